"""
Write and read rosbag2 bags (sqlite3 or MCAP) with the neck_msgs types, using rosbags.

No rclpy here: bags can be written from a node (serialized CDR bytes straight from the wire)
and read in a plain script or test. The neck_msgs definitions are registered from the .msg
files themselves, found in the installed share/neck_msgs or in the source tree, so a bag
carries the exact definitions the graph used and opens in `ros2 bag` and Foxglove.
"""

import collections
import os
import pathlib

import numpy as np
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

INTERFACE_PACKAGE = 'neck_msgs'
STORAGE_PLUGINS = {'sqlite3': StoragePlugin.SQLITE3, 'mcap': StoragePlugin.MCAP}
_SOURCE_MSG_DIR = pathlib.Path(__file__).resolve().parents[2] / INTERFACE_PACKAGE


class BagError(Exception):
    """A bag could not be written or read; the message names the bag and the reason."""


def interface_directory():
    """Return the folder holding neck_msgs' msg/ and srv/ (installed share/ first)."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        candidate = pathlib.Path(prefix) / 'share' / INTERFACE_PACKAGE
        if (candidate / 'msg').is_dir():
            return candidate
    if (_SOURCE_MSG_DIR / 'msg').is_dir():
        return _SOURCE_MSG_DIR
    raise BagError('neck_msgs interface definitions not found (no share/neck_msgs/msg on '
                   'AMENT_PREFIX_PATH and no src/neck_msgs next to this package)')


def make_typestore():
    """Return a Jazzy typestore with every neck_msgs message type registered."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for msg_file in sorted((interface_directory() / 'msg').glob('*.msg')):
        type_name = f'{INTERFACE_PACKAGE}/msg/{msg_file.stem}'
        types.update(get_types_from_msg(msg_file.read_text(), type_name))
    store.register(types)
    return store


class BagWriter:
    """
    Append serialized messages to a new bag; counts what it wrote per topic.

    Use as a context manager or call close(); close() is idempotent and leaves a bag that
    rosbags and `ros2 bag` read.
    """

    def __init__(self, path, storage='sqlite3', typestore=None):
        """Create the bag at `path` (must not exist); storage is 'sqlite3' or 'mcap'."""
        if storage not in STORAGE_PLUGINS:
            raise BagError(f'unknown storage {storage!r}; use one of {sorted(STORAGE_PLUGINS)}')
        self.path = pathlib.Path(path)
        self.typestore = typestore or make_typestore()
        try:
            self._writer = Writer(self.path, version=9, storage_plugin=STORAGE_PLUGINS[storage])
            self._writer.open()
        except Exception as error:  # rosbags raises several types; name the bag
            raise BagError(f'cannot create bag {self.path}: {error}') from error
        self._connections = {}
        self.counts = collections.Counter()
        self._closed = False

    def add_topic(self, topic, msgtype):
        """Register `topic` with ROS type name `msgtype` (e.g. 'geometry_msgs/msg/Wrench')."""
        if topic in self._connections:
            return
        if msgtype not in self.typestore.fielddefs:
            raise BagError(f'unknown message type {msgtype!r} for topic {topic}')
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.typestore)

    def write_serialized(self, topic, data, timestamp_ns):
        """Write CDR bytes `data` received on `topic` at `timestamp_ns` (int, ns)."""
        self._writer.write(self._connections[topic], int(timestamp_ns), bytes(data))
        self.counts[topic] += 1

    def write(self, topic, message, timestamp_ns):
        """Serialize a rosbags message object and write it."""
        connection = self._connections[topic]
        data = self.typestore.serialize_cdr(message, connection.msgtype)
        self.write_serialized(topic, data, timestamp_ns)

    def close(self):
        """Finish the bag (metadata and indexes); safe to call twice."""
        if not self._closed:
            self._closed = True
            self._writer.close()

    def __enter__(self):
        """Return self."""
        return self

    def __exit__(self, *exc):
        """Close the bag."""
        self.close()


def read_messages(path, topics=None, typestore=None):
    """Yield (topic, timestamp_ns, message) for every message of a bag, in time order."""
    store = typestore or make_typestore()
    try:
        reader = Reader(pathlib.Path(path))
        reader.open()
    except Exception as error:
        raise BagError(f'cannot open bag {path}: {error}') from error
    try:
        connections = [c for c in reader.connections if topics is None or c.topic in topics]
        for connection, timestamp, raw in reader.messages(connections=connections):
            yield connection.topic, timestamp, store.deserialize_cdr(raw, connection.msgtype)
    finally:
        reader.close()


def topic_counts(path):
    """Return {topic: message count} from the bag's metadata."""
    try:
        with Reader(pathlib.Path(path)) as reader:
            return {c.topic: c.msgcount for c in reader.connections}
    except Exception as error:
        raise BagError(f'cannot open bag {path}: {error}') from error


def _flatten(message, prefix, row):
    """Collect the numeric leaves of a rosbags message into `row` ({dotted.name: value})."""
    if isinstance(message, (bool, int, float, np.integer, np.floating)):
        row[prefix] = float(message)
    elif isinstance(message, np.ndarray):
        if message.dtype.kind in 'biuf':
            row[prefix] = message.astype(float)
    elif hasattr(message, '__dataclass_fields__'):
        for field in message.__dataclass_fields__:
            _flatten(getattr(message, field), f'{prefix}.{field}' if prefix else field, row)


def bag_to_arrays(path, topics=None):
    """
    Turn a bag into numpy arrays per topic.

    Returns {topic: {'t': receive times [s] (float array), field: array}} where each numeric
    field of the message (dotted names, e.g. 'wrench.force.x', 'activation') becomes an
    array with one row per message. Fields whose length changes between messages are kept
    as lists.
    """
    rows = collections.defaultdict(list)
    stamps = collections.defaultdict(list)
    for topic, timestamp, message in read_messages(path, topics):
        row = {}
        _flatten(message, '', row)
        rows[topic].append(row)
        stamps[topic].append(timestamp * 1e-9)
    result = {}
    for topic, topic_rows in rows.items():
        columns = {'t': np.asarray(stamps[topic])}
        for key in topic_rows[0]:
            values = [r.get(key) for r in topic_rows]
            try:
                columns[key] = np.asarray(values, dtype=float)
            except (ValueError, TypeError):
                columns[key] = values
        result[topic] = columns
    return result
