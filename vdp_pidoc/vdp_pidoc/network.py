"""The PIDOC network t -> x and its exact derivatives, in torch and in numpy.

Paper section 3.1: fully connected, tanh hidden layers (6 x 30), linear output,
Xavier-normal weights, zero biases.  The input is scaled to [-1, 1] over the
training span inside the network: unscaled t in [0, 50] saturates tanh.
"""

import numpy as np
import torch
from torch import nn


class PidocNet(nn.Module):
    def __init__(self, depth=6, width=30, t_span=(0.0, 50.0), dtype=torch.float64):
        super().__init__()
        self.depth, self.width = depth, width
        sizes = [1] + [width] * depth + [1]
        self.layers = nn.ModuleList(nn.Linear(a, b, dtype=dtype) for a, b in zip(sizes, sizes[1:]))
        self.register_buffer('t_span', torch.tensor(t_span, dtype=dtype))
        for layer in self.layers:
            nn.init.xavier_normal_(layer.weight)
            nn.init.zeros_(layer.bias)

    @property
    def architecture(self):
        return [1] + [self.width] * self.depth + [1]

    def forward(self, t):
        """x(t) for a column of times t (shape [n, 1])."""
        t0, t1 = self.t_span
        h = 2.0 * (t - t0) / (t1 - t0) - 1.0
        for layer in self.layers[:-1]:
            h = torch.tanh(layer(h))
        return self.layers[-1](h)


def with_derivatives(net, t):
    """(x, x', x'') at times t (shape [n, 1]) by automatic differentiation; differentiable
    with respect to the weights, for the loss."""
    t = t.detach().requires_grad_(True)
    x = net(t)
    v = torch.autograd.grad(x, t, torch.ones_like(x), create_graph=True)[0]
    a = torch.autograd.grad(v, t, torch.ones_like(v), create_graph=True)[0]
    return x, v, a


class NumpyPidoc:
    """The same network evaluated with numpy, derivatives propagated forward exactly.

    For inference in the controller node: no autograd graph, ~10x cheaper than
    torch per point.  Per layer z = W h + b, h = tanh z, so h' = (1 - h^2) z' and
    h'' = (1 - h^2) z'' - 2 h (1 - h^2) z'^2.
    """

    def __init__(self, net):
        self.weights = [(layer.weight.detach().numpy().copy(), layer.bias.detach().numpy().copy())
                        for layer in net.layers]
        t0, t1 = (float(v) for v in net.t_span)
        self.t_span = (t0, t1)
        self.scale = 2.0 / (t1 - t0)

    def __call__(self, t):
        """(x, x', x'') as arrays for an array (or scalar) of times."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        t0 = self.t_span[0]
        h = (self.scale * (t - t0) - 1.0)[None, :]
        dh = np.full_like(h, self.scale)
        ddh = np.zeros_like(h)
        for w, b in self.weights[:-1]:
            z, dz, ddz = w @ h + b[:, None], w @ dh, w @ ddh
            h = np.tanh(z)
            slope = 1.0 - h * h
            h, dh, ddh = h, slope * dz, slope * ddz - 2.0 * h * slope * dz * dz
        w, b = self.weights[-1]
        return (w @ h + b[:, None])[0], (w @ dh)[0], (w @ ddh)[0]


class ReferenceTrajectory:
    """(x_p, x_p', x_p'') of a trained network at any t of its training span.

    The whole training grid is evaluated once, in one vectorised pass, so that a
    controller step on that grid is a table look-up; other times are evaluated
    on demand.  The network depends on t alone, so this changes no value.
    """

    def __init__(self, evaluator, dt, t_end):
        self.evaluate = evaluator
        self.dt, self.t_end = dt, t_end
        n = int(round(t_end / dt))
        # Tuples of floats: a step's look-up is then a list index, no numpy call.
        self.table = [tuple(map(float, row))
                      for row in np.stack(evaluator(np.arange(n + 1) * dt), axis=1)]

    def __call__(self, t):
        k = int(round(t / self.dt))
        if 0 <= k < len(self.table) and abs(k * self.dt - t) <= 1e-9 * max(1.0, t):
            return self.table[k]
        return tuple(float(v[0]) for v in self.evaluate(t))
