"""The DPC policies evaluated in numpy, one state at a time, for the controller node: no
torch, whose import was most of the node's start.  The pieces they share with the torch
policies (the features, the force scale, the MLP, the conditioned force) work on torch
tensors too: policy.py and conditioned.py train with them.

The per-case policy's inputs are the state, the desired trajectory and the tracking error,
divided by L so that every case sees inputs of order one; its output is multiplied by the
case's force scale (the largest feedforward force over a period), so that the last layer's
weights are of order one too, from L = 1 (a few N) to mu = 10, L = 5 (~1,250 N).  The
conditioned one adds the case (mu / 10, L / 10) to the inputs (conditioned.py says why it
is residual on the model's feed-forward).
"""

import numpy as np

from vdp_controllers.laws import inverse_dynamics_force, peak_feedforward_force
from vdp_controllers.learned_checkpoint import numpy_layers

N_FEATURES = 7
N_CONDITIONED = N_FEATURES + 2  # the per-case features, then mu / 10 and L / 10
FORMAT_KIND = 'conditioned'  # its checkpoint's metadata 'kind'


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


def conditioned_force(weights, x, v, xd, vd, ad, mu, lam, scale, tanh, stack):
    """The force of the conditioned policy, on torch batches and numpy scalars alike."""
    case = [mu / 10.0, lam / 10.0]
    h = stack(features(x, v, xd, vd, ad, lam) + case)
    on_trajectory = stack(features(xd, vd, xd, vd, ad, lam) + case)
    residual = mlp(weights, h, tanh)[..., 0] - mlp(weights, on_trajectory, tanh)[..., 0]
    return inverse_dynamics_force(xd, vd, ad, mu) + scale * residual


class NumpyPolicy:
    """The per-case policy in numpy for one state at a time: ~10 us a step, no autograd.
    `weights`: its layers' (W, b) arrays."""

    def __init__(self, weights, lam: float, scale: float):
        self.weights, self.lam, self.scale = weights, float(lam), float(scale)

    @classmethod
    def of(cls, policy):
        """The numpy twin of a torch DpcPolicy."""
        return cls(numpy_layers(policy.weights()), policy.lam, policy.scale)

    def __call__(self, x, v, xd, vd, ad) -> float:
        h = np.array(features(x, v, xd, vd, ad, self.lam))
        return float(mlp(self.weights, h, np.tanh)[0]) * self.scale


class NumpyConditionedPolicy:
    """The conditioned policy for one case, one state at a time, in numpy."""

    def __init__(self, weights, mu: float, lam: float):
        self.weights = weights
        self.mu, self.lam, self.scale = float(mu), float(lam), force_scale(mu, lam)

    @classmethod
    def of(cls, policy, mu: float, lam: float):
        """The numpy twin of a torch ConditionedPolicy, for the case (mu, L)."""
        return cls(numpy_layers(policy.weights()), mu, lam)

    def __call__(self, x, v, xd, vd, ad) -> float:
        return float(conditioned_force(self.weights, x, v, xd, vd, ad, self.mu, self.lam,
                                       self.scale, np.tanh, np.array))
