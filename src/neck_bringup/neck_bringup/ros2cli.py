"""
The workspace's `ros2` command: the verbs of ros2cli a user of the neck graph needs.

ros2cli itself is not installable from the pip wheels this workspace runs on, so this module
gives the same command lines and, where it covers them, the same output:

    ros2 run PKG EXE [ARGS] [--ros-args ...]       (rclpy parses --ros-args itself)
    ros2 topic list [-t] | info TOPIC [-v] | echo TOPIC [TYPE] [--once] [--field F]
               | pub TOPIC TYPE [VALUES] [--once | -t N] [-r HZ] | hz TOPIC [--window N]
    ros2 node list | info NODE
    ros2 param list [NODE] | get NODE NAME | set NODE NAME VALUE | describe NODE NAME
               | dump NODE
    ros2 service list [-t] | call SERVICE TYPE [VALUES]
    ros2 bag info BAG | play BAG [--clock [HZ]] [-r RATE] [--topics T ...] | reindex BAG
               | record [-o BAG] [-a | TOPIC ...] [-s sqlite3|mcap] [--use-sim-time]

On a full ROS 2 install the real ros2 comes first on PATH and this one is never used (env.sh
puts ros2_ws/bin on PATH only when no other `ros2` exists). The command's own participant is
a hidden node `_ros2cli_<pid>` confined like every node here (LOCALHOST, loopback profile).
"""

import argparse
import importlib
import os
import pathlib
import sys
import time

import yaml

# Without a ros2 daemon every command discovers the graph itself; on a loaded 2-core machine
# took up to 2.6 s with 3 s announcements, up to 1.3 s with the 1 s of config/dds (measured)
DISCOVERY_WAIT_S = 2.5  # [s] for discovery (a command that names its node or topic returns
DISCOVERY_QUIET_S = 0.5  # [s] once that is seen), then until nothing changed for this long,
DISCOVERY_MAX_S = 10.0  # [s] but no longer than this
HIDDEN_PREFIX = '_'


# --- Messages as YAML (rosidl_runtime_py is not in the wheels) -----------------------------

def interface_class(type_name, kind='msg'):
    """Return the class of 'pkg/msg/Type' (or 'pkg/Type'); `kind` is 'msg' or 'srv'."""
    parts = type_name.split('/')
    if len(parts) == 2:
        parts = [parts[0], kind, parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f'the passed {kind} type is invalid: {type_name!r}')
    try:
        module = importlib.import_module(f'{parts[0]}.{parts[1]}')
        return getattr(module, parts[2])
    except (ImportError, AttributeError):
        raise ValueError(f'the passed {kind} type is invalid: {type_name!r}') from None


def message_to_ordered(message):
    """Return a message as plain Python data (dicts, lists, numbers, strings)."""
    if hasattr(message, 'get_fields_and_field_types'):
        return {field: message_to_ordered(getattr(message, field))
                for field in message.get_fields_and_field_types()}
    if isinstance(message, (list, tuple)) or type(message).__name__ in ('array', 'ndarray'):
        return [message_to_ordered(item) for item in message]
    if isinstance(message, bytes):
        return list(message)
    if hasattr(message, 'item'):  # numpy scalars
        return message.item()
    return message


def set_message_fields(message, values):
    """Fill `message` from a mapping (as parsed from YAML); raise ValueError naming a field."""
    if values is None:
        return message
    if not isinstance(values, dict):
        raise ValueError(f'expected a mapping of field names, got {values!r}')
    fields = message.get_fields_and_field_types()
    for name, value in values.items():
        if name not in fields:
            raise ValueError(f'{type(message).__name__} has no field {name!r}; fields: '
                             f'{", ".join(fields)}')
        current = getattr(message, name)
        try:
            if hasattr(current, 'get_fields_and_field_types'):
                set_message_fields(current, value)
                continue
            field_type = fields[name]
            if ('sequence<' in field_type or '[' in field_type) and '/' in field_type:
                item_class = type(current[0]) if len(current) else _item_class(field_type)
                value = [set_message_fields(item_class(), v) for v in value]
            elif isinstance(current, float) or field_type in ('double', 'float'):
                value = float(value)
            elif isinstance(current, bool):
                value = bool(value)
            elif isinstance(current, int):
                value = int(value)
            setattr(message, name, value)
        except (TypeError, ValueError, AssertionError) as error:
            raise ValueError(f'field {name!r}: {error}') from None
    return message


def _item_class(field_type):
    inner = field_type.split('<', 1)[-1].rstrip('>').split('[')[0].split(',')[0]
    package, _, name = inner.partition('/')
    return interface_class(f'{package}/msg/{name}')


def parse_values(text):
    """Parse the VALUES argument (YAML) of pub and call."""
    try:
        return yaml.safe_load(text) if text else {}
    except yaml.YAMLError as error:
        raise ValueError(f'the passed value needs to be a dictionary in YAML format: {error}')


# --- The command's node ----------------------------------------------------------------------

class Cli:
    """An rclpy context with one hidden node, spun on demand."""

    def __init__(self):
        """Initialise rclpy (confined to loopback like every process of the workspace)."""
        from neck_bringup.dds import confine_to_loopback
        confine_to_loopback(os.environ)  # Cli is also used on its own (tests, scripts)
        import rclpy
        self.rclpy = rclpy
        rclpy.init(args=['ros2', '--ros-args', '--disable-rosout-logs'])
        self.node = rclpy.create_node(f'{HIDDEN_PREFIX}ros2cli_{os.getpid()}',
                                      start_parameter_services=False)

    def spin_for(self, seconds):
        """Process callbacks for `seconds` [s]."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=min(0.05, end - time.monotonic()))

    def spin_until(self, future, timeout):
        """Spin until `future` is done or `timeout` [s] passed; return the result or None."""
        self.rclpy.spin_until_future_complete(self.node, future, timeout_sec=timeout)
        return future.result() if future.done() else None

    def discover(self, node=None, topic=None):
        """
        Give discovery time to find the graph (there is no ros2 daemon keeping it).

        Spins at least DISCOVERY_WAIT_S and until the set of nodes and topics has not changed
        for DISCOVERY_QUIET_S, at most DISCOVERY_MAX_S; with `node` or `topic`, until it is
        seen.
        """
        start = time.monotonic()
        last, quiet_since = None, start
        while time.monotonic() - start < DISCOVERY_MAX_S:
            self.spin_for(0.1)
            seen = (tuple(self.nodes()), tuple(sorted(
                name for name, _ in self.node.get_topic_names_and_types())))
            if seen != last:
                last, quiet_since = seen, time.monotonic()
            topics = [] if topic is None else [topic] if isinstance(topic, str) else topic
            found = (node is None or node in seen[0]) and all(t in seen[1] for t in topics)
            waited = time.monotonic() - start >= DISCOVERY_WAIT_S or topics or node
            if found and waited and time.monotonic() - quiet_since >= DISCOVERY_QUIET_S:
                return

    def close(self):
        """Destroy the node and shut down."""
        self.node.destroy_node()
        self.rclpy.try_shutdown()

    def nodes(self):
        """Return the fully qualified names of the visible nodes, sorted."""
        names = self.node.get_node_names_and_namespaces()
        return sorted(f'{ns.rstrip("/")}/{name}' for name, ns in names
                      if not name.startswith(HIDDEN_PREFIX))

    def topic_type(self, topic):
        """Return the type name of `topic` or raise ValueError."""
        for name, types in self.node.get_topic_names_and_types():
            if name == topic:
                return types[0]
        raise ValueError(f'Could not determine the type for the passed topic {topic}')


def qos_text(profile):
    """Describe an rclpy QoS profile as `ros2 topic info -v` does."""
    def duration(value):
        return f'{value.nanoseconds} nanoseconds' if value.nanoseconds < 2**62 else 'Infinite'
    return (f'  Reliability: {profile.reliability.name}\n'
            f'  History (Depth): {profile.history.name} ({profile.depth})\n'
            f'  Durability: {profile.durability.name}\n'
            f'  Lifespan: {duration(profile.lifespan)}\n'
            f'  Deadline: {duration(profile.deadline)}\n'
            f'  Liveliness: {profile.liveliness.name}\n'
            f'  Liveliness lease duration: {duration(profile.liveliness_lease_duration)}')


def subscription_qos(cli, topic):
    """Return a QoS that matches every publisher of `topic` (best effort if any is)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    publishers = cli.node.get_publishers_info_by_topic(topic)
    best_effort = any(p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                      for p in publishers)
    transient = publishers and all(
        p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
    return QoSProfile(depth=100, reliability=(ReliabilityPolicy.BEST_EFFORT if best_effort
                                              else ReliabilityPolicy.RELIABLE),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient
                                  else DurabilityPolicy.VOLATILE))


# --- Verbs -----------------------------------------------------------------------------------

def cmd_run(args):
    """Replace this process by the executable (its own --ros-args handling applies)."""
    from neck_bringup.runner import find_executable, RunnerError
    try:
        executable = find_executable(args.package, args.executable)
    except RunnerError as error:
        print(error, file=sys.stderr)
        return 1
    os.execv(str(executable), [str(executable), *args.argv])


def cmd_topic(args, cli):
    """ros2 topic list | info | echo | pub | hz."""
    if args.verb == 'list':
        cli.discover()
        for name, types in sorted(cli.node.get_topic_names_and_types()):
            print(f'{name} [{", ".join(types)}]' if args.show_types else name)
        return 0
    if args.verb == 'info':
        cli.discover(topic=args.topic)
        type_name = cli.topic_type(args.topic)
        publishers = cli.node.get_publishers_info_by_topic(args.topic)
        subscribers = [s for s in cli.node.get_subscriptions_info_by_topic(args.topic)
                       if not s.node_name.startswith(HIDDEN_PREFIX)]
        print(f'Type: {type_name}')
        for title, endpoints in (('Publisher', publishers), ('Subscription', subscribers)):
            print(f'{title} count: {len(endpoints)}')
            if args.verbose:
                for info in endpoints:
                    print(f'\nNode name: {info.node_name}\nNode namespace: '
                          f'{info.node_namespace}\nTopic type: {info.topic_type}\n'
                          f'Endpoint type: {info.endpoint_type.name}\n'
                          f'QoS profile:\n{qos_text(info.qos_profile)}')
            print()
        return 0
    if args.verb == 'echo':
        return _echo(args, cli)
    if args.verb == 'pub':
        return _pub(args, cli)
    if args.verb == 'hz':
        return _hz(args, cli)
    raise AssertionError(args.verb)


def _echo(args, cli):
    cli.discover(topic=None if args.type else args.topic)
    type_name = args.type or cli.topic_type(args.topic)
    message_class = interface_class(type_name)
    received = []

    def show(message):
        if args.once and received:
            return
        data = message_to_ordered(message)
        for part in (args.field or '').split('.') if args.field else []:
            data = data[part]
        text = yaml.safe_dump(data, default_flow_style=False, sort_keys=False).rstrip()
        print(text.removesuffix('\n...') + '\n---', flush=True)
        received.append(1)

    cli.node.create_subscription(message_class, args.topic, show,
                                 subscription_qos(cli, args.topic))
    while cli.rclpy.ok() and not (args.once and received):
        cli.spin_for(0.05)
    return 0


def _pub(args, cli):
    message_class = interface_class(args.type)
    message = set_message_fields(message_class(), parse_values(args.values))
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    publisher = cli.node.create_publisher(message_class, args.topic, QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE))
    times = 1 if args.once else args.times
    # Wait for a subscriber like ros2 topic pub (a message published before the match is
    # lost), at most `--wait-matching-subscriptions` seconds.
    deadline = time.monotonic() + args.wait_matching_subscriptions
    while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
        cli.spin_for(0.05)
    print('publisher: beginning loop\n')
    count = 0
    while cli.rclpy.ok() and (times == 0 or count < times):
        count += 1
        print(f'publishing #{count}: {message}\n', flush=True)
        publisher.publish(message)
        if times == 0 or count < times:
            cli.spin_for(1.0 / args.rate)
    from rclpy.duration import Duration
    publisher.wait_for_all_acked(Duration(seconds=1.0))
    return 0


def _hz(args, cli):
    cli.discover(topic=args.topic)
    message_class = interface_class(cli.topic_type(args.topic))
    arrivals = []
    cli.node.create_subscription(message_class, args.topic,
                                 lambda _: arrivals.append(time.monotonic()),
                                 subscription_qos(cli, args.topic))
    import numpy as np
    shown = 0
    end = time.monotonic() + args.duration if args.duration else None
    while cli.rclpy.ok() and (end is None or time.monotonic() < end):
        cli.spin_for(1.0)
        window = arrivals[-args.window:]
        if len(window) < 2 or len(arrivals) == shown:
            continue
        shown = len(arrivals)
        periods = np.diff(window)
        print(f'average rate: {1.0 / periods.mean():.3f}\n\tmin: {periods.min():.3f}s max: '
              f'{periods.max():.3f}s std dev: {periods.std():.5f}s window: {len(window)}',
              flush=True)
    return 0


def cmd_node(args, cli):
    """ros2 node list | info."""
    cli.discover(node=None if args.verb == 'list' else
                 (args.node if args.node.startswith('/') else '/' + args.node))
    if args.verb == 'list':
        for name in cli.nodes():
            print(name)
        return 0
    wanted = args.node if args.node.startswith('/') else '/' + args.node
    matches = [(n, ns) for n, ns in cli.node.get_node_names_and_namespaces()
               if f'{ns.rstrip("/")}/{n}' == wanted]
    if not matches:
        print(f"Unable to find node '{args.node}'", file=sys.stderr)
        return 1
    name, namespace = matches[0]
    print(wanted)
    sections = (
        ('Subscribers', cli.node.get_subscriber_names_and_types_by_node(name, namespace)),
        ('Publishers', cli.node.get_publisher_names_and_types_by_node(name, namespace)),
        ('Service Servers', cli.node.get_service_names_and_types_by_node(name, namespace)),
        ('Service Clients', cli.node.get_client_names_and_types_by_node(name, namespace)))
    for title, entries in sections:
        print(f'  {title}:')
        for topic, types in sorted(entries):
            print(f'    {topic}: {", ".join(types)}')
    return 0


PARAMETER_TYPE_NAMES = {1: 'Boolean', 2: 'Integer', 3: 'Double', 4: 'String',
                        5: 'Byte array', 6: 'Boolean array', 7: 'Integer array',
                        8: 'Double array', 9: 'String array'}
DESCRIPTOR_TYPE_NAMES = {1: 'boolean', 2: 'integer', 3: 'double', 4: 'string',
                         5: 'byte array', 6: 'boolean array', 7: 'integer array',
                         8: 'double array', 9: 'string array'}


def cmd_param(args, cli):
    """ros2 param list | get | set | describe | dump."""
    from rclpy.parameter import Parameter, parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient
    if args.verb == 'list' and not args.node:
        cli.discover()
        targets = cli.nodes()
    else:
        targets = [args.node if args.node.startswith('/') else '/' + args.node]
        cli.discover(node=targets[0])
        if targets[0] not in cli.nodes():
            print('Node not found', file=sys.stderr)
            return 1
    for target in targets:
        client = AsyncParameterClient(cli.node, target)
        if not client.wait_for_services(timeout_sec=5.0):
            print(f'Wait for service timed out waiting for parameter services for node '
                  f'{target}', file=sys.stderr)
            return 1
        if args.verb in ('list', 'dump'):
            names = sorted(cli.spin_until(client.list_parameters(), 5.0).result.names)
            if args.verb == 'list':
                print(f'{target}:')
                for name in names:
                    print(f'  {name}')
                continue
            values = cli.spin_until(client.get_parameters(names), 5.0).values
            dump = {target: {'ros__parameters': {
                n: parameter_value_to_python(v) for n, v in zip(names, values)}}}
            print(yaml.safe_dump(dump, default_flow_style=False), end='')
            continue
        if args.verb == 'get':
            value = cli.spin_until(client.get_parameters([args.name]), 5.0).values[0]
            if value.type == 0:
                print('Parameter not set.')
                return 1
            python = parameter_value_to_python(value)
            plural = value.type >= 5
            print(f'{PARAMETER_TYPE_NAMES[value.type]} value{"s are" if plural else " is"}: '
                  f'{python}')
            return 0
        if args.verb == 'set':
            parameter = Parameter(args.name, value=yaml.safe_load(args.value))
            result = cli.spin_until(client.set_parameters([parameter]), 5.0).results[0]
            if result.successful:
                print('Set parameter successful')
                return 0
            print('Setting parameter failed' + (f': {result.reason}' if result.reason else ''))
            return 1
        if args.verb == 'describe':
            response = cli.spin_until(client.describe_parameters([args.name]), 5.0)
            for descriptor in response.descriptors:
                print(f'Parameter name: {descriptor.name}')
                print(f'  Type: {DESCRIPTOR_TYPE_NAMES.get(descriptor.type, "not set")}')
                if descriptor.description:
                    print(f'  Description: {descriptor.description}')
                constraints = []
                for bound in descriptor.floating_point_range:
                    constraints += [f'    Min value: {bound.from_value}',
                                    f'    Max value: {bound.to_value}']
                for bound in descriptor.integer_range:
                    constraints += [f'    Min value: {bound.from_value}',
                                    f'    Max value: {bound.to_value}']
                if descriptor.read_only:
                    constraints.append('    Read only: true')
                if constraints:
                    print('  Constraints:\n' + '\n'.join(constraints))
            return 0
    return 0


def cmd_service(args, cli):
    """ros2 service list | call."""
    if args.verb == 'list':
        cli.discover()
        for name, types in sorted(cli.node.get_service_names_and_types()):
            if f'/{HIDDEN_PREFIX}ros2cli' in name:
                continue
            print(f'{name} [{", ".join(types)}]' if args.show_types else name)
        return 0
    service_class = interface_class(args.type, 'srv')
    request = set_message_fields(service_class.Request(), parse_values(args.values))
    client = cli.node.create_client(service_class, args.service)
    deadline = time.monotonic() + 10.0
    while not client.service_is_ready():
        if time.monotonic() > deadline:
            print(f'waiting for service to become available... timed out: {args.service}',
                  file=sys.stderr)
            return 1
        cli.spin_for(0.1)
    print(f'requester: making request: {request}\n')
    response = cli.spin_until(client.call_async(request), args.timeout)
    if response is None:
        print(f'no response within {args.timeout:g} s', file=sys.stderr)
        return 1
    print(f'response:\n{response}\n')
    return 0


def cmd_bag(args):
    """ros2 bag info | play | reindex | record."""
    from neck_bringup import bag_tools
    try:
        if args.verb == 'info':
            return _bag_info(args.bag)
        if args.verb == 'reindex':
            counts = bag_tools.repair(args.bag)
            print(f'reindexed {args.bag}: {sum(counts.values())} messages')
            return 0
    except bag_tools.BagError as error:
        print(f'[ERROR] {error}', file=sys.stderr)
        return 1
    if args.verb == 'play':
        return _bag_play(args)
    if args.verb == 'record':
        return _bag_record(args)
    raise AssertionError(args.verb)


def _bag_info(path):
    from neck_bringup.bag_tools import open_reader
    reader = open_reader(path)
    try:
        information = yaml.safe_load((pathlib.Path(path) / 'metadata.yaml').read_text())[
            'rosbag2_bagfile_information']
        files = [pathlib.Path(path) / p for p in information['relative_file_paths']]
        size = sum(f.stat().st_size for f in files if f.exists())
        start, end = reader.start_time, reader.end_time
        print(f'Files:             {", ".join(f.name for f in files)}')
        print(f'Bag size:          {size / 1024:.1f} KiB')
        print(f'Storage id:        {information["storage_identifier"]}')
        print(f'Duration:          {max(0, end - start) * 1e-9:.9f}s')
        if reader.message_count:
            print(f'Start:             {time.ctime(start * 1e-9)} ({start * 1e-9:.9f})')
            print(f'End:               {time.ctime(end * 1e-9)} ({end * 1e-9:.9f})')
        print(f'Messages:          {reader.message_count}')
        lines = [f'Topic: {c.topic} | Type: {c.msgtype} | Count: {c.msgcount} | '
                 f'Serialization Format: {c.ext.serialization_format}'
                 for c in reader.connections]
        print('Topic information: ' + '\n                   '.join(lines))
    finally:
        reader.close()
    return 0


def rclpy_qos(qos_list):
    """Return the rclpy QoSProfile to offer for a topic recorded with `qos_list` (rosbags)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    profile = QoSProfile(depth=1000)
    if qos_list:
        if all(q.reliability.name == 'BEST_EFFORT' for q in qos_list):
            profile.reliability = ReliabilityPolicy.BEST_EFFORT
        if all(q.durability.name == 'TRANSIENT_LOCAL' for q in qos_list):
            profile.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return profile


def _bag_play(args):
    from rosgraph_msgs.msg import Clock
    from neck_bringup.bag_tools import BagError, open_reader
    try:
        reader = open_reader(args.bag)
    except BagError as error:
        print(f'[ERROR] {error}', file=sys.stderr)
        return 1
    cli = Cli()
    try:
        connections = [c for c in reader.connections
                       if not args.topics or c.topic in args.topics]
        publishers = {}
        for connection in connections:
            if args.clock is not None and connection.topic == '/clock':
                continue  # the played time replaces the recorded clock
            publishers[connection.topic] = cli.node.create_publisher(
                interface_class(connection.msgtype), connection.topic,
                rclpy_qos(connection.ext.offered_qos_profiles))
        clock_pub = (cli.node.create_publisher(Clock, '/clock', 10)
                     if args.clock is not None else None)
        cli.spin_for(0.5)  # let subscribers match before the first message
        start_wall, start_bag = time.monotonic(), reader.start_time
        next_clock = 0.0
        played = 0
        for connection, stamp, raw in reader.messages(connections=connections):
            due = start_wall + (stamp - start_bag) * 1e-9 / args.rate
            while True:
                now = time.monotonic()
                if clock_pub is not None and now >= next_clock:
                    bag_time = start_bag + int((now - start_wall) * args.rate * 1e9)
                    clock_pub.publish(Clock(clock=_time_msg(min(bag_time, stamp))))
                    next_clock = now + 1.0 / args.clock
                if now >= due:
                    break
                cli.rclpy.spin_once(cli.node, timeout_sec=min(due - now, 0.01))
            if connection.topic in publishers:
                publishers[connection.topic].publish(bytes(raw))
                played += 1
        from rclpy.duration import Duration
        for publisher in publishers.values():
            publisher.wait_for_all_acked(Duration(seconds=1.0))
        print(f'played {played} messages from {args.bag}')
    except KeyboardInterrupt:
        pass
    finally:
        reader.close()
        cli.close()
    return 0


def _time_msg(nanoseconds):
    from builtin_interfaces.msg import Time
    return Time(sec=nanoseconds // 10**9, nanosec=nanoseconds % 10**9)


def _bag_record(args):
    if not args.all and not args.topics:
        print('Need to specify one of --all or topics', file=sys.stderr)
        return 2
    output = args.output or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
    ros_args = ['ros2', '--ros-args', '-r', f'__node:={HIDDEN_PREFIX}ros2bag_{os.getpid()}',
                '-p', f'output:={output}', '-p', f'storage:={args.storage}']
    if args.use_sim_time:
        ros_args += ['-p', 'use_sim_time:=true', '-p', 'stamp_clock:=node']
    if args.topics:
        cli = Cli()  # find the types of the named topics, as ros2 bag record does
        try:
            cli.discover(topic=list(args.topics))
            entries = [f'{topic}:{cli.topic_type(topic)}' for topic in args.topics]
        except ValueError as error:
            print(error, file=sys.stderr)
            return 1
        finally:
            cli.close()
        ros_args += ['-p', 'topics:=[' + ','.join(f'"{e}"' for e in entries) + ']']
    from neck_bringup.recorder_node import main as record
    try:
        record(args=ros_args)
    except SystemExit as end:
        return end.code or 0
    return 0


def _verbs(commands, name, helptext):
    """Add the command `name` and return the subparsers of its verbs (one is required)."""
    command = commands.add_parser(name, help=helptext)
    verbs = command.add_subparsers(dest='verb', metavar='Commands')
    verbs.required = True
    return verbs


def build_parser():
    """Return the argument parser of the ros2 command."""
    parser = argparse.ArgumentParser(prog='ros2', description='ros2 is an extensible '
                                     "command-line tool for ROS 2 (the neck workspace's "
                                     'subset of ros2cli).')
    commands = parser.add_subparsers(dest='command', metavar='Commands')
    commands.required = True
    run = commands.add_parser('run', help='Run a package specific executable')
    run.add_argument('package')
    run.add_argument('executable')
    run.add_argument('argv', nargs=argparse.REMAINDER,
                     help='Pass arbitrary arguments to the executable (--ros-args ...)')

    verbs = _verbs(commands, 'topic', 'Various topic related sub-commands')
    listing = verbs.add_parser('list', help='Output a list of available topics')
    listing.add_argument('-t', '--show-types', action='store_true')
    info = verbs.add_parser('info', help='Print information about a topic')
    info.add_argument('topic')
    info.add_argument('-v', '--verbose', action='store_true')
    echo = verbs.add_parser('echo', help='Output messages from a topic')
    echo.add_argument('topic')
    echo.add_argument('type', nargs='?')
    echo.add_argument('--once', action='store_true', help='Print the first message and exit')
    echo.add_argument('--field', help='Echo a selected field of a message (a.b.c)')
    pub = verbs.add_parser('pub', help='Publish a message to a topic')
    pub.add_argument('topic')
    pub.add_argument('type')
    pub.add_argument('values', nargs='?', default='{}', help='YAML of the message fields')
    pub.add_argument('-r', '--rate', type=float, default=1.0, help='[Hz] (default 1)')
    pub.add_argument('-1', '--once', action='store_true', help='Publish one message, exit')
    pub.add_argument('-t', '--times', type=int, default=0, help='Publish this many, exit')
    pub.add_argument('-w', '--wait-matching-subscriptions', type=float, default=1.0,
                     help='[s] wait this long for a subscriber before publishing')
    hz = verbs.add_parser('hz', help='Print the average publishing rate to screen')
    hz.add_argument('topic')
    hz.add_argument('--window', '-w', type=int, default=10000)
    hz.add_argument('--duration', type=float, help='[s] stop after this long')

    verbs = _verbs(commands, 'node', 'Various node related sub-commands')
    verbs.add_parser('list', help='Output a list of available nodes')
    node_info = verbs.add_parser('info', help='Output information about a node')
    node_info.add_argument('node')

    verbs = _verbs(commands, 'param', 'Various param related sub-commands')
    param_list = verbs.add_parser('list', help='Output a list of available parameters')
    param_list.add_argument('node', nargs='?')
    for verb, helptext in (('get', 'Get parameter'), ('describe', 'Show descriptive '
                                                      'information about declared parameters')):
        parser_verb = verbs.add_parser(verb, help=helptext)
        parser_verb.add_argument('node')
        parser_verb.add_argument('name')
    param_set = verbs.add_parser('set', help='Set parameter')
    param_set.add_argument('node')
    param_set.add_argument('name')
    param_set.add_argument('value', help='YAML value (1.0, true, "text", [1, 2])')
    dump = verbs.add_parser('dump', help='Show all of the parameters of a node in YAML')
    dump.add_argument('node')

    verbs = _verbs(commands, 'service', 'Various service related sub-commands')
    service_list = verbs.add_parser('list', help='Output a list of available services')
    service_list.add_argument('-t', '--show-types', action='store_true')
    call = verbs.add_parser('call', help='Call a service')
    call.add_argument('service')
    call.add_argument('type')
    call.add_argument('values', nargs='?', default='{}')
    call.add_argument('--timeout', type=float, default=600.0, help='[s] wait for the answer')

    verbs = _verbs(commands, 'bag', 'Various rosbag related sub-commands')
    for verb, helptext in (('info', 'Print information about a bag to the screen'),
                           ('reindex', 'Reconstruct metadata of a bag (after a crash)')):
        verbs.add_parser(verb, help=helptext).add_argument('bag')
    play = verbs.add_parser('play', help='Play back ROS data from a bag')
    play.add_argument('bag')
    play.add_argument('-r', '--rate', type=float, default=1.0)
    play.add_argument('--topics', nargs='+')
    play.add_argument('--clock', type=float, nargs='?', const=40.0,
                      help='publish /clock at this rate [Hz] (default 40) with the bag time')
    record = verbs.add_parser('record', help='Record ROS data to a bag')
    record.add_argument('topics', nargs='*')
    record.add_argument('-a', '--all', action='store_true')
    record.add_argument('-o', '--output')
    record.add_argument('-s', '--storage', default='sqlite3', choices=['sqlite3', 'mcap'])
    record.add_argument('--use-sim-time', action='store_true')
    return parser


def main(argv=None):
    """Entry point of the ros2 command; returns the exit code."""
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    # Every participant this command starts or execs stays on loopback (also when run as
    # `python -m neck_bringup.ros2cli` without env.sh).
    from neck_bringup.dds import confine_to_loopback
    confine_to_loopback(os.environ)
    if args.command == 'run':
        return cmd_run(args)
    if args.command == 'bag':
        return cmd_bag(args)
    cli = Cli()
    try:
        handler = {'topic': cmd_topic, 'node': cmd_node, 'param': cmd_param,
                   'service': cmd_service}[args.command]
        return handler(args, cli)
    except ValueError as error:
        print(error, file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    finally:
        cli.close()


if __name__ == '__main__':
    sys.exit(main())
