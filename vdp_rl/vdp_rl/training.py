"""Training of the RL policy: SAC (stable-baselines3) in the loop's gymnasium environment,
conditioned on (mu, L) over the region the conditioned DPC covers, each episode drawn as
its rollouts are (vdp_gym.Randomization: model error, sensor noise, delay, force limits).

The agent sees `features` of the environment's observation and acts in [-1, 1] (policy.py);
the environment's own reward is its reward.  Training episodes are `episode_steps` long
(truncated: the value of the state after them is bootstrapped).  Every `validate_every`
steps the actor's deterministic policy runs a fixed set of validation episodes (drawn
once, from `seed`), and the policy kept is the one with the lowest mean RMS error of x
over their second half, / L.  Ctrl-C ends training early and keeps the best policy so
far; the same config (seed included) gives the same policy.
"""

import copy
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import gymnasium
import numpy as np
import stable_baselines3
import torch
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger

from vdp_gym import ForcedVanDerPolEnv, Randomization
from vdp_gym.env import FORCE_WEIGHT
from vdp_plant.validation import check

from .inference import N_FEATURES, NumpyRlPolicy, features, force_scale, rollout
from .policy import RlPolicy

DIVERGED_ERROR = 1.0  # a validation episode that diverged counts as an error of L
LOST = 2.0  # a training episode's |x - x_d| or |x' - x_d'| / L beyond which it ends


@dataclass
class RlConfig:
    dt: float = 0.01
    steps: int = 400_000  # environment steps
    episode_steps: int = 2000  # 20 s a training episode
    learning_starts: int = 5000
    batch: int = 256
    buffer: int = 400_000
    learning_rate: float = 3e-4  # Adam's, decayed linearly to learning_rate_end
    learning_rate_end: float = 3e-5
    gamma: float = 0.98
    tau: float = 0.005
    entropy: float = 0.1  # the entropy coefficient's start (tuned on from there)
    target_entropy: float = -1.0  # what the coefficient is tuned to (SAC's -dim(action))
    train_freq: int = 4  # environment steps between updates
    gradient_steps: int = 1  # updates each time
    width: int = 64
    depth: int = 2
    validate_every: int = 20_000
    validation_episodes: int = 8
    validation_steps: int = 2000
    seed: int = 0
    max_time_s: float = 0.0  # a wall-time budget; 0: none
    threads: int = 1  # torch's: the networks are small (two would wait on each other)
    randomization: Randomization = field(default_factory=Randomization)

    def __post_init__(self):
        check('dt', self.dt)


class TrainingEnv(gymnasium.Wrapper):
    """The environment as the agent sees it: the policy's features (float32) and an action
    in [-1, 1], a force of the case's scale, and its reward for the tracking error (see
    tracking_reward).  An episode whose tracking error leaves LOST times L ends there, as
    if it stayed at that bound for good: beyond it the sampled plant at large mu diverges
    within steps, and the errors of those steps (10^4 and more squared) would swamp the
    critic's targets."""

    def __init__(self, env: ForcedVanDerPolEnv, gamma: float = 0.98):
        super().__init__(env)
        # As if the episode went on at the bound for good: lost is no better than that.
        self.lost_reward = -np.sqrt(2.0) * LOST / (1.0 - gamma)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (N_FEATURES,), np.float32)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        episode = self.env.unwrapped.episode
        self.scale = force_scale(episode.mu, episode.lam)
        return features(obs).astype(np.float32), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step([float(action[0]) * self.scale])
        if terminated:  # diverged: its observation is zeros, L among them
            return np.zeros(N_FEATURES, np.float32), reward, True, truncated, info
        seen = features(obs)
        if max(abs(obs[0]), abs(obs[1])) > LOST * obs[6]:
            return seen.astype(np.float32), self.lost_reward, True, truncated, info
        return seen.astype(np.float32), self.tracking_reward(reward, info), False, truncated, \
            info

    def tracking_reward(self, reward, info):
        """The environment's reward with its squared tracking error / L^2 made the error
        / L itself: near the trajectory, where 1% of L is 1e-4 squared, the critic would
        hardly tell a better force from a worse one."""
        penalty = FORCE_WEIGHT * (info['applied'] / self.env.unwrapped.force_scale) ** 2
        return -np.sqrt(max(-reward - penalty, 0.0)) - penalty


def validation_set(config: RlConfig) -> list:
    """The validation episodes (vdp_gym.Episode), drawn once from the seed."""
    env = ForcedVanDerPolEnv(randomize=config.randomization, dt=config.dt)
    episodes = []
    for i in range(config.validation_episodes):
        env.reset(seed=config.seed + 1_000_003 + i)
        episodes.append(env.episode)
    return episodes


def validation_error(policy: RlPolicy, episodes: list, config: RlConfig) -> float:
    """Mean over the episodes of the RMS error of x over each one's second half, / L."""
    errors = []
    for episode in episodes:
        env = ForcedVanDerPolEnv(t_end=config.validation_steps * config.dt, dt=config.dt)
        run = rollout(NumpyRlPolicy.of(policy, episode.mu, episode.lam), env,
                      {'mu': episode.mu, 'lam': episode.lam, 'plant_mu': episode.plant_mu,
                       'perturbations': episode.perturbations})
        if run['diverged']:
            errors.append(DIVERGED_ERROR)
            continue
        late = run['t'] >= run['t'][-1] / 2
        error = run['x'][late] - episode.lam * np.sin(run['t'][late])
        errors.append(min(float(np.sqrt(np.mean(error ** 2))) / episode.lam, DIVERGED_ERROR))
    return float(np.mean(errors))


@dataclass
class TrainResult:
    policy: RlPolicy
    metadata: dict = field(default_factory=dict)


class _Validation(BaseCallback):
    """Progress, validation and the best policy so far, the time budget."""

    def __init__(self, config, episodes, progress, started):
        super().__init__()
        self.config, self.episodes, self.progress, self.started = \
            config, episodes, progress, started
        self.best = {'error': np.inf, 'state': None, 'step': 0}
        self.history = []  # [environment steps, validation error, wall s]
        self.stop = 'step cap'

    def validate(self):
        policy = RlPolicy.from_actor(self.model.actor)
        error = validation_error(policy, self.episodes, self.config)
        self.history.append([self.num_timesteps, error,
                             round(time.perf_counter() - self.started, 2)])
        if error < self.best['error']:
            self.best.update(error=error, step=self.num_timesteps,
                             state=copy.deepcopy(policy.state_dict()))

    def _on_step(self) -> bool:
        steps = self.num_timesteps
        if steps % self.config.validate_every == 0 or steps == self.config.steps:
            self.validate()
        if self.progress:
            self.progress(steps, self.best['error'], time.perf_counter() - self.started)
        if self.config.max_time_s and \
                time.perf_counter() - self.started >= self.config.max_time_s:
            self.stop = 'time budget'
            return False
        return True


def train(config: RlConfig,
          progress: Callable[[int, float, float], None] | None = None) -> TrainResult:
    """Train a policy for `config`; `progress(environment steps, best validation error,
    elapsed)` is called after every step."""
    torch.set_num_threads(config.threads)
    env = gymnasium.wrappers.TimeLimit(
        TrainingEnv(ForcedVanDerPolEnv(randomize=config.randomization, dt=config.dt),
                    config.gamma),
        config.episode_steps)
    start, end = config.learning_rate, config.learning_rate_end
    model = SAC('MlpPolicy', env, learning_rate=lambda left: end + (start - end) * left,
                buffer_size=config.buffer,
                learning_starts=config.learning_starts, batch_size=config.batch,
                tau=config.tau, gamma=config.gamma, ent_coef=f'auto_{config.entropy:g}',
                target_entropy=config.target_entropy,
                train_freq=config.train_freq,
                gradient_steps=config.gradient_steps, seed=config.seed, device='cpu',
                policy_kwargs={'net_arch': [config.width] * config.depth}, verbose=0)
    # A logger with no output: SB3's own, at verbose=0, makes an empty SB3-<date> folder
    # in the temporary directory at every learn().
    model.set_logger(Logger(folder=None, output_formats=[]))
    started, cpu_started = time.perf_counter(), time.process_time()
    callback = _Validation(config, validation_set(config), progress, started)
    try:
        callback.init_callback(model)
        callback.validate()  # the untrained policy: the first point of the curve
        model.learn(config.steps, callback=callback)
    except KeyboardInterrupt:
        callback.stop = 'interrupted'
    if callback.history[-1][0] != model.num_timesteps:
        callback.validate()
    policy = RlPolicy(config.depth, config.width)
    policy.load_state_dict(callback.best['state'])
    randomization = config.randomization
    return TrainResult(policy, {
        'case': {'dt': config.dt, 'mu_range': list(randomization.mu_range),
                 'lam_range': list(randomization.lam_range),
                 'stiffness': randomization.stiffness},
        'architecture': policy.architecture,
        'config': asdict(config),
        'seed': config.seed,
        'env_steps': int(model.num_timesteps),
        'updates': int(model._n_updates),
        'stop': callback.stop,
        'best_step': callback.best['step'],
        'validation_error': callback.best['error'],
        'wall_s': time.perf_counter() - started,
        'cpu_s': time.process_time() - cpu_started,
        'history': callback.history,
        'torch': torch.__version__,
        'stable_baselines3': stable_baselines3.__version__,
        'threads': torch.get_num_threads(),
    })
