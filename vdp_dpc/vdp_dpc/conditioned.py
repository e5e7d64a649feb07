"""One DPC policy for every case: conditioned on the controller's model (mu, L), trained
over mu in [1, 10] and L in [1, 9] on loops that are not ideal.

The policy is residual on the model's own feed-forward: F = F_ff(x_d; mu) + s(mu, L)
(pi(state, x_d) - pi(x_d, x_d)), with s the case's force scale (inference.force_scale).  The
feed-forward term carries the forces from a few N to ~1,250 N that one network would
otherwise have to span; the network learns the feedback that holds the trajectory, from
the per-case features (divided by L) and the case itself (mu / 10, L / 10).  Its value on
the trajectory is subtracted, so that the residual vanishes there: trained on loops with
delays and wrong models, a network alone learns a bias that suits their average and
costs the ideal loop its accuracy (measured: 1.3-19% of L where the feed-forward alone
has 0.35%).

Every rollout of a batch draws its own loop: a case, a plant whose mu differs from the
model's by up to `model_error`, sensor noise up to `noise` on what the policy sees, a
delay of up to `max_delay` steps and, for a share of rollouts, a force limit between
1.5 and 3 times the case's peak feed-forward force (the actuator of vdp_plant.actuator,
in torch).  Cases where the sampled plant cannot hold the trajectory at all (mu (L^2 - 1)
beyond `stiffness`: RK4 at dt = 0.01 diverges there) are not drawn.
"""

import math
from dataclasses import asdict, dataclass

import torch

from vdp_controllers.laws import peak_feedforward_force
from vdp_plant.dynamics import rk4_step

from .inference import FORMAT_KIND, N_CONDITIONED, conditioned_force
from .policy import TanhMlp
from .training import TrainResult, held_in_bounds, optimise


class ConditionedPolicy(TanhMlp):
    """Untrained, it is the model's feed-forward alone."""

    def __init__(self, depth: int = 3, width: int = 64, dtype=torch.float64):
        super().__init__(N_CONDITIONED, depth, width, dtype)

    def forward(self, x, v, xd, vd, ad, mu, lam, scale):
        return conditioned_force(self.weights(), x, v, xd, vd, ad, mu, lam, scale, torch.tanh,
                                 lambda columns: torch.stack(columns, dim=-1))


@dataclass
class ConditionedConfig:
    dt: float = 0.01
    mu_range: tuple = (1.0, 10.0)
    lam_range: tuple = (1.0, 9.0)
    stiffness: float = 250.0  # mu (L^2 - 1) at most: the paper's mu = 10, L = 5 is 240
    line_share: float = 0.5  # rollouts on the paper's two lines (mu = 1; L = 5)
    model_error: float = 0.3  # the plant's mu / the model's, in [1 - e, 1 + e]
    noise: float = 0.05  # largest std of the sensor noise the policy sees
    max_delay: int = 2  # steps
    limit_share: float = 0.3  # rollouts with a force limit
    horizon: int = 60
    batch: int = 384
    iterations: int = 3000
    learning_rate: float = 3e-3
    depth: int = 3
    width: int = 64
    spread: float = 0.05  # std of the initial tracking error, as a fraction of L
    # Rollouts from (1, 0) at t = 0, the runs' start: their errors of order L would
    # outweigh the rest of the loss at a share of 1/8, as for one case (training.py).
    start_share: float = 0.03
    clip: float = 1.0
    validate_every: int = 50
    seed: int = 0
    max_time_s: float = 0.0


def draw_loops(config: ConditionedConfig, n: int, generator: torch.Generator) -> dict:
    """n rollouts' loops and initial states, as tensors."""
    def uniform(low, high, size=n):
        return low + (high - low) * torch.rand(size, generator=generator, dtype=torch.float64)
    mu, lam = torch.empty(0, dtype=torch.float64), torch.empty(0, dtype=torch.float64)
    while len(mu) < n:  # the region, with the stiff corner left out
        mus, lams = uniform(*config.mu_range, 4 * n), uniform(*config.lam_range, 4 * n)
        keep = mus * (lams * lams - 1.0) <= config.stiffness
        mu, lam = torch.cat([mu, mus[keep]]), torch.cat([lam, lams[keep]])
    mu, lam = mu[:n].clone(), lam[:n].clone()
    lines = int(round(config.line_share * n))  # half on mu = 1, half on L = 5
    mu[:lines // 2], lam[lines // 2:lines] = 1.0, 5.0
    lam[:lines // 2] = uniform(*config.lam_range, lines // 2)
    mu[lines // 2:lines] = uniform(*config.mu_range, lines - lines // 2)
    t0 = uniform(0.0, 2.0 * math.pi)
    spread = config.spread * lam
    x = lam * torch.sin(t0) + spread * torch.randn(n, generator=generator, dtype=torch.float64)
    v = lam * torch.cos(t0) + spread * torch.randn(n, generator=generator, dtype=torch.float64)
    starts = int(round(config.start_share * n))
    t0[:starts], x[:starts], v[:starts] = 0.0, 1.0, 0.0
    peak = torch.tensor([peak_feedforward_force(float(a), float(b)) for a, b in zip(mu, lam)],
                        dtype=torch.float64)
    limited = torch.rand(n, generator=generator, dtype=torch.float64) < config.limit_share
    return {'t0': t0, 'x': x, 'v': v, 'mu': mu, 'lam': lam, 'scale': 1.0 + peak,
            'plant_mu': mu * uniform(1.0 - config.model_error, 1.0 + config.model_error),
            'noise': uniform(0.0, config.noise),
            'delay': torch.randint(0, config.max_delay + 1, (n,), generator=generator),
            'limit': torch.where(limited, uniform(1.5, 3.0) * peak, torch.inf),
            'noise_draws': torch.randn((config.horizon, 2, n), generator=generator,
                                       dtype=torch.float64)}


def rollout_loss(policy: ConditionedPolicy, loops: dict, config: ConditionedConfig):
    """Mean over the batch and the horizon of ((x - x_d)^2 + (x' - x_d')^2) / L^2, each
    rollout on its own loop (the delay as a queue of the last forces, the limit a clamp)."""
    t0, x, v, lam, dt = loops['t0'], loops['x'], loops['v'], loops['lam'], config.dt
    queue = [torch.zeros_like(x) for _ in range(config.max_delay)]  # oldest first
    delay = loops['delay']
    total = 0.0
    for j in range(config.horizon):
        t = t0 + j * dt
        xd, vd = lam * torch.sin(t), lam * torch.cos(t)
        seen_x = x + loops['noise'] * loops['noise_draws'][j, 0]
        seen_v = v + loops['noise'] * loops['noise_draws'][j, 1]
        command = policy(seen_x, seen_v, xd, vd, -xd, loops['mu'], lam, loops['scale'])
        history = queue + [command]  # history[-1 - d]: the command of d steps ago
        acting = history[-1]
        for d in range(1, config.max_delay + 1):
            acting = torch.where(delay == d, history[-1 - d], acting)
        queue = history[1:]
        acting = torch.clamp(acting, -loops['limit'], loops['limit'])
        x, v = rk4_step(x, v, acting, loops['plant_mu'], dt)
        x, v = held_in_bounds(x, v, lam)
        total = total + (((x - lam * torch.sin(t + dt)) ** 2
                          + (v - lam * torch.cos(t + dt)) ** 2) / (lam * lam)).mean()
    return total / config.horizon


def train_conditioned(config: ConditionedConfig, progress=None) -> TrainResult:
    """Train the conditioned policy; deterministic per seed, as train()."""
    torch.manual_seed(config.seed)
    sampler = torch.Generator().manual_seed(config.seed)
    validation = draw_loops(config, config.batch,
                            torch.Generator().manual_seed(config.seed + 1_000_003))
    policy = ConditionedPolicy(config.depth, config.width)
    run = optimise(policy, lambda: draw_loops(config, config.batch, sampler), validation,
                   lambda p, loops: rollout_loss(p, loops, config), config, progress)
    return TrainResult(policy, {
        'kind': FORMAT_KIND,
        'case': {'dt': config.dt, 'mu_range': list(config.mu_range),
                 'lam_range': list(config.lam_range), 'stiffness': config.stiffness},
        'architecture': policy.architecture,
        'config': asdict(config),
        **run})
