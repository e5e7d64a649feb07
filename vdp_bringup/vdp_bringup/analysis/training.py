"""What the learned controllers' checkpoints say of their training: its wall time (the
computation table's) and, for the learned feedback policies, its TrainingSummary (the
training table's), read through each controller's checkpoint module."""

import functools
import importlib

from ..controllers import CONTROLLERS


@functools.lru_cache(maxsize=256)
def training_summary(controller: str, checkpoint: str):
    """How a learned feedback policy's checkpoint was trained (its checkpoint module's
    `training_summary`, a TrainingSummary); None for a controller without one, or a
    checkpoint that cannot be read."""
    module = CONTROLLERS[controller].checkpoints if controller in CONTROLLERS else ''
    loader = importlib.import_module(module) if module else None
    summarize = getattr(loader, 'training_summary', None)  # PIDOC's network has none
    if summarize is None or not checkpoint:
        return None
    try:
        metadata = loader.load(checkpoint)[1]
    except Exception:  # noqa: BLE001 - moved or unreadable: the table has no row for it
        return None
    return summarize(metadata)


@functools.lru_cache(maxsize=256)  # every run of a case shares its checkpoint
def training_time(controller: str, checkpoint: str) -> float:
    """Wall seconds a learned controller's network took to train, from its checkpoint's
    metadata (the checkpoint module of the controller loads it)."""
    try:
        loader = importlib.import_module(CONTROLLERS[controller].checkpoints)
        return float(loader.load(checkpoint)[1]['wall_s'])
    except Exception:  # noqa: BLE001 - the table then shows no training time
        return float('nan')
