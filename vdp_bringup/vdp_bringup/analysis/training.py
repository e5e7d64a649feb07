"""What the learned controllers' checkpoints say of their training: its wall time (the
computation table's) and, for the learned feedback policies, its TrainingSummary (the
training table's), both from one read of each checkpoint's metadata through the
controller's checkpoint module."""

import functools
import importlib

from ..controllers import CONTROLLERS


@functools.lru_cache(maxsize=256)  # every run of a case shares its checkpoint
def checkpoint_metadata(controller: str, checkpoint: str):
    """(the controller's checkpoint module, the checkpoint's metadata), or None for a
    controller without checkpoints or a checkpoint that cannot be read."""
    module = CONTROLLERS[controller].checkpoints if controller in CONTROLLERS else ''
    if not module or not checkpoint:
        return None
    loader = importlib.import_module(module)
    try:
        return loader, loader.load(checkpoint)[1]
    except Exception:  # noqa: BLE001 - moved or unreadable: the tables say nothing of it
        return None


def training_summary(controller: str, checkpoint: str):
    """How a learned feedback policy's checkpoint was trained (its checkpoint module's
    `training_summary`, a TrainingSummary); None for a controller without one, or a
    checkpoint that cannot be read."""
    found = checkpoint_metadata(controller, checkpoint)
    summarize = getattr(found[0], 'training_summary', None) if found else None  # not PIDOC
    return summarize(found[1]) if summarize else None


def training_time(controller: str, checkpoint: str) -> float:
    """Wall seconds a learned controller's network took to train, from its checkpoint's
    metadata; NaN where there is none."""
    found = checkpoint_metadata(controller, checkpoint)
    return float(found[1].get('wall_s', float('nan'))) if found else float('nan')
