"""The direct backend (vdp_plant.direct): a run's nodes in one process, their messages
delivered without DDS, whose bags equal the DDS bags of the same runs message for message,
byte for byte, for every controller, perturbation, switch and ending."""

import signal
import subprocess
import time
from pathlib import Path

import pytest
from paper_hashes import HASHES, record_hash

from helpers import assert_same_bag, step_payloads
from vdp_bringup.analysis.records import read_run
from vdp_bringup.analysis.report import write_report
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.study import Case, paper_cases
from vdp_bringup.sweep import SweepSpec, sweep
from vdp_plant.bag import custom_data
from vdp_plant.errors import ParameterError

ROOT = Path(__file__).resolve().parents[2]
VDP = str(ROOT / 'scripts' / 'vdp')
# Every built-in perturbation at once (PIDOC's model is its checkpoint's: no model_mu).
EVERY_PERTURBATION = {'noise_std': 0.05, 'noise_seed': 3, 'disturbance': 'sine:0.8:1:2',
                      'delay_steps': 2, 'force_limit': 60.0, 'quantization': 0.001}
CONTROLLERS = ['ff', 'fb', 'c', 'mpc', 'ampc', 'dpc']


def run_both(bag_path, name, **fields):
    """The same run over DDS (composed: test_loop and test_persistent hold its bags to
    separate processes') and on the direct backend; their bags."""
    bags = {}
    for backend in ('dds', 'direct'):
        config = RunConfig(bag=bag_path(f'{name}_{backend}'), backend=backend,
                           composed=backend == 'dds', **fields)
        result = run(config)
        assert result.status in ('finished', 'diverged'), result.summary()
        bags[backend] = config.bag
    return bags['direct'], bags['dds']


def test_every_controller_and_perturbation_gives_the_dds_bag(tmp_path):
    """One sweep that varies the backend: both runs of each variant are kept, named by
    their backend, and hold the same messages."""
    spec = SweepSpec(cases=[Case(1.0, 5.0)], controllers=CONTROLLERS, t_end=2.0,
                     vary={'backend': ['dds', 'direct']},
                     variants=[{**EVERY_PERTURBATION, 'model_mu': 1.5}])
    rows = sweep(spec, tmp_path, jobs=2, progress=False)
    assert [row['status'] for row in rows] == ['finished'] * 24, rows
    names = {row['name'] for row in rows}
    for name in names:
        if '_backenddirect' in name:
            dds = name.replace('_backenddirect', '_backenddds')
            assert dds in names
            assert_same_bag(tmp_path / name, tmp_path / dds)
    assert {row['variant'].split(' ')[0] for row in rows} == {'backend=dds', 'backend=direct'}


def test_pidoc_under_every_perturbation_gives_the_dds_bag(bag_path):
    assert_same_bag(*run_both(bag_path, 'pidoc', controller='pidoc', t_end=1.0,
                              noise_std=0.05, noise_seed=3, disturbance=('sine', 0.8, 1.0, 2.0),
                              delay_steps=2, force_limit=60.0, quantization=0.001))


def test_switches_standby_and_divergence_give_the_dds_bags(bag_path):
    assert_same_bag(*run_both(bag_path, 'switch', controller='ff', t_end=1.5, noise_std=0.05,
                              switch_at=((0.5, 'c'), (1.0, 'mpc')), standby=('fb',)))
    direct, dds = run_both(bag_path, 'diverged', controller='ff', t_end=20.0, noise_std=0.2,
                           params={'plant': {'state_bound': 3.0}})
    assert read_run(direct).run_status.state == 'diverged'
    assert_same_bag(direct, dds)


def test_the_papers_sweep_on_the_direct_backend_hashes_as_before(tmp_path):
    """The paper's four controllers on its ends and its benchmark case (L 1 and 9 at mu 1,
    mu 10 at L 5, and mu 1 L 5), direct, give the hashes of the bags recorded over DDS
    before the registries (tests/paper_hashes.py).  (All 40 took 30 s here; the other
    cases' runs differ from these in their numbers only.)"""
    cases = [case for case in paper_cases() if case in (
        Case(1.0, 1.0), Case(1.0, 9.0), Case(10.0, 5.0), Case(1.0, 5.0))]
    rows = sweep(SweepSpec(cases=cases, backend='direct'), tmp_path / 'runs', jobs=2,
                 progress=False)
    assert [row['status'] for row in rows] == ['finished'] * 16
    for row in rows:
        assert record_hash(read_run(row['bag'])) == HASHES[row['name']], row['name']


def test_the_report_says_which_backend_each_run_used(tmp_path):
    spec = SweepSpec(cases=[Case(1.0, 5.0)], controllers=['ff'], t_end=1.0,
                     vary={'backend': ['dds', 'direct']})
    assert len(sweep(spec, tmp_path / 'runs', jobs=2, progress=False)) == 2
    count, problems, _ = write_report(tmp_path / 'runs', tmp_path / 'report')
    assert count == 2 and not problems
    assert 'Of them, 1 ran over DDS, 1 ran on the direct backend.' in \
        (tmp_path / 'report' / 'report.md').read_text()


@pytest.mark.parametrize('fields, says', [
    ({'clock': 'wall'}, 'backend: direct runs in lockstep'),
    ({'cpu_load': 1}, 'backend: direct runs in lockstep'),
    ({'controller': 'external', 'controller_cmd': 'true'},
     'backend: the external controller is a node of its own process'),
])
def test_what_needs_dds_is_refused_before_anything_starts(bag_path, fields, says):
    config = RunConfig(bag=bag_path(), backend='direct', **fields)
    with pytest.raises(ParameterError, match=says):
        config.validated()
    assert not Path(config.bag).exists()


def test_the_command_line_refuses_a_bad_backend_and_the_wall_clock(tmp_path):
    for args, says in ((['--backend', 'grpc'], "argument --backend: invalid choice: 'grpc'"),
                       (['--backend', 'direct', '--clock', 'wall'],
                        'error: backend: direct runs in lockstep')):
        done = subprocess.run([VDP, 'run', *args, '--bag', str(tmp_path / 'b')],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 2 and says in done.stderr, done.stderr
        assert len(done.stderr.strip().splitlines()[-1:]) == 1
        assert not (tmp_path / 'b').exists()


def test_sigterm_ends_a_direct_run_with_its_bag_closed(tmp_path):
    """A direct run stops at whatever step the signal finds it, exit 130, its bag closed
    and readable up to there."""
    bag = tmp_path / 'long'
    proc = subprocess.Popen([VDP, 'run', '--controller', 'c', '--t-end', '5000', '--backend',
                             'direct', '--bag', str(bag)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not any(bag.glob('*.mcap')):  # the recorder has made the bag: the run is on
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.05)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert stdout.startswith('interrupted: ')
    record = read_run(bag)
    assert 100 < len(record.t) < 500001 and custom_data(bag)['vdp.recorder']['complete'] is False


def counting_deliveries(monkeypatch):
    """A list that grows by one for each message the direct transport delivers."""
    from vdp_plant.direct import DirectTransport
    delivered, deliver = [], DirectTransport.deliver
    monkeypatch.setattr(DirectTransport, 'deliver',
                        lambda self, *args: (delivered.append(1), deliver(self, *args))[1])
    return delivered


def test_the_steps_after_the_handshake_are_computed_not_delivered(bag_path, monkeypatch):
    """A run of 5,001 steps delivers the handshake's messages and its end's, not its steps'
    (vdp_plant.computed_steps), with every perturbation, and with a switch to a
    controller side by side."""
    delivered = counting_deliveries(monkeypatch)
    for name, fields in (('ff', {}), ('perturbed', {**EVERY_PERTURBATION, 'model_mu': 1.5}),
                         ('switch', {'switch_at': ((20.0, 'c'),), 'standby': ('fb',)})):
        delivered.clear()
        result = run(RunConfig(bag=bag_path(name), backend='direct', controller='ff', **fields))
        assert result.status == 'finished' and result.steps == 5001, result.summary()
        assert len(delivered) < 100, name  # ~20,000 messages a run were delivered before


def test_a_run_handed_back_to_messages_gives_the_bag_of_messages(bag_path, monkeypatch):
    """Where the computed loop stops (a controller that no longer answers; a state that
    two controllers may answer, none being active), the transport goes on with messages:
    the run ends as it does when every step is delivered, with the same bag."""
    from vdp_controllers.ff_node import FeedforwardController
    from vdp_plant.computed_steps import ComputedSteps
    monkeypatch.setattr(FeedforwardController, 'accepts', lambda self, t: t < 0.5)
    cases = {'silent': {'params': {'plant': {'step_timeout': 0.5}}},
             'two answer': {'standby': ('c',), 'params': {'plant': {'active_controller': ''}}}}
    bags, results = {}, {}
    for how in ('computed', 'messages'):
        if how == 'messages':
            monkeypatch.setattr(ComputedSteps, 'applies', classmethod(lambda *_: False))
        for name, fields in cases.items():
            config = RunConfig(bag=bag_path(f'{name} {how}'), backend='direct', controller='ff',
                               t_end=1.0, **fields)
            results[name, how], bags[name, how] = run(config), config.bag
    for name in cases:
        computed, messages = results[name, 'computed'], results[name, 'messages']
        assert (computed.status, computed.reason) == (messages.status, messages.reason)
        assert step_payloads(bags[name, 'computed']) == step_payloads(bags[name, 'messages'])
        for key in ('vdp.status', 'vdp.recorder'):
            assert custom_data(bags[name, 'computed'])[key] == \
                custom_data(bags[name, 'messages'])[key]
    assert results['silent', 'computed'].reason.endswith(
        'no command from the controller for step 50 t=0.5 within 0.5 s; last step done: 49')
    assert results['two answer', 'computed'].status == 'finished'  # the first answer counts


def test_a_computed_stretch_longer_than_a_timeout_is_not_a_silent_plant(bag_path,
                                                                       monkeypatch):
    """Timers do not fire within the computed loop: the peers' plant_timeout (1 s here)
    counts from its end, as each step's state would have reset it.  The controller stops
    answering at t = 5 s, after over 1.5 s of computed steps (a step_delay of 3 ms); the
    plant resends the state every 0.2 s from then on (0.8 s within the peers' timeout,
    for a loaded machine).  The run ends by the plant's step_timeout, not by a peer that
    found the plant silent."""
    from vdp_controllers.ff_node import FeedforwardController
    monkeypatch.setattr(FeedforwardController, 'accepts', lambda self, t: t < 5.0)
    quick = {'plant_timeout': 1.0}
    result = run(RunConfig(bag=bag_path(), backend='direct', controller='ff', t_end=10.0,
                           params={'controller': {**quick, 'step_delay': 0.003},
                                   'recorder': quick,
                                   'plant': {'step_timeout': 2.0, 'resend_period': 0.2}}))
    assert result.status == 'failed' and result.reason.endswith(
        'no command from the controller for step 500 t=5 within 2 s; last step done: 499'), \
        result.summary()
    assert 'fell silent' not in result.logs['composed']
    assert read_run(result.bag).counts['/vdp/state'] == 501
