"""
Latency where users feel it: loads published to the running graph, answers received back.

Starts the simulator (real time, isometric, its defaults) and the allocator as separate
processes through the runner, in a ROS domain of this run's own on loopback, and a client
node in this process that publishes /neck/desired_head_load and subscribes
/neck/muscle_activations. The round trip is measured in one clock: the request's header stamp
(system time when published) to the answer's receipt here (system time in the callback);
answers are matched to requests by stamp. The allocator's own solve time comes from the
answers (solve_time). Sequences:

  * protocol: the paper's protocol loads (MVC and 50 % MVC, ten directions), one at a time;
  * random: random directions at 5-95 % of their strength (exact MVC per direction), one at a
    time;
  * beyond: loads 1.2x to 1e6x their strength, one at a time (answer: INFEASIBLE);
  * burst: a slowly varying load published at 1000 loads/s for 1 s, then every answer that
    comes within 10 s.

The graph runs once per CPU placement (--placement both, the default): `shared`, every node
free to run on any CPU, and `partitioned`, the simulator on the last CPU and the allocator and
this client on the others, as config/realtime_graph.yaml places them (neck_bringup.runner,
`cpus:`). Printed per placement and sequence: loads, answered, skipped (load_policy
keep_latest), round-trip median / p99 / max and solve median / p99 [ms] of the solved ones,
and the cores the simulator, the allocator and this client used meanwhile (CPU s per wall s,
from /proc: on two cores a sum near 2 means the round trip waits for a core) and the
simulator's real-time factor (the simulated time it reports at exit over the wall time it
ran); then each sequence's p99 per run for the placements side by side and, last, per
placement `p99 round trip within strength: X ms` (protocol, random and burst loads) and
`p99 round trip: X ms (all sequences, PLACEMENT)` (with the INFEASIBLE answers).

With --overload it runs the overload table instead, with a recorder taking the loads and
answers into a bag: slowly varying loads at 100, 1000 and 5000 loads/s for
--overload-seconds each (then 10 s for late answers), per rate: sent, solved, skipped
(counted, keep_latest), unanswered, and how many loads and answers the bag holds; then
flexion loads of 1e4, 1e6, 1e30 and 1e200 N one at a time with their status and round trip;
and what the nodes themselves reported lost (the allocator's loads that never reached it,
the recorder's messages that never reached the bag: gaps in the sender's sequence numbers).
Usage:

    python benchmarks/graph_latency.py [--static-model paper|atlas] [--count 100]
                                       [--load-policy queue|keep_latest] [--repeat 1]
                                       [--placement both|shared|partitioned]
                                       [--overload [--overload-seconds 10]]
"""

import argparse
import os
import pathlib
import re
import sys
import threading
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
SKIPPED = 4  # neck_msgs/MuscleActivations.STATUS_SKIPPED


class Client:
    """Publishes loads with a system-time stamp, records each answer's receipt time."""

    def __init__(self, domain_id):
        """Use the test harness' probe node (own context, LOCALHOST discovery, spin thread)."""
        from geometry_msgs.msg import WrenchStamped
        from neck_bringup.testing import TopicProbe
        from neck_msgs.msg import MuscleActivations
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        self.probe = TopicProbe(domain_id)
        self.wrench_type = WrenchStamped
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                         reliability=ReliabilityPolicy.RELIABLE)
        self.publisher = self.probe.node.create_publisher(WrenchStamped,
                                                          '/neck/desired_head_load', qos)
        self.answers = {}  # stamp (ns) -> (receipt ns, solve time s, status)
        self.cond = threading.Condition()
        self.probe.node.create_subscription(MuscleActivations, '/neck/muscle_activations',
                                            self._on_answer, qos)

    def _on_answer(self, msg):
        received = time.time_ns()
        stamp = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
        with self.cond:
            self.answers[stamp] = (received, msg.solve_time, msg.status)
            self.cond.notify_all()

    def publish(self, load):
        """Publish a load (6-vector, N and N m) stamped now; return the stamp [ns]."""
        msg = self.wrench_type()
        msg.header.frame_id = 'head_cog'
        now = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 10 ** 9)
        (msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z, msg.wrench.torque.x,
         msg.wrench.torque.y, msg.wrench.torque.z) = (float(v) for v in load)
        self.publisher.publish(msg)
        return now

    def wait(self, stamps, timeout):
        """Wait until every stamp has an answer or `timeout` [s] passed."""
        deadline = time.monotonic() + timeout
        with self.cond:
            while any(s not in self.answers for s in stamps):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return
                self.cond.wait(min(remaining, 0.1))

    def close(self):
        """Stop the probe."""
        self.probe.close()


def sequences(static_model_name, count, seed=1):
    """Return {name: [6-vector loads]} computed with the allocator's own static model."""
    import numpy as np
    from neck_muscle_allocator.allocator import MuscleAllocator, MVC_DIRECTIONS
    from neck_muscle_allocator.static_model import STATIC_MODEL_FILES, StaticModel
    solver = MuscleAllocator(StaticModel.load(STATIC_MODEL_FILES[static_model_name]), 'full')
    protocol = []
    for direction in MVC_DIRECTIONS:
        unit = solver.unit_direction(direction)
        limit = solver.mvc(direction)[0]
        protocol += [unit * limit, unit * 0.5 * limit]
    rng = np.random.default_rng(seed)
    random, beyond = [], []
    for index in range(count):
        unit = rng.normal(size=6)
        unit[3:] *= 0.05  # moments of N m against forces of 100 N: comparable shares
        unit /= np.linalg.norm(unit)
        limit = solver.max_scale(unit)
        random.append(unit * limit * rng.uniform(0.05, 0.95))
        if index < count // 4:
            beyond.append(unit * limit * 10.0 ** rng.uniform(np.log10(1.2), 6.0))
    base = solver.unit_direction('flexion') * 50.0
    burst = [base * (1.0 + 0.2 * np.sin(2 * np.pi * k / 1000)) for k in range(1000)]
    return {'protocol': protocol, 'random': random, 'beyond': beyond, 'burst': burst}


def tree_cpu_seconds(root):
    """Return the CPU seconds [s] the live process `root` and its descendants used so far."""
    tick = os.sysconf('SC_CLK_TCK')
    parent, used = {}, {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat') as stat:
                fields = stat.read().rsplit(')', 1)[1].split()
        except OSError:
            continue  # exited meanwhile
        parent[int(entry)] = int(fields[1])
        used[int(entry)] = (int(fields[11]) + int(fields[12])) / tick
    total = 0.0
    for pid, seconds in used.items():
        ancestor = pid
        while ancestor not in (root, 0, 1) and ancestor in parent:
            ancestor = parent[ancestor]
        if ancestor == root:
            total += seconds
    return total


class CpuMeter:
    """Cores used [CPU s per wall s] by the simulator, the allocator and this client."""

    def __init__(self, processes):
        """Measure the process trees of `processes` (ManagedProcess) and this process."""
        self.roots = [process.process.pid for process in processes]
        self.start()

    def _now(self):
        return [tree_cpu_seconds(root) for root in self.roots] + [time.process_time()]

    def start(self):
        """Start a new interval."""
        self._wall, self._cpu = time.monotonic(), self._now()

    def cores(self):
        """Return the cores each used since start(): [simulator, allocator, client]."""
        wall = max(time.monotonic() - self._wall, 1e-9)
        return [(b - a) / wall for a, b in zip(self._cpu, self._now())]


def wait_until(deadline):
    """Sleep until time.monotonic() reaches `deadline` [s]."""
    # Sleeping, not spinning: on two cores a busy-waiting client takes a whole core from the
    # simulator and the allocator it measures (sleep overshoots by about 0.1 ms here; the
    # schedule is absolute, so the rate holds).
    remaining = deadline - time.monotonic()
    if remaining > 0:
        time.sleep(remaining)


def percentile(values, q):
    """Return the q-th percentile of a list (nan if empty)."""
    import numpy as np
    return float(np.percentile(values, q)) if values else float('nan')


PLACEMENTS = {
    # name: (simulator's CPUs, allocator's and this client's CPUs), runner placements
    'shared': (None, None),
    'partitioned': ('last', 'rest'),
}


def main():
    """Start the graph once per placement, run the sequences, print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--static-model', default='paper', choices=['paper', 'atlas'])
    parser.add_argument('--count', type=int, default=100, help='random loads')
    parser.add_argument('--load-policy', default='queue', choices=['queue', 'keep_latest'],
                        help="the allocator's load_policy (keep_latest: SKIPPED answers are "
                             'counted, not timed)')
    parser.add_argument('--placement', default='both', choices=['both', *PLACEMENTS],
                        help='CPU placement of the nodes (shared: any CPU; partitioned: the '
                             'simulator on the last CPU, the rest on the others, as '
                             'config/realtime_graph.yaml has it); both: one after the other')
    parser.add_argument('--overload', action='store_true',
                        help='run the overload table (100/1000/5000 loads/s, absurd loads)')
    parser.add_argument('--overload-seconds', type=float, default=10.0)
    parser.add_argument('--repeat', type=int, default=1,
                        help='runs of the sequences in one graph, each with new random loads '
                             '(the p99 of one run of 100 loads is its second-worst answer)')
    args = parser.parse_args()
    sys.path.insert(0, str(REPO / 'src' / 'neck_bringup'))
    if args.overload:
        return overload(args)
    print(f'computing the load sequences ({args.static_model} static model) ...', flush=True)
    loads = [sequences(args.static_model, args.count, seed=1 + run)
             for run in range(args.repeat)]
    placements = list(PLACEMENTS) if args.placement == 'both' else [args.placement]
    summary = {}
    for placement in placements:
        summary[placement] = run_graph(args, placement, loads)
    if len(placements) > 1:
        print('p99 round trip per run [ms], placements side by side:')
        for name in summary[placements[0]]['per_run_p99']:
            print(f'{name:10s} ' + '   '.join(
                f'{placement} ' + ', '.join(f'{v:.2f}' for v in
                                            summary[placement]['per_run_p99'][name])
                for placement in placements))
    for placement in placements:
        print(f'p99 round trip within strength: {summary[placement]["within"]:.2f} ms '
              f'(protocol, random, burst; {placement})')
    for placement in placements:
        print(f'p99 round trip: {summary[placement]["p99"]:.2f} ms (all sequences, '
              f'{placement})')
    return 0


def cpus_arguments(cpus):
    """Return the runner arguments that place a node on `cpus` (a placement name; None: any)."""
    return ['--cpus', cpus] if cpus else []


def place_this_process(cpus):
    """
    Put this thread on `cpus` (a placement name; None: leave it); return the CPUs it had.

    Called before the client starts: the threads it starts then (its DDS participant's)
    inherit the placement.
    """
    own = os.sched_getaffinity(0)
    if cpus:
        from neck_bringup.runner import resolve_cpus
        os.sched_setaffinity(0, resolve_cpus(cpus))
    return own


def run_graph(args, placement, loads):
    """Run the sequences `loads` (one dict per run) in a graph of `placement`; return figures."""
    from neck_bringup.runner import resolve_cpus
    from neck_bringup.testing import start_runner, unique_domain_id
    from neck_muscle_allocator.static_model import STATIC_MODEL_FILES
    sim_cpus, rest_cpus = PLACEMENTS[placement]
    domain = unique_domain_id()
    processes = [
        start_runner(['node', 'neck_sim', 'simulator', '--name', 'neck_simulator',
                      *cpus_arguments(sim_cpus)], domain, name='simulator'),
        start_runner(['node', 'neck_muscle_allocator', 'allocator', '--name',
                      'neck_muscle_allocator', '--param',
                      f'static_model_file:={STATIC_MODEL_FILES[args.static_model]}',
                      '--param', f'load_policy:={args.load_policy}',
                      *cpus_arguments(rest_cpus)], domain, name='allocator')]
    client = None
    cpus = {None: 'any CPU'}  # as the runners resolve them: from this process's CPUs
    cpus.update({c: f'CPUs {",".join(map(str, resolve_cpus(c)))}'
                 for c in (sim_cpus, rest_cpus) if c})
    own_cpus = place_this_process(rest_cpus)
    try:
        processes[0].wait_for_line(r'nv = ', timeout=60.0)
        sim_started = time.monotonic()  # it steps from its first line on
        processes[1].wait_for_line(r'listening', timeout=60.0)
        client = Client(domain)
        client.probe.wait_for_subscribers(client.publisher)
        client.wait([client.publish([1.0, 0, 0, 0, 0, 0])], 10.0)  # first answer: warm-up
        print(f'placement {placement}: simulator on {cpus[sim_cpus]}, allocator and client on '
              f'{cpus[rest_cpus]}', flush=True)
        print(f'{"sequence":10s} {"loads":>6s} {"answered":>8s} {"skipped":>7s} {"rtt med":>8s} '
              f'{"rtt p99":>8s} {"rtt max":>8s} {"solve med":>9s} {"solve p99":>9s}  (ms)   '
              'cores: sim alloc client', flush=True)
        everything = []
        trips_of = {}
        meter = CpuMeter(processes)
        per_run_p99 = {}
        for run, run_loads in enumerate(loads):
            if run:  # new random loads each run: a load solved before starts at its answer
                print(f'run {run + 1} of {len(loads)}', flush=True)
            for name, sequence in run_loads.items():
                stamps = []
                meter.start()
                if name == 'burst':
                    start = time.monotonic()
                    for k, load in enumerate(sequence):
                        wait_until(start + k / 1000.0)
                        stamps.append(client.publish(load))
                    client.wait(stamps, 10.0)
                else:
                    for load in sequence:
                        stamp = client.publish(load)
                        client.wait([stamp], 10.0)
                        stamps.append(stamp)
                answered = [s for s in stamps if s in client.answers]
                solved = [s for s in answered if client.answers[s][2] != SKIPPED]
                trips = [(client.answers[s][0] - s) / 1e6 for s in solved]
                solves = [1e3 * client.answers[s][1] for s in solved]
                everything += trips
                trips_of.setdefault(name, []).extend(trips)
                per_run_p99.setdefault(name, []).append(percentile(trips, 99))
                print(f'{name:10s} {len(stamps):6d} {len(answered):8d} '
                      f'{len(answered) - len(solved):7d} {percentile(trips, 50):8.2f} '
                      f'{percentile(trips, 99):8.2f} {max(trips, default=float("nan")):8.2f} '
                      f'{percentile(solves, 50):9.2f} {percentile(solves, 99):9.2f}         '
                      + ' '.join(f'{c:5.2f}' for c in meter.cores()), flush=True)
        if len(loads) > 1:
            for name, values in per_run_p99.items():
                print(f'{name:10s} p99 per run: ' + ', '.join(f'{v:.2f}' for v in values)
                      + ' ms')
        print(f'p99 round trip: {percentile(everything, 99):.2f} ms (all sequences, '
              f'{placement})', flush=True)
        within = [t for name in ('protocol', 'random', 'burst') for t in trips_of[name]]
        print(f'p99 round trip within strength: {percentile(within, 99):.2f} ms (protocol, '
              f'random, burst; {placement})', flush=True)
    finally:
        if client is not None:
            client.close()
        sim_stopped = time.monotonic()
        for process in processes:
            process.stop()
        os.sched_setaffinity(0, own_cpus)
    # Kept real time? The simulated time it reports at its exit over the wall time it ran.
    found = re.search(r'published \{.*\} refused \d+ resets \d+ t (\d+\.\d+)',
                      processes[0].output)
    if found:
        print(f'simulator real-time factor: '
              f'{float(found.group(1)) / (sim_stopped - sim_started):.3f} (simulated '
              f'{float(found.group(1)):.1f} s in {sim_stopped - sim_started:.1f} s)', flush=True)
    return {'per_run_p99': per_run_p99, 'p99': percentile(everything, 99),
            'within': percentile(within, 99)}


def overload(args):
    """Run the overload table (see the module docstring); return 0."""
    import tempfile
    import numpy as np
    from neck_bringup import bag_tools
    from neck_bringup.testing import start_runner, unique_domain_id
    from neck_muscle_allocator.allocator import MuscleAllocator
    from neck_muscle_allocator.static_model import STATIC_MODEL_FILES, StaticModel
    domain = unique_domain_id()
    unit = MuscleAllocator(StaticModel.load(STATIC_MODEL_FILES[args.static_model]),
                           'full').unit_direction('flexion')
    folder = pathlib.Path(tempfile.mkdtemp(prefix='overload_'))
    bag = folder / 'bag'
    topics = ('["/neck/desired_head_load:geometry_msgs/msg/WrenchStamped",'
              '"/neck/muscle_activations:neck_msgs/msg/MuscleActivations"]')
    # The real-time graph's placement unless --placement shared.
    sim_cpus, rest_cpus = PLACEMENTS['shared' if args.placement == 'shared' else 'partitioned']
    print(f'placement: simulator {sim_cpus or "any CPU"}, the others {rest_cpus or "any CPU"}',
          file=sys.stderr)
    processes = [
        start_runner(['node', 'neck_sim', 'simulator', *cpus_arguments(sim_cpus)], domain,
                     name='simulator'),
        start_runner(['node', 'neck_muscle_allocator', 'allocator', '--param',
                      f'static_model_file:={STATIC_MODEL_FILES[args.static_model]}',
                      '--param', f'load_policy:={args.load_policy}',
                      *cpus_arguments(rest_cpus)], domain, name='allocator'),
        start_runner(['node', 'neck_bringup', 'recorder', '--param', f'output:={bag}',
                      '--param', f'topics:={topics}', *cpus_arguments(rest_cpus)], domain,
                     name='recorder')]
    client = None
    rows, absurd = [], []
    own_cpus = place_this_process(rest_cpus)
    try:
        for process, pattern in zip(processes, ('nv = ', 'listening', 'recording into')):
            process.wait_for_line(pattern, timeout=60.0)
        client = Client(domain)
        client.probe.wait_for_subscribers(client.publisher, count=2)  # allocator, recorder
        client.wait([client.publish(unit * 10.0)], 10.0)
        for rate in (100, 1000, 5000):
            count = int(rate * args.overload_seconds)
            print(f'{rate} loads/s for {args.overload_seconds:g} s ...', file=sys.stderr)
            stamps, start = [], time.monotonic()
            for k in range(count):
                wait_until(start + k / rate)
                stamps.append(client.publish(unit * 50.0 * (1.0 + 0.2 * np.sin(k / 100.0))))
            client.wait(stamps, 10.0)
            statuses = [client.answers[s][2] for s in stamps if s in client.answers]
            rows.append((rate, stamps, len(statuses),
                         sum(1 for st in statuses if st == SKIPPED)))
        for magnitude in (1e4, 1e6, 1e30, 1e200):
            stamp = client.publish(unit * magnitude)
            client.wait([stamp], 10.0)
            answer = client.answers.get(stamp)
            absurd.append((magnitude, answer))
    finally:
        if client is not None:
            client.close()
        for process in reversed(processes):
            process.stop()
        os.sched_setaffinity(0, own_cpus)
    import json
    reported = {}  # what the nodes themselves said was lost (never silent)
    for process in processes:
        found = re.search(r'(\d+) loads lost before they arrived', process.output)
        if found:
            reported['lost before the allocator'] = int(found.group(1))
        found = re.search(r'recorder: missed (\{.*?\})', process.output)
        if found:
            for topic, missed in json.loads(found.group(1)).items():
                reported[f'missed by the bag on {topic}'] = missed
    in_bag = {'/neck/desired_head_load': set(), '/neck/muscle_activations': set()}
    for topic, _, message in bag_tools.read_messages(bag, topics=list(in_bag)):
        in_bag[topic].add(message.header.stamp.sec * 10 ** 9 + message.header.stamp.nanosec)
    print(f'load_policy {args.load_policy}; bag {bag}')
    print(f'{"rate/s":>7s} {"sent":>6s} {"answered":>8s} {"solved":>7s} {"skipped":>7s} '
          f'{"unanswered":>10s} {"loads in bag":>12s} {"answers in bag":>14s}')
    for rate, stamps, answered, skipped in rows:
        loads_in_bag = sum(1 for s in stamps if s in in_bag['/neck/desired_head_load'])
        answers_in_bag = sum(1 for s in stamps if s in in_bag['/neck/muscle_activations'])
        print(f'{rate:7d} {len(stamps):6d} {answered:8d} {answered - skipped:7d} '
              f'{skipped:7d} {len(stamps) - answered:10d} {loads_in_bag:12d} '
              f'{answers_in_bag:14d}')
    print('reported by the nodes (all rates): '
          + (', '.join(f'{key} {value}' for key, value in reported.items()) or 'no loss'))
    names = {0: 'OK', 1: 'INFEASIBLE', 2: 'INVALID_INPUT', 3: 'SOLVER_ERROR', 4: 'SKIPPED'}
    for magnitude, answer in absurd:
        if answer is None:
            print(f'{magnitude:9.0e} N flexion: no answer within 10 s')
        else:
            print(f'{magnitude:9.0e} N flexion: {names.get(answer[2], answer[2])}, solve '
                  f'{1e3 * answer[1]:.1f} ms')
    return 0


if __name__ == '__main__':
    sys.exit(main())
