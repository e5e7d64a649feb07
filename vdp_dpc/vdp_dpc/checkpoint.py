"""DPC checkpoints: the policy's state dict and a metadata record (how it was trained),
in the file format of the project's learned controllers (vdp_controllers.learned_checkpoint)."""

from pathlib import Path

from vdp_controllers.learned_checkpoint import (
    CheckpointError,
    load_state,
    read_checkpoint,
    shipped_folder,
    write_checkpoint,
)

from .policy import N_FEATURES, DpcPolicy

FORMAT = 'vdp-dpc/1'
__all__ = ['CheckpointError', 'checkpoint_name', 'describe', 'load', 'save',
           'shipped_checkpoint']


def checkpoint_name(mu: float, lam: float) -> str:
    return f'dpc_mu{mu:g}_lam{lam:g}.pt'


def shipped_checkpoint(mu: float, lam: float) -> Path:
    """Path of the pretrained policy for (mu, L) installed with the package."""
    return shipped_folder('vdp_dpc') / checkpoint_name(mu, lam)


def save(path: str | Path, policy: DpcPolicy, metadata: dict) -> None:
    write_checkpoint(path, FORMAT, policy, metadata)


def load(path: str | Path) -> tuple[DpcPolicy, dict]:
    """(DpcPolicy, metadata) from `path`; CheckpointError with a one-line reason otherwise."""
    state, metadata = read_checkpoint(path, FORMAT, 'DPC')
    layers = metadata.get('architecture', [])
    if len(layers) < 3 or layers[0] != N_FEATURES or layers[-1] != 1 or \
            len(set(layers[1:-1])) != 1:
        raise CheckpointError(f'checkpoint: {path} has an unknown architecture {layers}')
    policy = DpcPolicy(metadata['case']['lam'], metadata['force_scale'], len(layers) - 2,
                       layers[1])
    load_state(path, policy, state)
    return policy, metadata


def describe(metadata: dict) -> str:
    """One line on how a policy was trained, for `vdp dpc-info`."""
    case, config = metadata['case'], metadata['config']
    return (f"mu={case['mu']:g} L={case['lam']:g} dt={case['dt']:g}: "
            f"{metadata['iterations']} iterations of {config['batch']} rollouts x "
            f"{config['horizon']} steps, {metadata['wall_s']:.0f} s wall, "
            f"{metadata['cpu_s']:.0f} s CPU; validation loss {metadata['validation_loss']:.4g} "
            f"(best at iteration {metadata['best_iteration']}); stop: {metadata['stop']}")
