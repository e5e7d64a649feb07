"""Training of the PIDOC network: the paper's loss (eqs. 4, 5, 7) minimised by L-BFGS.

MSE_NN = mean (x_train - x_pred / L)^2 with x_train the unforced van der Pol
response from (1, 0); MSE_I = (x_pred(0) - x_d(0))^2; MSE_D = mean ((x_d'' -
x_pred'') + (x_d - x_pred))^2, derivatives by autograd.  Options reproduce the
reference code's variants: sums instead of means, and x_pred(0) - 1 (the
plant's start) as the initial-condition term.
"""

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from vdp_plant.dynamics import vdp_acceleration
from vdp_plant.timebase import time_grid
from vdp_plant.validation import one_of

from .network import PidocNet, with_derivatives

REDUCTIONS = ('mean', 'sum')
PRECISIONS = ('float64', 'float32')
IC_TARGETS = ('desired', 'plant')
MACHINE_EPSILON = float(np.finfo(float).eps)


@dataclass
class TrainConfig:
    mu: float
    lam: float
    t_end: float = 50.0
    dt: float = 0.01
    x0: float = 1.0
    v0: float = 0.0
    depth: int = 6
    width: int = 30
    reduction: str = 'mean'  # 'sum' as in the reference code
    ic_target: str = 'desired'  # x_d(0) as in the paper, or 'plant': x(0) = x0
    weights: tuple = (1.0, 1.0, 1.0)  # of MSE_NN, MSE_I, MSE_D
    max_iter: int = 200_000  # the paper's cap; the tolerances end training
    ftol: float = MACHINE_EPSILON  # L-BFGS-B's ftol as in the paper (absolute below 1)
    gtol: float = 1e-5  # L-BFGS-B's default pgtol
    history: int = 50  # maxcor
    # The plateau test: training has converged when the best loss fell by less than
    # plateau_rtol (relative) over the last plateau_window iterations; 0 turns it off.
    # In float64 the paper's ftol = eps is met only when a step changes nothing at all.
    plateau_window: int = 0
    plateau_rtol: float = 1e-3
    max_time_s: float = 0.0  # a wall-time budget; 0: none
    adam_steps: int = 0  # optional warm start
    adam_lr: float = 1e-3
    seed: int = 0
    compile: bool = False  # torch.compile the loss (needs a C++ compiler; ~2.6x faster)
    precision: str = 'float64'  # or 'float32', the reference code's (TensorFlow 1's default)

    def __post_init__(self):
        one_of('reduction', self.reduction, REDUCTIONS)
        one_of('ic_target', self.ic_target, IC_TARGETS)
        one_of('precision', self.precision, PRECISIONS)


def unforced_response(mu, t, x0=1.0, v0=0.0):
    """x of the unforced van der Pol oscillator at times t (odeint's LSODA, as the paper)."""
    from scipy.integrate import solve_ivp
    sol = solve_ivp(lambda _, y: (y[1], vdp_acceleration(y[0], y[1], 0.0, mu)),
                    (float(t[0]), float(t[-1])), (x0, v0), method='LSODA', t_eval=t,
                    rtol=1e-6, atol=1e-10)
    if not sol.success:
        raise ArithmeticError(f'training data: the unforced response failed: {sol.message}')
    return sol.y[0]


def loss_terms(net, t, x_train, lam, reduction='mean', ic_target='desired', x0=1.0):
    """{'mse_nn', 'mse_i', 'mse_d'} as 0-d tensors; t and x_train are [n, 1], t[0] = 0."""
    reduce = torch.mean if reduction == 'mean' else torch.sum
    x, _, a = with_derivatives(net, t)
    xd = lam * torch.sin(t)
    ad = -xd
    ic = xd[0, 0] if ic_target == 'desired' else torch.as_tensor(x0, dtype=t.dtype)
    return {'mse_nn': reduce((x_train - x / lam) ** 2),
            'mse_i': (x[0, 0] - ic) ** 2,
            'mse_d': reduce(((ad - a) + (xd - x)) ** 2)}


@dataclass
class TrainResult:
    net: PidocNet
    metadata: dict = field(default_factory=dict)


def training_tensors(config):
    t = np.array(time_grid(config.dt, config.t_end).times())
    x_train = unforced_response(config.mu, t, config.x0, config.v0)
    dtype = getattr(torch, config.precision)
    as_column = lambda a: torch.tensor(a, dtype=dtype).reshape(-1, 1)  # noqa: E731
    return as_column(t), as_column(x_train)


CHUNK = 100  # L-BFGS iterations per step() call; its history carries over between calls
LOSS_TERMS = ('mse_nn', 'mse_i', 'mse_d')
OPTIMIZER_FIELDS = ('max_iter', 'ftol', 'gtol', 'history', 'plateau_window', 'plateau_rtol',
                    'adam_steps', 'adam_lr')


def train(config: TrainConfig, progress: Callable[[int, dict, float], None] | None = None,
          init: tuple[PidocNet, dict] | None = None) -> 'TrainResult':
    """Train a network for `config`; `progress(iteration, terms, elapsed)` is called after
    every loss evaluation.  Ctrl-C ends training early and keeps the best network so far.
    `init` = (network, metadata) of a checkpoint continues its training: iterations and
    times then count from the start of the first training."""
    torch.manual_seed(config.seed)
    t, x_train = training_tensors(config)
    net = PidocNet(config.depth, config.width, (0.0, config.t_end),
                   dtype=getattr(torch, config.precision))
    if init is not None:
        net.load_state_dict(init[0].state_dict())
    sitting = Sitting(config, net, t, x_train, init[1] if init is not None else {}, progress)
    stop = sitting.run()
    net.load_state_dict(sitting.best['state'])
    return TrainResult(net, sitting.metadata(stop, int(t.shape[0]), continued=init is not None))


class Sitting:
    """One training sitting: the loss, the best network so far, L-BFGS in chunks."""

    def __init__(self, config, net, t, x_train, earlier, progress):
        self.config, self.net, self.t, self.x_train = config, net, t, x_train
        self.earlier, self.progress = earlier, progress
        self.iterations_before = earlier.get('iterations', 0)
        self.history = list(earlier.get('history', []))
        self.best = {'loss': math.inf, 'state': None, 'terms': None}
        self.evaluations = 0
        self.loss_of = torch.compile(self.weighted_loss) if config.compile else self.weighted_loss
        self.lbfgs = torch.optim.LBFGS(
            net.parameters(), lr=1.0, max_iter=CHUNK, max_eval=CHUNK * 25,
            tolerance_grad=config.gtol, tolerance_change=config.ftol,
            history_size=config.history, line_search_fn='strong_wolfe')
        self.started, self.cpu_started = time.perf_counter(), time.process_time()

    def weighted_loss(self):
        config = self.config
        terms = loss_terms(self.net, self.t, self.x_train, config.lam, config.reduction,
                           config.ic_target, config.x0)
        return sum(w * terms[k] for w, k in zip(config.weights, LOSS_TERMS)), terms

    def iterations(self):
        """Of this sitting: torch's count in the optimizer's state of the first parameter
        (it goes on across step() calls)."""
        first = self.lbfgs.param_groups[0]['params'][0]
        return self.lbfgs.state[first].get('n_iter', 0) if first in self.lbfgs.state else 0

    def elapsed(self):
        return time.perf_counter() - self.started

    def objective(self):
        loss, terms = self.loss_of()
        self.evaluations += 1
        value = loss.item()
        if value < self.best['loss']:
            self.best.update(loss=value, terms={k: v.item() for k, v in terms.items()},
                             state={k: v.clone() for k, v in self.net.state_dict().items()})
        if self.progress:
            self.progress(self.iterations_before + self.iterations(), self.best['terms'],
                          self.elapsed())
        return loss

    def closure(self):
        self.lbfgs.zero_grad()
        loss = self.objective()
        loss.backward()
        return loss

    def run(self):
        """Train until a stop reason; returns it ('interrupted' on Ctrl-C)."""
        config, stop = self.config, None
        try:
            if config.adam_steps:
                adam = torch.optim.Adam(self.net.parameters(), lr=config.adam_lr)
                for _ in range(config.adam_steps):
                    adam.zero_grad()
                    self.objective().backward()
                    adam.step()
            while stop is None:
                chunk = min(CHUNK, config.max_iter - self.iterations())
                self.lbfgs.param_groups[0]['max_iter'] = chunk
                before = self.iterations()
                self.lbfgs.step(self.closure)
                self.history.append([self.iterations_before + self.iterations(),
                                     self.best['loss'],
                                     round(self.elapsed() + self.earlier.get('wall_s', 0.0), 1)])
                stop = stop_reason(config, self.iterations() - before < chunk, self.iterations(),
                                   self.evaluations, self.history, self.elapsed())
        except KeyboardInterrupt:
            stop = 'interrupted'
        return stop

    def metadata(self, stop, n_points, continued):
        config, earlier = self.config, self.earlier
        return {
            'case': {'mu': config.mu, 'lam': config.lam, 't_end': config.t_end, 'dt': config.dt,
                     'n_points': n_points, 'x0': config.x0, 'v0': config.v0},
            'architecture': self.net.architecture,
            'loss': {'reduction': config.reduction, 'ic_target': config.ic_target,
                     'weights': list(config.weights)},
            'optimizer': {k: v for k, v in asdict(config).items() if k in OPTIMIZER_FIELDS},
            'seed': config.seed,
            'iterations': self.iterations_before + self.iterations(),
            'evaluations': self.evaluations + earlier.get('evaluations', 0),
            'stop': stop,
            'final_loss': self.best['terms'],
            'wall_s': self.elapsed() + earlier.get('wall_s', 0.0),
            'cpu_s': time.process_time() - self.cpu_started + earlier.get('cpu_s', 0.0),
            'continued_from': earlier.get('continued_from', 0) + (1 if continued else 0),
            'history': self.history,  # [iteration, best loss, wall s] after every CHUNK
            'torch': torch.__version__,
            'threads': torch.get_num_threads(),
            'compiled': config.compile,
            'precision': config.precision,
        }


def stop_reason(config, ended_early, iterations, evaluations, history, elapsed):
    """Why training ends after a chunk of L-BFGS iterations, or None to go on.
    `iterations` and `evaluations` count this sitting; `history` every sitting."""
    if ended_early:
        return 'converged (ftol/gtol)'  # torch's tolerances ended the step() call early
    if iterations >= config.max_iter:
        return 'iteration cap'
    if evaluations >= int(config.max_iter * 1.25):  # torch's default ratio
        return 'evaluation cap'
    lag = config.plateau_window // CHUNK
    if lag and len(history) > lag:
        then, now = history[-1 - lag][1], history[-1][1]
        if then - now <= config.plateau_rtol * abs(then):
            return (f'converged (plateau: the loss fell by less than {config.plateau_rtol:g} '
                    f'in {config.plateau_window} iterations)')
    if config.max_time_s and elapsed >= config.max_time_s:
        return 'time budget'
    return None
