"""The DPC policy F = pi(x, x', x_d, x_d', x_d''): a small tanh MLP, in torch for training
and in numpy for the controller node's per-step inference.

Its inputs are the state, the desired trajectory and the tracking error, divided by L so
that every case sees inputs of order one; its output is multiplied by the case's force
scale (the largest feedforward force over a period), so that the last layer's weights are
of order one too, from L = 1 (a few N) to mu = 10, L = 5 (~1,250 N).
"""


import numpy as np
import torch
from torch import nn

from vdp_controllers.laws import peak_feedforward_force

N_FEATURES = 7


def features(x, v, xd, vd, ad, lam):
    """The policy's inputs, as a list (torch tensors or floats alike)."""
    return [x / lam, v / lam, xd / lam, vd / lam, ad / lam, (x - xd) / lam, (v - vd) / lam]


def force_scale(mu: float, lam: float) -> float:
    """1 + the largest |x_d'' - mu (1 - x_d^2) x_d' + x_d| over a period of x_d = L sin t."""
    return 1.0 + peak_feedforward_force(mu, lam)


def mlp(weights, h, tanh):
    """The network's output for inputs h: tanh hidden layers, a linear last one.  Works on
    torch tensors ([batch, N_FEATURES]) and numpy vectors ([N_FEATURES]) alike."""
    for w, b in weights[:-1]:
        h = tanh(h @ w.T + b)
    w, b = weights[-1]
    return h @ w.T + b


class TanhMlp(nn.Module):
    """`inputs` -> `depth` tanh layers of `width` -> one linear output, whose last layer
    starts at zero: an untrained policy adds no force."""

    def __init__(self, inputs: int, depth: int, width: int, dtype=torch.float64):
        super().__init__()
        self.inputs, self.depth, self.width = inputs, depth, width
        sizes = self.architecture
        self.layers = nn.ModuleList(nn.Linear(a, b, dtype=dtype) for a, b in zip(sizes, sizes[1:]))
        nn.init.zeros_(self.layers[-1].weight)
        nn.init.zeros_(self.layers[-1].bias)

    @property
    def architecture(self) -> list[int]:
        return [self.inputs] + [self.width] * self.depth + [1]

    def weights(self):
        return [(layer.weight, layer.bias) for layer in self.layers]


class DpcPolicy(TanhMlp):
    # The untrained policy applies no force: the first rollouts are the free oscillator,
    # which stays finite, where a random one can blow up at mu = 10.
    def __init__(self, lam: float, scale: float, depth: int = 2, width: int = 64,
                 dtype=torch.float64):
        super().__init__(N_FEATURES, depth, width, dtype)
        self.lam, self.scale = float(lam), float(scale)

    def forward(self, x, v, xd, vd, ad):
        """The force for batches (1-d tensors) of states and desired points."""
        h = torch.stack(features(x, v, xd, vd, ad, self.lam), dim=-1)
        return mlp(self.weights(), h, torch.tanh)[..., 0] * self.scale


class NumpyPolicy:
    """The same policy in numpy for one state at a time: ~10 us a step, no autograd."""

    def __init__(self, policy: DpcPolicy):
        self.weights = [(w.detach().numpy().copy(), b.detach().numpy().copy())
                        for w, b in policy.weights()]
        self.lam, self.scale = policy.lam, policy.scale

    def __call__(self, x, v, xd, vd, ad) -> float:
        h = np.array(features(x, v, xd, vd, ad, self.lam))
        return float(mlp(self.weights, h, np.tanh)[0]) * self.scale
