"""Plant and recorder on one network host, the controller on another: two network
namespaces joined by a veth pair, discovery pointed at the other end (ROS_STATIC_PEERS),
Fast DDS on UDP alone (shared memory would bypass the network).  Every packet stays
inside the namespaces this test makes: their only interfaces are loopback and the veth."""

import os
import subprocess
import tempfile

import pytest

from helpers import network_hosts, step_payloads, veth_bytes
from skips import is_root_with_ip, skip_unless
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.launcher.executables import commands
from vdp_bringup.launcher.params_file import write_params_files

pytestmark = skip_unless(is_root_with_ip(), 'netns')

SUBNET = '10.213.7.'  # exists only on the veth pair inside the two namespaces


@pytest.fixture
def two_hosts():
    with network_hosts(SUBNET) as hosts:
        yield hosts


def test_plant_and_controller_on_two_hosts_give_the_same_bag(two_hosts, tmp_path):
    config = RunConfig(bag=str(tmp_path / 'two_hosts'), controller='c', t_end=5.0)
    placement = {'recorder': 'h1', 'plant': 'h1', 'controller': 'h2'}
    workdir = tempfile.mkdtemp(dir=tmp_path)
    argvs = commands(config, write_params_files(workdir, config))
    processes = {}
    for role, argv in argvs.items():
        host = placement[role]
        other = two_hosts['h2' if host == 'h1' else 'h1'][2]
        env = dict(os.environ, ROS_DOMAIN_ID='77', ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
                   ROS_STATIC_PEERS=other, FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
        env.pop('ROS_LOCALHOST_ONLY', None)
        processes[role] = subprocess.Popen(['ip', 'netns', 'exec', two_hosts[host][0], *argv],
                                           env=env, stdout=subprocess.PIPE,
                                           stderr=subprocess.STDOUT, text=True)
    outputs = {}
    try:
        for role, proc in processes.items():
            outputs[role] = proc.communicate(timeout=90)[0]
    finally:
        for proc in processes.values():
            proc.kill() if proc.poll() is None else None
    assert all(proc.returncode == 0 for proc in processes.values()), outputs
    # The loop really crossed the network: the controller's host sent its 501 commands and
    # desired trajectories (plus discovery) over the veth.
    assert veth_bytes(*two_hosts['h2'][:2], 'tx') > 501 * 200
    assert veth_bytes(*two_hosts['h2'][:2], 'rx') > 501 * 100
    one_host = RunConfig(bag=str(tmp_path / 'one_host'), controller='c', t_end=5.0)
    assert run(one_host).ok
    assert step_payloads(config.bag) == step_payloads(one_host.bag)
