"""
Start one node, or a whole graph from a YAML file, where `ros2 run`/`ros2 launch` are absent.

Usage:
    runner node PACKAGE EXECUTABLE [--name NAME] [--params FILE ...] [--param NAME:=VALUE ...]
                [--cpus last|rest|N,M]
    runner graph GRAPH.yaml [--duration SECONDS]

Executables are looked up the way `ros2 run` does: <prefix>/lib/<package>/<executable> for
every prefix of AMENT_PREFIX_PATH. Every child gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST,
runs in a process group of its own, and has its output prefixed with its name. SIGINT and
SIGTERM sent to the runner are forwarded to every child; a child that has not exited after a
grace period is sent SIGTERM, then SIGKILL. A node that dies on its own is reported, and then
(per node, in the graph file) restarted (`respawn: true`), ignored (`required: false`), or
ends the graph (the default; the runner then exits non-zero). A node marked `exit_shuts_down:
true` (an experiment, say) ends the graph cleanly when it finishes.

Graph file (paths relative to the graph file's folder):

    nodes:
      - name: talker                 # ROS node name (also the log prefix)
        package: neck_bringup
        executable: demo_talker
        parameters: [demo.yaml]       # --params-file for each
        arguments: []                 # extra command-line arguments before --ros-args
        respawn: false
        required: true
        exit_shuts_down: false
        cpus: last                    # optional CPU placement (below)

CPU placement (`cpus:` in a graph file, `--cpus` for one node): the CPUs the node's process
and every thread it starts (its DDS participant's too) may run on, set in the child before
the node's program starts. A list of CPU numbers, or `last` (the last CPU this runner may
use) or `rest` (all the others). Without it, a node may run on any CPU. On a machine of two
cores the simulator's physics takes most of one: left free to share both, it and the
allocator preempt each other and the allocator's round trip waits a scheduling slice for a
core now and then; with the simulator on `last` and the rest of the graph on `rest` they
never meet (benchmarks/graph_latency.py measures both placements side by side). On one CPU
both names mean that CPU.

Exit codes: 0 all nodes ended cleanly after a requested stop (or an exit_shuts_down node
ended with 0); 1 a node failed; 2 bad usage (unknown node, missing or corrupt file).
"""

import argparse
import dataclasses
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

from neck_bringup.dds import confine_to_loopback
import yaml

GRACE_PERIOD_S = 10.0
TERM_PERIOD_S = 5.0
RESPAWN_DELAY_S = 1.0


class RunnerError(Exception):
    """A problem with the runner's input: unknown node, missing or corrupt file."""


@dataclasses.dataclass
class NodeSpec:
    """How to start one node."""

    name: str
    package: str
    executable: str
    parameters: list = dataclasses.field(default_factory=list)
    param_overrides: list = dataclasses.field(default_factory=list)
    arguments: list = dataclasses.field(default_factory=list)
    respawn: bool = False
    required: bool = True
    exit_shuts_down: bool = False
    rename: bool = True  # remap the node to `name` (graph files always name their nodes)
    cpus: tuple = None  # CPU numbers the node may run on (resolve_cpus); None: any


CPU_PLACEMENTS = ('last', 'rest')


def resolve_cpus(value, available=None):
    """
    Return the sorted tuple of CPU numbers that `value` names; raise RunnerError if none.

    value: None (no placement: returns None), `last` (the highest CPU of `available`),
    `rest` (all of `available` but the last; the last itself when it is the only one), a
    comma-separated string of CPU numbers, or a list of them. available: the CPUs this
    process may use (default: os.sched_getaffinity(0), which honours a container's cpuset).
    """
    if value is None:
        return None
    available = sorted(os.sched_getaffinity(0) if available is None else available)
    if value == 'last':
        return (available[-1],)
    if value == 'rest':
        return tuple(available[:-1]) or (available[-1],)
    items = value.split(',') if isinstance(value, str) else value
    if not isinstance(items, (list, tuple)) or not items:
        raise RunnerError(f'cpus: expected {" or ".join(CPU_PLACEMENTS)} or a list of CPU '
                          f'numbers, got {value!r}')
    cpus = set()
    for item in items:
        try:
            number = int(str(item).strip())
        except ValueError:
            raise RunnerError(f'cpus: {item!r} is not a CPU number (or use '
                              f'{" or ".join(CPU_PLACEMENTS)})') from None
        if number not in available:
            raise RunnerError(f'cpus: CPU {number} is not available here (available: '
                              f'{",".join(map(str, available))})')
        cpus.add(number)
    return tuple(sorted(cpus))


def find_executable(package, executable, prefixes=None):
    """
    Return the path of lib/<package>/<executable> in the first prefix that has it.

    prefixes: list of install prefixes (default: AMENT_PREFIX_PATH). Raises RunnerError
    naming the searched prefixes when nothing is found.
    """
    if prefixes is None:
        prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    package_found = False
    for prefix in prefixes:
        package_dir = pathlib.Path(prefix) / 'lib' / package
        if package_dir.is_dir():
            package_found = True
            candidate = package_dir / executable
            if candidate.is_file() and os.access(candidate, os.X_OK):
                return candidate
    if not package_found:
        raise RunnerError(f'package {package!r} not found (searched AMENT_PREFIX_PATH: '
                          f'{", ".join(prefixes) or "empty"}); did you source ros2_ws/env.sh?')
    raise RunnerError(f'no executable {executable!r} in package {package!r}')


def _as_bool(value, key, where):
    if not isinstance(value, bool):
        raise RunnerError(f'{where}: {key!r} must be true or false, got {value!r}')
    return value


def load_graph(path):
    """Read a graph file and return its NodeSpec list; raise RunnerError on any problem."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise RunnerError(f'graph file not found: {path}')
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise RunnerError(f'graph file {path} is not valid YAML: {error}') from None
    if not isinstance(data, dict) or not isinstance(data.get('nodes'), list) \
            or not data['nodes']:
        raise RunnerError(f'graph file {path}: expected a non-empty list under "nodes"')
    specs = []
    names = set()
    for index, entry in enumerate(data['nodes']):
        where = f'{path}: nodes[{index}]'
        if not isinstance(entry, dict):
            raise RunnerError(f'{where}: expected a mapping')
        unknown = set(entry) - {f.name for f in dataclasses.fields(NodeSpec)}
        if unknown:
            raise RunnerError(f'{where}: unknown keys {sorted(unknown)}')
        for key in ('name', 'package', 'executable'):
            if not isinstance(entry.get(key), str) or not entry[key]:
                raise RunnerError(f'{where}: missing {key!r}')
        if entry['name'] in names:
            raise RunnerError(f'{where}: node name {entry["name"]!r} used twice')
        names.add(entry['name'])
        params = [str((path.parent / p).resolve()) for p in entry.get('parameters', [])]
        try:
            cpus = resolve_cpus(entry.get('cpus'))
        except RunnerError as error:
            raise RunnerError(f'{where}: {error}') from None
        spec = NodeSpec(
            name=entry['name'], package=entry['package'], executable=entry['executable'],
            parameters=params,
            param_overrides=[str(p) for p in entry.get('param_overrides', [])],
            arguments=[str(a) for a in entry.get('arguments', [])],
            respawn=_as_bool(entry.get('respawn', False), 'respawn', where),
            required=_as_bool(entry.get('required', True), 'required', where),
            exit_shuts_down=_as_bool(entry.get('exit_shuts_down', False), 'exit_shuts_down',
                                     where),
            cpus=cpus)
        specs.append(spec)
    return specs


def check_parameter_file(path):
    """Raise RunnerError unless `path` is a readable YAML mapping (a ROS parameter file)."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise RunnerError(f'parameter file not found: {path}')
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise RunnerError(f'parameter file {path} is not valid YAML: {error}') from None
    if not isinstance(data, dict):
        raise RunnerError(f'parameter file {path}: expected a mapping of node names')


def command_line(spec, executable):
    """Return the argv that starts `spec` with its name, parameter files and overrides."""
    argv = [str(executable), *spec.arguments, '--ros-args']
    if spec.rename:  # otherwise the node keeps its own name, the key of config/*.yaml
        argv += ['-r', f'__node:={spec.name}']
    for params in spec.parameters:
        argv += ['--params-file', params]
    for override in spec.param_overrides:
        argv += ['-p', override]
    return argv


def _die_with_parent():
    """In the child before exec: get SIGTERM when the runner dies, even by SIGKILL (Linux)."""
    try:
        import ctypes
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # not Linux: the runner's own signal handling still stops its nodes


def _child_setup(cpus):
    """Return the function the child runs before exec: parent-death signal, CPU placement."""
    def setup():
        _die_with_parent()
        if cpus is not None:
            # Before exec, so that every thread the node starts inherits the placement.
            os.sched_setaffinity(0, cpus)
    return setup


def child_environment():
    """Return the environment for children: DDS confined to this machine."""
    env = confine_to_loopback(dict(os.environ))
    env.setdefault('ROS_DOMAIN_ID', '42')
    env['PYTHONUNBUFFERED'] = '1'
    return env


class ManagedNode:
    """One child process with its output pump."""

    def __init__(self, spec, executable, out, on_output_broken=None):
        """
        Remember how to start the node; `out` is the stream for prefixed output.

        on_output_broken: called (once) when writing to `out` fails, e.g. a closed pipe.
        """
        self.spec = spec
        self.executable = executable
        self.out = out
        self.on_output_broken = on_output_broken
        self.process = None
        self.restarts = 0
        self._pump = None

    def start(self):
        """Start (or restart) the process in its own process group."""
        self.process = subprocess.Popen(
            command_line(self.spec, self.executable), env=child_environment(),
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True, text=True, errors='replace', bufsize=1,
            preexec_fn=_child_setup(self.spec.cpus))
        self._pump = threading.Thread(target=self._forward_output, daemon=True)
        self._pump.start()

    def _forward_output(self):
        broken = False
        for line in self.process.stdout:
            if broken:
                continue  # keep draining, so that the child never blocks on a full pipe
            try:
                self.out.write(f'[{self.spec.name}] {line}')
                self.out.flush()
            except (OSError, ValueError):  # BrokenPipeError, or the stream was closed
                broken = True
                if self.on_output_broken is not None:
                    self.on_output_broken(self.spec.name)

    def poll(self):
        """Return the exit code, or None while running."""
        return self.process.poll() if self.process else None

    def signal(self, signum):
        """Send `signum` to the node's process group, if it still runs."""
        if self.process and self.process.poll() is None:
            try:
                os.killpg(self.process.pid, signum)
            except ProcessLookupError:
                pass

    def join_output(self):
        """Wait for the output pump to drain."""
        if self._pump:
            self._pump.join(timeout=2.0)


class GraphRunner:
    """Run a list of NodeSpecs until a stop is requested or a required node fails."""

    def __init__(self, specs, out=sys.stdout, grace_period=GRACE_PERIOD_S):
        """Resolve every executable now, so that an unknown node fails before anything runs."""
        self.out = out
        self.grace_period = grace_period
        for spec in specs:
            for params in spec.parameters:
                check_parameter_file(params)
        self.nodes = [ManagedNode(spec, find_executable(spec.package, spec.executable), out,
                                  self._output_broken)
                      for spec in specs]
        self._stop_signal = None
        self._output_is_broken = False
        self._failed = []
        self.completed = False

    def log(self, text):
        """Write a runner message (nothing, once the output is broken)."""
        if self._output_is_broken:
            return
        try:
            self.out.write(f'[runner] {text}\n')
            self.out.flush()
        except (OSError, ValueError):
            self._output_broken('runner')

    def _output_broken(self, _who):
        """Stop the graph (not orphan it) once its output is gone (e.g. `| head` exited)."""
        self._output_is_broken = True
        if self._stop_signal is None:
            self._stop_signal = signal.SIGTERM

    def request_stop(self, signum, _frame=None):
        """Signal handler: remember the signal; the main loop forwards it."""
        if self._stop_signal is None:
            self._stop_signal = signum

    def run_until_signal(self, duration=None):
        """Route SIGINT/SIGTERM of this process to the graph, then run it (see run)."""
        signal.signal(signal.SIGINT, self.request_stop)
        signal.signal(signal.SIGTERM, self.request_stop)
        return self.run(duration=duration)

    def run(self, duration=None):
        """Start all nodes and supervise them; return the runner's exit code."""
        domain = os.environ.get('ROS_DOMAIN_ID', '42')
        self.log(f'starting {len(self.nodes)} node(s), ROS_DOMAIN_ID={domain}, '
                 'discovery LOCALHOST')
        for node in self.nodes:
            node.start()
            where = ('' if node.spec.cpus is None
                     else f' on CPUs {",".join(map(str, node.spec.cpus))}')
            self.log(f'started {node.spec.name} (pid {node.process.pid}){where}')
        deadline = None if duration is None else time.monotonic() + duration
        clean_exit = False
        while self._stop_signal is None:
            if deadline is not None and time.monotonic() >= deadline:
                self.log(f'duration of {duration:g} s reached, stopping')
                self._stop_signal = signal.SIGINT
                break
            if self._supervise():
                clean_exit = not self._failed
                break
            time.sleep(0.05)
        # True only when the graph ended because its ending node exited 0 (not by a signal,
        # a timeout or a failed node): the run's completion, by exit codes.
        self.completed = clean_exit
        return self._shutdown(clean_exit)

    def _supervise(self):
        """Check every child once; return True when the graph must end."""
        for node in self.nodes:
            code = node.poll()
            if code is None:
                continue
            spec = node.spec
            if spec.exit_shuts_down:
                self.log(f'{spec.name} finished with exit code {code}; ending the graph')
                if code != 0:
                    self._failed.append(spec.name)
                node.process = None
                return True
            self.log(f'node {spec.name!r} died unexpectedly with exit code {code}')
            if spec.respawn:
                time.sleep(RESPAWN_DELAY_S)
                node.restarts += 1
                node.start()
                self.log(f'respawned {spec.name} (pid {node.process.pid}, '
                         f'restart {node.restarts})')
            elif spec.required:
                self._failed.append(spec.name)
                node.process = None
                return True
            else:
                node.process = None
        return False

    def _shutdown(self, clean_exit):
        """Forward the stop signal, escalate after the grace period, return the exit code."""
        signum = self._stop_signal or signal.SIGINT
        running = [n for n in self.nodes if n.process is not None and n.poll() is None]
        if running:
            self.log(f'sending {signal.Signals(signum).name} to '
                     f'{", ".join(n.spec.name for n in running)}')
        for node in running:
            node.signal(signum)
        self._wait(running, self.grace_period, signal.SIGTERM)
        self._wait(running, TERM_PERIOD_S, signal.SIGKILL)
        self._wait(running, TERM_PERIOD_S, None)
        exit_code = 0 if (clean_exit or self._stop_signal is not None) else 1
        for node in self.nodes:
            node.join_output()
            if node.process is None:
                continue
            code = node.poll()
            self.log(f'{node.spec.name} exited with code {code}')
            if code != 0:
                exit_code = 1
        if self._failed:
            self.log(f'failed node(s): {", ".join(self._failed)}')
            exit_code = 1
        if self._output_is_broken:
            exit_code = 1  # stopped because nobody reads the output any more
        return exit_code

    def _wait(self, nodes, period, escalation):
        end = time.monotonic() + period
        while time.monotonic() < end and any(n.poll() is None for n in nodes):
            time.sleep(0.02)
        if escalation is None:
            return
        for node in nodes:
            if node.poll() is None:
                self.log(f'{node.spec.name} still running, sending '
                         f'{signal.Signals(escalation).name}')
                node.signal(escalation)


def parse_arguments(argv):
    """Parse the runner's command line."""
    parser = argparse.ArgumentParser(prog='runner', description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    node = sub.add_parser('node', help='start one node')
    node.add_argument('package')
    node.add_argument('executable')
    node.add_argument('--name', help="node name (default: the node's own, e.g. "
                      'neck_simulator, the key of config/*.yaml)')
    node.add_argument('--params', action='append', default=[], metavar='FILE',
                      help='ROS parameter file (repeatable)')
    node.add_argument('--param', action='append', default=[], metavar='NAME:=VALUE',
                      help='single parameter override (repeatable)')
    node.add_argument('--duration', type=float, help='stop after this many seconds')
    node.add_argument('--cpus', help='CPU placement: last, rest or CPU numbers like 0,1 '
                      '(see the module docstring)')
    graph = sub.add_parser('graph', help='start every node of a graph file')
    graph.add_argument('graph_file')
    graph.add_argument('--duration', type=float, help='stop after this many seconds')
    return parser.parse_args(argv)


def main(argv=None):
    """Entry point; returns the process exit code."""
    args = parse_arguments(sys.argv[1:] if argv is None else argv)
    try:
        if args.command == 'node':
            specs = [NodeSpec(name=args.name or args.executable, rename=bool(args.name),
                              package=args.package,
                              executable=args.executable,
                              parameters=[str(pathlib.Path(p).resolve()) for p in args.params],
                              param_overrides=args.param, exit_shuts_down=True,
                              cpus=resolve_cpus(args.cpus))]
        else:
            specs = load_graph(args.graph_file)
        runner = GraphRunner(specs)
    except RunnerError as error:
        print(f'runner: error: {error}', file=sys.stderr)
        return 2
    return runner.run_until_signal(duration=args.duration)


if __name__ == '__main__':
    sys.exit(main())
