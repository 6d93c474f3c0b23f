"""
Write and read rosbag2 bags (sqlite3 or MCAP) with the neck_msgs types, using rosbags.

No rclpy here: bags can be written from a node (serialized CDR bytes straight from the wire)
and read in a plain script or test. The neck_msgs definitions are registered from the .msg
files themselves, found in the installed share/neck_msgs or in the source tree, so a bag
carries the exact definitions the graph used and opens in `ros2 bag` and Foxglove.

Crash safety: a BagWriter makes what it wrote durable at least every `flush_period` (sqlite3:
a commit; MCAP: the open chunk closed and the file flushed) and keeps metadata.yaml current
with what is durable, so a writer killed with SIGKILL loses at most the last period. A full
disk (or any storage error) raises BagError at once, naming the bag. `repair(path)` makes a
bag left by a killed writer readable: sqlite3 counts what the database holds and rewrites
metadata.yaml; MCAP keeps every complete record of the file (a truncated tail is dropped) and
rewrites the file with its summary. Command line: `python -m neck_bringup.bag_tools repair
BAG` (also `info BAG`).

The flush reaches into rosbags' storage writers (the sqlite connection, the MCAP chunk and
file): rosbags is pinned in ros2_ws/requirements.lock and tests/test_bag_crash.py covers it.
"""

import argparse
import collections
import io
import os
import pathlib
import sqlite3
import struct
import sys
import time

import numpy as np
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
import yaml

INTERFACE_PACKAGE = 'neck_msgs'
STORAGE_PLUGINS = {'sqlite3': StoragePlugin.SQLITE3, 'mcap': StoragePlugin.MCAP}
STORAGE_SUFFIXES = {'sqlite3': '.db3', 'mcap': '.mcap'}
BAG_VERSION = 9
FLUSH_PERIOD_S = 0.5
UNKNOWN_TYPE_HASH = 'RIHS01_' + '0' * 64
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


def offered_qos(history, depth, reliability, durability, deadline_ns, lifespan_ns,
                liveliness, lease_ns, avoid_ros_namespace_conventions=False):
    """
    Return a rosbags Qos from the values of an rmw QoS profile.

    The enums are rmw's integers (rclpy's HistoryPolicy, ReliabilityPolicy, DurabilityPolicy
    and LivelinessPolicy values); the durations are in ns.
    """
    def as_time(nanoseconds):
        nanoseconds = int(nanoseconds)
        return QosTime(nanoseconds // 10**9, nanoseconds % 10**9)

    def member(enum, value):
        try:
            return enum(int(value))
        except ValueError:
            return enum.UNKNOWN
    return Qos(member(QosHistory, history), int(depth), member(QosReliability, reliability),
               member(QosDurability, durability), as_time(deadline_ns), as_time(lifespan_ns),
               member(QosLiveliness, liveliness), as_time(lease_ns),
               bool(avoid_ros_namespace_conventions))


def metadata_document(storage, file_name, topics, start_ns, end_ns):
    """
    Return the rosbag2 (version 9) metadata.yaml text of a bag of one file.

    `topics` is a list of dicts with name, type, serialization_format, offered_qos_profiles
    (a list of rosbags Qos), type_description_hash and message_count; times in ns.
    """
    count = sum(t['message_count'] for t in topics)
    start_ns = start_ns if count else 0
    duration = max(0, end_ns - start_ns) if count else 0
    information = {
        'version': BAG_VERSION,
        'storage_identifier': storage,
        'relative_file_paths': [file_name],
        'duration': {'nanoseconds': int(duration)},
        'starting_time': {'nanoseconds_since_epoch': int(start_ns)},
        'message_count': int(count),
        'topics_with_message_count': [
            {'topic_metadata': {
                'name': t['name'], 'type': t['type'],
                'serialization_format': t['serialization_format'],
                'offered_qos_profiles': dump_qos_v9(list(t['offered_qos_profiles'])),
                'type_description_hash': t['type_description_hash']},
             'message_count': int(t['message_count'])} for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': file_name, 'starting_time': {'nanoseconds_since_epoch': int(start_ns)},
                   'duration': {'nanoseconds': int(duration)}, 'message_count': int(count)}],
        'custom_data': None,
        'ros_distro': 'rosbags',
    }
    return yaml.safe_dump({'rosbag2_bagfile_information': information}, sort_keys=False)


def write_metadata(bag_path, text):
    """Replace BAG/metadata.yaml by `text` atomically (write a sibling, then rename)."""
    target = pathlib.Path(bag_path) / 'metadata.yaml'
    temporary = target.with_suffix('.yaml.tmp')
    temporary.write_text(text, 'utf8')
    temporary.replace(target)


def _storage_error(path, action, error):
    text = str(error)
    if isinstance(error, OSError) and error.errno == 28 or 'full' in text.lower():
        return BagError(f'bag {path}: disk full while {action} ({text}); what was flushed '
                        'before is kept')
    return BagError(f'bag {path}: storage error while {action}: {text}')


class BagWriter:
    """
    Append serialized messages to a new bag; counts what it wrote per topic.

    Durable at least every `flush_period` seconds of writing (call flush() from a timer to
    cover quiet periods too), metadata.yaml current with the durable part. Use as a context
    manager or call close(); close() is idempotent and leaves a bag that rosbags and
    `ros2 bag` read. After a storage error (disk full) every write raises BagError.
    """

    def __init__(self, path, storage='sqlite3', typestore=None, flush_period=FLUSH_PERIOD_S):
        """Create the bag at `path` (must not exist); storage is 'sqlite3' or 'mcap'."""
        if storage not in STORAGE_PLUGINS:
            raise BagError(f'unknown storage {storage!r}; use one of {sorted(STORAGE_PLUGINS)}')
        self.path = pathlib.Path(path)
        self.storage = storage
        self.typestore = typestore or make_typestore()
        self.flush_period = float(flush_period)
        try:
            self._writer = Writer(self.path, version=BAG_VERSION,
                                  storage_plugin=STORAGE_PLUGINS[storage])
            self._writer.open()
        except Exception as error:  # rosbags raises several types; name the bag
            raise BagError(f'cannot create bag {self.path}: {error}') from error
        self._connections = {}
        self._qos = {}
        self.counts = collections.Counter()
        self.durable_counts = collections.Counter()
        self._times = [None, None]  # first and last timestamp written [ns]
        self._durable_times = [None, None]
        self._closed = False
        self.error = None
        self._last_flush = time.monotonic()
        self._write_metadata()

    def add_topic(self, topic, msgtype, offered_qos_profiles=()):
        """
        Register `topic` with ROS type name `msgtype` (e.g. 'geometry_msgs/msg/Wrench').

        `offered_qos_profiles`: the publishers' QoS (rosbags Qos, see offered_qos()), stored in
        the bag so that a replay can offer the same.
        """
        if topic in self._connections:
            return
        if msgtype not in self.typestore.fielddefs:
            raise BagError(f'unknown message type {msgtype!r} for topic {topic}')
        self._check_usable()
        self._qos[topic] = list(offered_qos_profiles)
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.typestore,
            offered_qos_profiles=self._qos[topic])

    def has_topic(self, topic):
        """Return True if `topic` is registered."""
        return topic in self._connections

    def write_serialized(self, topic, data, timestamp_ns):
        """Write CDR bytes `data` received on `topic` at `timestamp_ns` (int, ns)."""
        self._check_usable()
        timestamp_ns = int(timestamp_ns)
        try:
            self._writer.write(self._connections[topic], timestamp_ns, bytes(data))
        except (sqlite3.Error, OSError) as error:
            self._fail(_storage_error(self.path, 'writing', error))
        self.counts[topic] += 1
        first, last = self._times
        self._times = [timestamp_ns if first is None else min(first, timestamp_ns),
                       timestamp_ns if last is None else max(last, timestamp_ns)]
        if time.monotonic() - self._last_flush >= self.flush_period:
            self.flush()

    def write(self, topic, message, timestamp_ns):
        """Serialize a rosbags message object and write it."""
        connection = self._connections[topic]
        data = self.typestore.serialize_cdr(message, connection.msgtype)
        self.write_serialized(topic, data, timestamp_ns)

    def flush(self):
        """Make everything written so far durable and metadata.yaml say so."""
        if self._closed or self.error is not None:
            return
        self._last_flush = time.monotonic()
        storage = self._writer.storage
        try:
            if self.storage == 'sqlite3':
                storage.conn.commit()
            else:
                if storage.chunk.bio.tell():
                    storage.close_chunk()
                storage.bio.flush()
            self.durable_counts = collections.Counter(self.counts)
            self._durable_times = list(self._times)
            self._write_metadata()
        except (sqlite3.Error, OSError) as error:
            self._fail(_storage_error(self.path, 'flushing', error))

    def _write_metadata(self):
        first, last = self._durable_times
        topics = [{'name': topic, 'type': connection.msgtype, 'serialization_format': 'cdr',
                   'offered_qos_profiles': self._qos[topic],
                   'type_description_hash': connection.digest,
                   'message_count': self.durable_counts[topic]}
                  for topic, connection in self._connections.items()]
        file_name = self.path.name + STORAGE_SUFFIXES[self.storage]
        write_metadata(self.path, metadata_document(
            self.storage, file_name, topics, first or 0, last or 0))

    def _check_usable(self):
        if self.error is not None:
            raise self.error
        if self._closed:
            raise BagError(f'bag {self.path} is closed')

    def _fail(self, error):
        self.error = error
        raise error

    def close(self):
        """Finish the bag (metadata and indexes); safe to call twice; raises BagError."""
        if self._closed:
            return
        self._closed = True
        if self.error is not None:
            # The storage refused writes: drop what is not durable, keep the rest and its
            # metadata.yaml as last written.
            storage, self._writer.storage = self._writer.storage, None
            try:
                if self.storage == 'sqlite3':
                    storage.conn.rollback()
                    storage.conn.close()
                else:
                    storage.bio.close()
            except (sqlite3.Error, OSError):
                pass
            return
        try:
            self._writer.close()
        except (sqlite3.Error, OSError) as error:
            self.error = _storage_error(self.path, 'closing', error)
            raise self.error from error

    def __enter__(self):
        """Return self."""
        return self

    def __exit__(self, *exc):
        """Close the bag."""
        self.close()


def open_reader(path):
    """Return an opened rosbags Reader of the bag at `path`; BagError names bag and reason."""
    try:
        reader = Reader(pathlib.Path(path))
        reader.open()
    except Exception as error:  # rosbags raises several types; name the bag
        raise BagError(f'cannot open bag {path}: {error}') from error
    return reader


def read_messages(path, topics=None, typestore=None):
    """Yield (topic, timestamp_ns, message) for every message of a bag, in time order."""
    store = typestore or make_typestore()
    reader = open_reader(path)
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


# --- Repair of bags left by a killed or starved writer -------------------------------------

def _bag_file(path):
    """Return (storage, file) of the bag folder `path` (one .db3 or .mcap file)."""
    path = pathlib.Path(path)
    if not path.is_dir():
        raise BagError(f'bag {path}: not a folder')
    for storage, suffix in STORAGE_SUFFIXES.items():
        files = sorted(path.glob('*' + suffix))
        if len(files) == 1:
            return storage, files[0]
        if len(files) > 1:
            raise BagError(f'bag {path}: {len(files)} {suffix} files, expected one')
    raise BagError(f'bag {path}: no .db3 or .mcap file')


def repair(path):
    """
    Make the bag at `path` readable after its writer died; return {topic: recovered count}.

    sqlite3: the database's own journal rolls back the unfinished transaction; the topics
    and counts it holds are written to metadata.yaml. MCAP: every complete record is kept
    (the file is rewritten from its readable prefix with index and summary; the original is
    kept as FILE.damaged). Raises BagError with the reason if nothing can be recovered.
    """
    path = pathlib.Path(path)
    storage, data_file = _bag_file(path)
    if storage == 'sqlite3':
        return _repair_sqlite(path, data_file)
    return _repair_mcap(path, data_file)


def _repair_sqlite(path, data_file):
    try:
        connection = sqlite3.connect(str(data_file))
        try:
            check = connection.execute('PRAGMA quick_check').fetchone()[0]
            if check != 'ok':
                raise BagError(f'bag {path}: database damaged ({check})')
            topics = connection.execute(
                'SELECT t.id, t.name, t.type, t.serialization_format, t.offered_qos_profiles, '
                't.type_description_hash, COUNT(m.id), MIN(m.timestamp), MAX(m.timestamp) '
                'FROM topics t LEFT JOIN messages m ON m.topic_id = t.id GROUP BY t.id '
                'ORDER BY t.id').fetchall()
        finally:
            connection.close()
    except sqlite3.Error as error:
        raise BagError(f'bag {path}: cannot read {data_file.name}: {error}') from error
    entries, starts, ends = [], [], []
    for _, name, msgtype, fmt, qos_text, digest, count, first, last in topics:
        entries.append({'name': name, 'type': msgtype, 'serialization_format': fmt,
                        'offered_qos_profiles': parse_qos(qos_text) if qos_text else [],
                        'type_description_hash': digest, 'message_count': count})
        if count:
            starts.append(first)
            ends.append(last)
    write_metadata(path, metadata_document('sqlite3', data_file.name, entries,
                                           min(starts, default=0), max(ends, default=0)))
    return {e['name']: e['message_count'] for e in entries}


class _Truncated(Exception):
    """The MCAP stream ends inside a record."""


def _take(stream, size):
    data = stream.read(size)
    if len(data) != size:
        raise _Truncated()
    return data


def _string(stream):
    (length,) = struct.unpack('<I', _take(stream, 4))
    return _take(stream, length).decode('utf8')


def _string_map(stream):
    (length,) = struct.unpack('<I', _take(stream, 4))
    inner = io.BytesIO(_take(stream, length))
    result = {}
    while inner.tell() < length:
        key = _string(inner)
        result[key] = _string(inner)
    return result


def _mcap_records(stream):
    """Yield (opcode, content bytes) of the complete records of an MCAP stream."""
    while True:
        head = stream.read(9)
        if len(head) < 9:
            return
        opcode, length = struct.unpack('<BQ', head)
        content = stream.read(length)
        if len(content) != length:
            return
        yield opcode, content


def _scan_mcap(data_file):
    """Return (schemas, channels, messages) recovered from an MCAP file's complete records."""
    schemas, channels, messages = {}, {}, []

    def visit(opcode, content):
        body = io.BytesIO(content)
        if opcode == 0x03:  # Schema
            (schema_id,) = struct.unpack('<H', _take(body, 2))
            name, encoding = _string(body), _string(body)
            (length,) = struct.unpack('<I', _take(body, 4))
            schemas[schema_id] = (name, encoding, _take(body, length).decode('utf8'))
        elif opcode == 0x04:  # Channel
            channel_id, schema_id = struct.unpack('<HH', _take(body, 4))
            topic, encoding = _string(body), _string(body)
            channels[channel_id] = (schema_id, topic, encoding, _string_map(body))
        elif opcode == 0x05:  # Message
            channel_id, _, log_time, _ = struct.unpack('<HIQQ', _take(body, 22))
            messages.append((channel_id, log_time, body.read()))
        elif opcode == 0x06:  # Chunk
            _take(body, 28)
            compression = _string(body)
            (length,) = struct.unpack('<Q', _take(body, 8))
            records = _take(body, length)
            if compression == 'zstd':
                from backports import zstd  # what rosbags uses on Python 3.11
                records = zstd.decompress(records)
            elif compression:
                raise BagError(f'{data_file}: chunk compression {compression!r} not supported')
            for inner in _mcap_records(io.BytesIO(records)):
                visit(*inner)

    with open(data_file, 'rb') as stream:
        if stream.read(8) != b'\x89MCAP0\r\n':
            raise BagError(f'{data_file}: not an MCAP file (bad magic)')
        for record in _mcap_records(stream):
            try:
                visit(*record)
            except _Truncated:
                break
    return schemas, channels, messages


def _repair_mcap(path, data_file):
    schemas, channels, messages = _scan_mcap(data_file)
    if not channels:
        raise BagError(f'bag {path}: no complete channel record in {data_file.name}')
    store = make_typestore()
    rebuilt = path.parent / f'.{path.name}.repair'
    if rebuilt.exists():
        raise BagError(f'bag {path}: {rebuilt} exists (an earlier repair?); remove it')
    writer = Writer(rebuilt, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    connections, counts = {}, {}
    for channel_id, (schema_id, topic, encoding, metadata) in sorted(channels.items()):
        msgtype, _, msgdef = schemas.get(schema_id, ('', '', ''))
        try:
            digest = store.hash_rihs01(msgtype)
        except Exception:  # a type this workspace does not know: keep the definition
            digest = UNKNOWN_TYPE_HASH
        qos = metadata.get('offered_qos_profiles', '')
        connections[channel_id] = writer.add_connection(
            topic, msgtype, msgdef=msgdef, rihs01=digest, serialization_format=encoding,
            offered_qos_profiles=parse_qos(qos) if qos else [])
        counts[topic] = 0
    for channel_id, log_time, data in messages:
        if channel_id in connections:
            writer.write(connections[channel_id], log_time, data)
            counts[connections[channel_id].topic] += 1
    writer.close()
    data_file.rename(data_file.with_name(data_file.name + '.damaged'))
    (rebuilt / (rebuilt.name + '.mcap')).rename(data_file)
    text = (rebuilt / 'metadata.yaml').read_text()
    write_metadata(path, text.replace(rebuilt.name + '.mcap', data_file.name))
    (rebuilt / 'metadata.yaml').unlink()
    rebuilt.rmdir()
    return counts


def main(argv=None):
    """`python -m neck_bringup.bag_tools repair|info BAG`: repair a bag or print its counts."""
    parser = argparse.ArgumentParser(prog='python -m neck_bringup.bag_tools',
                                     description='Repair or inspect a rosbag2 bag.')
    parser.add_argument('verb', choices=['repair', 'info'])
    parser.add_argument('bag')
    args = parser.parse_args(argv)
    try:
        counts = repair(args.bag) if args.verb == 'repair' else topic_counts(args.bag)
    except BagError as error:
        print(f'bag_tools: {error}', file=sys.stderr)
        return 2
    for topic, count in sorted(counts.items()):
        print(f'{topic}: {count}')
    print(f'{sum(counts.values())} messages' + (' recovered' if args.verb == 'repair' else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
