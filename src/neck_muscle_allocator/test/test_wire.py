"""The allocator's serialized answers read back as the messages rclpy itself would write."""

import numpy as np
import pytest


def _fields(message):
    """Return every field of a MuscleActivations message as plain Python values."""
    load = message.requested_head_load
    return (message.header.stamp.sec, message.header.stamp.nanosec, message.header.frame_id,
            list(message.name), list(message.activation), list(message.force),
            (load.force.x, load.force.y, load.force.z, load.torque.x, load.torque.y,
             load.torque.z), message.status, message.status_message, message.feasible_scale,
            message.cost, message.equilibrium_residual, message.solve_time)


def test_written_bytes_deserialize_to_the_message_rclpy_would_serialize():
    """300 random answers (names, none, odd string lengths, UTF-8, NaN): equal field by field."""
    from neck_msgs.msg import MuscleActivations
    from neck_muscle_allocator.wire import MuscleActivationsWriter
    from rclpy.serialization import deserialize_message, serialize_message
    rng = np.random.default_rng(0)
    names = [f'segment_{i}' + 'é' * (i % 7) for i in range(258)]
    writer = MuscleActivationsWriter(names)
    for _ in range(300):
        count = 258 if rng.random() < 0.7 else 0
        stamp = (int(rng.integers(-5, 10 ** 9)), int(rng.integers(0, 10 ** 9)))
        frame = 'head_cog'[:rng.integers(0, 9)]
        activation, force = rng.random(count), 100 * rng.random(count)
        load = rng.normal(size=6)
        status = int(rng.integers(0, 5))
        text = 'é' * int(rng.integers(0, 5)) + 'x' * int(rng.integers(0, 9))
        scale, cost, residual, solve = rng.random(4)
        if rng.random() < 0.2:
            cost = float('nan')
        expected = MuscleActivations()
        expected.header.stamp.sec, expected.header.stamp.nanosec = stamp
        expected.header.frame_id = frame
        expected.name = names if count else []
        expected.activation, expected.force = activation.tolist(), force.tolist()
        wrench = expected.requested_head_load
        (wrench.force.x, wrench.force.y, wrench.force.z, wrench.torque.x, wrench.torque.y,
         wrench.torque.z) = load.tolist()
        expected.status, expected.status_message = status, text
        (expected.feasible_scale, expected.cost, expected.equilibrium_residual,
         expected.solve_time) = scale, cost, residual, solve
        written = writer.serialize(stamp, frame, activation, force, load, status, text, scale,
                                   cost, residual, solve)
        got = _fields(deserialize_message(written, MuscleActivations))
        want = _fields(deserialize_message(serialize_message(expected), MuscleActivations))
        # repr: floats to the last bit, and a NaN equal to a NaN.
        assert repr(got) == repr(want)


def test_an_answer_of_the_wrong_length_is_refused():
    """Activations that do not match the names (or each other) raise, nothing is written."""
    from neck_muscle_allocator.wire import MuscleActivationsWriter
    writer = MuscleActivationsWriter(['a', 'b'])
    for activation, force in (([1.0], [1.0]), ([1.0, 2.0], [1.0])):
        with pytest.raises(ValueError, match='activations and'):
            writer.serialize((0, 0), 'head_cog', activation, force, np.zeros(6), 0, '', 1.0,
                             0.0, 0.0, 0.0)
