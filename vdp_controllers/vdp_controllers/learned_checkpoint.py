"""The checkpoint file of the project's learned controllers (PIDOC, DPC, and a user's own):
{'format', 'state_dict', 'metadata'}, plain enough for torch.load(weights_only=True), with
one-line errors.  It sits below the learned packages, so that neither imports the other."""

import json
from pathlib import Path

from vdp_plant.errors import ParameterError


class CheckpointError(ParameterError):
    """A checkpoint that is missing, unreadable or for something else."""


def shipped_folder(package: str) -> Path:
    """The folder of the checkpoints installed with `package` (share/PACKAGE/checkpoints)."""
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory(package), 'checkpoints')


def write_checkpoint(path: str | Path, fmt: str, module, metadata: dict) -> None:
    """Write `module`'s state (a torch module) and `metadata` as a `fmt` checkpoint."""
    import torch  # lazy: only the learned controllers need it
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().clone() for k, v in module.state_dict().items()}
    plain = json.loads(json.dumps(metadata, default=str))  # loadable with weights_only
    torch.save({'format': fmt, 'state_dict': state, 'metadata': plain}, path)


def read_checkpoint(path: str | Path, fmt: str, what: str) -> tuple[dict, dict]:
    """(state dict, metadata) of the `fmt` checkpoint at `path`; CheckpointError with a
    one-line reason otherwise (`what` names the kind: 'PIDOC')."""
    import torch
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


def load_state(path: str | Path, module, state: dict) -> None:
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
