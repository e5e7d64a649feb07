"""The conditioned DPC policy: residual on the model's feed-forward, the same in torch and
numpy, its rollout the loop computed directly (delay, limit and a wrong model included),
its draws of loops, and its training (deterministic per seed, lowering the loss)."""

import numpy as np
import pytest
import torch
from numpy.testing import assert_allclose

from vdp_controllers.laws import desired_trajectory, feedforward_force, peak_feedforward_force
from vdp_dpc.checkpoint import is_conditioned, load, save
from vdp_dpc.conditioned import (
    ConditionedConfig,
    ConditionedPolicy,
    draw_loops,
    rollout_loss,
    train_conditioned,
)
from vdp_dpc.inference import NumpyConditionedPolicy
from vdp_plant.actuator import Actuator
from vdp_plant.closed_loop import simulate
from vdp_plant.timebase import time_grid

SMALL = {'horizon': 10, 'batch': 32, 'width': 8, 'depth': 2, 'validate_every': 5,
         'learning_rate': 0.05, 'iterations': 20}


def random_policy(seed=0):
    torch.manual_seed(seed)
    policy = ConditionedPolicy(depth=2, width=8)
    for layer in policy.layers:
        torch.nn.init.normal_(layer.weight, std=0.5)
        torch.nn.init.normal_(layer.bias, std=0.5)
    return policy


def test_the_untrained_policy_is_the_models_feedforward():
    law = NumpyConditionedPolicy.of(ConditionedPolicy(), mu=3.0, lam=5.0)
    for t in (0.0, 1.3, 4.0):
        assert law(0.3, -1.0, *desired_trajectory(t, 5.0)) == pytest.approx(
            feedforward_force(t, 5.0, 3.0), rel=1e-12, abs=1e-12)


def test_numpy_inference_equals_the_torch_policy():
    policy, rng = random_policy(), np.random.default_rng(1)
    rows = rng.normal(size=(40, 5)) * 3
    mu, lam = 4.0, 6.0
    scale = torch.full((40,), 1.0 + peak_feedforward_force(mu, lam), dtype=torch.float64)
    want = policy(*torch.tensor(rows.T), torch.full((40,), mu, dtype=torch.float64),
                  torch.full((40,), lam, dtype=torch.float64), scale).detach().numpy()
    law = NumpyConditionedPolicy.of(policy, mu, lam)
    assert_allclose([law(*row) for row in rows], want, rtol=1e-12, atol=1e-9)


def one_loop(config, **loop):
    """A batch of one rollout with the loop given (t0, x, v, mu, lam, plant_mu, ...)."""
    n = torch.tensor
    loops = {key: n([float(value)], dtype=torch.float64) for key, value in loop.items()}
    loops['delay'] = torch.tensor([int(loop['delay'])])
    loops['scale'] = 1.0 + torch.tensor([peak_feedforward_force(loop['mu'], loop['lam'])],
                                        dtype=torch.float64)
    loops['noise_draws'] = torch.zeros((config.horizon, 2, 1), dtype=torch.float64)
    return loops


@pytest.mark.parametrize('delay, limit, plant_mu', [(0, np.inf, 3.0), (2, 40.0, 3.9),
                                                    (1, 25.0, 2.1)])
def test_the_rollout_is_the_loop_the_plant_computes(delay, limit, plant_mu):
    """The rollout from the run's start, with its delay, limit and plant mu, has the loss
    of the loop computed directly with vdp_plant's actuator."""
    policy, config = random_policy(), ConditionedConfig(**SMALL)
    law = NumpyConditionedPolicy.of(policy, 3.0, 2.0)
    actuator = Actuator(delay, 0.0 if np.isinf(limit) else limit)
    direct = simulate(lambda t, x, v: law(x, v, *desired_trajectory(t, 2.0)),
                      time_grid(0.01, 0.1), plant_mu, actuator=actuator)
    t, x, v = (np.array(a[1:]) for a in (direct.t, direct.x, direct.v))
    want = np.mean((x - 2 * np.sin(t)) ** 2 + (v - 2 * np.cos(t)) ** 2) / 4.0
    loops = one_loop(config, t0=0.0, x=1.0, v=0.0, mu=3.0, lam=2.0, plant_mu=plant_mu,
                     noise=0.0, delay=delay, limit=limit)
    assert_allclose(rollout_loss(policy, loops, config).item(), want, rtol=1e-10)


def test_the_loops_drawn_cover_the_region_and_leave_out_the_stiff_corner():
    config = ConditionedConfig()
    loops = draw_loops(config, 2000, torch.Generator().manual_seed(0))
    mu, lam = loops['mu'].numpy(), loops['lam'].numpy()
    assert mu.min() >= 1.0 and mu.max() <= 10.0 and lam.min() >= 1.0 and lam.max() <= 9.0
    assert (mu * (lam ** 2 - 1.0) <= config.stiffness).all()
    assert np.mean(mu == 1.0) == pytest.approx(0.25, abs=0.01)  # the paper's two lines
    assert np.mean(lam == 5.0) == pytest.approx(0.25, abs=0.01)
    ratio = (loops['plant_mu'] / loops['mu']).numpy()
    assert 0.7 <= ratio.min() and ratio.max() <= 1.3
    assert set(loops['delay'].tolist()) == {0, 1, 2}
    limited = np.isfinite(loops['limit'].numpy())
    assert np.mean(limited) == pytest.approx(0.3, abs=0.04)
    peak = np.array([peak_feedforward_force(m, lam_) for m, lam_ in zip(mu[limited], lam[limited])])
    assert (loops['limit'].numpy()[limited] >= 1.5 * peak - 1e-9).all()


def test_training_lowers_the_validation_loss_and_is_deterministic_per_seed():
    first, again = (train_conditioned(ConditionedConfig(**SMALL)) for _ in range(2))
    other = train_conditioned(ConditionedConfig(**SMALL, seed=1))
    history = first.metadata['history']
    assert first.metadata['validation_loss'] == min(row[2] for row in history)
    assert first.metadata['validation_loss'] < 0.9 * history[0][2]
    state = lambda r: list(r.policy.state_dict().values())  # noqa: E731
    assert all(torch.equal(a, b) for a, b in zip(state(first), state(again)))
    assert not all(torch.equal(a, b) for a, b in zip(state(first), state(other)))


def test_a_conditioned_checkpoint_round_trips(tmp_path):
    result = train_conditioned(ConditionedConfig(**{**SMALL, 'iterations': 2}))
    save(tmp_path / 'c.pt', result.policy, result.metadata)
    policy, meta = load(tmp_path / 'c.pt')
    assert is_conditioned(meta) and meta['architecture'] == [9, 8, 8, 1]
    a, b = (NumpyConditionedPolicy.of(p, 4.0, 6.0) for p in (policy, result.policy))
    assert a(1.0, 2.0, 0.5, 6.0, -0.5) == b(1.0, 2.0, 0.5, 6.0, -0.5)


def test_train_dpc_conditioned_writes_a_policy_dpc_info_describes(tmp_path, capsys):
    from vdp_bringup.cli import main
    out = tmp_path / 'c.pt'
    assert main(['train-dpc', '--conditioned', '--iterations', '2', '--batch', '8',
                 '--horizon', '5', '--quiet', '--out', str(out)]) == 0
    assert main(['dpc-info', str(out)]) == 0
    assert 'conditioned, mu in [1.0, 10.0] x L in [1.0, 9.0] dt=0.01: 2 iterations of 8 ' \
        'rollouts x 5 steps' in capsys.readouterr().out


@pytest.mark.parametrize('args', [['--conditioned', '--mu', '1'], ['--lam', '5'], []])
def test_train_dpc_takes_a_case_or_conditioned_alone(args, capsys):
    from vdp_bringup.cli import main
    assert main(['train-dpc', *args]) == 2
    assert capsys.readouterr().err.strip() == \
        'vdp train-dpc: error: mu: give --mu and --lam for a case, or --conditioned alone'
