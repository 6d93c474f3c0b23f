"""
The allocator's answer, neck_msgs/MuscleActivations, written straight into its wire bytes.

rclpy turns a message into bytes field by field: the 258 segment names alone (the same in
every answer) cost about 0.1 ms a message to convert, and building the Python message with
three 258-element lists about as much again, on a node whose whole answer otherwise takes
0.3-0.6 ms. `MuscleActivationsWriter` writes the serialized message instead (the plain CDR
encoding, little endian, that rmw_fastrtps publishes), with the name sequence encoded once;
`Publisher.publish` takes the bytes as they are. The field order and types are those of
neck_msgs/msg/MuscleActivations.msg; test/test_wire.py reads the bytes back with rclpy's
deserializer against rclpy's own serialization (padding bytes aside, which rclpy leaves
uninitialized), so a changed message definition fails there, not on the wire. No rclpy
import here.
"""

import struct

import numpy as np

ENCAPSULATION_CDR_LE = b'\x00\x01\x00\x00'  # representation identifier CDR, little endian


def _align(buffer, alignment):
    """Pad `buffer` (the payload after the encapsulation header) to a multiple of alignment."""
    buffer.extend(b'\x00' * (-len(buffer) % alignment))


def _put_string(buffer, text):
    """Append a CDR string: uint32 length with the terminating NUL, UTF-8 bytes, NUL."""
    encoded = text.encode('utf-8')
    _align(buffer, 4)
    buffer.extend(struct.pack('<I', len(encoded) + 1))
    buffer.extend(encoded)
    buffer.extend(b'\x00')


def _put_doubles(buffer, values):
    """Append a CDR float64 sequence: uint32 count, then the values aligned to 8 bytes."""
    values = np.ascontiguousarray(values, dtype='<f8')
    _align(buffer, 4)
    buffer.extend(struct.pack('<I', values.size))
    if values.size:
        _align(buffer, 8)
        buffer.extend(values.tobytes())


class MuscleActivationsWriter:
    """Serialize MuscleActivations answers for a fixed list of segment names."""

    def __init__(self, names):
        """names: the segment names every answer with activations carries, in order."""
        self.names = tuple(names)
        self._name_blocks = {}  # payload offset mod 8 -> encoded name sequence

    def _names_block(self, offset):
        """Return the encoded name sequence for a sequence starting at payload `offset`."""
        key = offset % 8
        block = self._name_blocks.get(key)
        if block is None:
            buffer = bytearray(b'\x00' * key)
            _align(buffer, 4)
            buffer.extend(struct.pack('<I', len(self.names)))
            for name in self.names:
                _put_string(buffer, name)
            block = bytes(buffer[key:])
            self._name_blocks[key] = block
        return block

    def serialize(self, stamp, frame_id, activation, force, requested_load, status,
                  status_message, feasible_scale, cost, residual, solve_time):
        """
        Return the serialized message (bytes, with the encapsulation header).

        stamp: (sec, nanosec) of the header; frame_id: str; activation [-] and force [N]:
        arrays of the names' length, or both empty (then no names: a SKIPPED answer);
        requested_load: 6 numbers (force [N], moment [N m]); status: uint8 code;
        status_message: str; feasible_scale [-], cost, residual [N m], solve_time [s].
        """
        activation = np.asarray(activation, dtype=float).ravel()
        force = np.asarray(force, dtype=float).ravel()
        if activation.size != force.size or activation.size not in (0, len(self.names)):
            raise ValueError(f'{activation.size} activations and {force.size} forces for '
                             f'{len(self.names)} names')
        payload = bytearray(struct.pack('<iI', int(stamp[0]), int(stamp[1])))
        _put_string(payload, frame_id)
        if activation.size:
            _align(payload, 4)
            payload.extend(self._names_block(len(payload)))
        else:
            _align(payload, 4)
            payload.extend(struct.pack('<I', 0))
        _put_doubles(payload, activation)
        _put_doubles(payload, force)
        _align(payload, 8)
        payload.extend(np.asarray(requested_load, dtype='<f8').reshape(6).tobytes())
        payload.extend(struct.pack('<B', int(status)))
        _put_string(payload, status_message)
        _align(payload, 8)
        payload.extend(struct.pack('<4d', feasible_scale, cost, residual, solve_time))
        return ENCAPSULATION_CDR_LE + bytes(payload)
