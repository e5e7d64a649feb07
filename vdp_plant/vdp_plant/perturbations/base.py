"""What a perturbation of the loop is: a wrapper on the sensor (what the controller sees),
the actuator (what acts of its command) or the load (a force added at the plant), with its
settings declared once.  The plant node declares each setting as a parameter, the direct
loop builds the same objects from the same values, and the layers above derive from the
same declarations their command-line options, sweep axes, launch arguments and the
variant a bag records (docs/architecture.md)."""

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from ..parameters import ros_type

# The stages, in the order a step applies them: the measurement, then the command's way to
# the plant (what acts is recorded as the state's effort), then the load.
STAGES = ('sensor', 'actuator', 'load')


@dataclass(frozen=True)
class Setting:
    """One parameter of a perturbation: a parameter of the plant node (its ROS type the
    default's), an argument of the perturbation's constructor, and, unless the perturbation
    says otherwise, an axis of its own."""

    name: str
    default: Any
    description: str
    check: Callable[[Any], Any]  # a value -> the checked value, or ParameterError
    title: str = ''  # its axis's title on the robustness figures, if it has a size there
    robustness: bool = False  # its axis is one of the robustness map's

    @property
    def ros_type(self) -> str:
        return ros_type(self.default)


@dataclass(frozen=True)
class Axis:
    """A loop variable as a user varies it: a `vdp run` option (--name-with-dashes), a
    launch argument, a sweep axis and a key of the variant a bag records."""

    name: str
    default: Any
    help: str
    parse: Callable[[Any], Any]  # text (command line, sweep) or a YAML value -> the value
    metavar: str | None = None
    # The value as the recorded variant and run names show it ('step:0.5:20:1').
    text: Callable[[Any], Any] = field(default=lambda value: value)
    title: str = ''  # on the robustness figures, for an axis with a size
    size: Callable[[Any], float] | None = None  # its size on those figures
    robustness: bool = False  # an axis of the robustness map


class Perturbation:
    """The base of a perturbation, built-in or a user's (entry point group
    `vdp.perturbations`, docs/plugins.md).  A subclass declares `name`, `stage` and
    `settings`; its constructor takes the settings' values as keyword arguments named as
    the settings.  A sensor stage overrides `measure`, the others `act`.  `active` is False
    for the values that change nothing: the loop then skips it, and its axes stay out of
    the recorded variant."""

    name: ClassVar[str]
    stage: ClassVar[str]
    settings: ClassVar[tuple[Setting, ...]] = ()
    # Where the user's axes are not the settings one for one (a disturbance is one axis
    # of four settings), the class declares them and the two conversions below.
    axes: ClassVar[tuple[Axis, ...] | None] = None

    @property
    def active(self) -> bool:
        return True

    def measure(self, t: float, x: float, v: float) -> tuple[float, float]:
        """What the controller sees of the state (x, v) at t (sensor stage)."""
        return x, v

    def act(self, t: float, dt: float, force: float) -> float:
        """The force over the step [t, t + dt) given `force` (actuator and load stages)."""
        return force

    @classmethod
    def declared_axes(cls) -> tuple[Axis, ...]:
        if cls.axes is not None:
            return cls.axes
        return tuple(Axis(s.name, s.default, s.description, s.check, title=s.title,
                          size=float if s.title else None, robustness=s.robustness)
                     for s in cls.settings)

    @classmethod
    def settings_from_axes(cls, values: Mapping[str, Any]) -> dict[str, Any]:
        """{setting: value} from {axis: value} (the axes' defaults where absent)."""
        return {axis.name: values.get(axis.name, axis.default) for axis in cls.declared_axes()}

    @classmethod
    def axes_from_settings(cls, settings: Mapping[str, Any]) -> dict[str, Any]:
        """{axis: value} from the settings recorded in a bag (defaults where absent)."""
        return {s.name: settings.get(s.name, s.default) for s in cls.settings}

    @classmethod
    def from_settings(cls, settings: Mapping[str, Any]) -> 'Perturbation':
        return cls(**{s.name: settings.get(s.name, s.default) for s in cls.settings})
