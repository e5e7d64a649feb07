"""vdp_native's ping-pong, the native baselines of `scripts/bench --only realtime`: it
refuses a bad command line with its usage, and measures round trips over rcl, back to back
and paced at a period, as a wall-clock loop exchanges one state and command a tick."""

import os
import subprocess
import time

import pytest

from helpers import native_executable
from vdp_bringup.launcher.domains import domain_lease

USAGE = ('usage: pingpong pong | pingpong ping N [PERIOD_S] (N > 0 round trips, '
         'PERIOD_S >= 0 seconds from one state to the next, 0: none)\n')


def test_a_bad_command_line_gets_the_usage_and_exit_2():
    for argv in ([], ['ping'], ['ping', '0'], ['ping', '5x'], ['ping', '5', '-0.001'],
                 ['ping', '5', '1ms'], ['ping', '5', 'nan'], ['ping', '5', '0.1', '2'],
                 ['pang']):
        done = subprocess.run([native_executable('pingpong'), *argv], capture_output=True,
                              text=True, timeout=30)
        assert done.returncode == 2, argv
        assert done.stderr == USAGE, argv


@pytest.fixture
def ping():
    """`pingpong ping ARGS` against a pong in a domain of its own: the printed figures
    (mean, p50, p99, max, late share) and the ping's wall time."""
    with domain_lease() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        pong = subprocess.Popen([native_executable('pingpong'), 'pong'], env=env)

        def pinged(*argv):
            started = time.monotonic()
            done = subprocess.run([native_executable('pingpong'), 'ping', *argv], env=env,
                                  capture_output=True, text=True, timeout=60)
            assert done.returncode == 0, done.stderr
            return [float(word) for word in done.stdout.split()], time.monotonic() - started
        try:
            yield pinged
        finally:
            pong.terminate()
            assert pong.wait(timeout=10) == 0  # SIGTERM ends it cleanly


def test_ping_against_pong_prints_its_round_trips(ping):
    (mean, p50, p99, longest, late), _ = ping('200')
    assert 0.0 < mean <= longest < 1.0  # seconds a round trip
    assert 0.0 < p50 <= p99 <= longest
    assert late == 0.0  # without a period no round trip is late


def test_a_paced_ping_keeps_its_period_and_counts_round_trips_longer_than_it(ping):
    # The states go at ticks a period apart on the steady clock, the warm-up's 20 too, so
    # the ping cannot end sooner than their count times the period.
    (mean, p50, p99, longest, late), wall = ping('100', '0.02')
    assert wall >= 119 * 0.02
    assert 0.0 < p50 <= p99 <= longest and mean <= longest
    assert 0.0 <= late <= 1.0
    # Every round trip takes longer than a nanosecond: each is late at that period.
    (*_, late), _ = ping('50', '1e-9')
    assert late == 1.0
