"""The RL policy, the deterministic action of a SAC actor, as a plain torch module (no
stable-baselines3 at run time), for training; inference.py has its numpy twin, which the
controller node evaluates, and says what it sees and gives."""

import torch
from torch import nn

from .inference import N_FEATURES


class RlPolicy(nn.Module):
    """a = tanh(out(relu(... relu(hidden(features))))), the SAC actor's mean action."""

    def __init__(self, depth: int = 2, width: int = 64):
        super().__init__()
        sizes = [N_FEATURES] + [width] * depth
        self.hidden = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes, sizes[1:]))
        self.out = nn.Linear(width, 1)

    @property
    def architecture(self) -> list[int]:
        return [N_FEATURES] + [layer.out_features for layer in self.hidden] + [1]

    def weights(self):
        return [(layer.weight, layer.bias) for layer in [*self.hidden, self.out]]

    def forward(self, h):
        for layer in self.hidden:
            h = torch.relu(layer(h))
        return torch.tanh(self.out(h))

    @classmethod
    def from_actor(cls, actor) -> 'RlPolicy':
        """The deterministic part of a stable-baselines3 SAC actor (latent_pi, then mu)."""
        linears = [m for m in actor.latent_pi if isinstance(m, nn.Linear)]
        policy = cls(len(linears), linears[0].out_features)
        with torch.no_grad():
            for mine, theirs in zip([*policy.hidden, policy.out], [*linears, actor.mu]):
                mine.weight.copy_(theirs.weight)
                mine.bias.copy_(theirs.bias)
        return policy
