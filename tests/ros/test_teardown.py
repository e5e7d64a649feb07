"""No run ends in a kill: a node whose teardown hangs once its work is done exits by itself
with its code and a WARN line; a peer the launcher has to stop after the bag is whole
leaves the verdict to the bag, with a warning and its stacks kept; a persistent graph whose
teardown hangs is replaced without losing or repeating a run."""

import shutil
from pathlib import Path

import pytest

from helpers import step_payloads
from vdp_bringup.launcher import RunConfig, processes, run
from vdp_bringup.study import Case
from vdp_bringup.sweep import SweepSpec, read_index, sweep
from vdp_plant.bag import custom_data
from vdp_plant.protocol import HANG_TEARDOWN_VARIABLE
from vdp_plant.teardown import NATIVE_GRACE_S, TEARDOWN_LIMIT_S

BOUND_S = 20.0  # generous: the bound is TEARDOWN_LIMIT_S after the run's end
pytestmark = pytest.mark.waits  # hung teardowns waited out: a sixth of it is CPU


HANGS = [('recorder', ''), ('controller', ''), ('plant', ''), ('recorder', 'gil'),
         ('controller', 'gil')]


@pytest.mark.parametrize('role, how', HANGS, ids=[f'{r}{"-gil" if h else ""}' for r, h in HANGS])
def test_a_node_whose_teardown_hangs_exits_by_itself_with_its_code(role, how, bag_path,
                                                                   monkeypatch):
    """A hang that leaves the GIL free is cut short by a watchdog thread, which says where;
    one that holds it (as rcl's participant destruction does) by native timers."""
    monkeypatch.setenv(HANG_TEARDOWN_VARIABLE, f'{role}:{how}')
    result = run(RunConfig(bag=bag_path(), controller='c', t_end=0.5))
    assert result.ok and result.returncodes == {'recorder': 0, 'controller': 0, 'plant': 0}, \
        result.summary()
    assert not result.warnings and result.stacks is None  # nobody had to stop it
    assert TEARDOWN_LIMIT_S < result.wall_s < BOUND_S
    log = result.logs[role]
    warning = [line for line in log.splitlines() if '[WARN]' in line]
    assert len(warning) == 1, log
    if how == 'gil':
        assert f'[{role if role != "controller" else "c_controller"}]: teardown cut short ' \
            f'after {TEARDOWN_LIMIT_S + NATIVE_GRACE_S:g} s in native code holding the GIL' \
            in warning[0], warning
    else:
        assert f'teardown cut short after {TEARDOWN_LIMIT_S:g} s, hung at ' \
            'vdp_plant/protocol.py' in warning[0] and 'in destroy_node' in warning[0], warning
    assert warning[0].endswith('exiting with code 0')
    # Every thread's stack follows, the hung one in destroy_node.
    assert 'most recent call first' in log and 'in destroy_node' in log
    assert custom_data(result.bag)['vdp.recorder']['complete'] is True


def test_a_peer_stopped_after_the_bag_is_whole_keeps_the_verdict_with_its_stacks(
        bag_path, monkeypatch):
    """The launcher's grace runs out before the node's own bound: it asks for the stacks,
    kills the controller, and the bag, whole, gives the verdict."""
    monkeypatch.setenv(HANG_TEARDOWN_VARIABLE, 'controller')
    monkeypatch.setattr(processes, 'PEER_EXIT_GRACE_S', 0.5)
    result = run(RunConfig(bag=bag_path(), controller='c', t_end=0.5))
    assert result.status == 'finished' and result.reason == '', result.summary()
    assert result.returncodes['controller'] in (-2, -9)  # SIGINT, or SIGKILL after it
    assert result.warnings == ['controller did not exit after its bag was whole and was stopped']
    stacks = Path(result.stacks)
    assert stacks == Path(f'{result.bag}.logs') and f'stacks in {stacks}' in result.summary()
    # The Python stacks, asked for with a signal before the kill, in the process's own log.
    log = (stacks / 'controller.log').read_text()
    assert 'most recent call first' in log and 'in destroy_node' in log
    if shutil.which('py-spy'):
        native = (stacks / 'controller.native.txt').read_text()
        assert 'destroy_node' in native, native
    assert {'plant.log', 'recorder.log'} <= {p.name for p in stacks.iterdir()}


@pytest.mark.parametrize('how', ['', 'gil'])
def test_a_graph_whose_teardown_hangs_is_replaced_and_no_run_is_lost_or_repeated(
        how, tmp_path, monkeypatch):
    monkeypatch.setenv(HANG_TEARDOWN_VARIABLE, f'recorder:{how}')
    spec = SweepSpec(cases=[Case(1.0, 5.0), Case(1.0, 3.0)], controllers=['c'], t_end=0.5)
    rows = sweep(spec, tmp_path / 'runs', jobs=1, progress=False)
    assert [row['status'] for row in rows] == ['finished', 'finished'], rows
    index = read_index(tmp_path / 'runs')
    for row in rows:
        assert index[row['name']]['warnings'].startswith(
            'the graph was replaced: teardown cut short '), index[row['name']]
        assert custom_data(row['bag'])['vdp.recorder']['counts']['/vdp/state'] == 51
    monkeypatch.delenv(HANG_TEARDOWN_VARIABLE)
    fresh = RunConfig(bag=str(tmp_path / 'fresh'), controller='c', lam=5.0, t_end=0.5,
                      composed=True)
    assert run(fresh).ok
    assert step_payloads(fresh.bag) == step_payloads(rows[0]['bag'])
