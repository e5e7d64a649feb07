"""The PIDOC network t -> x and its exact derivatives, in torch and in numpy.

Paper section 3.1: fully connected, tanh hidden layers (6 x 30), linear output,
Xavier-normal weights, zero biases.  The input is scaled to [-1, 1] over the
training span inside the network: unscaled t in [0, 50] saturates tanh.
"""

import numpy as np
import torch
from torch import nn

from vdp_plant.timebase import time_grid


class PidocNet(nn.Module):
    def __init__(self, depth=6, width=30, t_span=(0.0, 50.0), dtype=torch.float64):
        super().__init__()
        self.depth, self.width = depth, width
        sizes = [1] + [width] * depth + [1]
        self.layers = nn.ModuleList(nn.Linear(a, b, dtype=dtype) for a, b in zip(sizes, sizes[1:]))
        self.register_buffer('t_span', torch.tensor(t_span, dtype=dtype))
        # Python floats beside the buffer: a compiled loss then has no graph break.
        self.span = tuple(float(v) for v in t_span)
        for layer in self.layers:
            nn.init.xavier_normal_(layer.weight)
            nn.init.zeros_(layer.bias)

    @property
    def architecture(self):
        return [1] + [self.width] * self.depth + [1]

    def scaled(self, t):
        """t mapped to [-1, 1] over the training span, and d(scaled)/dt."""
        t0, t1 = self.span
        return 2.0 * (t - t0) / (t1 - t0) - 1.0, 2.0 / (t1 - t0)

    def forward(self, t):
        """x(t) for a column of times t (shape [n, 1])."""
        h, _ = self.scaled(t)
        for layer in self.layers[:-1]:
            h = torch.tanh(layer(h))
        return self.layers[-1](h)

    def weights(self):
        return [(layer.weight, layer.bias) for layer in self.layers]


def matmul_dense(a, w):
    """a W^T, torch's or numpy's matmul (for numpy, BLAS)."""
    return a @ w.T


def blas_free_dense(a, w):
    """a W^T by numpy's own loops (einsum, not BLAS): the same sums whatever BLAS's
    threads.  OpenBLAS sums a 5001-row product one way on one thread and another on two
    or more (measured: PIDOC's bags then differed), and a run's processes may have either
    (`OPENBLAS_NUM_THREADS`, or the machine's cores)."""
    return np.einsum('nk,jk->nj', a, w)


def propagate(weights, h, dh, tanh, dense=matmul_dense):
    """(x, x', x'') of a tanh network, propagated forward exactly (Taylor mode).

    `h` is the column of scaled inputs [n, 1] and `dh` its constant derivative in
    t.  Per layer z = h W^T + b and h = tanh z, so h' = (1 - h^2) z' and
    h'' = (1 - h^2) z'' - 2 h (1 - h^2) z'^2.  One pass gives all three, and the
    loss's gradient then needs one backward pass instead of autograd's nested
    ones (measured ~15% faster, and it compiles: ~2.6x).  Works on torch
    tensors and numpy arrays alike; `dense(a, w)` is a W^T.
    """
    dh = dh + 0.0 * h
    ddh = 0.0 * h
    for w, b in weights[:-1]:
        z, dz, ddz = dense(h, w) + b, dense(dh, w), dense(ddh, w)
        h = tanh(z)
        slope = 1.0 - h * h
        dh, ddh = slope * dz, slope * ddz - 2.0 * h * slope * dz * dz
    w, b = weights[-1]
    return dense(h, w) + b, dense(dh, w), dense(ddh, w)


def with_derivatives(net, t):
    """(x, x', x'') at times t (shape [n, 1]); differentiable in the weights, for the loss."""
    h, dh = net.scaled(t)
    return propagate(net.weights(), h, dh, torch.tanh)


def autograd_derivatives(net, t):
    """The same by nested reverse-mode autograd: the independent check of `propagate`."""
    t = t.detach().requires_grad_(True)
    x = net(t)
    v = torch.autograd.grad(x, t, torch.ones_like(x), create_graph=True)[0]
    a = torch.autograd.grad(v, t, torch.ones_like(v), create_graph=True)[0]
    return x, v, a


class NumpyPidoc:
    """The same network evaluated with numpy, for inference in the controller node:
    no autograd graph, ~10x cheaper than torch per point; its products without BLAS, so
    that every process gives the same values."""

    def __init__(self, net):
        self.weights = [(w.detach().numpy().copy(), b.detach().numpy().copy())
                        for w, b in net.weights()]
        self.scaled = net.scaled

    def __call__(self, t):
        """(x, x', x'') as arrays for an array (or scalar) of times."""
        t = np.atleast_1d(np.asarray(t, dtype=float))[:, None]
        h, dh = self.scaled(t)
        return tuple(c[:, 0] for c in propagate(self.weights, h, dh, np.tanh,
                                                blas_free_dense))


class ReferenceTrajectory:
    """(x_p, x_p', x_p'') of a trained network at any t of its training span.

    The whole training grid is evaluated once, in one vectorised pass, and kept
    by the grid's times exactly as the loop computes them (timebase.TimeGrid.t),
    so that a controller step on that grid is one dict look-up; other times are
    evaluated on demand.  The network depends on t alone, so this changes no value.
    """

    def __init__(self, evaluator, dt, t_end):
        self.evaluate = evaluator
        times = time_grid(dt, t_end).times()
        # Tuples of floats: a step then needs no numpy call.
        self.table = {t: tuple(map(float, row))
                      for t, row in zip(times, np.stack(evaluator(np.array(times)), axis=1))}

    def __call__(self, t):
        point = self.table.get(t)
        return point if point is not None else tuple(float(v[0]) for v in self.evaluate(t))
