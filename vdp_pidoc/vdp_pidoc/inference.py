"""The PIDOC network t -> (x, x', x'') evaluated in numpy, for the controller node: no
torch, whose import was most of the node's start (1.60 s of CPU with it, 0.38 s
without).  The forward pass itself (`propagate`) works on torch tensors too: training
(network.py) uses it."""

import numpy as np

from vdp_controllers.learned_checkpoint import listed_layers, numpy_layers
from vdp_plant.timebase import time_grid


def scaled(t, span):
    """t mapped to [-1, 1] over the training span (t0, t1), and d(scaled)/dt."""
    t0, t1 = span
    return 2.0 * (t - t0) / (t1 - t0) - 1.0, 2.0 / (t1 - t0)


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


class NumpyPidoc:
    """The network evaluated with numpy, for inference in the controller node: no
    autograd graph, ~10x cheaper than torch per point; its products without BLAS, so
    that every process gives the same values.  `weights`: its layers' (W, b) float64
    arrays; `span`: its training span (t0, t1)."""

    def __init__(self, weights, span):
        self.weights, self.span = weights, tuple(float(v) for v in span)

    @classmethod
    def of(cls, net):
        """The numpy twin of a torch PidocNet."""
        return cls(numpy_layers(net.weights()), net.span)

    @classmethod
    def of_state(cls, path, state, architecture, span):
        """From a checkpoint's state dict (PidocNet's: its layers, and its span as the
        buffer t_span)."""
        return cls(listed_layers(path, state, architecture, others=('t_span',)), span)

    def __call__(self, t):
        """(x, x', x'') as arrays for an array (or scalar) of times."""
        t = np.atleast_1d(np.asarray(t, dtype=float))[:, None]
        h, dh = scaled(t, self.span)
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
