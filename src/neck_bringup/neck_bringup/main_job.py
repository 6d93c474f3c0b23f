"""
The README's main job: a bag-recorded validation run of the default model.

Starts config/validation_graph.yaml (simulator in isometric mode, allocator, validator with
the bag recorder, experiment runner), plays the paper's protocol (config/protocols/
paper.yaml: MVC and 50 % MVC in eight horizontal directions and axial rotation both ways),
records every topic under bags/, then reads the bag back and writes a report (markdown,
CSV and plots) of the static-vs-dynamic deviation per direction. It checks that, for every
topic, the bag holds as many messages as its publishers sent.

Exit code: 0 when the run completed and the bag is complete; 1 otherwise (2: bad input).
"""

import argparse
import datetime
import io
import json
import os
import pathlib
import re
import sys

from neck_bringup import bag_tools
from neck_bringup.experiment import load_protocol, ProtocolError
from neck_bringup.runner import GraphRunner, load_graph, RunnerError
from neck_muscle_allocator.static_model import StaticModelError
from neck_sim.node_support import wrench_to_vector

REPO = pathlib.Path(os.environ.get('NECK_REPO', pathlib.Path.cwd()))
PUBLISHED = re.compile(r'^\[(?P<node>[^\]]+)\] (?P<who>[\w]+): published (?P<json>\{.*\})')


class Tee(io.TextIOBase):
    """Write to a stream and keep every line (the nodes' prefixed output)."""

    def __init__(self, stream):
        """Forward to `stream`."""
        self.stream = stream
        self.lines = []

    def write(self, text):
        """Forward and remember `text`."""
        self.stream.write(text)
        self.lines.extend(text.splitlines())
        return len(text)

    def flush(self):
        """Flush the forwarded stream."""
        self.stream.flush()


def published_counts(lines):
    """Return {topic: messages sent} summed over the nodes' 'published {...}' lines."""
    totals = {}
    for line in lines:
        match = PUBLISHED.match(line)
        if match:
            for topic, count in json.loads(match['json']).items():
                totals[topic] = totals.get(topic, 0) + count
    return totals


COUNTS_TOPIC = '/neck/published_counts'


def bag_published_counts(bag):
    """
    Return {topic: messages sent} from the nodes' neck_msgs/PublishedCounts in the bag.

    The messages are cumulative: the last one of each node counts. A count that goes down is
    a new instance of the node (respawned): the earlier instance's last counts are kept too.
    {} if the bag has none.
    """
    latest, totals = {}, {}

    def bank(counts):
        for topic, count in counts.items():
            totals[topic] = totals.get(topic, 0) + count

    for _, _, message in bag_tools.read_messages(bag, topics=[COUNTS_TOPIC]):
        counts = dict(zip(message.topics, (int(c) for c in message.counts)))
        previous = latest.get(message.node, {})
        if any(counts.get(topic, 0) < count for topic, count in previous.items()):
            bank(previous)
        latest[message.node] = counts
    for counts in latest.values():
        bank(counts)
    return totals


def completeness(bag, lines=()):
    """
    Return rows (topic, sent, recorded, ok) comparing publishers' counts with the bag.

    The publishers' counts come from the bag itself (neck_msgs/PublishedCounts on
    /neck/published_counts, bookkeeping over ROS); the nodes' `published {...}` lines of
    `lines` are the fallback for a bag without them.
    """
    recorded = bag_tools.topic_counts(bag)
    sent_counts = bag_published_counts(bag) or published_counts(lines)
    rows = []
    for topic, sent in sorted(sent_counts.items()):
        rows.append((topic, sent, recorded.get(topic, 0), recorded.get(topic, 0) == sent))
    return rows


def comparisons(bag):
    """Return the steady-state comparisons of a bag as dicts, in order."""
    rows = []
    for _, _, msg in bag_tools.read_messages(bag, topics=['/neck/steady_state_comparison']):
        def vec(w):
            return wrench_to_vector(w).tolist()
        rows.append({'label': msg.label, 'requested': vec(msg.requested_load),
                     'static': vec(msg.static_model_load), 'measured': vec(msg.measured_load),
                     'relative_deviation': msg.relative_deviation,
                     'relative_force_deviation': msg.relative_force_deviation,
                     'relative_moment_deviation': msg.relative_moment_deviation,
                     'settled': msg.settled, 'settling_time': msg.settling_time,
                     'passed': msg.passed, 'tolerance': msg.tolerance, 'note': msg.note})
    return rows


def timing(bag):
    """
    Return end-to-end latency and real-time figures from the bag's receive times.

    latency: from the recorder receiving a desired load to it receiving the allocator's
    answer (matched by header stamp and load), median and 99th percentile [s];
    real_time_factor: simulated time / wall time over the /clock messages.
    """
    import numpy as np
    pending = {}
    latencies = []
    clock = []
    topics = ['/neck/desired_head_load', '/neck/muscle_activations', '/clock']
    for topic, stamp_ns, msg in bag_tools.read_messages(bag, topics=topics):
        if topic == '/clock':
            clock.append((stamp_ns * 1e-9, msg.clock.sec + 1e-9 * msg.clock.nanosec))
            continue
        wrench = msg.wrench if topic == '/neck/desired_head_load' else msg.requested_head_load
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec, wrench.force.x, wrench.force.y,
               wrench.torque.z)
        if topic == '/neck/desired_head_load':
            pending.setdefault(key, []).append(stamp_ns)
        elif pending.get(key):
            latencies.append((stamp_ns - pending[key].pop(0)) * 1e-9)
    result = {'answered': len(latencies)}
    if latencies:
        result['latency_median_s'] = float(np.median(latencies))
        result['latency_p99_s'] = float(np.percentile(latencies, 99))
    if len(clock) > 1:
        wall = clock[-1][0] - clock[0][0]
        result['real_time_factor'] = (clock[-1][1] - clock[0][1]) / wall if wall > 0 else 0.0
    return result


def final_per_label(rows):
    """Return the last comparison of each protocol step label (the settled answer)."""
    result = {}
    for row in rows:
        result[row['label']] = row
    return result


ROUND_TRIP = re.compile(r'experiment: round trip (\{.*\})')


def round_trip(lines):
    """Return the experiment's round-trip summary (ms figures) from the run's output, or {}."""
    for line in reversed(lines):
        match = ROUND_TRIP.search(line)
        if match:
            return json.loads(match.group(1))
    return {}


def provenance(protocol_file, static_file, bag):
    """Return the facts that identify a run: commit, model hashes, inputs, date, machine."""
    import platform
    import subprocess
    from neck_muscle_allocator.static_model import StaticModel
    try:
        commit = subprocess.run(['git', '-C', str(REPO), 'rev-parse', 'HEAD'],
                                capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(['git', '-C', str(REPO), 'status', '--porcelain', '--', 'src',
                                'config'], capture_output=True, text=True,
                               timeout=10).stdout.strip()
        commit = (commit or 'unknown') + (' (with uncommitted changes in src/ or config/)'
                                          if dirty else '')
    except (OSError, subprocess.SubprocessError):
        commit = 'unknown (no git)'
    static = StaticModel.load(static_file)
    return {
        'commit': commit,
        'dynamic model hash': static.model_hash,
        'static model': f'{static.joint_set} ({len(static.dof_names)} DOF), '
                        f'{pathlib.Path(static_file).name}',
        'protocol': str(protocol_file),
        'bag': str(bag),
        'date': datetime.datetime.now().astimezone().isoformat(timespec='seconds'),
        'machine': f'{platform.node()}, {platform.platform()}, {os.cpu_count()} CPUs, '
                   f'Python {platform.python_version()}',
        'ROS_DOMAIN_ID': os.environ.get('ROS_DOMAIN_ID', ''),
    }


def off_request(requested, static, measured):
    """
    Return (|F| [N], |M| [N m]) of measured - static off the requested direction.

    Over Fx, Fy and the three moments (the static model has no vertical head force): the
    difference minus its component along the request, split into force and moment.
    """
    import numpy as np
    keep = np.array([0, 1, 3, 4, 5])
    difference = (np.asarray(measured, float) - np.asarray(static, float))[keep]
    direction = np.asarray(requested, float)[keep]
    norm = np.linalg.norm(direction)
    if norm > 0:
        unit = direction / norm
        difference = difference - unit * (difference @ unit)
    return float(np.linalg.norm(difference[:2])), float(np.linalg.norm(difference[2:]))


def write_report(out, rows, complete, protocol, times=None, static_model='paper',
                 facts=None, trips=None, bag=None):
    """Write report.md, comparisons.csv and the plots into `out`; return the text."""
    out.mkdir(parents=True, exist_ok=True)
    final = final_per_label(rows)
    lines = [f'# Validation run: {protocol}, static model {static_model}', '',
             f'Static model: {static_model}.', '']
    if facts:
        lines += ['| run | |', '|---|---|'] + [f'| {k} | {v} |' for k, v in facts.items()]
        lines += ['']
    lines += [
             'Static model vs dynamic model, steady-state isometric head load '
             '(de Bruijn et al. 2016, section 7). Loads in N (N m for axial rotation). '
             'Fixture Fz: the vertical force of the held skull on the fixture (zero when the '
             "fixture is free vertically), which the static model's equations do not contain. "
             'Off the request: the rest of '
             '|dynamic - static| over the components the static model has (Fx, Fy; Mx, My, '
             'Mz), which the deviation along the request does not see.', '',
             '| step | requested | static model | dynamic model | deviation | fixture Fz (N) | '
             'off the request: F (N), M (N m) | settled (s) | pass | note |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for label, row in final.items():
        axis = 5 if label.startswith('axial') else None

        def magnitude(v):
            return abs(v[axis]) if axis else (v[0] ** 2 + v[1] ** 2) ** 0.5
        off_force, off_moment = off_request(row['requested'], row['static'], row['measured'])
        lines.append(f'| {label} | {magnitude(row["requested"]):.1f} | '
                     f'{magnitude(row["static"]):.1f} | {magnitude(row["measured"]):.1f} | '
                     f'{row["relative_deviation"]:.2%} | {row["measured"][2]:.0f} | '
                     f'{off_force:.1f}, {off_moment:.1f} | '
                     f'{row["settling_time"]:.2f}{"" if row["settled"] else " (not)"} | '
                     f'{"yes" if row["passed"] else "NO"} | {row["note"]} |')
    deviations = [r['relative_deviation'] for r in final.values()
                  if r['relative_deviation'] == r['relative_deviation']]
    if deviations:
        lines += ['', f'Largest deviation: {100 * max(deviations):.2f} %', '',
                  'Target < 5 %, the paper reached < 11 %; mean {:.2%}.'.format(
                      sum(deviations) / len(deviations))]
    if times or trips:
        lines += ['', '## Timing', '']
    if trips:
        lines += [f'Round trip, load published to its answer received (both in the experiment '
                  f'node, one monotonic clock): median {trips["median_ms"]:.2f} ms, p99 '
                  f'{trips["p99_ms"]:.2f} ms, max {trips["max_ms"]:.2f} ms over '
                  f'{trips["count"]} loads.', '']
    if times:
        lines += [f'Simulation real-time factor while the graph ran (simulated time over the '
                  f'recorder\'s wall clock): {times.get("real_time_factor", float("nan")):.2f}.']
    lines += ['', '## Bag completeness', '', '| topic | sent | in bag | ok |', '|---|---|---|---|']
    lines += [f'| {t} | {s} | {r} | {"yes" if ok else "NO"} |' for t, s, r, ok in complete]
    text = '\n'.join(lines) + '\n'
    (out / 'report.md').write_text(text)
    with open(out / 'comparisons.csv', 'w') as handle:
        handle.write('label,relative_deviation,relative_force_deviation,'
                     'relative_moment_deviation,settled,settling_time_s,passed,note\n')
        for row in rows:
            handle.write(f'{row["label"]},{row["relative_deviation"]:.6f},'
                         f'{row["relative_force_deviation"]:.6f},'
                         f'{row["relative_moment_deviation"]:.6f},{int(row["settled"])},'
                         f'{row["settling_time"]:.4f},{int(row["passed"])},'
                         f'"{row["note"]}"\n')
    if final:
        import matplotlib
        matplotlib.use('Agg')
        from matplotlib import pyplot
        figure, axes = pyplot.subplots(figsize=(10, 4))
        labels = list(final)
        axes.bar(range(len(labels)), [100 * final[k]['relative_deviation'] for k in labels])
        axes.axhline(5.0, color='k', linestyle='--', label='target 5 %')
        axes.axhline(11.0, color='r', linestyle=':', label='de Bruijn 2016: < 11 %')
        axes.set_xticks(range(len(labels)), labels, rotation=60, ha='right', fontsize=8)
        axes.set_ylabel('deviation along the request (%)\n|dynamic - static| / |static|')
        axes.set_title('Static vs dynamic model, steady state per step')
        axes.legend()
        figure.tight_layout()
        figure.savefig(out / 'deviation.png', dpi=110)
        pyplot.close(figure)
    if bag is not None and final:
        plot_wrenches(bag, final, out / 'wrench_over_time.png')
    return text


def plot_wrenches(bag, final, path):
    """Plot the measured head load over simulated time per step, with the static model's."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot
    import numpy as np
    wrench = bag_tools.bag_to_arrays(bag, ['/neck/head_wrench']).get('/neck/head_wrench')
    steps = [(stamp * 1e-9, message.label) for _, stamp, message in
             bag_tools.read_messages(bag, ['/neck/experiment_step'])]
    if wrench is None or not steps:
        return
    sim_time = wrench['header.stamp.sec'] + 1e-9 * wrench['header.stamp.nanosec']
    received = wrench['t']
    step_received = [t for t, _ in steps]
    labels = [name for _, name in steps]
    # The horizontal load and the twist on the left axis with the static model's (dotted);
    # the fixture's vertical force, ten times larger and absent from the static model, on
    # the right axis in grey.
    columns = ['wrench.force.x', 'wrench.force.y', 'wrench.torque.z']
    names = ['Fx (N)', 'Fy (N)', 'Mz (N m)']
    count = len(final)
    cols = 4
    rows = -(-count // cols)
    figure, axes = pyplot.subplots(rows, cols, figsize=(4.2 * cols, 2.8 * rows), squeeze=False)
    for index, (label, row) in enumerate(final.items()):
        axis = axes[index // cols][index % cols]
        starts = [t for t, name in zip(step_received, labels) if name == label]
        if not starts:
            axis.set_visible(False)
            continue
        later = [t for t in step_received if t > starts[-1]]
        end = later[0] if later else received[-1] + 1.0
        window = (received >= starts[-1]) & (received < end)
        statics = np.asarray(row['static'])[[0, 1, 5]]
        for column, name, static in zip(columns, names, statics):
            line, = axis.plot(sim_time[window], wrench[column][window], label=name, lw=1)
            axis.axhline(static, color=line.get_color(), ls=':', lw=0.9)
        vertical = axis.twinx()
        vertical.plot(sim_time[window], wrench['wrench.force.z'][window], color='0.6', lw=0.8,
                      label='Fz (N, right)')
        vertical.tick_params(labelsize=7, colors='0.4')
        deviation = row['relative_deviation']
        axis.set_title(f'{label}: ' + (f'{deviation:.1%}' if deviation == deviation
                                       else 'no load'), fontsize=9)
        axis.set_xlabel('simulated time (s)', fontsize=8)
        axis.tick_params(labelsize=7)
        if index == 0:
            handles = axis.get_legend_handles_labels()
            extra = vertical.get_legend_handles_labels()
            axis.legend(handles[0] + extra[0], handles[1] + extra[1], fontsize=7, loc='best')
    for index in range(count, rows * cols):
        axes[index // cols][index % cols].set_visible(False)
    figure.suptitle("Head load on the fixture per step (solid), the static model's (dotted)")
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    pyplot.close(figure)


def write_failure_report(out, reason, lines, bag, protocol, static_model):
    """Write report.md for a run that did not finish: why, the errors seen, what was kept."""
    out.mkdir(parents=True, exist_ok=True)
    # Errors, and the runner's lines that name a node that failed or exited non-zero (a run
    # that ended with no error line still says which node ended it).
    pattern = re.compile(r'error|Traceback|died|killed|failed node|exited with code (?!0$)',
                         re.IGNORECASE)
    errors = [line for line in lines if pattern.search(line)][-20:]
    text = [f'# Validation run FAILED: {protocol}, static model {static_model}', '',
            f'Reason: {reason}.', '', f'Date: {datetime.datetime.now().isoformat()}', '']
    if bag.exists():
        try:
            counts = bag_tools.repair(bag)
            text += [f'The bag {bag} was kept (repaired): {sum(counts.values())} messages.', '']
        except bag_tools.BagError as error:
            text += [f'The bag could not be read: {error}', '']
    else:
        text += ['No bag was written.', '']
    text += ['Errors in the log (last 20):', '', '```', *errors, '```', '']
    (out / 'report.md').write_text('\n'.join(text))


def check_inputs(protocol, static_model):
    """
    Check the protocol and the static model completely before any node starts.

    Returns the static model's path. Raises ProtocolError (naming the step and field) or
    StaticModelError (corrupt, changed, or built from another dynamic model), so that a bad
    input costs no graph start, no restart loop and leaves no bag.
    """
    from neck_muscle_allocator.static_model import STATIC_MODEL_FILES, StaticModel
    from neck_sim.simulation import NeckModel
    load_protocol(protocol)
    static_file = pathlib.Path(STATIC_MODEL_FILES.get(static_model, static_model))
    StaticModel.load(static_file).check_against(NeckModel(), path=str(static_file))
    return static_file


DEFAULT_STATIC_MODELS = 'atlas,paper'
FIXTURES = ('rigid', 'vertical_free')


def graph_fixture(graph):
    """Return the simulator's `fixture` parameter in the graph's parameter files."""
    import yaml
    fixture = 'rigid'
    for spec in load_graph(graph):
        if spec.executable != 'simulator':
            continue
        for path in spec.parameters:
            with open(path) as handle:
                for entry in (yaml.safe_load(handle) or {}).values():
                    value = (entry or {}).get('ros__parameters', {}).get('fixture')
                    fixture = value or fixture
    return fixture


def run_static_model(args, static_model, static_file, protocol, fixture, bag, report):
    """Run the graph once with one static model; return (exit code, report text or None)."""
    try:
        specs = load_graph(args.graph)
        for spec in specs:
            if spec.executable == 'validator':
                spec.param_overrides.append(f'output:={bag}')
            if spec.executable == 'experiment':
                spec.param_overrides.append(f'protocol_file:={protocol}')
            if spec.executable == 'simulator':
                spec.param_overrides.append(f'fixture:={fixture}')
            if spec.executable in ('allocator', 'validator') and static_model != 'paper':
                spec.param_overrides.append(f'static_model_file:={static_file}')
        tee = Tee(sys.stdout)
        runner = GraphRunner(specs, out=tee)
    except RunnerError as error:
        print(f'main_job: error: {error}', file=sys.stderr)
        return 2, None
    print(f'main_job: {protocol.name} on {args.graph}, static model {static_model}, fixture '
          f'{fixture}, recording {bag}', flush=True)
    code = runner.run_until_signal(duration=args.timeout)
    # Completion by exit codes: the runner exits 0 only if the experiment (whose exit ends
    # the graph) exited 0, i.e. played its protocol to the end, and no node failed.
    if code != 0 or not runner.completed:
        reason = (f'the protocol did not complete (runner exit {code}'
                  + ('' if runner.completed else ', the experiment did not finish') + ')')
        write_failure_report(report, reason, tee.lines, bag, protocol.stem, static_model)
        print(f'main_job: {reason}; report in {report}', file=sys.stderr)
        return 1, None
    try:
        complete = completeness(bag, tee.lines)
        rows = comparisons(bag)
        times = timing(bag)
    except bag_tools.BagError as error:
        print(f'main_job: {error}', file=sys.stderr)
        return 1, None
    facts = provenance(protocol, static_file, bag)
    facts['head fixture'] = fixture
    text = write_report(report, rows, complete, protocol.stem, times, static_model,
                        facts=facts, trips=round_trip(tee.lines), bag=bag)
    print(text)
    print(f'main_job: report in {report}')
    lost = [row for row in complete if not row[3]]
    if lost:
        print(f'main_job: messages lost: {lost}', file=sys.stderr)
        return 1, text
    return (0 if code == 0 else 1), text


def write_summary(out, protocol, fixture, entries):
    """Write the summary report.md of a run over several static models; return its text."""
    out.mkdir(parents=True, exist_ok=True)
    lines = [f'# Validation run: {protocol}, static models {", ".join(e[0] for e in entries)}',
             '', f'Head fixture: {fixture}. One graph run and one bag per static model; each '
             "model's full report is in its own folder.", '']
    for name, code, text, report in entries:
        largest = re.search(r'^Largest deviation: .*$', text or '', re.MULTILINE)
        lines += [f'## Static model {name}', '',
                  largest.group(0) if largest else 'Largest deviation: none (the run failed)',
                  '', f'Exit {code}; report: {report}/report.md', '']
    text = '\n'.join(lines)
    (out / 'report.md').write_text(text)
    return text


def main(argv=None):
    """Run the validation graph with a protocol, then check and report the bag."""
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--graph', default=str(REPO / 'config' / 'validation_graph.yaml'))
    parser.add_argument('--protocol', default=str(REPO / 'config' / 'protocols' / 'paper.yaml'))
    parser.add_argument('--timeout', type=float, default=1800.0,
                        help='[s] wall-clock limit of each run')
    parser.add_argument('--bag', help='bag folder (default: bags/main_<time>; with several '
                                      'static models, one bag <bag>_<model> each)')
    parser.add_argument('--report', help='report folder (default: <bag>_report)')
    parser.add_argument('--domain-id', type=int,
                        help='ROS_DOMAIN_ID of the run (default: a free one of 215-232, '
                             'reserved for the run)')
    parser.add_argument('--static-model', default=DEFAULT_STATIC_MODELS,
                        help="the allocator's static model(s), comma-separated, one graph run "
                             "each: 'atlas' (24 DOF, C2-C1 and C1-C0 apart, this project's), "
                             "'paper' (21 DOF, de Bruijn 2016) or a .npz file (default: "
                             f'{DEFAULT_STATIC_MODELS})')
    parser.add_argument('--fixture', choices=FIXTURES,
                        help="the simulator's head fixture (default: the graph's parameter "
                             'files, config/validation.yaml)')
    args = parser.parse_args(argv)
    from neck_bringup.dds import reserve_domain
    if args.domain_id is None:
        try:
            domain, reservation = reserve_domain()  # held until the process ends
        except RuntimeError as error:
            print(f'main_job: error: {error}', file=sys.stderr)
            return 2
    else:
        domain, reservation = args.domain_id, None
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    print(f'main_job: ROS_DOMAIN_ID={domain}'
          + (' (reserved for this run)' if reservation is not None else ''), flush=True)
    stamp = datetime.datetime.now().strftime('%Y%m%d_%H%M%S')
    bag = pathlib.Path(args.bag or REPO / 'bags' / f'main_{stamp}').resolve()
    report = pathlib.Path(args.report or f'{bag}_report').resolve()
    bag.parent.mkdir(parents=True, exist_ok=True)
    protocol = pathlib.Path(args.protocol).resolve()
    models = [name.strip() for name in args.static_model.split(',') if name.strip()]
    try:
        if not models:
            raise StaticModelError('no static model given')
        fixture = args.fixture or graph_fixture(args.graph)
        files = {name: check_inputs(protocol, name) for name in models}
    except (ProtocolError, StaticModelError, RunnerError) as error:
        print(f'main_job: error: {error}', file=sys.stderr)
        return 2
    if len(models) == 1:
        return run_static_model(args, models[0], files[models[0]], protocol, fixture, bag,
                                report)[0]
    entries = []
    for name in models:
        label = pathlib.Path(name).stem if name.endswith('.npz') else name
        code, text = run_static_model(args, name, files[name], protocol, fixture,
                                      pathlib.Path(f'{bag}_{label}'),
                                      pathlib.Path(f'{bag}_{label}_report'))
        entries.append((name, code, text, pathlib.Path(f'{bag}_{label}_report')))
    print(write_summary(report, protocol.stem, fixture, entries))
    print(f'main_job: summary in {report}')
    return max(code for _, code, _, _ in entries)


if __name__ == '__main__':
    sys.exit(main())
