"""PIDOC checkpoints: the state dict (no optimizer state) and a metadata record; read as
a torch network for training (`load`) or, without torch, as the node's numpy one
(`load_inference`)."""

from pathlib import Path

from vdp_controllers.learned_checkpoint import (
    CheckpointError,
    load_state,
    read_checkpoint,
    shipped_folder,
    write_checkpoint,
)

from .inference import NumpyPidoc

__all__ = ['CheckpointError', 'checkpoint_name', 'describe', 'load', 'load_inference',
           'save', 'shipped_checkpoint']

FORMAT = 'vdp-pidoc/1'


def checkpoint_name(mu, lam):
    return f'pidoc_mu{mu:g}_lam{lam:g}.pt'


def shipped_checkpoint(mu: float, lam: float) -> Path:
    """Path of the pretrained network for (mu, L) installed with the package."""
    return shipped_folder('vdp_pidoc') / checkpoint_name(mu, lam)


def save(path: str | Path, net, metadata: dict) -> None:
    """Write `net` (a PidocNet) and `metadata` as a PIDOC checkpoint."""
    write_checkpoint(path, FORMAT, net, metadata)


def read(path: str | Path, architecture: list[int] | None = None) -> tuple[dict, dict]:
    """(state dict of numpy arrays, metadata) of the PIDOC checkpoint at `path`, its
    architecture checked (against `architecture` where given); CheckpointError with a
    one-line reason otherwise."""
    state, metadata = read_checkpoint(path, FORMAT, 'PIDOC')
    layers = metadata.get('architecture', [])
    if architecture is not None and layers != list(architecture):
        raise CheckpointError(f'checkpoint: {path} holds a {layers} network, expected '
                              f'{list(architecture)}')
    if len(layers) < 3 or len(set(layers[1:-1])) != 1:
        raise CheckpointError(f'checkpoint: {path} has an unknown architecture {layers}')
    return state, metadata


def span(metadata: dict) -> tuple[float, float]:
    return 0.0, float(metadata['case']['t_end'])


def load(path: str | Path, architecture: list[int] | None = None) -> tuple:
    """(PidocNet, metadata) from `path`, for training; CheckpointError with a one-line
    reason otherwise."""
    from .network import PidocNet  # lazy: torch, which the node does without
    state, metadata = read(path, architecture)
    layers = metadata['architecture']
    net = PidocNet(depth=len(layers) - 2, width=layers[1], t_span=span(metadata))
    load_state(path, net, state)
    return net, metadata


def load_inference(path: str | Path) -> tuple[NumpyPidoc, dict]:
    """(the network in numpy, as the node evaluates it, metadata) from `path`, without
    torch; CheckpointError with a one-line reason otherwise."""
    state, metadata = read(path)
    return NumpyPidoc.of_state(path, state, metadata['architecture'], span(metadata)), \
        metadata


def describe(metadata):
    """One line on how a network was trained, for `vdp pidoc-info`."""
    case, loss = metadata['case'], metadata['final_loss']
    terms = ' '.join(f'{k} {v:.4g}' for k, v in loss.items())
    sittings = metadata.get('continued_from', 0) + 1
    return (f"mu={case['mu']:g} L={case['lam']:g} t=[0, {case['t_end']:g}] dt={case['dt']:g}: "
            f"{metadata['iterations']} iterations in {sittings} sitting(s), "
            f"{metadata['wall_s']:.0f} s wall, {metadata['cpu_s']:.0f} s CPU; "
            f"loss {sum(loss.values()):.5g} ({terms}); stop: {metadata['stop']}")
