"""Benchmark of the lockstep loop on this machine; prints its figures.

  steps/s of a full 5000-step run (plant + controller + recorder), separate
  processes and composed; steps/s of a bare rclpy ping-pong with the same
  message types, QoS and executor (the ceiling of this stack); the ratio of
  each mode to its ceiling; each run's wall time and each process's peak memory.
"""

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor

from vdp_plant.launcher import RunConfig, domain_lease, run
from vdp_plant.protocol import STEP_QOS, STEP_TOPIC_TYPES

STATE_TYPE = STEP_TOPIC_TYPES['/vdp/state']
COMMAND_TYPE = STEP_TOPIC_TYPES['/vdp/command']
WARMUP = 20


def ping_pong_nodes(n_round_trips):
    """A ping node (JointState out, WrenchStamped in) and a pong node answering it."""
    ping, pong = rclpy.create_node('bench_ping'), rclpy.create_node('bench_pong')
    state_pub = ping.create_publisher(STATE_TYPE, '/bench/state', STEP_QOS)
    command_pub = pong.create_publisher(COMMAND_TYPE, '/bench/command', STEP_QOS)
    reply = COMMAND_TYPE()
    pong.create_subscription(STATE_TYPE, '/bench/state',
                             lambda msg: command_pub.publish(reply), STEP_QOS)
    state = STATE_TYPE(name=['x'], position=[0.0], velocity=[0.0])
    done = rclpy.task.Future()
    counter = {'n': 0, 't0': None}

    def on_command(msg):
        counter['n'] += 1
        if counter['n'] == WARMUP:
            counter['t0'] = time.perf_counter()
        if counter['n'] == WARMUP + n_round_trips:
            done.set_result(time.perf_counter() - counter['t0'])
            return
        state.position = [float(counter['n'])]
        state_pub.publish(state)
    ping.create_subscription(COMMAND_TYPE, '/bench/command', on_command, STEP_QOS)
    return ping, pong, state_pub, state, done


def ping_pong(n_round_trips, mode):
    """Round trips per second; `mode` 'composed' (one process) or 'separate'."""
    with domain_lease() as domain:
        os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        rclpy.init()
        try:
            ping, pong, state_pub, state, done = ping_pong_nodes(n_round_trips)
            nodes = [ping, pong]
            child = None
            if mode == 'separate':
                pong.destroy_node()
                nodes = [ping]
                child = subprocess.Popen([sys.executable, __file__, '--pong'])
            executor = EventsExecutor()
            for node in nodes:
                executor.add_node(node)
            while state_pub.get_subscription_count() < 1:
                executor.spin_once(timeout_sec=0.01)
            # The first ping may be lost to discovery: resend until the exchange runs.
            while not done.done():
                state_pub.publish(state)
                executor.spin_until_future_complete(done, timeout_sec=0.5)
            seconds = done.result()
            if child:
                child.terminate()
                child.wait()
        finally:
            rclpy.try_shutdown()
    return n_round_trips / seconds


def pong_process():
    rclpy.init()
    node = rclpy.create_node('bench_pong')
    command_pub = node.create_publisher(COMMAND_TYPE, '/bench/command', STEP_QOS)
    reply = COMMAND_TYPE()
    node.create_subscription(STATE_TYPE, '/bench/state',
                             lambda msg: command_pub.publish(reply), STEP_QOS)
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.5)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # terminated by the ping side: the measurement is over
    finally:
        rclpy.try_shutdown()


def loop_run(composed, steps):
    with tempfile.TemporaryDirectory() as folder:
        result = run(RunConfig(bag=str(Path(folder, 'bag')), controller='c', dt=0.01,
                               t_end=steps * 0.01, composed=composed))
    if not result.ok:
        raise SystemExit(f'bench: the run failed: {result.summary()}')
    plant_log = result.logs['composed' if composed else 'plant']
    rate = float(re.search(r'([0-9.]+) steps/s from step 0', plant_log).group(1))
    return rate, result


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=5000)
    parser.add_argument('--repeat', type=int, default=3, help='best of N for every figure')
    parser.add_argument('--pong', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.pong:
        return pong_process()
    print(f'# lockstep loop benchmark, {args.steps} steps, best of {args.repeat}, '
          f'{os.cpu_count()} CPUs, EventsExecutor')
    for mode, composed in (('separate', False), ('composed', True)):
        ceiling = max(ping_pong(args.steps, mode) for _ in range(args.repeat))
        runs = [loop_run(composed, args.steps) for _ in range(args.repeat)]
        rate, result = max(runs, key=lambda r: r[0])
        memory = ', '.join(f'{role} {mb:.0f} MB' for role, mb in result.peak_rss_mb.items()
                           if mb)
        print(f'{mode}: full loop {rate:,.0f} steps/s (run wall {result.wall_s:.2f} s incl. '
              f'start-up; peak memory {memory})')
        print(f'{mode}: bare ping-pong ceiling {ceiling:,.0f} round trips/s')
        print(f'{mode}: ratio {rate / ceiling:.2f} (target >= 0.8)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
