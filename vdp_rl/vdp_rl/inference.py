"""The RL policy, the deterministic action of a SAC actor (a ReLU MLP squashed by tanh),
in numpy for the controller node: no torch, whose import was most of the node's start
(the torch module, policy.py, is for training).

What it sees is the environment's observation (vdp_gym.OBSERVATION) made of order one:
the errors divided by L and times ERROR_GAIN, the desired state divided by L, the case
as mu / 10 and L / 9 (the region's far corners).  What it gives, a in [-1, 1], is a
force of a times ACTION_GAIN times the case's force scale (1 + its peak feed-forward
force, as DPC's output is scaled): a number of the case, the same for every state, so
the policy still learns every force it applies from the loop alone.
"""

import numpy as np

from vdp_controllers.laws import peak_feedforward_force
from vdp_controllers.learned_checkpoint import dense_layers, numpy_layers
from vdp_gym import OBSERVATION, observation

MU_SCALE, LAM_SCALE = 10.0, 9.0
ERROR_GAIN = 10.0  # the errors / L, times this: an error of 1% of L is an input of 0.1
ACTION_GAIN = 2.0  # |F| up to twice the case's scale: feedback beyond the feed-forward
N_FEATURES = len(OBSERVATION)


def features(obs: np.ndarray) -> np.ndarray:
    """The policy's inputs from an observation (float64)."""
    ex, ev, xd, vd, ad, mu, lam = obs
    return np.array([ERROR_GAIN * ex / lam, ERROR_GAIN * ev / lam, xd / lam, vd / lam,
                     ad / lam, mu / MU_SCALE, lam / LAM_SCALE])


def force_scale(mu: float, lam: float) -> float:
    """N of a = 1 for the case (mu, L)."""
    return ACTION_GAIN * (1.0 + peak_feedforward_force(mu, lam))


class NumpyRlPolicy:
    """The policy for one case, a state at a time, in float64 numpy (~10 us a step)."""

    def __init__(self, weights, mu: float, lam: float):
        self.weights = [(np.asarray(w, np.float64), np.asarray(b, np.float64))
                        for w, b in weights]
        self.mu, self.lam, self.scale = float(mu), float(lam), force_scale(mu, lam)

    @classmethod
    def of(cls, policy, mu: float, lam: float):
        """The numpy twin of a torch RlPolicy, for the case (mu, L)."""
        return cls(numpy_layers(policy.weights()), mu, lam)

    @classmethod
    def of_state(cls, path, state, architecture, mu: float, lam: float):
        """From a checkpoint's state dict (RlPolicy's: hidden.I.weight and .bias, then
        out.weight and .bias)."""
        names = [f'hidden.{i}' for i in range(len(architecture) - 2)] + ['out']
        return cls(dense_layers(path, state, names, architecture), mu, lam)

    def action(self, obs: np.ndarray) -> float:
        h = features(obs)
        for w, b in self.weights[:-1]:
            h = np.maximum(w @ h + b, 0.0)
        w, b = self.weights[-1]
        return float(np.tanh(w @ h + b)[0])

    def force_of(self, obs: np.ndarray) -> float:
        """The force for an environment's observation."""
        return self.action(obs) * self.scale

    def __call__(self, t: float, x: float, v: float) -> float:
        """The force for the measured state (x, x') at t: what the node answers."""
        return self.force_of(observation(t, x, v, self.mu, self.lam))


def rollout(policy: NumpyRlPolicy, env, options: dict | None = None,
            seed: int | None = None) -> dict:
    """One episode of `env` (a ForcedVanDerPolEnv) under `policy`: arrays of the time, the
    true state and the applied force of every step, and whether it diverged.  Over DDS
    the rl node's bag holds the same states (tests/ros)."""
    obs, info = env.reset(seed=seed, options=options)
    t, x, v, applied = [info['t']], [info['x']], [info['v']], []
    while True:
        obs, _, terminated, truncated, info = env.step([policy.force_of(obs)])
        applied.append(info['applied'])
        if terminated:  # diverged: the state is not kept
            break
        t.append(info['t'])
        x.append(info['x'])
        v.append(info['v'])
        if truncated:
            break
    return {'t': np.array(t), 'x': np.array(x), 'v': np.array(v),
            'applied': np.array(applied), 'diverged': bool(terminated)}
