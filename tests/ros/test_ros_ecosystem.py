"""What a ROS 2 user relies on: parameter files, sim time, replay, and bags that the
standard tools read.  test_ros2_tools.py runs the launch file under the real launch_ros."""

import json
from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from vdp_bringup.analysis.records import read_run
from vdp_bringup.controllers import BUILTIN as CONTROLLERS  # the project's own
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.study import paper_cases
from vdp_plant.bag import bag_metadata, custom_data, read_messages

SHARE = Path(get_package_share_directory('vdp_bringup'))


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """One recorded PIDOC run and one FB run, shared by the bag tests."""
    folder = tmp_path_factory.mktemp('bags')
    bags = {}
    for controller in ('pidoc', 'fb'):
        config = RunConfig(bag=str(folder / controller), controller=controller, t_end=5.0)
        result = run(config)
        assert result.ok, result.summary()
        bags[controller] = config.bag
    return bags


@pytest.fixture(scope='module')
def announced(tmp_path_factory):
    """{node: its run info} of every node, each announcing the parameters it declares:
    short composed runs, the controllers side by side (PIDOC, which cannot be switched to
    or from, in a run of its own)."""
    folder = tmp_path_factory.mktemp('all')
    others = tuple(sorted(set(CONTROLLERS) - {'pidoc', 'ff'}))
    nodes = {}
    for name, standby in (('ff', others), ('pidoc', ())):
        bag = folder / name
        result = run(RunConfig(bag=str(bag), controller=name, standby=standby, t_end=0.05,
                               composed=True))
        assert result.ok, result.summary()
        for message in read_messages(bag)[0]['/vdp/run_info'].messages:
            info = json.loads(message.data)
            nodes[info['node']] = info
    assert set(nodes) == {'/plant', '/recorder'} | {f'/{s.node_name}'
                                                     for s in CONTROLLERS.values()}
    return nodes


@pytest.mark.parametrize('case', paper_cases(), ids=lambda c: f'mu{c.mu:g}_lam{c.lam:g}')
def test_paper_parameter_files_set_known_parameters_of_known_nodes(case, announced):
    """Each node's section names parameters that this very node declares."""
    document = yaml.safe_load((SHARE / 'config' / f'paper_mu{case.mu:g}_lam{case.lam:g}.yaml')
                              .read_text())
    assert set(document) == {'/plant'} | {f'/{s.node_name}' for s in CONTROLLERS.values()}
    for node, section in document.items():
        parameters = section['ros__parameters']
        declared = set(announced[node]['parameters']) | {'use_sim_time'}
        assert set(parameters) <= declared, (node, set(parameters) - declared)
        assert parameters['mu'] == case.mu and parameters.get('lam', case.lam) == case.lam


def test_a_parameter_file_drives_a_run(tmp_path):
    config = RunConfig(bag=str(tmp_path / 'b'), controller='c', t_end=2.0,
                       params_files=(str(SHARE / 'config' / 'paper_mu3_lam5.yaml'),))
    assert run(config).ok
    info = read_run(config.bag).run_info
    assert info['plant']['parameters']['mu'] == 3.0
    assert info['controller']['parameters']['mu'] == 3.0


def test_controller_clock_follows_sim_time(recorded):
    stats = custom_data(recorded['fb'])['vdp.stats.controller']
    assert stats['clock_ns'] == 5_000_000_000  # /clock at the last step, not the wall clock


def test_metadata_is_what_rosbag2_jazzy_writes(recorded):
    meta = bag_metadata(recorded['pidoc'])
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['ros_distro'] == 'jazzy'
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    state = topics['/vdp/state']
    assert state['topic_metadata']['type'] == 'sensor_msgs/msg/JointState'
    assert state['topic_metadata']['serialization_format'] == 'cdr'
    assert state['message_count'] == 501
    qos = state['topic_metadata']['offered_qos_profiles'][0]
    assert (qos['history'], qos['reliability'], qos['durability']) == \
        ('keep_all', 'reliable', 'volatile')
    assert topics['/vdp/reference']['message_count'] == 501
    assert meta['duration']['nanoseconds'] == 5_000_000_000


def test_every_message_decodes_with_the_mcap_ros2_reader(recorded):
    (mcap_file,) = Path(recorded['pidoc']).glob('*.mcap')
    counts = {}
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        for schema, channel, _message, _decoded in reader.iter_decoded_messages():
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts['/vdp/state'] == counts['/vdp/reference'] == counts['/clock'] == 501


def test_replay_fed_to_a_recorder_gives_the_same_bag(recorded, tmp_path, monkeypatch):
    import os
    import subprocess
    import time as clock

    from helpers import step_payloads
    from vdp_bringup.replay import replay
    domain = str(180 + os.getpid() % 40)
    monkeypatch.setenv('ROS_DOMAIN_ID', domain)
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    exe = Path(get_package_prefix('vdp_plant'), 'lib', 'vdp_plant', 'recorder')
    again = tmp_path / 'again'
    recorder = subprocess.Popen([str(exe), '--ros-args', '-p', f'bag:={again}',
                                 '-p', 'use_sim_time:=true'],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    started = clock.monotonic()
    count = replay(recorded['fb'], rate=5.0, wait_for=1, log=lambda line: None)
    replay_s = clock.monotonic() - started
    output, _ = recorder.communicate(timeout=30)
    assert recorder.returncode == 0, output
    assert count == sum(read_run(recorded['fb']).counts.values())
    assert 1.0 <= replay_s < 8.0  # 5 s of simulated time at 5x, plus discovery
    assert step_payloads(again) == step_payloads(recorded['fb'])
    replayed, original = read_run(again).run_info, read_run(recorded['fb']).run_info
    assert replayed['plant'] == original['plant']
    assert replayed['controller'] == original['controller']


def test_the_parameter_catalogue_is_what_the_nodes_declare(announced):
    """check_params_file's catalogue holds, for every node (the six controllers too), the
    names and ROS types that the node declares (read from the run info it announces)."""
    from vdp_bringup.launcher.params_file import COMMON_PARAMETERS, node_parameter_types, type_error
    NODE_PARAMETERS = node_parameter_types()
    assert set(NODE_PARAMETERS) == {node.lstrip('/') for node in announced}
    for entry in announced.values():
        node = entry['node'].lstrip('/')
        assert set(NODE_PARAMETERS[node]) == set(entry['parameters']), node
        for name, value in entry['parameters'].items():
            assert type_error(NODE_PARAMETERS[node][name], value) is None, (node, name)
    assert COMMON_PARAMETERS == {'use_sim_time': 'bool'}
