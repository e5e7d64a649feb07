"""The loop as a gymnasium environment (vdp_gym, docs/rl.md): gymnasium's own checker,
the direct loop's states bit for bit when fed its forces, deterministic episodes per
seed, and the reward and observation from their definitions."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from numpy.testing import assert_allclose

from vdp_controllers.laws import combined_force, desired_trajectory, peak_feedforward_force
from vdp_gym import ENV_ID, OBSERVATION, ForcedVanDerPolEnv, Randomization
from vdp_gym.env import DIVERGED_REWARD, FORCE_WEIGHT
from vdp_plant.closed_loop import simulate
from vdp_plant.dynamics import STATE_BOUND
from vdp_plant.errors import ParameterError
from vdp_plant.perturbations import Perturbations
from vdp_plant.timebase import time_grid

EVERY_PERTURBATION = {'noise_std': 0.05, 'noise_seed': 7, 'delay_steps': 2,
                      'force_limit': 60.0, 'quantization': 0.01, 'disturbance': 'sine',
                      'disturbance_amplitude': 3.0, 'disturbance_frequency': 2.0}


@pytest.mark.parametrize('randomize', [None, Randomization()], ids=['fixed', 'randomized'])
def test_gymnasiums_checker_passes_it(randomize):
    check_env(ForcedVanDerPolEnv(randomize=randomize, t_end=1.0), skip_render_check=True)


@pytest.mark.parametrize('settings', [{}, EVERY_PERTURBATION], ids=['ideal', 'perturbed'])
def test_fed_the_direct_loops_forces_it_gives_its_states_bit_for_bit(settings):
    mu, plant_mu, lam = 3.0, 2.1, 5.0  # the controller's model off the plant's
    grid = time_grid(0.01, 10.0)
    traj = simulate(lambda t, x, v: combined_force(t, x, v, lam, mu, -2.6818, -0.4142), grid,
                    plant_mu, perturbations=Perturbations.from_settings(settings))
    env = ForcedVanDerPolEnv(mu=mu, lam=lam, plant_mu=plant_mu, perturbations=settings,
                             t_end=10.0)
    _, info = env.reset(seed=0)
    xs, vs, applied, truncated = [info['x']], [info['v']], [], False
    for force in traj.force[:-1]:
        assert not truncated
        _, _, terminated, truncated, info = env.step(np.array([force]))
        assert not terminated
        xs.append(info['x'])
        vs.append(info['v'])
        applied.append(info['applied'])
    assert truncated and len(xs) == grid.n_steps + 1
    assert xs == traj.x and vs == traj.v and applied == traj.applied  # exact, not close


def test_the_observation_is_the_measured_error_the_desired_state_and_the_case():
    env = ForcedVanDerPolEnv(mu=2.0, lam=4.0, t_end=1.0)
    obs, _ = env.reset(seed=0)
    xd, vd, ad = desired_trajectory(0.0, 4.0)
    assert OBSERVATION == ('x_error', 'v_error', 'x_desired', 'v_desired', 'a_desired', 'mu',
                           'lam')
    assert obs.tolist() == [1.0 - xd, 0.0 - vd, xd, vd, ad, 2.0, 4.0]


def test_the_reward_is_the_squared_tracking_error_over_l_squared_and_a_force_penalty():
    env = ForcedVanDerPolEnv(mu=2.0, lam=4.0, t_end=1.0)
    env.reset(seed=0)
    obs, reward, *_, info = env.step(np.array([30.0]))
    x_error, v_error = obs[0], obs[1]  # no sensor perturbation: the true errors
    scale = 1.0 + peak_feedforward_force(2.0, 4.0)
    assert_allclose(reward, -(x_error ** 2 + v_error ** 2) / 16.0
                    - FORCE_WEIGHT * (30.0 / scale) ** 2, rtol=1e-12)
    assert info['t'] == 0.01


def test_a_seed_gives_the_same_episodes_and_another_seed_others():
    def episodes(seed, n=3):
        env = ForcedVanDerPolEnv(randomize=Randomization(), t_end=0.1)
        env.reset(seed=seed)
        drawn = []
        for _ in range(n):
            obs, _ = env.reset()
            trace = [env.step(np.array([5.0]))[0].tolist() for _ in range(10)]
            drawn.append((vars(env.episode), obs.tolist(), trace))
        return drawn
    assert episodes(4) == episodes(4)
    assert episodes(4) != episodes(5)


def test_the_randomized_episodes_cover_what_the_conditioned_dpc_trains_on():
    env = ForcedVanDerPolEnv(randomize=Randomization(), t_end=0.1)
    env.reset(seed=1)
    drawn = [env.draw() for _ in range(400)]
    mus, lams = np.array([e.mu for e in drawn]), np.array([e.lam for e in drawn])
    assert mus.min() >= 1.0 and mus.max() <= 10.0 and lams.min() >= 1.0 and lams.max() <= 9.0
    assert (mus * (lams ** 2 - 1.0) <= 250.0).all()
    ratio = np.array([e.plant_mu / e.mu for e in drawn])
    assert ratio.min() >= 0.7 and ratio.max() <= 1.3
    limited = [e for e in drawn if 'force_limit' in e.perturbations]
    assert 0.2 < len(limited) / len(drawn) < 0.4
    for e in limited:
        assert 1.5 <= e.perturbations['force_limit'] / peak_feedforward_force(e.mu, e.lam) <= 3
    assert {e.perturbations['delay_steps'] for e in drawn} == {0, 1, 2}


def test_a_reset_option_sets_the_case_and_a_perturbation():
    env = ForcedVanDerPolEnv(t_end=1.0)
    obs, info = env.reset(options={'mu': 7.0, 'lam': 2.0, 'perturbations': {'force_limit': 1}})
    assert (obs[5], obs[6], info['plant_mu']) == (7.0, 2.0, 7.0)
    *_, info = env.step(np.array([500.0]))
    assert info['applied'] == 1.0  # clipped by the actuator's limit


def test_gymnasium_makes_it_by_its_id_and_as_a_vector():
    env = gymnasium.make(f'vdp_gym:{ENV_ID}', t_end=1.0)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (len(OBSERVATION),)
    envs = gymnasium.make_vec(ENV_ID, num_envs=3, vectorization_mode='sync',
                              randomize=Randomization(), t_end=1.0)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, len(OBSERVATION)) and len({row[5] for row in obs}) == 3
    obs, reward, terminated, truncated, _ = envs.step(np.zeros((3, 1)))
    assert reward.shape == (3,) and not terminated.any() and not truncated.any()
    envs.close()


def test_an_episode_ends_truncated_at_t_end_or_terminated_when_it_diverges():
    env = ForcedVanDerPolEnv(t_end=0.5)
    env.reset(seed=0)
    ends = [env.step(np.array([0.0]))[3] for _ in range(50)]
    assert ends == [False] * 49 + [True]
    # A plant of negative mu pumps energy in where |x| > 1: from x0 = 3 it runs away.
    env = ForcedVanDerPolEnv(plant_mu=-1.0, x0=3.0, t_end=50.0)
    env.reset(seed=0)
    terminated = truncated = False
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(np.array([0.0]))
    assert terminated and not truncated and info['diverged'] and env.k < 5000
    assert reward == DIVERGED_REWARD and abs(info['x']) <= STATE_BOUND  # the last sound state


@pytest.mark.parametrize('arg, value, says', [
    ('mu', 'abc', 'mu'), ('lam', -1.0, 'lam'), ('dt', 0.03, 't_end'),
    ('perturbations', {'noise_std': -1.0}, 'noise_std'), ('max_force', 0.0, 'max_force')])
def test_bad_input_is_refused_naming_the_parameter(arg, value, says):
    with pytest.raises(ParameterError, match=says):
        ForcedVanDerPolEnv(**{arg: value})
