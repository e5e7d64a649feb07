"""What a ROS 2 user relies on: the launch file, parameter files, sim time, and bags that
the standard tools read."""

import sys
import types
from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from vdp_plant.bag import bag_metadata, custom_data, read_run
from vdp_plant.launcher import RunConfig, run
from vdp_plant.registry import CONTROLLERS
from vdp_plant.sweep import paper_cases

SHARE = Path(get_package_share_directory('vdp_plant'))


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


def fake_launch_modules():
    """Just enough of launch and launch_ros to evaluate our launch file without them."""
    class Recorded:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context[self.name]
    modules = {
        'launch': types.SimpleNamespace(LaunchDescription=Recorded),
        'launch.actions': types.SimpleNamespace(DeclareLaunchArgument=Recorded,
                                                OpaqueFunction=Recorded),
        'launch.substitutions': types.SimpleNamespace(LaunchConfiguration=LaunchConfiguration),
        'launch_ros': types.SimpleNamespace(),
        'launch_ros.actions': types.SimpleNamespace(Node=Recorded),
    }
    return modules


def declared_parameters(bag):
    info = read_run(bag).run_info
    return {role: set(entry['parameters']) | {'use_sim_time'} for role, entry in info.items()}


@pytest.mark.parametrize('controller', sorted(CONTROLLERS))
def test_launch_file_names_only_executables_and_parameters_that_exist(
        controller, recorded, monkeypatch):
    path = SHARE / 'launch' / 'vdp.launch.py'
    for name, module in fake_launch_modules().items():
        monkeypatch.setitem(sys.modules, name, module)
    namespace = {}
    exec(compile(path.read_text(), str(path), 'exec'), namespace)
    description = namespace['generate_launch_description']()
    arguments = {a.args[0]: a.kwargs['default_value'] for a in description.args[0][:-1]}
    assert set(arguments) >= {'controller', 'mu', 'lam', 'bag'}
    context = {**arguments, 'controller': controller, 'bag': '/tmp/x'}
    nodes = namespace['launch_setup'](context)
    known = declared_parameters(recorded['pidoc' if controller == 'pidoc' else 'fb'])
    roles = {'plant': 'plant', 'recorder': 'recorder'}
    for node in nodes:
        package, executable = node.kwargs['package'], node.kwargs['executable']
        assert Path(get_package_prefix(package), 'lib', package, executable).exists()
        role = roles.get(node.kwargs['name'], 'controller')
        for parameters in node.kwargs['parameters']:
            assert set(parameters) <= known[role], (node.kwargs['name'], set(parameters))


@pytest.mark.parametrize('case', paper_cases(), ids=lambda c: f'mu{c.mu:g}_lam{c.lam:g}')
def test_paper_parameter_files_set_known_parameters_of_known_nodes(case, recorded):
    document = yaml.safe_load((SHARE / 'config' / f'paper_mu{case.mu:g}_lam{case.lam:g}.yaml')
                              .read_text())
    known = declared_parameters(recorded['pidoc'])
    nodes = {'/plant': 'plant'} | {f'/{s.node_name}': 'controller' for s in CONTROLLERS.values()}
    assert set(document) == set(nodes)
    for node, section in document.items():
        parameters = section['ros__parameters']
        assert set(parameters) <= known[nodes[node]]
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
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts['/vdp/state'] == counts['/vdp/reference'] == counts['/clock'] == 501


def test_replay_fed_to_a_recorder_gives_the_same_bag(recorded, tmp_path, monkeypatch):
    import os
    import subprocess
    import time as clock

    from conftest import step_payloads
    from vdp_plant.replay import replay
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
