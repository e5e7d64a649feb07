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


def shipped_folder(package: str) -> Path:
    """The folder of the checkpoints installed with `package` (share/PACKAGE/checkpoints)."""
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory(package), 'checkpoints')


def shipped_checkpoint(mu: float, lam: float) -> Path:
    """Path of the pretrained network for (mu, L) installed with the package."""
    return shipped_folder('vdp_pidoc') / checkpoint_name(mu, lam)


# The checkpoint file of the project's learned controllers (PIDOC here, DPC beside it):
# {'format', 'state_dict', 'metadata'}, plain enough for torch.load(weights_only=True).

def write_checkpoint(path: str | Path, fmt: str, module: torch.nn.Module,
                     metadata: dict) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().clone() for k, v in module.state_dict().items()}
    plain = json.loads(json.dumps(metadata, default=str))  # loadable with weights_only
    torch.save({'format': fmt, 'state_dict': state, 'metadata': plain}, path)


def read_checkpoint(path: str | Path, fmt: str, what: str) -> tuple[dict, dict]:
    """(state dict, metadata) of the `fmt` checkpoint at `path`; CheckpointError with a
    one-line reason otherwise (`what` names the kind: 'PIDOC')."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f'checkpoint: no file at {path}')
    try:
        data = torch.load(path, map_location='cpu', weights_only=True)
    except Exception:  # noqa: BLE001 - every way of being unreadable gives the same answer
        raise CheckpointError(f'checkpoint: {path} is not a readable {what} checkpoint') \
            from None
    if not isinstance(data, dict) or data.get('format') != fmt:
        raise CheckpointError(f'checkpoint: {path} is not a {fmt} checkpoint')
    return data['state_dict'], data['metadata']


def load_state(path: str | Path, module: torch.nn.Module, state: dict) -> None:
    """Load `state` into `module`; CheckpointError where it does not fit."""
    try:
        module.load_state_dict(state)
    except (RuntimeError, KeyError) as error:
        raise CheckpointError(f'checkpoint: {path} does not fit its architecture: '
                              f'{str(error).splitlines()[0]}') from None


def print_descriptions(paths: list, folder: Path, load_metadata, describe) -> int:
    """`vdp *-info`: a line on each checkpoint at `paths` (default: those in `folder`)."""
    for path in paths or sorted(folder.glob('*.pt')):
        print(f'{path}: {describe(load_metadata(path))}')
    return 0


def save(path: str | Path, net: PidocNet, metadata: dict) -> None:
    write_checkpoint(path, FORMAT, net, metadata)


def load(path: str | Path, architecture: list[int] | None = None) -> tuple[PidocNet, dict]:
    """(PidocNet, metadata) from `path`; CheckpointError with a one-line reason otherwise."""
    state, metadata = read_checkpoint(path, FORMAT, 'PIDOC')
    layers = metadata.get('architecture', [])
    if architecture is not None and layers != list(architecture):
        raise CheckpointError(f'checkpoint: {path} holds a {layers} network, expected '
                              f'{list(architecture)}')
    if len(layers) < 3 or len(set(layers[1:-1])) != 1:
        raise CheckpointError(f'checkpoint: {path} has an unknown architecture {layers}')
    net = PidocNet(depth=len(layers) - 2, width=layers[1],
                   t_span=(0.0, float(metadata['case']['t_end'])))
    load_state(path, net, state)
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
