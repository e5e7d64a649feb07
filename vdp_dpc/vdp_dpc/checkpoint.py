"""DPC checkpoints: the policy's state dict and a metadata record (how it was trained)."""

import json
from pathlib import Path

import torch

from vdp_plant.errors import ParameterError

from .policy import N_FEATURES, DpcPolicy

FORMAT = 'vdp-dpc/1'


class CheckpointError(ParameterError):
    """A checkpoint that is missing, unreadable or for something else."""


def checkpoint_name(mu: float, lam: float) -> str:
    return f'dpc_mu{mu:g}_lam{lam:g}.pt'


def shipped_checkpoint(mu: float, lam: float) -> Path:
    """Path of the pretrained policy for (mu, L) installed with the package."""
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory('vdp_dpc'), 'checkpoints', checkpoint_name(mu, lam))


def save(path: str | Path, policy: DpcPolicy, metadata: dict) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().clone() for k, v in policy.state_dict().items()}
    plain = json.loads(json.dumps(metadata, default=str))  # loadable with weights_only
    torch.save({'format': FORMAT, 'state_dict': state, 'metadata': plain}, path)


def load(path: str | Path) -> tuple[DpcPolicy, dict]:
    """(DpcPolicy, metadata) from `path`; CheckpointError with a one-line reason otherwise."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f'checkpoint: no file at {path}')
    try:
        data = torch.load(path, map_location='cpu', weights_only=True)
    except Exception:  # noqa: BLE001 - every way of being unreadable gives the same answer
        raise CheckpointError(f'checkpoint: {path} is not a readable DPC checkpoint') from None
    if not isinstance(data, dict) or data.get('format') != FORMAT:
        raise CheckpointError(f'checkpoint: {path} is not a {FORMAT} checkpoint')
    metadata = data['metadata']
    layers = metadata.get('architecture', [])
    if len(layers) < 3 or layers[0] != N_FEATURES or layers[-1] != 1 or \
            len(set(layers[1:-1])) != 1:
        raise CheckpointError(f'checkpoint: {path} has an unknown architecture {layers}')
    policy = DpcPolicy(metadata['case']['lam'], metadata['force_scale'], len(layers) - 2,
                       layers[1])
    try:
        policy.load_state_dict(data['state_dict'])
    except (RuntimeError, KeyError) as error:
        raise CheckpointError(f'checkpoint: {path} does not fit its architecture: '
                              f'{str(error).splitlines()[0]}') from None
    return policy, metadata


def describe(metadata: dict) -> str:
    """One line on how a policy was trained, for `vdp dpc-info`."""
    case, config = metadata['case'], metadata['config']
    return (f"mu={case['mu']:g} L={case['lam']:g} dt={case['dt']:g}: "
            f"{metadata['iterations']} iterations of {config['batch']} rollouts x "
            f"{config['horizon']} steps, {metadata['wall_s']:.0f} s wall, "
            f"{metadata['cpu_s']:.0f} s CPU; validation loss {metadata['validation_loss']:.4g} "
            f"(best at iteration {metadata['best_iteration']}); stop: {metadata['stop']}")
