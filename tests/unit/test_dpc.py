"""DPC: the policy in torch and numpy, the rollout against the loop computed directly,
training (deterministic per seed, lowering the loss), checkpoints and their errors."""

import math

import numpy as np
import pytest
import torch
from numpy.testing import assert_allclose

from vdp_controllers.laws import desired_trajectory
from vdp_dpc.checkpoint import CheckpointError, load, save
from vdp_dpc.inference import NumpyPolicy, force_scale
from vdp_dpc.policy import DpcPolicy
from vdp_dpc.training import DpcConfig, initial_states, rollout_loss, train
from vdp_plant.closed_loop import simulate
from vdp_plant.timebase import time_grid

SMALL = {'mu': 3.0, 'lam': 2.0, 'horizon': 10, 'batch': 32, 'width': 8, 'validate_every': 5,
         'learning_rate': 0.1}


def trained_a_little(**changes):
    return train(DpcConfig(**{**SMALL, 'iterations': 20, **changes}))


def random_policy(seed=0):
    torch.manual_seed(seed)
    policy = DpcPolicy(2.0, force_scale(3.0, 2.0), width=8)
    for layer in policy.layers:  # the last layer starts at zero: give it weights too
        torch.nn.init.normal_(layer.weight, std=0.5)
        torch.nn.init.normal_(layer.bias, std=0.5)
    return policy


def test_force_scale_is_the_largest_feedforward_force():
    assert force_scale(0.0, 5.0) == pytest.approx(1.0)  # mu = 0: x_d'' + x_d = 0
    # mu = 10, L = 5: |mu (1 - x_d^2) x_d'| peaks at x_d = 0 (50) and near |x_d| = 4.1
    t = np.linspace(0, 2 * np.pi, 200_001)
    xd, vd = 5 * np.sin(t), 5 * np.cos(t)
    assert force_scale(10.0, 5.0) == pytest.approx(1 + np.max(np.abs(10 * (1 - xd**2) * vd)),
                                                   rel=1e-5)


def test_numpy_inference_equals_the_torch_policy():
    policy, rng = random_policy(), np.random.default_rng(1)
    states = rng.normal(size=(50, 5)) * 3
    want = policy(*torch.tensor(states.T)).detach().numpy()
    got = [NumpyPolicy.of(policy)(*row) for row in states]
    assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_the_rollout_is_the_loop_the_plant_computes():
    """Training rolls the same sampled loop as the plant (RK4, force held): from the run's
    start, the rollout's loss equals the one of the loop computed directly."""
    policy, config = random_policy(), DpcConfig(**SMALL)
    law = NumpyPolicy.of(policy)
    direct = simulate(lambda t, x, v: law(x, v, *desired_trajectory(t, 2.0)),
                      time_grid(0.01, 0.1), 3.0)
    t, x, v = (np.array(a[1:]) for a in (direct.t, direct.x, direct.v))
    want = np.mean((x - 2 * np.sin(t)) ** 2 + (v - 2 * np.cos(t)) ** 2) / 4.0
    start = tuple(torch.tensor([value], dtype=torch.float64) for value in (0.0, 1.0, 0.0))
    assert_allclose(rollout_loss(policy, *start, config).item(), want, rtol=1e-12)


def test_initial_states_start_some_rollouts_at_the_runs_start():
    t0, x, v = initial_states(DpcConfig(**SMALL), 32, torch.Generator().manual_seed(0))
    assert (t0[:4] == 0).all() and (x[:4] == 1).all() and (v[:4] == 0).all()
    err = torch.hypot(x[4:] - 2 * torch.sin(t0[4:]), v[4:] - 2 * torch.cos(t0[4:]))
    assert 0 < err.max() < 0.5  # near the trajectory: the std is 5% of L


def test_training_lowers_the_validation_loss_and_keeps_the_best_policy():
    result = trained_a_little()
    history = result.metadata['history']
    assert [row[0] for row in history] == [0, 5, 10, 15, 20]
    assert result.metadata['validation_loss'] == min(row[2] for row in history)
    assert result.metadata['validation_loss'] < 0.5 * history[0][2]
    assert result.metadata['stop'] == 'iteration cap' and result.metadata['iterations'] == 20


def test_training_is_deterministic_for_a_seed():
    first, again, other = trained_a_little(), trained_a_little(), trained_a_little(seed=1)
    state = lambda r: list(r.policy.state_dict().values())  # noqa: E731
    assert all(torch.equal(a, b) for a, b in zip(state(first), state(again)))
    assert not all(torch.equal(a, b) for a, b in zip(state(first), state(other)))


def test_a_time_budget_ends_training():
    result = trained_a_little(iterations=100_000, max_time_s=0.5)
    assert result.metadata['stop'] == 'time budget'
    assert 0 < result.metadata['iterations'] < 100_000


def test_checkpoint_round_trip_and_clear_errors(tmp_path):
    result = trained_a_little()
    save(tmp_path / 'p.pt', result.policy, result.metadata)
    policy, meta = load(tmp_path / 'p.pt')
    assert meta['case'] == {'mu': 3.0, 'lam': 2.0, 'dt': 0.01, 'x0': 1.0, 'v0': 0.0}
    inputs = torch.tensor([[0.5, -1.0, 0.3, 1.2, -0.3]]).double().T
    assert torch.equal(policy(*inputs), result.policy(*inputs))
    with pytest.raises(CheckpointError, match='checkpoint: no file at'):
        load(tmp_path / 'missing.pt')
    (tmp_path / 'corrupt.pt').write_bytes(b'\x80\x04 not a checkpoint')
    with pytest.raises(CheckpointError, match='is not a readable DPC checkpoint'):
        load(tmp_path / 'corrupt.pt')
    torch.save({'format': 'vdp-pidoc/1'}, tmp_path / 'pidoc.pt')
    with pytest.raises(CheckpointError, match='is not a vdp-dpc/1 checkpoint'):
        load(tmp_path / 'pidoc.pt')


def test_dpc_info_and_bad_training_arguments(tmp_path, capsys):
    from vdp_bringup.cli import main
    result = trained_a_little()
    save(tmp_path / 'p.pt', result.policy, result.metadata)
    assert main(['dpc-info', str(tmp_path / 'p.pt')]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith(f"{tmp_path / 'p.pt'}: mu=3 L=2 dt=0.01: 20 iterations of 32 "
                           'rollouts x 10 steps')
    assert line.endswith('stop: iteration cap')
    assert main(['dpc-info']) == 0  # the shipped policies: one line each
    assert len(capsys.readouterr().out.splitlines()) == 11  # ten cases, one conditioned
    with pytest.raises(SystemExit) as refused:
        main(['train-dpc', '--mu', '1', '--lam', '5', '--horizon', '0'])
    assert refused.value.code == 2
    assert "argument --horizon: must be a whole number >= 1, got '0'" in capsys.readouterr().err


def test_shipped_policies_hold_the_trajectory_in_the_loop_computed_directly():
    """The benchmark case's shipped policy, 20 s of the loop computed directly."""
    from vdp_dpc.checkpoint import shipped_checkpoint
    policy, meta = load(shipped_checkpoint(1.0, 5.0))
    law = NumpyPolicy.of(policy)
    loop = simulate(lambda t, x, v: law(x, v, *desired_trajectory(t, 5.0)),
                    time_grid(0.01, 20.0), 1.0)
    t, x = np.array(loop.t), np.array(loop.x)
    last = t >= 10.0
    assert math.sqrt(np.mean((x[last] - 5 * np.sin(t[last])) ** 2)) / 5.0 < 0.05


def test_ctrl_c_during_training_keeps_the_best_policy_so_far(tmp_path):
    """SIGTERM (the command line's Ctrl-C) after the first validations: the checkpoint
    holds the policy with the lowest validation loss seen, and says it was interrupted.
    Small rollouts (32 of 10 steps): what is under test is the stop, not the policy."""
    import subprocess
    from pathlib import Path

    from helpers import bar_count, wait_for
    out = tmp_path / 'policy.pt'
    vdp = Path(__file__).resolve().parents[2] / 'scripts' / 'vdp'
    proc = subprocess.Popen([str(vdp), 'train-dpc', '--mu', '1', '--lam', '5', '--threads', '1',
                             '--batch', '32', '--horizon', '10', '--out', str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    count, stderr = bar_count(proc)
    config = DpcConfig(mu=1.0, lam=5.0, batch=32, horizon=10)
    wait_for(lambda: count() > 2 * config.validate_every, timeout=180, proc=proc)
    proc.terminate()
    proc.wait(timeout=60)
    assert proc.returncode == 0, stderr()
    assert proc.stdout.read().startswith('interrupted: ')
    policy, meta = load(out)
    assert meta['stop'] == 'interrupted' and meta['iterations'] > 2 * config.validate_every
    assert meta['iterations'] < config.iterations
    losses = [validation for _, _, validation, _ in meta['history']]
    assert len(losses) >= 3 and meta['validation_loss'] == min(losses)
    # The saved policy is that best one: its validation loss, computed again.
    validation = initial_states(config, config.batch,
                                torch.Generator().manual_seed(config.seed + 1_000_003))
    with torch.no_grad():
        again = rollout_loss(policy, *validation, config).item()
    assert again == pytest.approx(meta['validation_loss'], rel=1e-12)
