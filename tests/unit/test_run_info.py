"""The typed records at the boundaries (vdp_plant/run_info.py, analysis.metrics.RunMetrics):
each round-trips through its dict, and a record a reader needs a key of says which it
lacks in one line."""

import math

import pytest

from vdp_bringup.analysis.metrics import DIVERGED_METRICS, RunMetrics
from vdp_plant.errors import ParameterError
from vdp_plant.run_info import (
    RecorderSummary,
    RunInfo,
    RunStats,
    RunStatus,
    info_key,
    stats_key,
)

CONTROLLER = {'role': 'controller', 'node': '/c_controller', 'version': '0.1.0',
              'parameters': {'lam': 5.0, 'mu': 1.0}, 'controller': 'c',
              'resolved_gains': {'kp': -2.68, 'kd': -0.41}}


def test_a_run_info_round_trips_and_keeps_what_its_role_adds():
    info = RunInfo.from_dict(CONTROLLER)
    assert (info.role, info.node, info.controller) == ('controller', '/c_controller', 'c')
    assert info.extra['resolved_gains'] == {'kp': -2.68, 'kd': -0.41}
    assert info.to_dict() == CONTROLLER
    plant = RunInfo.from_dict({'role': 'plant', 'parameters': {'mu': 2.0},
                               'topics': ['/vdp/true_state']})
    assert plant.topics == ('/vdp/true_state',) and plant.parameters['mu'] == 2.0


@pytest.mark.parametrize('drop, key', [('controller', 'controller'), ('parameters', 'parameters')])
def test_a_run_info_without_a_key_its_readers_need_is_one_line(drop, key):
    payload = {k: v for k, v in CONTROLLER.items() if k != drop}
    with pytest.raises(ParameterError, match=f"^the controller's run info lacks '{key}' "
                       r'\(docs/protocol.md says what a run info holds\)$'):
        RunInfo.from_dict(payload)
    lamless = {**CONTROLLER, 'parameters': {'mu': 1.0}}
    with pytest.raises(ParameterError, match="lacks 'parameters.lam'"):
        RunInfo.from_dict(lamless)


def test_a_status_and_stats_round_trip():
    lockstep = {'state': 'finished', 'steps': 5001, 't': 50.0, 'reason': ''}
    assert RunStatus.from_dict(lockstep).to_dict() == lockstep
    assert RunStatus.from_dict(lockstep).answered == 5001
    wall = {**lockstep, 'commands': 4990}
    assert RunStatus.from_dict(wall).to_dict() == wall
    assert RunStatus.from_dict(wall).answered == 4990
    stats = {'role': 'plant', 'node': '/plant', 'clock_ns': 7, 'loop_wall_s': 1.5, 'steps': 3}
    assert RunStats.from_dict(stats).to_dict() == stats
    assert RunStats.from_dict(stats).values == {'loop_wall_s': 1.5, 'steps': 3}
    assert (info_key('plant'), stats_key('controller')) == ('vdp.plant', 'vdp.stats.controller')
    summary = {'complete': True, 'counts': {'/vdp/state': 3}}
    assert RecorderSummary.from_dict(summary).to_dict() == summary
    assert RecorderSummary.from_dict({}).complete is False


def test_metrics_are_a_record_read_by_name_too():
    assert DIVERGED_METRICS['rms_last20'] == math.inf and not DIVERGED_METRICS.converged
    as_dict = DIVERGED_METRICS.to_dict()
    assert list(as_dict) == ['relerr', 'rms_last20', 'radius_err_last20',
                             'converge_time_1pct', 'effort', 'converged', 'vel_rms_last20',
                             'force_change_last20', 'at_limit_last20']
    again = RunMetrics.from_dict(as_dict)
    assert again.rms_last20 == math.inf and again.converged is False
    with pytest.raises(ParameterError, match="^metrics: lack 'effort'$"):
        RunMetrics.from_dict({k: v for k, v in as_dict.items() if k != 'effort'})
    with pytest.raises(KeyError):
        DIVERGED_METRICS['to_dict']


@pytest.mark.parametrize('status, lost, expected', [
    # topic order: /clock, /vdp/state, /vdp/command, /vdp/desired, /vdp/true_state
    ({'state': 'finished', 'steps': 5001}, False, [5001, 5001, 5001, 5001, 5001]),
    ({'state': 'finished', 'steps': 5001}, True, [5001, 5001, 5001, 5001, 5001]),
    # The last state of a run that did not finish has no command.
    ({'state': 'diverged', 'steps': 30}, True, [30, 30, 29, 29, 29]),
    ({'state': 'failed', 'steps': 30}, False, [30, 30, 29, 29, 29]),
    # A dead or stopped controller's last applied command may never reach the recorder.
    ({'state': 'failed', 'steps': 30}, True, [30, 30, 28, 28, 29]),
    # On the wall clock: the commands after the last one that came never will.
    ({'state': 'finished', 'steps': 500, 'commands': 490}, False, [500, 500, 490, 490, 500]),
    ({'state': 'failed', 'steps': 500, 'commands': 490}, True, [500, 500, 489, 489, 499]),
])
def test_the_messages_a_whole_bag_holds_follow_from_the_final_status(status, lost, expected):
    topics = ['/clock', '/vdp/state', '/vdp/command', '/vdp/desired', '/vdp/true_state']
    run_status = RunStatus.from_dict(status)
    assert [run_status.expected_messages(topic, lost) for topic in topics] == expected
