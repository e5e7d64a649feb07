"""The perturbations a loop knows, in the order they apply: the built-ins, then those of
outside packages (entry point group `vdp.perturbations`), found once, when first asked.
`Perturbations` is one run's chain of them, the same object in the plant node and in the
direct loop."""

from collections.abc import Mapping
from functools import cache
from typing import Any

from ..errors import ParameterError
from ..parameters import ros_type
from ..plugins import find_plugins
from .base import STAGES, Perturbation, Setting
from .delay import Delay
from .disturbance import Disturbance
from .force_limit import ForceLimit
from .noise import SensorNoise
from .quantization import Quantization

ENTRY_POINT_GROUP = 'vdp.perturbations'
# Within a stage, in this order: the noise is sensed, then quantized; the command is
# delayed, then limited.
BUILTIN: tuple[type[Perturbation], ...] = (SensorNoise, Quantization, Delay, ForceLimit,
                                           Disturbance)


@cache
def _discovered() -> tuple[tuple[type[Perturbation], ...], tuple[str, ...]]:
    """(the plugins' classes that load and declare themselves well, [one-line problem])."""
    taken = {cls.name: 'vdp_plant' for cls in BUILTIN}
    settings_taken = {s.name: cls.name for cls in BUILTIN for s in cls.settings}
    found, problems = find_plugins(ENTRY_POINT_GROUP, 'perturbation', taken)
    classes = []
    for name, plugin in found.items():
        try:
            cls = plugin.load()
            problem = declaration_problem(cls, name, settings_taken)
        except Exception as error:  # noqa: BLE001 - another package's code: say why, go on
            problem = (f'perturbation: the plugin {name!r} of package {plugin.package} cannot '
                       f'be loaded ({plugin.target}): {type(error).__name__}: '
                       f'{str(error).splitlines()[0]}')
        if problem:
            problems.append(problem)
            continue
        settings_taken.update({s.name: name for s in cls.settings})
        classes.append(cls)
    return tuple(classes), tuple(problems)


def declaration_problem(cls: type, name: str, settings_taken: dict[str, str]) -> str | None:
    """What is wrong with a plugin's class, in one line; None if nothing."""
    where = f'perturbation: the plugin {name!r}'
    if not (isinstance(cls, type) and issubclass(cls, Perturbation)):
        return f'{where} must be a subclass of vdp_plant.perturbations.Perturbation'
    if getattr(cls, 'name', None) != name:
        return f'{where}: its class says name = {getattr(cls, "name", None)!r}; it must be {name!r}'
    if getattr(cls, 'stage', None) not in STAGES:
        return f"{where}: stage must be one of {', '.join(STAGES)}, got {cls.stage!r}"
    for setting in cls.settings:
        if not isinstance(setting, Setting):
            return f'{where}: each of settings must be a vdp_plant.perturbations.Setting'
        if setting.name in settings_taken:
            return (f'{where}: its setting {setting.name!r} clashes with that of the '
                    f'perturbation {settings_taken[setting.name]!r}; rename it')
        try:
            ros_type(setting.default)
        except TypeError as error:
            return f'{where}: setting {setting.name!r}: {error}'
    return None


def perturbation_classes() -> tuple[type[Perturbation], ...]:
    """Every perturbation, built-in then plugged in, in the order it applies."""
    classes = BUILTIN + _discovered()[0]
    return tuple(sorted(classes, key=lambda cls: STAGES.index(cls.stage)))


def check_perturbation_plugins() -> None:
    """A ParameterError (exit 2) with the first plugin problem, if there is one."""
    problems = _discovered()[1]
    if problems:
        raise ParameterError(problems[0])


def perturbation_settings() -> tuple[Setting, ...]:
    """Every perturbation's settings: the plant's parameters of its perturbations."""
    return tuple(s for cls in perturbation_classes() for s in cls.settings)


class Perturbations:
    """One run's perturbations, applied each step in their declared order; the inactive
    ones (zero noise, no limit) are left out, so an ideal loop computes what it always did."""

    def __init__(self, perturbations=(), settings: Mapping[str, Any] | None = None):
        self.items = [p for p in perturbations if p is not None and p.active]
        self.settings = dict(settings or {})  # what they were built from, if known
        self._sensor = [p for p in self.items if p.stage == 'sensor']
        self._actuator = [p for p in self.items if p.stage == 'actuator']
        self._load = [p for p in self.items if p.stage == 'load']

    @classmethod
    def from_settings(cls, settings: Mapping[str, Any]) -> 'Perturbations':
        """The chain of every known perturbation, from {setting: value} (defaults where
        absent), each value checked by its perturbation."""
        return cls((p.from_settings(settings) for p in perturbation_classes()), settings)

    def variant(self) -> dict[str, Any]:
        """{axis: value} of the active perturbations, as a bag's variant shows them: the
        plant announces it in its run info, so that a bag says its perturbations to a reader
        that does not have a plugged-in one installed."""
        variant = {}
        for perturbation in self.items:
            cls = type(perturbation)
            values = cls.axes_from_settings(self.settings)
            variant.update({axis.name: axis.text(values[axis.name])
                            for axis in cls.declared_axes()})
        return variant

    @property
    def changes_measurement(self) -> bool:
        """Whether the controller sees anything but the true state: the plant then
        publishes the true state too, and the recorder records it."""
        return bool(self._sensor)

    def measure(self, t: float, x: float, v: float) -> tuple[float, float]:
        for perturbation in self._sensor:
            x, v = perturbation.measure(t, x, v)
        return x, v

    def actuate(self, t: float, dt: float, command: float) -> float:
        """The force the actuator applies over [t, t + dt) given the command for t: what
        the next state's effort records."""
        for perturbation in self._actuator:
            command = perturbation.act(t, dt, command)
        return command

    def load(self, t: float, dt: float, applied: float) -> float:
        """The force on the plant over [t, t + dt): the applied one and the load's."""
        for perturbation in self._load:
            applied = perturbation.act(t, dt, applied)
        return applied
