"""How a run's verdict is told from its processes and its bag (launcher/result.py), on bags
written here: a whole bag keeps the plant's verdict whatever was stopped after it; a bag
the recorder could not close whole fails the run."""

from types import SimpleNamespace

from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from vdp_bringup.launcher import RunConfig
from vdp_bringup.launcher.result import outcome
from vdp_plant.bag import BagWriter, offered_qos
from vdp_plant.protocol import stamp_from_ns
from vdp_plant.topics import STATE

RECORDER_FAILED_CLOSE = ('[ERROR] [1797344170.9] [recorder]: bag incomplete after 5 s: '
                         '/vdp/command has 50 of 51\n')


def bag_with(path, state, complete, steps=51):
    """A bag of `steps` states whose metadata says the plant's final `state` and whether the
    recorder closed it `complete`."""
    writer = BagWriter(path)
    writer.add_topic(STATE, 'sensor_msgs/msg/JointState',
                     offered_qos('keep_all', 0, 'reliable', 'volatile'))
    for k in range(steps):
        msg = JointState(name=['x'], position=[1.0], velocity=[0.0])
        stamp_from_ns(k * 10_000_000, msg.header.stamp)
        writer.write(STATE, k * 10_000_000, serialize_message(msg))
    writer.set_custom_data('vdp.status', {'state': state, 'steps': steps, 't': 0.5,
                                          'reason': 'diverged at t=0.5' if state != 'finished'
                                          else ''})
    writer.set_custom_data('vdp.recorder', {'complete': complete, 'counts': {STATE: steps}})
    writer.close()
    return RunConfig(bag=str(path), controller='c', t_end=0.5)


def processes(**codes):
    return {role: SimpleNamespace(returncode=code) for role, code in
            {'recorder': 0, 'controller': 0, 'plant': 0, **codes}.items()}


def test_a_peer_stopped_after_the_bag_is_whole_is_a_warning(tmp_path):
    config = bag_with(tmp_path / 'bag', 'finished', complete=True)
    result = outcome(config, processes(recorder=-9), {}, 'recorder', False, 16.0, 130.0,
                     stuck={'recorder'}, stacks=f'{config.bag}.logs')
    assert result.status == 'finished' and result.ok and result.reason == ''
    assert result.warnings == ['recorder did not exit after its bag was whole and was stopped']
    assert result.returncodes['recorder'] == -9  # what happened, still said
    assert result.summary().endswith(
        '(warning: recorder did not exit after its bag was whole and was stopped; '
        f'stacks in {config.bag}.logs)')


def test_a_whole_bag_of_a_diverged_run_keeps_that_verdict(tmp_path):
    config = bag_with(tmp_path / 'bag', 'diverged', complete=True)
    result = outcome(config, processes(plant=1, controller=-9), {}, 'controller', False, 1.0,
                     130.0, stuck={'controller'})
    assert result.status == 'diverged' and result.reason == 'diverged at t=0.5'
    assert result.warnings == ['controller did not exit after its bag was whole and was stopped']


def test_a_peer_stopped_before_the_bag_was_whole_fails_the_run(tmp_path):
    config = bag_with(tmp_path / 'bag', 'finished', complete=False)
    result = outcome(config, processes(recorder=-9), {}, 'recorder', False, 16.0, 130.0,
                     stuck={'recorder'})
    assert result.status == 'failed' and not result.warnings
    assert 'recorder exited with code -9' in result.reason


def test_the_recorders_failed_close_fails_the_run(tmp_path):
    """The recorder ends with 'bag incomplete' (exit 1) after a finished run: failed."""
    config = bag_with(tmp_path / 'bag', 'finished', complete=False)
    result = outcome(config, processes(recorder=1), {'recorder': RECORDER_FAILED_CLOSE},
                     'recorder', False, 6.0, 130.0)
    assert result.status == 'failed'
    assert result.reason == 'recorder exited with code 1: bag incomplete after 5 s: ' \
        '/vdp/command has 50 of 51'


def test_a_bag_not_marked_complete_fails_the_run_even_if_every_process_exited_0(tmp_path):
    config = bag_with(tmp_path / 'bag', 'finished', complete=False)
    result = outcome(config, processes(), {'recorder': RECORDER_FAILED_CLOSE}, None, False,
                     6.0, 130.0)
    assert result.status == 'failed'
    assert result.reason.startswith('the bag is incomplete: bag incomplete after 5 s')
