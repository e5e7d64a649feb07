"""vdp_native's ping-pong, the native baseline of `scripts/bench --only realtime`: it
refuses a bad command line with its usage, and measures a round trip over rcl."""

import os
import subprocess

from helpers import native_executable
from vdp_bringup.launcher.domains import domain_lease


def test_a_bad_command_line_gets_the_usage_and_exit_2():
    for argv in ([], ['ping'], ['ping', '0'], ['pang']):
        done = subprocess.run([native_executable('pingpong'), *argv], capture_output=True,
                              text=True, timeout=30)
        assert done.returncode == 2, argv
        assert done.stderr == 'usage: pingpong pong | pingpong ping N (N > 0 round trips)\n'


def test_ping_against_pong_prints_the_mean_round_trip():
    with domain_lease() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        pong = subprocess.Popen([native_executable('pingpong'), 'pong'], env=env)
        try:
            done = subprocess.run([native_executable('pingpong'), 'ping', '200'], env=env,
                                  capture_output=True, text=True, timeout=60)
        finally:
            pong.terminate()
            assert pong.wait(timeout=10) == 0  # SIGTERM ends it cleanly
    assert done.returncode == 0, done.stderr
    assert 0.0 < float(done.stdout) < 1.0  # seconds a round trip
