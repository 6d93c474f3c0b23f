"""
What an rclpy executor costs a message: the project's two executors side by side.

An echo process (subscribes a WrenchStamped topic, publishes each message back) and a client
process (publishes at a fixed rate, times each message's return) run once with rclpy's
SingleThreadedExecutor and once with its EventsExecutor (neck_sim.node_support.make_executor,
NECK_EXECUTOR). Printed per executor: CPU seconds per message of the echo and of the client
(process CPU over the run, including DDS threads and idle spinning), the round trip median
and p99, and last the ratio of the two. The messages are tiny, so this is the executor's and
the middleware's share of every callback of the graph, not the work a node does.

Both processes get their own ROS domain, LOCALHOST discovery and the loopback-only Fast DDS
profile (neck_bringup.testing).

    python benchmarks/executor_overhead.py [--rate 400] [--seconds 4]
"""

import argparse
import os
import subprocess
import sys
import time

ROLE_ECHO, ROLE_CLIENT = 'echo', 'client'


def run_role(role, rate, seconds):
    """Run one side (echo or client) with the executor NECK_EXECUTOR names; print a line."""
    import numpy as np
    from geometry_msgs.msg import WrenchStamped
    from neck_sim.node_support import LOSSLESS, make_executor
    import rclpy
    rclpy.init()
    node = rclpy.create_node(f'executor_overhead_{role}')
    executor = make_executor()
    received = []
    if role == ROLE_ECHO:
        back = node.create_publisher(WrenchStamped, 'executor_overhead_back', LOSSLESS)

        def echo(msg):
            back.publish(msg)
            received.append(1)
        node.create_subscription(WrenchStamped, 'executor_overhead_out', echo, LOSSLESS)
        duration = seconds + 6.0  # outlives the client's discovery and run
    else:
        out = node.create_publisher(WrenchStamped, 'executor_overhead_out', LOSSLESS)

        def returned(msg):
            sent = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            received.append(time.monotonic() - sent)
        node.create_subscription(WrenchStamped, 'executor_overhead_back', returned, LOSSLESS)
        deadline = time.monotonic() + 10.0
        while out.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)  # the echo's reply path matched too

        def publish():
            msg = WrenchStamped()
            now = time.monotonic()
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(now), int(now % 1 * 1e9)
            out.publish(msg)
        node.create_timer(1.0 / rate, publish)
        duration = seconds
    executor.add_node(node)
    start_wall, start_cpu = time.monotonic(), time.process_time()
    while time.monotonic() - start_wall < duration:
        executor.spin_once(timeout_sec=0.05)
    cpu = time.process_time() - start_cpu
    wall = time.monotonic() - start_wall
    count = len(received)
    if role == ROLE_ECHO:
        print(f'echo {count} {cpu:.4f} {wall:.3f}', flush=True)
    else:
        rtt = np.array(received[int(rate * 0.5):] or [np.nan]) * 1e3  # after 0.5 s
        print(f'client {count} {cpu:.4f} {wall:.3f} {np.median(rtt):.4f} '
              f'{np.percentile(rtt, 99):.4f}', flush=True)
    os._exit(0)  # rclpy's teardown is not what is measured


def measure(kind, rate, seconds):
    """Run echo and client with executor `kind`; return their parsed result lines."""
    from neck_bringup.testing import ros_environment, unique_domain_id
    env = ros_environment(unique_domain_id(), {'NECK_EXECUTOR': kind})
    argv = [sys.executable, __file__, '--role']
    echo = subprocess.Popen(argv + [ROLE_ECHO, '--rate', str(rate), '--seconds', str(seconds)],
                            env=env, stdout=subprocess.PIPE, text=True)
    client = subprocess.run(argv + [ROLE_CLIENT, '--rate', str(rate), '--seconds',
                                    str(seconds)], env=env, stdout=subprocess.PIPE, text=True,
                            timeout=seconds + 30)
    echo_out, _ = echo.communicate(timeout=seconds + 30)
    echo_fields = echo_out.split()
    client_fields = client.stdout.split()
    echoed = int(echo_fields[1])
    return {'echo_cpu_per_msg': float(echo_fields[2]) / max(echoed, 1),
            'client_cpu_per_msg': float(client_fields[2]) / max(int(client_fields[1]), 1),
            'returned': int(client_fields[1]), 'rtt_median': float(client_fields[4]),
            'rtt_p99': float(client_fields[5])}


def main():
    """Measure both executors; print the table and the ratios."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rate', type=float, default=400.0, help='[1/s] messages sent')
    parser.add_argument('--seconds', type=float, default=4.0, help='[s] of sending')
    parser.add_argument('--role', choices=(ROLE_ECHO, ROLE_CLIENT), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role:
        run_role(args.role, args.rate, args.seconds)
        return
    print(f'{args.rate:.0f} messages/s for {args.seconds:.0f} s, each executor in turn')
    print('executor  returned  echo CPU/msg  client CPU/msg  rtt med  rtt p99  (ms)')
    results = {}
    for kind in ('single', 'events'):
        result = measure(kind, args.rate, args.seconds)
        results[kind] = result
        print(f'{kind:8s}  {result["returned"]:8d}  {result["echo_cpu_per_msg"] * 1e3:12.3f}  '
              f'{result["client_cpu_per_msg"] * 1e3:14.3f}  {result["rtt_median"]:7.3f}  '
              f'{result["rtt_p99"]:7.3f}')
    single, events = results['single'], results['events']
    ratios = {key: events[key] / single[key]
              for key in ('echo_cpu_per_msg', 'client_cpu_per_msg', 'rtt_median', 'rtt_p99')}
    print(f'events / single: echo CPU {ratios["echo_cpu_per_msg"]:.2f}, client CPU '
          f'{ratios["client_cpu_per_msg"]:.2f}, rtt median {ratios["rtt_median"]:.2f}, p99 '
          f'{ratios["rtt_p99"]:.2f}')


if __name__ == '__main__':
    main()
