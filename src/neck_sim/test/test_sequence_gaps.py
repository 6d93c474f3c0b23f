"""Messages never delivered are found as gaps in one publisher's sequence numbers."""

from neck_sim.node_support import SequenceGaps


def test_gaps_between_received_messages_are_counted():
    """1, 2, 5, 6, 10: 3, 4 and 7, 8, 9 were missed; each call returns its own gap."""
    gaps = SequenceGaps()
    assert [gaps.observe(s, 1) for s in (1, 2, 5, 6, 10)] == [0, 0, 2, 0, 3]
    assert gaps.missed == 5


def test_unknown_or_several_publishers_reset_the_reference():
    """
    Without a sequence number, or with two publishers matched, nothing can be attributed.

    The count then restarts from the next message (a new publisher's numbers restart).
    """
    gaps = SequenceGaps()
    gaps.observe(10, 1)
    assert gaps.observe(None, 1) == 0
    assert gaps.observe(20, 1) == 0  # no reference after the unknown one
    assert gaps.observe(30, 2) == 0
    assert gaps.observe(1, 1) == 0  # a new publisher starts at 1
    assert gaps.observe(3, 1) == 1
    assert gaps.missed == 1


def test_messages_received_without_their_number_are_not_counted_as_missed():
    """
    1, (unnumbered), (unnumbered), 6: of 2..5 two arrived unnumbered, two were missed.

    The executor hands the allocator its first load of a callback without the message info;
    such a load still arrived, and the next numbered one settles the gap.
    """
    gaps = SequenceGaps()
    gaps.observe(1, 1)
    gaps.observe_unnumbered()
    gaps.observe_unnumbered()
    assert gaps.observe(6, 1) == 2
    gaps.observe_unnumbered()
    assert gaps.observe(8, 1) == 0  # 7 was the unnumbered one
    assert gaps.missed == 2


def test_unnumbered_messages_before_any_number_change_nothing():
    """Without a reference number there is nothing to settle: the first gap counts in full."""
    gaps = SequenceGaps()
    gaps.observe_unnumbered()
    gaps.observe(5, 1)
    assert gaps.observe(9, 1) == 3
    assert gaps.missed == 3
