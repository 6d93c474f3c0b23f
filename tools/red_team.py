"""
Re-run the red-team table of issue 13 from the tests that pin each of its rows.

One row per hostile case: what happens now, and the test that shows it (each row fails if
the behaviour regresses).

Usage (after the bootstrap, with ros2_ws/env.sh sourced): python tools/red_team.py
[--timeout S]. Runs the tests below in one pytest process (JUnit XML into a temporary
folder) and prints a Markdown table with each row's outcome and wall time; exit 1 if a row
failed. The tests start their own nodes in domains of their own, on loopback.
"""

import argparse
import pathlib
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ElementTree

REPO = pathlib.Path(__file__).resolve().parents[1]
# (case, what happens now, test node ids)
CASES = [
    ('recorder SIGKILLed mid-run (sqlite3)', 'all flushed messages back after reindex',
     ['tests/test_bag_crash.py::test_recorder_node_killed_mid_run']),
    ('writer SIGKILLed, sqlite3 / MCAP', 'unbroken prefix, loss <= one flush period',
     ['tests/test_bag_crash.py::test_killed_writer_loses_at_most_the_last_flush']),
    ('full disk (1 MiB tmpfs)', 'reported at once, durable part readable',
     ['tests/test_bag_crash.py::test_full_disk_is_reported_and_the_durable_part_kept']),
    ('not a bag / foreign file', 'repair refuses with the reason',
     ['tests/test_bag_crash.py::test_repair_refuses_what_is_not_a_bag']),
    ('/clock backwards, 2^31-1 s ahead, NaN', 'refused by the experiment with a reason',
     ['src/neck_bringup/test/test_validation_core.py::test_clock_jumps_are_refused']),
    ('forged /neck/head_wrench; NaN wrench', 'comparison flagged, does not pass; refused',
     ['tests/test_validator_guards.py::test_forged_head_wrench_is_flagged']),
    ('static model edited (names, numbers, hash)', 'refused: content hash',
     ['src/neck_muscle_allocator/test/test_static_model.py::test_edited_files_are_refused']),
    ('static model of another dynamic model', 'refused: model hash / names',
     ['src/neck_muscle_allocator/test/test_static_model.py::'
      'test_a_model_of_another_dynamic_model_is_refused']),
    ('bad protocol or static model given to the main job', 'exit 2 before any node, no bag',
     ['tests/test_validation_run.py::test_bad_inputs_are_refused_before_the_graph_starts']),
    ('protocol files with a bad step (33 variants)', 'error names the step and field',
     ['src/neck_bringup/test/test_validation_core.py::test_bad_protocols_name_the_step']),
    ('step service with 2^31-1 steps', 'refused, the node keeps answering',
     ['tests/test_nodes.py::test_paused_simulator_steps_deterministically']),
    ('runner output closed (piped into head); runner SIGKILLed',
     'nodes stopped, exit 1; nodes die',
     ['tests/test_runner_ends.py']),
    ('participant on the eth0 address', 'discovers nothing, records nothing (+ control)',
     ['tests/test_dds_loopback.py::test_outside_participant_gets_nothing']),
    ('sockets of the nodes', 'every receiving port on 127.0.0.1',
     ['tests/test_dds_loopback.py::test_nodes_receive_on_loopback_only']),
    ('DDS packets during a run', 'none off loopback (tcpdump)',
     ['tests/test_dds_loopback.py::test_no_dds_packets_off_loopback']),
    ('a second node of a running name', 'refused, exit 2, first runs on',
     ['tests/test_ros2_command.py::test_a_second_node_of_the_same_name_is_refused']),
]


def main(argv=None):
    """Run the cases and print the table; return 1 if any failed."""
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--timeout', type=float, default=1200.0, help='[s] for all cases')
    args = parser.parse_args(argv)
    ids = [test for _, _, tests in CASES for test in tests]
    with tempfile.TemporaryDirectory() as folder:
        report = pathlib.Path(folder) / 'junit.xml'
        try:
            subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                            f'--junitxml={report}', *ids], cwd=REPO, timeout=args.timeout)
        except subprocess.TimeoutExpired:
            print(f'red_team: the cases did not finish within {args.timeout:g} s')
            return 1
        results = {}
        for case in ElementTree.parse(report).iter('testcase'):
            path = case.get('classname', '').replace('.', '/') + '.py'
            failed = case.find('failure') is not None or case.find('error') is not None
            skipped = case.find('skipped') is not None
            entry = results.setdefault(path, [])
            entry.append((case.get('name'), 'FAILED' if failed else 'skipped' if skipped
                          else 'passed', float(case.get('time', 0.0))))
    print('| case | now | test | outcome | s |\n|---|---|---|---|---|')
    code = 0
    for case, now, tests in CASES:
        outcomes, seconds = [], 0.0
        for test in tests:
            path, _, name = test.partition('::')
            rows = [r for r in results.get(path, []) if not name or r[0].split('[')[0] == name]
            outcomes += [r[1] for r in rows] or ['not run']
            seconds += sum(r[2] for r in rows)
        outcome = ('FAILED' if 'FAILED' in outcomes or 'not run' in outcomes else
                   'skipped' if set(outcomes) == {'skipped'} else 'passed')
        code |= outcome == 'FAILED'
        print(f'| {case} | {now} | {tests[0].split("::")[-1]} | {outcome} '
              f'({len(outcomes)}) | {seconds:.1f} |')
    return code


if __name__ == '__main__':
    sys.exit(main())
