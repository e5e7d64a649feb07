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
from typing import ClassVar

from vdp_plant.errors import ParameterError
from vdp_plant.parameters import Parameter
from vdp_plant.plugins import Plugin, find_plugins

ENTRY_POINT_GROUP = 'vdp.controllers'
__all__ = ['ENTRY_POINT_GROUP', 'ControlLaw', 'ExternalNode', 'Parameter', 'Plugin',
           'find_controller_plugins', 'law_parameters']


@dataclass(frozen=True)
class ExternalNode:
    """A controller node of the user's own, in any client library, that speaks the loop's
    topic contract (docs/protocol.md), declared once so that its name goes wherever a
    controller's does (vdp run, sweeps, the report, switching, vdp check-controller):

        entry_points={'vdp.controllers': ['mine = my_pkg.declare:MINE']}
        MINE = ExternalNode('ros2 run my_pkg my_node', node='my_controller')

    The launcher starts `command` with `--ros-args -p mu:=.. -p lam:=.. -p use_sim_time:=true`
    appended, in processes of its own (it cannot be composed).  `node` is the name the node
    gives itself (the plant hands it the steps it is to answer by that name)."""

    command: str
    node: str = ''  # '': NAME_controller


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


def find_controller_plugins(builtin: dict[str, str]) -> tuple[dict[str, Plugin], list[str]]:
    """({name: Plugin} of the entry points of ENTRY_POINT_GROUP, [one-line problem]):
    a name taken by a built-in (`builtin`: {name: package}) or by two packages is a
    problem, and is not a plugin."""
    return find_plugins(ENTRY_POINT_GROUP, 'controller', builtin)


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
