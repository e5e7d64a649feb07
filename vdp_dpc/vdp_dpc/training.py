"""Training of a DPC policy by differentiable predictive control.

The sampled closed loop is rolled forward in torch exactly as the plant steps it (the
plant's own rk4_step, the force held over each step) from a batch of initial states: most
near the desired trajectory at random phases, some at the run's start (x0, v0) at t = 0.
The loss is the mean squared tracking error of x and x' over the horizon, divided by L^2;
Adam lowers it by gradient descent through the rollout.  The policy kept is the one with
the lowest loss on a fixed validation batch, checked every `validate_every` iterations.
"""

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import torch

from vdp_plant.dynamics import rk4_step
from vdp_plant.validation import check

from .inference import force_scale
from .policy import DpcPolicy


@dataclass
class DpcConfig:
    mu: float
    lam: float
    dt: float = 0.01
    x0: float = 1.0
    v0: float = 0.0
    horizon: int = 50  # steps per rollout
    batch: int = 256  # rollouts per iteration
    iterations: int = 1000
    learning_rate: float = 3e-3  # Adam's, decayed to 1e-5 on a cosine
    depth: int = 2
    width: int = 64
    noise: float = 0.05  # std of the initial tracking error, as a fraction of L
    start_share: float = 0.125  # the share of rollouts from the run's start
    clip: float = 1.0  # gradient norm
    validate_every: int = 50
    seed: int = 0
    max_time_s: float = 0.0  # a wall-time budget; 0: none

    def __post_init__(self):
        for name in ('mu', 'lam', 'dt', 'x0', 'v0'):
            check(name, getattr(self, name))


def initial_states(config: DpcConfig, n: int, generator: torch.Generator):
    """(t0, x, v) of n rollouts: near x_d at random phases, the first ones at the start."""
    lam, dtype = config.lam, torch.float64
    t0 = torch.rand(n, generator=generator, dtype=dtype) * (2.0 * math.pi)
    x = lam * torch.sin(t0) + config.noise * lam * torch.randn(n, generator=generator,
                                                              dtype=dtype)
    v = lam * torch.cos(t0) + config.noise * lam * torch.randn(n, generator=generator,
                                                              dtype=dtype)
    starts = int(round(config.start_share * n))
    t0[:starts], x[:starts], v[:starts] = 0.0, config.x0, config.v0
    return t0, x, v


def held_in_bounds(x, v, lam):
    """(x, v) of a rollout held inside |x| <= 2L + 2, |x'| <= 10L + 10 (its gradient is
    then zero there): the sampled plant at mu = 10 diverges beyond |x| ~ 5.3, and one inf
    would make the whole batch's gradient nan.  `lam` is a float or one L per rollout."""
    x_bound, v_bound = 2.0 * lam + 2.0, 10.0 * lam + 10.0
    return torch.clamp(x, -x_bound, x_bound), torch.clamp(v, -v_bound, v_bound)


def rollout_loss(policy: DpcPolicy, t0, x, v, config: DpcConfig):
    """Mean over the batch and the horizon of ((x - x_d)^2 + (x' - x_d')^2) / L^2."""
    lam, mu, dt = config.lam, config.mu, config.dt
    total = 0.0
    for j in range(config.horizon):
        t = t0 + j * dt
        xd, vd = lam * torch.sin(t), lam * torch.cos(t)
        x, v = rk4_step(x, v, policy(x, v, xd, vd, -xd), mu, dt)
        x, v = held_in_bounds(x, v, lam)
        total = total + ((x - lam * torch.sin(t + dt)) ** 2
                         + (v - lam * torch.cos(t + dt)) ** 2).mean()
    return total / (config.horizon * lam * lam)


@dataclass
class TrainResult:
    policy: DpcPolicy
    metadata: dict = field(default_factory=dict)


def train(config: DpcConfig,
          progress: Callable[[int, float, float, float], None] | None = None) -> TrainResult:
    """Train a policy for `config`; `progress(iteration, loss, best validation loss,
    elapsed)` is called after every iteration.  Ctrl-C ends training early and keeps the
    best policy so far.  The same config (seed included) gives the same policy."""
    torch.manual_seed(config.seed)
    sampler = torch.Generator().manual_seed(config.seed)
    validation = initial_states(config, config.batch, torch.Generator().manual_seed(
        config.seed + 1_000_003))
    policy = DpcPolicy(config.lam, force_scale(config.mu, config.lam), config.depth,
                       config.width)
    run = optimise(policy, lambda: initial_states(config, config.batch, sampler),
                   validation, lambda p, batch: rollout_loss(p, *batch, config), config,
                   progress)
    return TrainResult(policy, {
        'case': {'mu': config.mu, 'lam': config.lam, 'dt': config.dt, 'x0': config.x0,
                 'v0': config.v0},
        'architecture': policy.architecture,
        'force_scale': policy.scale,
        'config': asdict(config),
        **run})


def optimise(policy, sample, validation, loss_of, config, progress) -> dict:
    """Adam on `loss_of(policy, batch)` over batches from `sample()`, its learning rate
    decayed on a cosine, the gradient's norm clipped; the policy keeps the weights with the
    lowest loss on the `validation` batch, checked every `validate_every` iterations.
    Returns the run's metadata: iterations, stop reason, losses, times, versions."""
    adam = torch.optim.Adam(policy.parameters(), lr=config.learning_rate)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(adam, config.iterations,
                                                          eta_min=1e-5)
    best = {'loss': math.inf, 'state': None, 'iteration': 0}
    history, started, cpu_started = [], time.perf_counter(), time.process_time()
    iteration, stop, loss = 0, 'iteration cap', math.nan

    def validate():
        with torch.no_grad():
            value = loss_of(policy, validation).item()
        history.append([iteration, loss, value, round(time.perf_counter() - started, 2)])
        if value < best['loss']:
            best.update(loss=value, iteration=iteration,
                        state={k: v.clone() for k, v in policy.state_dict().items()})

    try:
        validate()
        while iteration < config.iterations:
            adam.zero_grad()
            value = loss_of(policy, sample())
            value.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), config.clip)
            adam.step()
            schedule.step()
            iteration, loss = iteration + 1, value.item()
            if iteration % config.validate_every == 0 or iteration == config.iterations:
                validate()
            if progress:
                progress(iteration, loss, best['loss'], time.perf_counter() - started)
            if config.max_time_s and time.perf_counter() - started >= config.max_time_s:
                stop = 'time budget'
                break
    except KeyboardInterrupt:
        stop = 'interrupted'
    policy.load_state_dict(best['state'])
    return {
        'seed': config.seed,
        'iterations': iteration,
        'stop': stop,
        'best_iteration': best['iteration'],
        'validation_loss': best['loss'],
        'wall_s': time.perf_counter() - started,
        'cpu_s': time.process_time() - cpu_started,
        'history': history,  # [iteration, training loss, validation loss, wall s]
        'torch': torch.__version__,
        'threads': torch.get_num_threads(),
    }
