"""The model-free baseline (vdp_rl, docs/rl.md): the exported policy is the SAC actor's
deterministic action, training is deterministic per seed and keeps its best validated
policy (also on Ctrl-C), the command line refuses bad input, and the shipped policy holds
what its note says."""

import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from numpy.testing import assert_allclose

from vdp_gym import ForcedVanDerPolEnv
from vdp_rl.checkpoint import load, save, shipped_checkpoint
from vdp_rl.inference import NumpyRlPolicy, features, force_scale, rollout
from vdp_rl.policy import RlPolicy
from vdp_rl.training import RlConfig, TrainingEnv, train, validation_error, validation_set

SHORT = RlConfig(steps=1200, learning_starts=400, validate_every=400, validation_episodes=2,
                 validation_steps=300, buffer=2000, batch=64, width=16)


def test_the_exported_policy_is_the_sac_actors_deterministic_action():
    from stable_baselines3 import SAC
    env = TrainingEnv(ForcedVanDerPolEnv(mu=4.0, lam=5.0, t_end=1.0))
    model = SAC('MlpPolicy', env, seed=3, policy_kwargs={'net_arch': [32, 32]})
    policy = RlPolicy.from_actor(model.actor)
    assert policy.architecture == [7, 32, 32, 1]
    numpy_policy = NumpyRlPolicy.of(policy, 4.0, 5.0)
    obs, _ = env.env.reset(seed=0)
    for _ in range(50):
        seen = features(obs)
        action, _ = model.predict(seen.astype(np.float32), deterministic=True)
        with torch.no_grad():
            inputs = torch.tensor(seen, dtype=torch.float32)[None]
            exported = policy(inputs)
            assert torch.equal(exported, model.actor(inputs, deterministic=True))  # the same
        # predict() maps [-1, 1] onto the action space once more: a rounding apart
        assert_allclose(exported[0].numpy(), action, rtol=0, atol=1e-7)
        # in float64 numpy: within float32's rounding of the same network
        assert_allclose(numpy_policy.action(obs), action[0], rtol=1e-5, atol=1e-6)
        obs, *_ = env.env.step([numpy_policy.force_of(obs)])
    assert numpy_policy.force_of(obs) == numpy_policy.action(obs) * force_scale(4.0, 5.0)


def test_training_is_deterministic_per_seed_and_keeps_the_best_validated_policy(tmp_path):
    first, again = train(SHORT), train(SHORT)
    other = train(replace(SHORT, seed=1))
    for name, value in first.policy.state_dict().items():
        assert torch.equal(value, again.policy.state_dict()[name]), name
    assert not torch.equal(first.policy.out.weight, other.policy.out.weight)
    meta = first.metadata
    assert [step for step, *_ in meta['history']] == [0, 400, 800, 1200]
    assert meta['env_steps'] == 1200 and meta['updates'] == 200 and meta['stop'] == 'step cap'
    errors = [error for _, error, _ in meta['history']]
    assert meta['validation_error'] == min(errors)
    # The policy kept is that best one: its validation error, computed again after a save.
    save(tmp_path / 'rl.pt', first.policy, meta)
    policy, saved = load(tmp_path / 'rl.pt')
    assert validation_error(policy, validation_set(SHORT), SHORT) == saved['validation_error']


def test_the_time_budget_ends_training_with_the_best_policy(tmp_path, monkeypatch):
    """...and training leaves no folder of SB3's logger in the temporary directory."""
    import tempfile
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp_path))
    result = train(replace(SHORT, steps=100_000, max_time_s=3.0))
    assert result.metadata['stop'] == 'time budget'
    assert result.metadata['env_steps'] < 100_000
    assert result.metadata['history'][-1][0] == result.metadata['env_steps']
    assert not list(tmp_path.glob('SB3-*'))


def test_ctrl_c_during_training_keeps_the_best_policy_so_far(tmp_path):
    """SIGTERM (the command line's Ctrl-C) after the first validations: the checkpoint
    holds the policy with the lowest validation error seen, and says it was interrupted."""
    from helpers import bar_count, wait_for
    out = tmp_path / 'rl.pt'
    vdp = Path(__file__).resolve().parents[2] / 'scripts' / 'vdp'
    steps = 10_000  # a progress line each tenth, 1,000 steps, as well as each 10 s
    proc = subprocess.Popen([str(vdp), 'train-rl', '--validate-every', '500', '--width', '16',
                             '--steps', str(steps), '--out', str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    count, stderr = bar_count(proc)
    wait_for(lambda: count() > 1500, timeout=180, proc=proc)
    proc.terminate()
    proc.wait(timeout=60)
    assert proc.returncode == 0, stderr()
    assert proc.stdout.read().startswith('interrupted: ')
    _, meta = load(out)
    assert meta['stop'] == 'interrupted' and 1500 < meta['env_steps'] < steps
    errors = [error for _, error, _ in meta['history']]
    assert len(errors) >= 4 and meta['validation_error'] == min(errors)


def test_train_rl_and_rl_info_from_the_command_line(capsys):
    from vdp_bringup.cli import main
    assert main(['rl-info']) == 0  # the shipped policy: one line
    out = capsys.readouterr().out
    assert out.count('\n') == 1 and 'rl_conditioned.pt: SAC, conditioned' in out
    with pytest.raises(SystemExit) as refused:
        main(['train-rl', '--train-freq', '0'])
    assert refused.value.code == 2
    assert "argument --train-freq: must be a whole number >= 1, got '0'" in \
        capsys.readouterr().err


def test_the_shipped_policy_holds_its_validation_figure_in_the_environment():
    """The shipped policy's validation error, computed again from its checkpoint, and the
    benchmark case (mu 1, L 5, 50 s) without diverging."""
    policy, meta = load(shipped_checkpoint())
    config = RlConfig(**{**meta['config'], 'randomization': SHORT.randomization})
    assert validation_error(policy, validation_set(config), config) == \
        pytest.approx(meta['validation_error'], rel=1e-9)
    run = rollout(NumpyRlPolicy.of(policy, 1.0, 5.0), ForcedVanDerPolEnv())
    assert not run['diverged'] and len(run['x']) == 5001


def test_the_reports_training_table_has_a_row_per_learned_feedback_checkpoint():
    from vdp_bringup.analysis.metrics import DIVERGED_METRICS
    from vdp_bringup.analysis.runs import AnalyzedRun
    from vdp_bringup.analysis.tables import training_table
    from vdp_bringup.study import Case
    from vdp_dpc.checkpoint import load as load_dpc
    from vdp_dpc.checkpoint import shipped_conditioned
    from vdp_pidoc.checkpoint import shipped_checkpoint as shipped_pidoc

    def analyzed(controller, checkpoint):
        return AnalyzedRun('run', controller, Case(1.0, 5.0), 'finished', DIVERGED_METRICS,
                           timing={'checkpoint': str(checkpoint)})
    runs = [analyzed('dpc', shipped_conditioned()), analyzed('rl', shipped_checkpoint()),
            analyzed('dpc', shipped_conditioned()), analyzed('pidoc', shipped_pidoc(1.0, 5.0)),
            analyzed('c', '')]
    header, lines = training_table(runs)
    rows = [dict(zip(header, line)) for line in lines]
    assert [(row['controller'], row['checkpoint']) for row in rows] == \
        [('DPC', 'dpc_conditioned.pt'), ('RL', 'rl_conditioned.pt')]  # once each
    dpc, rl = load_dpc(shipped_conditioned())[1], load(shipped_checkpoint())[1]
    config = dpc['config']
    assert rows[0]['samples'] == str(dpc['iterations'] * config['batch'] * config['horizon'])
    assert rows[0]['samples are'] == 'rollout steps through the model'
    assert rows[0]['error reached'] == f"{dpc['validation_loss']:.4g}"
    assert (rows[1]['samples'], rows[1]['samples are']) == (str(rl['env_steps']),
                                                            'environment steps')
    assert rows[1]['wall (s)'] == f"{rl['wall_s']:.0f}"
    assert rows[1]['error reached'] == f"{rl['validation_error']:.4g}"


def test_a_law_on_the_environments_observation_gives_the_environments_rollout():
    """docs/rl.md's own agent as a plugin law: the loop computed directly (and so its
    bag) is the environment's rollout of the same policy, bit for bit, perturbed."""
    from vdp_controllers.plugin import ControlLaw
    from vdp_gym import observation
    from vdp_plant.closed_loop import simulate
    from vdp_plant.perturbations import Perturbations
    from vdp_plant.timebase import time_grid

    policy = NumpyRlPolicy.of(load(shipped_checkpoint())[0], 6.0, 4.0)

    class MyAgentLaw(ControlLaw):
        def __init__(self, mu, lam):
            self.mu, self.lam, self.act = mu, lam, policy.force_of

        def force(self, t, x, v):
            return self.act(observation(t, x, v, self.mu, self.lam))
    settings = {'noise_std': 0.02, 'noise_seed': 5, 'delay_steps': 1}
    loop = simulate(MyAgentLaw(6.0, 4.0).force, time_grid(0.01, 5.0), 5.0,
                    perturbations=Perturbations.from_settings(settings))
    want = rollout(policy, ForcedVanDerPolEnv(mu=6.0, lam=4.0, plant_mu=5.0,
                                              perturbations=settings, t_end=5.0))
    assert loop.x == want['x'].tolist() and loop.v == want['v'].tolist()
