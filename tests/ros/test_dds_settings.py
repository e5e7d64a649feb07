"""The loop's Fast DDS settings (share/vdp_plant/dds/fastdds.xml), which every node of a
run and `vdp check-controller`'s probes read: Fast DDS must take them whole, since a file
it cannot parse is dropped with every setting in it (the heartbeat and the first
announcements, docs/benchmark.md)."""

import os
import subprocess
import sys

from vdp_bringup.launcher.executables import DDS_PROFILES_VARIABLE, dds_profiles

A_NODE = "import rclpy; rclpy.init(); rclpy.create_node('settings_probe'); rclpy.shutdown()"


def test_fast_dds_reads_the_loops_settings_without_an_error():
    done = subprocess.run([sys.executable, '-c', A_NODE], stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, timeout=60,
                          env=dict(os.environ, **{DDS_PROFILES_VARIABLE: dds_profiles()}))
    assert done.returncode == 0, done.stdout
    assert 'XMLPARSER' not in done.stdout and 'Error' not in done.stdout, done.stdout
