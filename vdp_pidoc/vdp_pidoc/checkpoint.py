"""PIDOC checkpoints: the state dict (no optimizer state) and a metadata record."""

import json
from pathlib import Path

import torch

from vdp_plant.errors import ParameterError

from .network import PidocNet

FORMAT = 'vdp-pidoc/1'


class CheckpointError(ParameterError):
    """A checkpoint that is missing, unreadable or for something else."""


def checkpoint_name(mu, lam):
    return f'pidoc_mu{mu:g}_lam{lam:g}.pt'


def shipped_checkpoint(mu: float, lam: float) -> Path:
    """Path of the pretrained network for (mu, L) installed with the package."""
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory('vdp_pidoc'), 'checkpoints', checkpoint_name(mu, lam))


def save(path: str | Path, net: PidocNet, metadata: dict) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().clone() for k, v in net.state_dict().items()}
    plain = json.loads(json.dumps(metadata, default=str))  # loadable with weights_only
    torch.save({'format': FORMAT, 'state_dict': state, 'metadata': plain}, path)


def load(path: str | Path, architecture: list[int] | None = None) -> tuple[PidocNet, dict]:
    """(PidocNet, metadata) from `path`; CheckpointError with a one-line reason otherwise."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f'checkpoint: no file at {path}')
    try:
        data = torch.load(path, map_location='cpu', weights_only=True)
    except Exception:  # noqa: BLE001 - every way of being unreadable gives the same answer
        raise CheckpointError(f'checkpoint: {path} is not a readable PIDOC checkpoint') from None
    if not isinstance(data, dict) or data.get('format') != FORMAT:
        raise CheckpointError(f'checkpoint: {path} is not a {FORMAT} checkpoint')
    metadata = data['metadata']
    layers = metadata.get('architecture', [])
    if architecture is not None and layers != list(architecture):
        raise CheckpointError(f'checkpoint: {path} holds a {layers} network, expected '
                              f'{list(architecture)}')
    if len(layers) < 3 or len(set(layers[1:-1])) != 1:
        raise CheckpointError(f'checkpoint: {path} has an unknown architecture {layers}')
    net = PidocNet(depth=len(layers) - 2, width=layers[1],
                   t_span=(0.0, float(metadata['case']['t_end'])))
    try:
        net.load_state_dict(data['state_dict'])
    except (RuntimeError, KeyError) as error:
        raise CheckpointError(f'checkpoint: {path} does not fit its architecture: '
                              f'{str(error).splitlines()[0]}') from None
    return net, metadata


def describe(metadata):
    """One line on how a network was trained, for `vdp pidoc-info`."""
    case, loss = metadata['case'], metadata['final_loss']
    terms = ' '.join(f'{k} {v:.4g}' for k, v in loss.items())
    sittings = metadata.get('continued_from', 0) + 1
    return (f"mu={case['mu']:g} L={case['lam']:g} t=[0, {case['t_end']:g}] dt={case['dt']:g}: "
            f"{metadata['iterations']} iterations in {sittings} sitting(s), "
            f"{metadata['wall_s']:.0f} s wall, {metadata['cpu_s']:.0f} s CPU; "
            f"loss {sum(loss.values()):.5g} ({terms}); stop: {metadata['stop']}")
