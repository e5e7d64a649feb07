"""The native plant (vdp_native's native_plant, C on rcl): on the wall clock its bag is its
own proof and says what the Python plant's says, it refuses a bad parameter with the Python
plant's line and what only the Python plant does by name, and a dead or hung peer ends its
run as docs/faults.md says."""

import os
import signal
import subprocess

import pytest
from numpy.testing import assert_array_equal

from helpers import (
    SUMMARY_KEYS,
    assert_gone,
    native_executable,
    run_and_kill,
    summary_from_the_recorded_steps,
)
from vdp_bringup.analysis.real_time import held_commands, wall_clock_summary
from vdp_bringup.analysis.records import read_run
from vdp_bringup.analysis.runs import analyze_bag
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.launcher.domains import domain_lease
from vdp_bringup.launcher.executables import executable
from vdp_plant.closed_loop import simulate
from vdp_plant.errors import ParameterError
from vdp_plant.perturbations import perturbation_settings
from vdp_plant.run_info import RunStatus
from vdp_plant.teardown import NATIVE_GRACE_S, TEARDOWN_LIMIT_S
from vdp_plant.timebase import time_grid
from vdp_plant.topics import COMMAND, DESIRED


@pytest.fixture(scope='module')
def native_plant():
    return native_executable('native_plant')


def wall_run(bag, plant):
    """A wall-clock run whose controller is slower than the loop's step, so that steps hold
    older commands."""
    config = RunConfig(bag=bag, controller='c', t_end=2.0, clock='wall', plant=plant,
                       params={'controller': {'step_delay': 0.013}})
    result = run(config)
    assert result.ok, result.summary()
    return result, read_run(bag)


@pytest.mark.alone  # wall-clock runs: the machine must be theirs
def test_the_native_plants_bag_is_its_own_proof_and_says_what_the_python_plants_says(
        tmp_path, native_plant):
    result, record = wall_run(str(tmp_path / 'native'), 'native')
    _, python = wall_run(str(tmp_path / 'python'), 'python')
    held = held_commands(record)
    assert (record.timing['age_steps'][1:] > 0).any()  # some steps held an older command
    commands = iter(held)
    want = simulate(lambda t, x, v: next(commands, 0.0), time_grid(0.01, 2.0), 1.0)
    for name in ('x', 'v'):
        assert_array_equal(getattr(record, name), getattr(want, name), err_msg=name)
    assert_array_equal(record.applied[:-1], want.applied)  # the plant's recorded effort
    # Its run info: the Python plant's, but the perturbations' settings it does not have.
    settings = {setting.name for setting in perturbation_settings()}
    ours, theirs = record.custom['vdp.plant'], python.custom['vdp.plant']
    assert ours['parameters'] == {name: value for name, value in theirs['parameters'].items()
                                  if name not in settings}
    assert {k: v for k, v in ours.items() if k != 'parameters'} == \
        {k: v for k, v in theirs.items() if k != 'parameters'}
    # Its figures: counted again from the bag's per-step values, and as the analysis says.
    stats = record.custom['vdp.stats.plant']
    assert stats.keys() == python.custom['vdp.stats.plant'].keys()
    counted = summary_from_the_recorded_steps(record.timing, 0.01)
    assert {key: stats[key] for key in SUMMARY_KEYS} == pytest.approx(counted, rel=1e-12)
    analysed = wall_clock_summary(record)
    assert {key: stats[key] for key in SUMMARY_KEYS} == {key: analysed[key] for key in SUMMARY_KEYS}
    assert record.custom['vdp.status'].keys() == python.custom['vdp.status'].keys()
    # Both bags complete, with the same counts but the controller's: how many states it
    # answered is the wall clock's to say (its backlog after the plant's last step too);
    # each bag holds what its own status promises, and no more than a command a state.
    summaries = [bag.custom['vdp.recorder'] for bag in (record, python)]
    assert all(summary['complete'] for summary in summaries)
    answered = (COMMAND, DESIRED)
    others = [{t: n for t, n in s['counts'].items() if t not in answered} for s in summaries]
    assert others[0] == others[1]
    for summary, bag in zip(summaries, (record, python)):
        status = RunStatus.from_dict(bag.custom['vdp.status'])
        for topic in answered:
            assert status.expected_messages(topic) <= summary['counts'][topic] <= status.steps
    assert analyze_bag(str(tmp_path / 'native')).variant == \
        {'clock': 'wall', 'plant': 'native', 'step_delay': 0.013}
    assert 'the plant kept' in result.summary()


def refusal(argv):
    """(exit code, the last line of stderr) of a plant given `argv` as its ROS arguments, in
    a ROS domain of its own (the Python plant makes its node before it refuses)."""
    with domain_lease() as domain:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=60, check=False,
                              env={**os.environ, 'ROS_DOMAIN_ID': str(domain)})
    return done.returncode, (done.stderr.strip().splitlines() or [''])[-1]


# (parameter, value, the parameter the line names)
BAD = [('dt', '0.0', 'dt'), ('mu', '-1.0', 'mu'), ('t_end', '1.005', 'dt'),
       ('t_end', '3e9', 't_end'), ('real_time_factor', '0.0', 'real_time_factor'),
       ('x0', '.nan', 'x0'), ('state_bound', '-.inf', 'state_bound')]


@pytest.mark.parametrize('name, value, named', BAD, ids=[f'{n}={v}' for n, v, _ in BAD])
def test_a_bad_parameter_is_refused_with_the_python_plants_line(native_plant, name, value,
                                                                named):
    ros_args = ['--ros-args', '-p', 'clock:=wall', '-p', f'{name}:={value}']
    code, line = refusal([native_plant, *ros_args])
    assert (code, line) == refusal([executable('vdp_plant', 'plant'), *ros_args])
    assert code == 2 and line.startswith(f'error: {named}: must '), line


ONLY_PYTHON = [
    ('clock', 'lockstep', "clock: the native plant runs on the wall clock only"),
    ('integrator', 'dopri5', 'integrator: the native plant integrates with rk4 only'),
    ('switch_at', '20:fb_controller', 'switch_at: the native plant runs one controller'),
    ('noise_std', '0.1', 'noise_std: not a parameter of the native plant (the ideal loop'),
]


@pytest.mark.parametrize('name, value, says', ONLY_PYTHON, ids=[n for n, *_ in ONLY_PYTHON])
def test_what_only_the_python_plant_does_is_refused_by_name(native_plant, name, value, says):
    code, line = refusal([native_plant, '--ros-args', '-p', f'{name}:={value}'])
    assert code == 2 and line.startswith(f'error: {says}'), line


@pytest.mark.parametrize('settings, says', [
    ({'clock': 'lockstep'}, 'clock: the native plant runs on the wall clock only; lockstep'),
    ({'noise_std': 0.1}, 'plant: the native plant runs the ideal loop; the perturbation '
     'noise needs'),
    ({'composed': True}, 'composed: the native plant runs in a process of its own'),
    ({'integrator': 'dopri5'}, 'integrator: the native plant integrates with rk4 only'),
    ({'switch_at': ((1.0, 'fb'),)}, 'switch_at: the native plant runs one controller'),
], ids=['lockstep', 'noise', 'composed', 'dopri5', 'switch'])
def test_the_launcher_refuses_a_native_run_it_cannot_do_before_anything_starts(
        tmp_path, settings, says):
    config = RunConfig(bag=str(tmp_path / 'b'), plant='native', **{'clock': 'wall', **settings})
    with pytest.raises(ParameterError, match='^' + says):
        config.validated()


FAULTS = [('controller', signal.SIGKILL, 'no command from the controller for step', 5.0),
          ('recorder', signal.SIGSTOP, 'the recorder stopped answering: no heartbeat', 1.5)]


@pytest.mark.paired  # bounds in wall seconds
@pytest.mark.parametrize('role, sig, says, noticed_after', FAULTS,
                         ids=[f'{role}-{sig.name}' for role, sig, *_ in FAULTS])
def test_a_dead_or_hung_peer_ends_the_native_plants_run_and_it_says_why(
        bag_path, native_plant, role, sig, says, noticed_after):
    """docs/faults.md's bounds: the plant notices within step_timeout (5 s) or
    recorder_timeout (1.5 s), and the run ends within 3 s more."""
    config = RunConfig(bag=bag_path(), controller='c', t_end=200.0, clock='wall',
                       plant='native')
    result, after_signal, pids = run_and_kill(config, role, after_states=300, sig=sig)
    assert result.status == 'failed'
    assert says in result.reason, result.reason
    assert result.returncodes['plant'] == 1
    assert after_signal <= noticed_after + 3.0 + TEARDOWN_LIMIT_S + NATIVE_GRACE_S
    assert_gone(pids)
    if role == 'controller':
        record = read_run(config.bag)
        assert len(record.t) > 300 and record.counts['/vdp/state'] == len(record.t)


def test_a_native_run_where_vdp_native_is_not_built_is_refused_in_one_line(tmp_path,
                                                                          monkeypatch):
    """As on a machine without a C compiler, where scripts/setup skips vdp_native."""
    paths = os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
    monkeypatch.setenv('AMENT_PREFIX_PATH', os.pathsep.join(
        path for path in paths if not path.rstrip('/').endswith('vdp_native')))
    config = RunConfig(bag=str(tmp_path / 'b'), plant='native', clock='wall')
    with pytest.raises(ParameterError, match="^plant: native is not built here .*package "
                       "'vdp_native' not found.*scripts/setup builds it where a C compiler"):
        config.validated()
