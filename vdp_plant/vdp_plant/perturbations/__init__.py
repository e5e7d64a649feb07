"""The loop's perturbations, applied by the plant node and the direct loop alike, pure and
seeded: a perturbed run is as reproducible as an ideal one, and zero perturbation changes
nothing.  Each is one file: sensor noise and quantization on what the controller sees, the
delay and the force limit between its command and the plant, a disturbance at the plant.
A user's own plugs in through the entry point group `vdp.perturbations`."""

from .base import STAGES, Axis, Perturbation, Setting
from .delay import Delay
from .disturbance import DISTURBANCES, Disturbance, disturbance_text, parse_disturbance
from .force_limit import ForceLimit
from .noise import SensorNoise
from .quantization import Quantization
from .registry import (
    ENTRY_POINT_GROUP,
    Perturbations,
    check_perturbation_plugins,
    perturbation_classes,
    perturbation_settings,
)

__all__ = ['DISTURBANCES', 'ENTRY_POINT_GROUP', 'STAGES', 'Axis', 'Delay', 'Disturbance',
           'ForceLimit', 'Perturbation', 'Perturbations', 'Quantization', 'SensorNoise',
           'Setting', 'check_perturbation_plugins', 'disturbance_text', 'parse_disturbance',
           'perturbation_classes', 'perturbation_settings']
