"""The PIDOC network t -> x and its exact derivatives in torch, for training (the node's
numpy evaluation is inference.py's).

Paper section 3.1: fully connected, tanh hidden layers (6 x 30), linear output,
Xavier-normal weights, zero biases.  The input is scaled to [-1, 1] over the
training span inside the network: unscaled t in [0, 50] saturates tanh.
"""

import torch
from torch import nn

from .inference import propagate, scaled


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
        return scaled(t, self.span)

    def forward(self, t):
        """x(t) for a column of times t (shape [n, 1])."""
        h, _ = self.scaled(t)
        for layer in self.layers[:-1]:
            h = torch.tanh(layer(h))
        return self.layers[-1](h)

    def weights(self):
        return [(layer.weight, layer.bias) for layer in self.layers]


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
