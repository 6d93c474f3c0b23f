"""
The README's main job: run the graph with a bag recorder, then summarise the bag.

Until the neck model and validator exist this runs the 258-segment transport graph of
config/main_graph.yaml for `--duration` seconds, records /neck/muscle_activations under
bags/, and checks that the bag holds what the talker sent.
"""

import argparse
import datetime
import os
import pathlib
import sys

from neck_bringup import bag_tools
from neck_bringup.runner import GraphRunner, load_graph, RunnerError

REPO = pathlib.Path(os.environ.get('NECK_REPO', pathlib.Path.cwd()))


def main(argv=None):
    """Run the graph, record, summarise; return 0 when the bag is complete."""
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--graph', default=str(REPO / 'config' / 'main_graph.yaml'))
    parser.add_argument('--duration', type=float, default=10.0, help='[s] wall-clock run time')
    parser.add_argument('--bag', help='bag folder (default: bags/main_<time>)')
    args = parser.parse_args(argv)
    stamp = datetime.datetime.now().strftime('%Y%m%d_%H%M%S')
    bag = pathlib.Path(args.bag or REPO / 'bags' / f'main_{stamp}').resolve()
    bag.parent.mkdir(parents=True, exist_ok=True)
    try:
        specs = load_graph(args.graph)
        for spec in specs:
            if spec.executable == 'recorder':
                spec.param_overrides.append(f'output:={bag}')
        runner = GraphRunner(specs)
    except RunnerError as error:
        print(f'main_job: error: {error}', file=sys.stderr)
        return 2
    print(f'main_job: running {args.graph} for {args.duration:g} s, recording {bag}')
    code = runner.run_until_signal(duration=args.duration)
    if code != 0:
        print(f'main_job: graph ended with exit code {code}', file=sys.stderr)
        return code
    counts = bag_tools.topic_counts(bag)
    print('main_job: bag contents:')
    for topic, count in sorted(counts.items()):
        print(f'  {topic}: {count} messages')
    arrays = bag_tools.bag_to_arrays(bag, topics=['/neck/muscle_activations'])
    activations = arrays.get('/neck/muscle_activations', {}).get('activation')
    if activations is None or len(activations) == 0:
        print('main_job: no activations recorded', file=sys.stderr)
        return 1
    print(f'main_job: activation array {activations.shape[0]} x {activations.shape[1]}, '
          f'range {activations.min():.3f}..{activations.max():.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
