"""The forced van der Pol loop as a gymnasium environment (docs/rl.md).

One episode is one run: the plant's integrator on the run's time grid, the perturbation
chain the plant node builds from its parameters (`Perturbations.from_settings`), called
in the order `closed_loop.simulate` calls it, so that fed the same forces the episode's
states equal the direct loop's, and so a bag's, bit for bit.  The action is the force;
the policy sees the measured state's tracking errors, the desired state and the case
(mu, L) it is to track."""

from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from vdp_controllers.laws import desired_trajectory, peak_feedforward_force
from vdp_plant.dynamics import diverged, make_integrator
from vdp_plant.perturbations import Perturbations
from vdp_plant.timebase import time_grid
from vdp_plant.validation import finite_number

ENV_ID = 'vdp/ForcedVanDerPol-v0'
# The observation, in this order (float64).
OBSERVATION = ('x_error', 'v_error', 'x_desired', 'v_desired', 'a_desired', 'mu', 'lam')
# The reward a step: -(x_error^2 + v_error^2) / L^2 - FORCE_WEIGHT (F / (1 + peak))^2, of the
# true state reached and the force applied (peak: the case's peak feed-forward force).
FORCE_WEIGHT = 1e-3
DIVERGED_REWARD = -1e3


def observation(t: float, x: float, v: float, mu: float, lam: float) -> np.ndarray:
    """OBSERVATION of a measured state (x, x') at t: its errors, the desired state, the
    case.  A controller node builds what its policy saw in training with it."""
    xd, vd, ad = desired_trajectory(t, lam)
    return np.array([x - xd, v - vd, xd, vd, ad, mu, lam])


@dataclass(frozen=True)
class Randomization:
    """What each episode draws, as the conditioned DPC's training does (vdp_dpc
    ConditionedConfig): the case (mu, L) over the region less its stiff corner, the
    plant's mu off the model's, sensor noise, a delay and, in a share of episodes, a force
    limit of 1.5-3 times the case's peak feed-forward force."""

    mu_range: tuple[float, float] = (1.0, 10.0)
    lam_range: tuple[float, float] = (1.0, 9.0)
    stiffness: float = 250.0  # mu (L^2 - 1) at most
    model_error: float = 0.3  # the plant's mu / the case's, in [1 - e, 1 + e]
    noise: float = 0.05  # largest std of the sensor noise
    max_delay: int = 2  # steps
    limit_share: float = 0.3


@dataclass
class Episode:
    """One episode's loop, as drawn or given: the case, the plant's mu and the plant
    node's perturbation settings (noise_std, delay_steps, force_limit, ...)."""

    mu: float
    lam: float
    plant_mu: float
    perturbations: dict[str, Any] = field(default_factory=dict)


class ForcedVanDerPolEnv(gymnasium.Env):
    """x'' - mu (1 - x^2) x' + x = F tracking x_d = L sin t from (x0, v0) over `t_end`
    (the paper's 50 s: then truncated).  Options of reset() override the episode: `mu`,
    `lam`, `plant_mu` and `perturbations` ({plant parameter: value})."""

    metadata = {'render_modes': []}

    def __init__(self, mu: float = 1.0, lam: float = 5.0, plant_mu: float | None = None,
                 perturbations: dict | None = None, randomize: Randomization | None = None,
                 t_end: float = 50.0, dt: float = 0.01, x0: float = 1.0, v0: float = 0.0,
                 integrator: str = 'rk4', max_force: float = 3000.0):
        self.grid = time_grid(dt, t_end)
        self.default = Episode(finite_number('mu', mu, positive=True),
                               finite_number('lam', lam, positive=True),
                               finite_number('plant_mu', mu if plant_mu is None else plant_mu),
                               dict(perturbations or {}))
        Perturbations.from_settings(self.default.perturbations)  # refuses bad settings now
        self.randomize, self.integrator = randomize, integrator
        self.start = (finite_number('x0', x0), finite_number('v0', v0))
        max_force = finite_number('max_force', max_force, positive=True)
        # Constant over episodes, as gymnasium requires: a force limit narrows what is
        # applied (the actuator's clip), not the space.
        self.action_space = spaces.Box(-max_force, max_force, (1,), np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, (len(OBSERVATION),), np.float64)

    def draw(self) -> Episode:
        """An episode's loop from `randomize`, with this env's generator."""
        r, rng = self.randomize, self.np_random
        while True:
            mu, lam = rng.uniform(*r.mu_range), rng.uniform(*r.lam_range)
            if mu * (lam * lam - 1.0) <= r.stiffness:
                break
        settings = {'noise_std': float(rng.uniform(0.0, r.noise)),
                    'noise_seed': int(rng.integers(2**31)),
                    'delay_steps': int(rng.integers(r.max_delay + 1))}
        if rng.uniform() < r.limit_share:
            settings['force_limit'] = float(rng.uniform(1.5, 3.0) *
                                            peak_feedforward_force(mu, lam))
        plant_mu = mu * rng.uniform(1.0 - r.model_error, 1.0 + r.model_error)
        return Episode(float(mu), float(lam), float(plant_mu),
                       {**self.default.perturbations, **settings})

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        episode = self.draw() if self.randomize else self.default
        options = options or {}
        self.episode = Episode(
            float(options.get('mu', episode.mu)), float(options.get('lam', episode.lam)),
            float(options.get('plant_mu', options.get('mu', episode.plant_mu))),
            {**episode.perturbations, **options.get('perturbations', {})})
        self.chain = Perturbations.from_settings(self.episode.perturbations)
        self.step_state = make_integrator(self.integrator, self.episode.plant_mu).step
        self.force_scale = 1.0 + peak_feedforward_force(self.episode.mu, self.episode.lam)
        self.k, (self.x, self.v) = 0, self.start
        return self.observe(), self.info()

    def step(self, action):
        force = float(action[0])
        t, dt = self.grid.t(self.k), self.grid.dt
        applied = self.chain.actuate(t, dt, force)
        x, v = self.step_state(self.x, self.v, self.chain.load(t, dt, applied), dt)
        self.k += 1
        if diverged(x, v):
            return (np.zeros(len(OBSERVATION)), DIVERGED_REWARD, True, False,
                    {**self.info(), 'applied': applied, 'diverged': True})
        self.x, self.v = x, v
        xd, vd, _ = desired_trajectory(self.grid.t(self.k), self.episode.lam)
        lam = self.episode.lam
        reward = -((x - xd) ** 2 + (v - vd) ** 2) / (lam * lam) \
            - FORCE_WEIGHT * (applied / self.force_scale) ** 2
        truncated = self.k == self.grid.n_steps
        return self.observe(), reward, False, truncated, {**self.info(), 'applied': applied}

    def observe(self) -> np.ndarray:
        """What the policy sees of state k (`observation`), from its measured state."""
        t = self.grid.t(self.k)
        return observation(t, *self.chain.measure(t, self.x, self.v), self.episode.mu,
                           self.episode.lam)

    def info(self) -> dict:
        return {'t': self.grid.t(self.k), 'x': self.x, 'v': self.v,
                'plant_mu': self.episode.plant_mu}
