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
