"""RL checkpoints: the policy's state dict (RlPolicy, a plain torch module) and a metadata
record of its training, in the learned controllers' file format
(vdp_controllers.learned_checkpoint)."""

from pathlib import Path

from vdp_controllers.learned_checkpoint import (
    CheckpointError,
    TrainingSummary,
    load_state,
    read_checkpoint,
    shipped_folder,
    write_checkpoint,
)

from .inference import N_FEATURES, NumpyRlPolicy

FORMAT = 'vdp-rl/1'
SHIPPED_NAME = 'rl_conditioned.pt'  # the one policy for every case
__all__ = ['CheckpointError', 'describe', 'load', 'load_inference', 'read', 'save',
           'shipped_checkpoint', 'training_summary']


def shipped_checkpoint() -> Path:
    """Path of the policy installed with the package."""
    return shipped_folder('vdp_rl') / SHIPPED_NAME


def save(path: str | Path, policy, metadata: dict) -> None:
    """Write `policy` (an RlPolicy) and `metadata` as an RL checkpoint."""
    write_checkpoint(path, FORMAT, policy, metadata)


def read(path: str | Path) -> tuple[dict, dict]:
    """(state dict of numpy arrays, metadata) of the RL checkpoint at `path`, its
    architecture checked; CheckpointError with a one-line reason otherwise."""
    state, metadata = read_checkpoint(path, FORMAT, 'RL')
    layers = metadata.get('architecture', [])
    if len(layers) < 3 or layers[0] != N_FEATURES or layers[-1] != 1 or \
            len(set(layers[1:-1])) != 1:
        raise CheckpointError(f'checkpoint: {path} has an unknown architecture {layers}')
    return state, metadata


def load(path: str | Path) -> tuple:
    """(RlPolicy, metadata) from `path`, for training; CheckpointError with a one-line
    reason otherwise."""
    from .policy import RlPolicy  # lazy: torch, which the node does without
    state, metadata = read(path)
    layers = metadata['architecture']
    policy = RlPolicy(len(layers) - 2, layers[1])
    load_state(path, policy, state)
    return policy, metadata


def load_inference(path: str | Path, mu: float, lam: float) -> tuple[NumpyRlPolicy, dict]:
    """(the policy in numpy for the case (mu, L), as the node evaluates it, metadata) from
    `path`, without torch; CheckpointError with a one-line reason otherwise."""
    state, metadata = read(path)
    return NumpyRlPolicy.of_state(path, state, metadata['architecture'], mu, lam), metadata


def describe(metadata: dict) -> str:
    """One line on how a policy was trained, for `vdp rl-info`."""
    case, config = metadata['case'], metadata['config']
    return (f"SAC, conditioned, mu in {case['mu_range']} x L in {case['lam_range']} "
            f"dt={case['dt']:g}: {metadata['env_steps']} environment steps, "
            f"{metadata['updates']} updates (batch {config['batch']}), "
            f"{metadata['wall_s']:.0f} s wall, {metadata['cpu_s']:.0f} s CPU; validation "
            f"error {metadata['validation_error']:.4g} of L (best at step "
            f"{metadata['best_step']}); stop: {metadata['stop']}")


def training_summary(metadata: dict) -> TrainingSummary:
    """The report's training row: the environment steps, and the best validation error."""
    return TrainingSummary(
        metadata['env_steps'], 'environment steps', metadata['wall_s'], metadata['cpu_s'],
        metadata['validation_error'],
        'validation error: mean RMS (x - x_d) / L over its episodes\' second halves')
