"""The DPC policy F = pi(x, x', x_d, x_d', x_d''): a small tanh MLP in torch, for training;
its inputs and scale are inference.py's, whose numpy twin the controller node evaluates.
"""


import torch
from torch import nn

from .inference import N_FEATURES, features, mlp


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
