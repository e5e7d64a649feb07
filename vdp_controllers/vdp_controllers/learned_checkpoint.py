"""The checkpoint file of the project's learned controllers (PIDOC, DPC, and a user's own):
{'format', 'state_dict', 'metadata'}, plain enough for torch.load(weights_only=True), with
one-line errors.  It sits below the learned packages, so that neither imports the other."""

import json
from dataclasses import dataclass
from pathlib import Path

from vdp_plant.errors import ParameterError


class CheckpointError(ParameterError):
    """A checkpoint that is missing, unreadable or for something else."""


@dataclass(frozen=True)
class TrainingSummary:
    """How a learned feedback policy was trained, for the report's training table: what
    it cost and the error its training reached, each saying what it counts."""

    samples: int
    samples_are: str  # 'environment steps', 'rollout steps through the model'
    wall_s: float
    cpu_s: float
    error: float
    error_is: str  # its definition, with its units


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


def outside_region(mu: float, lam: float, case: dict) -> str:
    """Why (mu, L) is outside the region a conditioned policy was trained on (`case`, its
    checkpoint's: mu_range, lam_range, stiffness), or '' where it is inside."""
    (mu_low, mu_high), (lam_low, lam_high) = case['mu_range'], case['lam_range']
    if mu_low <= mu <= mu_high and lam_low <= lam <= lam_high and \
            mu * (lam ** 2 - 1.0) <= case['stiffness']:
        return ''
    return (f'mu={mu:g}, L={lam:g} is outside the region the policy was trained on '
            f'(mu in {mu_low:g}..{mu_high:g}, L in {lam_low:g}..{lam_high:g}, '
            f"mu (L^2 - 1) <= {case['stiffness']:g})")


def check_trained_step(path, metadata: dict, dt: float) -> None:
    """Refuse a policy trained with another loop step than the run's: it learned the force
    held over its own."""
    trained = metadata['case']['dt']
    if trained != dt:
        raise CheckpointError(f'checkpoint: {path} was trained for dt={trained:g}, not '
                              f'dt={dt:g}')
