"""Bring your own controller: a control law in a package of your own, found by its entry
point, put on the loop by the project's controller node.

A user's ament_python package declares, in its setup.py,

    entry_points={'vdp.controllers': ['pd = my_pkg.law:PdLaw']}

and, once its overlay is sourced, `vdp run --controller pd`, the launch file, sweeps and
the report take `pd` as they take `c`.  The law is a class like

    class PdLaw(ControlLaw):
        parameters = {'kp': Parameter(2.0, 'proportional gain')}

        def __init__(self, mu, lam, kp):
            self.mu, self.lam, self.kp = mu, lam, kp

        def force(self, t, x, v):
            return ...

`mu` is the controller's model of the plant's mu, `lam` the amplitude L of the desired
trajectory x_d = L sin t; each of `parameters` becomes a ROS parameter of the node
`/pd_controller` (its type the default's).  `force(t, x, v)` answers each state; the
optional `stats()` returns more numbers of the run for the bag.  The node
(plugin_node.py) does the rest: the loop protocol, the desired trajectory, parameter
checks, run info, compute timing, and the end of the run.  Bad parameter values: raise
ParameterError (or ValueError) with a line naming the parameter; the run is refused
with it, exit 2.  See docs/plugins.md.
"""

from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from typing import Any, ClassVar

from vdp_plant.errors import ParameterError

ENTRY_POINT_GROUP = 'vdp.controllers'
# The ROS parameter type of a default value, for parameter files and their checks.
ROS_TYPES = {bool: 'bool', int: 'integer', float: 'double', str: 'string'}


@dataclass(frozen=True)
class Parameter:
    """A parameter of a control law: its default (which gives its ROS type) and what it
    means."""

    default: Any
    description: str

    def ros_type(self) -> str:
        if isinstance(self.default, (list, tuple)):
            items = {ROS_TYPES.get(type(item)) for item in self.default}
            if len(items) != 1 or None in items:
                raise TypeError('a list default must hold items of one type')
            return f'{items.pop()}[]'
        if type(self.default) not in ROS_TYPES:
            raise TypeError(f'default {self.default!r}: must be bool, int, float, str or a '
                            'list of one of them')
        return ROS_TYPES[type(self.default)]


class ControlLaw:
    """The base of a user's control law (subclassing it is optional: the node reads only
    `parameters`, `holds_force_over_step`, `force` and `stats`)."""

    parameters: ClassVar[dict[str, Parameter]] = {}
    # True where the law's model holds the force over the loop's step: the node then
    # declares `dt` too and passes it as the keyword argument dt.
    holds_force_over_step: ClassVar[bool] = False

    def force(self, t: float, x: float, v: float) -> float:
        raise NotImplementedError

    def stats(self) -> dict:
        """More numbers of the run (JSON), recorded in the bag's vdp.stats.controller."""
        return {}


@dataclass(frozen=True)
class Plugin:
    name: str
    target: str  # 'module:Class', the entry point's value
    package: str  # the distribution that declares it

    def load(self) -> type:
        return EntryPoint(self.name, self.target, ENTRY_POINT_GROUP).load()


def find_plugins(builtin: dict[str, str]) -> tuple[dict[str, Plugin], list[str]]:
    """({name: Plugin} of the entry points of ENTRY_POINT_GROUP, [one-line problem]):
    a name taken by a built-in (`builtin`: {name: package}) or by two packages is a
    problem, and is not a plugin."""
    by_name = {}
    for entry in entry_points(group=ENTRY_POINT_GROUP):
        package = entry.dist.name if entry.dist else '?'
        by_name.setdefault(entry.name, {})[package] = entry.value  # one per package
    found, problems = {}, []
    for name, declared in sorted(by_name.items()):
        packages = sorted(declared)
        if name in builtin:
            problems.append(f'controller: the plugin {name!r} of package {packages[0]} '
                            f'clashes with the built-in {name!r} of {builtin[name]}; rename '
                            'the plugin')
        elif len(packages) > 1:
            problems.append(f'controller: the plugin {name!r} is declared by two packages, '
                            f'{packages[0]} and {packages[1]}; rename one')
        else:
            found[name] = Plugin(name, declared[packages[0]], packages[0])
    return found, problems


def law_parameters(law_class: type) -> dict[str, Parameter]:
    """The law's declared parameters, checked: a ParameterError names a bad one."""
    parameters = getattr(law_class, 'parameters', {})
    for name, parameter in parameters.items():
        if not isinstance(parameter, Parameter):
            raise ParameterError(f'{law_class.__name__}.parameters[{name!r}]: must be a '
                                 'vdp_controllers.plugin.Parameter')
        try:
            parameter.ros_type()
        except TypeError as error:
            raise ParameterError(f'{law_class.__name__}.parameters[{name!r}]: {error}') from None
    return parameters
