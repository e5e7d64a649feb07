"""DPC checkpoints: the policy's state dict and a metadata record (how it was trained),
in the file format of the project's learned controllers (vdp_controllers.learned_checkpoint)."""

from pathlib import Path

from vdp_controllers.learned_checkpoint import (
    CheckpointError,
    TrainingSummary,
    listed_layers,
    load_state,
    read_checkpoint,
    shipped_folder,
    write_checkpoint,
)

from .inference import (
    FORMAT_KIND,
    N_CONDITIONED,
    N_FEATURES,
    NumpyConditionedPolicy,
    NumpyPolicy,
)

FORMAT = 'vdp-dpc/1'
CONDITIONED_NAME = 'dpc_conditioned.pt'  # the one policy for every case
__all__ = ['CheckpointError', 'checkpoint_name', 'describe', 'is_conditioned', 'load',
           'load_inference', 'read', 'save', 'shipped_checkpoint', 'shipped_conditioned',
           'training_summary']


def checkpoint_name(mu: float, lam: float) -> str:
    return f'dpc_mu{mu:g}_lam{lam:g}.pt'


def shipped_checkpoint(mu: float, lam: float) -> Path:
    """Path of the pretrained policy for (mu, L) installed with the package."""
    return shipped_folder('vdp_dpc') / checkpoint_name(mu, lam)


def shipped_conditioned() -> Path:
    """Path of the conditioned policy installed with the package."""
    return shipped_folder('vdp_dpc') / CONDITIONED_NAME


def is_conditioned(metadata: dict) -> bool:
    return metadata.get('kind') == FORMAT_KIND


def save(path: str | Path, policy, metadata: dict) -> None:
    """Write `policy` (a DpcPolicy or ConditionedPolicy) and `metadata` as a DPC
    checkpoint."""
    write_checkpoint(path, FORMAT, policy, metadata)


def read(path: str | Path) -> tuple[dict, dict]:
    """(state dict of numpy arrays, metadata) of the DPC checkpoint at `path`, per-case or
    conditioned, its architecture checked; CheckpointError with a one-line reason
    otherwise."""
    state, metadata = read_checkpoint(path, FORMAT, 'DPC')
    layers = metadata.get('architecture', [])
    inputs = N_CONDITIONED if is_conditioned(metadata) else N_FEATURES
    if len(layers) < 3 or layers[0] != inputs or layers[-1] != 1 or \
            len(set(layers[1:-1])) != 1:
        raise CheckpointError(f'checkpoint: {path} has an unknown architecture {layers}')
    return state, metadata


def load(path: str | Path) -> tuple:
    """(the torch policy, metadata) from `path`, per-case or conditioned, for training;
    CheckpointError with a one-line reason otherwise."""
    from .conditioned import ConditionedPolicy  # lazy: torch, which the node does without
    from .policy import DpcPolicy
    state, metadata = read(path)
    layers = metadata['architecture']
    if is_conditioned(metadata):
        policy = ConditionedPolicy(len(layers) - 2, layers[1])
    else:
        policy = DpcPolicy(metadata['case']['lam'], metadata['force_scale'], len(layers) - 2,
                           layers[1])
    load_state(path, policy, state)
    return policy, metadata


def load_inference(path: str | Path, mu: float, lam: float) -> tuple:
    """(the policy in numpy, as the node evaluates it, metadata) from `path`, without
    torch; a conditioned one for the case (mu, L).  CheckpointError with a one-line reason
    otherwise."""
    state, metadata = read(path)
    weights = listed_layers(path, state, metadata['architecture'])
    if is_conditioned(metadata):
        return NumpyConditionedPolicy(weights, mu, lam), metadata
    return NumpyPolicy(weights, metadata['case']['lam'], metadata['force_scale']), metadata


def describe(metadata: dict) -> str:
    """One line on how a policy was trained, for `vdp dpc-info`."""
    case, config = metadata['case'], metadata['config']
    where = (f"conditioned, mu in {case['mu_range']} x L in {case['lam_range']} "
             f"dt={case['dt']:g}" if is_conditioned(metadata)
             else f"mu={case['mu']:g} L={case['lam']:g} dt={case['dt']:g}")
    return (f"{where}: "
            f"{metadata['iterations']} iterations of {config['batch']} rollouts x "
            f"{config['horizon']} steps, {metadata['wall_s']:.0f} s wall, "
            f"{metadata['cpu_s']:.0f} s CPU; validation loss {metadata['validation_loss']:.4g} "
            f"(best at iteration {metadata['best_iteration']}); stop: {metadata['stop']}")


def training_summary(metadata: dict) -> TrainingSummary:
    """The report's training row: every step of every rollout through the model, and the
    best validation loss."""
    config = metadata['config']
    return TrainingSummary(
        metadata['iterations'] * config['batch'] * config['horizon'],
        'rollout steps through the model', metadata['wall_s'], metadata['cpu_s'],
        metadata['validation_loss'],
        "validation loss: mean ((x - x_d)^2 + (x' - x_d')^2) / L^2 over its rollouts")
