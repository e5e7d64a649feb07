"""The controllers of the project, the one place that maps each name to the rest.

A controller has one name ('ff', 'fb', 'c', 'pidoc', 'mpc', 'ampc', 'dpc', 'rl'): the
`--controller` choice, the executable (`ros2 run vdp_controllers c`), the node
(`/c_controller`) and, in capitals, its label in tables ('C').  The launcher starts
executables by (package, executable), exactly as `ros2 run` does; the composed mode
imports the node classes instead.

Controllers from other packages join them through the entry point group
`vdp.controllers` (vdp_controllers/plugin.py): each is started as
`ros2 run vdp_controllers plugin --controller NAME`.  A plugin whose name a built-in or
another package has taken, or that cannot be loaded, is left out, and `check_plugins()`
refuses to go on with its one-line problem.
"""

import importlib
import shlex
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache

from vdp_controllers.parameters import AMPC, COMMON, GAINS, MPC, STEP
from vdp_controllers.plugin import ExternalNode, find_controller_plugins, law_parameters
from vdp_controllers.plugin_node import plugin_node_class
from vdp_dpc import PARAMETERS as DPC
from vdp_pidoc import PARAMETERS as PIDOC
from vdp_plant.errors import ParameterError
from vdp_plant.parameters import PLANT_TIMEOUT
from vdp_plant.topics import MU_ESTIMATE, REFERENCE, controller_node
from vdp_rl import PARAMETERS as RL


@dataclass(frozen=True)
class ControllerSpec:
    name: str
    package: str
    node_class: str  # 'module:Class'
    uses_gains: bool
    extra_topics: tuple = ()  # step topics this controller adds, recorded too
    needs_dt: bool = False  # its model holds the force over the loop's step
    # its parameters the run sets to the loop's values (launcher/params_file.LOOP_VALUES)
    told: tuple = ()
    checkpoints: str = ''  # the module that loads its trained checkpoints, if it has any
    # {name: Parameter} its node declares beside every controller's (and the gains'):
    # the same table the node declares them from
    parameters: dict = field(default_factory=dict, hash=False, compare=False)
    description: str = ''  # for the command line's help

    def parameter_table(self) -> dict:
        """Every parameter its node declares: every controller's, the gains' where it has
        them, its own."""
        return {**COMMON, **PLANT_TIMEOUT, **(GAINS if self.uses_gains else {}),
                **self.parameters}

    @property
    def executable(self) -> str:
        return self.name

    @property
    def node_name(self) -> str:
        return controller_node(self.name)

    @property
    def label(self) -> str:
        return self.name.upper()

    @property
    def executable_package(self) -> str:
        """The package whose executable runs the node (`ros2 run PACKAGE EXECUTABLE`)."""
        return self.package

    @property
    def arguments(self) -> tuple:
        """The executable's own arguments, before the ROS ones."""
        return ()

    @property
    def composable(self) -> bool:
        """Whether its node class can join a composed process (a persistent graph)."""
        return True

    def load_class(self) -> type:
        module, name = self.node_class.split(':')
        return getattr(importlib.import_module(module), name)


@dataclass(frozen=True)
class PluginSpec(ControllerSpec):
    """A controller of another package, its law found by its entry point."""

    law_class: type = None

    @property
    def executable_package(self) -> str:
        return 'vdp_controllers'

    @property
    def executable(self) -> str:
        return 'plugin'

    @property
    def arguments(self) -> tuple:
        return ('--controller', self.name)

    def load_class(self) -> type:
        return plugin_node_class(self.name, self.law_class)


@dataclass(frozen=True)
class ExternalSpec(ControllerSpec):
    """A controller node of the user's own (any client library) that speaks the loop's
    topic contract (docs/protocol.md): started by the user, or by the launcher with
    `--controller-cmd`; its name and label are what its run info says."""

    @property
    def composable(self) -> bool:
        return False

    def load_class(self) -> type:
        raise ParameterError(f'composed: the {self.name} controller runs in a process of its '
                             'own; drop --composed')


@dataclass(frozen=True)
class DeclaredNodeSpec(ExternalSpec):
    """An external node declared once (vdp_controllers.plugin.ExternalNode): a controller
    like the others, started by the launcher with its command."""

    command: str = ''
    node: str = ''

    @property
    def node_name(self) -> str:
        return self.node or controller_node(self.name)


EXTERNAL = 'external'

BUILTIN = {spec.name: spec for spec in (
    ControllerSpec('ff', 'vdp_controllers', 'vdp_controllers.ff_node:FeedforwardController',
                   False, description='feed-forward'),
    ControllerSpec('fb', 'vdp_controllers', 'vdp_controllers.fb_node:FeedbackController', True,
                   description='linearized feedback'),
    ControllerSpec('c', 'vdp_controllers', 'vdp_controllers.c_node:CombinedController', True,
                   description='combined'),
    ControllerSpec('pidoc', 'vdp_pidoc', 'vdp_pidoc.pidoc_node:PidocController', True,
                   (REFERENCE,), checkpoints='vdp_pidoc.checkpoint', parameters=PIDOC,
                   description="the paper's physics-informed network"),
    ControllerSpec('mpc', 'vdp_controllers', 'vdp_controllers.mpc_node:MpcController', False,
                   needs_dt=True, told=('measurement_noise',), parameters=MPC,
                   description='model-predictive'),
    ControllerSpec('ampc', 'vdp_controllers', 'vdp_controllers.ampc_node:AdaptiveMpcController',
                   False, (MU_ESTIMATE,), needs_dt=True,
                   told=('delay_steps', 'force_limit', 'measurement_noise'),
                   parameters={**MPC, **AMPC}, description='adaptive MPC'),
    ControllerSpec('dpc', 'vdp_dpc', 'vdp_dpc.dpc_node:DpcController', False, needs_dt=True,
                   checkpoints='vdp_dpc.checkpoint', parameters=DPC,
                   description='learned policy'),
    ControllerSpec('rl', 'vdp_rl', 'vdp_rl.rl_node:RlController', False, needs_dt=True,
                   checkpoints='vdp_rl.checkpoint', parameters=RL,
                   description='model-free policy (SAC)'),
)}
EXTERNAL_SPEC = ExternalSpec(EXTERNAL, 'vdp_bringup', '', False,
                             description='a node of your own: docs/protocol.md')


def _plugins():
    """({name: PluginSpec} of the installed plugins that load, [one-line problem])."""
    taken = {**{name: spec.package for name, spec in BUILTIN.items()},
             EXTERNAL: 'vdp_bringup (a node of your own, docs/protocol.md)'}
    found, problems = find_controller_plugins(taken)
    specs = {}
    for name, plugin in found.items():
        try:
            law_class = plugin.load()
            if isinstance(law_class, ExternalNode):
                specs[name] = declared_node(name, plugin, law_class)
                continue
            needs_dt = bool(getattr(law_class, 'holds_force_over_step', False))
            parameters = {**law_parameters(law_class), **(STEP if needs_dt else {})}
        except Exception as error:  # noqa: BLE001 - another package's code: say why, go on
            problems.append(f'controller: the plugin {name!r} of package {plugin.package} '
                            f'cannot be loaded ({plugin.target}): '
                            f'{type(error).__name__}: {str(error).splitlines()[0]}')
            continue
        specs[name] = PluginSpec(
            name, plugin.package, plugin.target, False, needs_dt=needs_dt,
            parameters=parameters, description=f'a plugin of {plugin.package}',
            law_class=law_class)
    return specs, problems


def declared_node(name: str, plugin, node: 'ExternalNode') -> DeclaredNodeSpec:
    try:
        shlex.split(node.command)
    except ValueError as error:
        raise ParameterError(f'controller: the external node {name!r} of package '
                             f'{plugin.package}: cannot split its command: {error}') from None
    return DeclaredNodeSpec(name, plugin.package, '', False, command=node.command,
                            node=node.node, description=f'a node of {plugin.package}')


@cache
def _registry() -> tuple[dict, list[str]]:
    """({name: spec} of every controller, [one-line plugin problem]), found once."""
    plugins, problems = _plugins()
    return {**BUILTIN, **plugins, EXTERNAL: EXTERNAL_SPEC}, problems


class ControllerRegistry(Mapping):
    """{name: ControllerSpec}: the built-ins, the plugins of `vdp.controllers` (looked for
    when the registry is first asked, not when this module is imported), and `external`;
    `nodes_only` leaves out the external, whose node the project does not start."""

    def __init__(self, nodes_only: bool = False):
        self.nodes_only = nodes_only

    def _specs(self) -> dict:
        specs = _registry()[0]
        return {n: s for n, s in specs.items() if n != EXTERNAL} if self.nodes_only else specs

    def __getitem__(self, name):
        return self._specs()[name]

    def __iter__(self):
        return iter(self._specs())

    def __len__(self):
        return len(self._specs())


CONTROLLERS = ControllerRegistry()
# The controllers whose node the project starts: every one but the external.
NODE_CONTROLLERS = ControllerRegistry(nodes_only=True)


def __getattr__(name):
    """PLUGINS and PLUGIN_PROBLEMS, found when first asked for."""
    if name == 'PLUGINS':
        return {n: s for n, s in _registry()[0].items() if isinstance(s, PluginSpec)}
    if name == 'PLUGIN_PROBLEMS':
        return list(_registry()[1])
    raise AttributeError(name)


def check_plugins() -> None:
    """A ParameterError (exit 2) with the first plugin problem, if there is one."""
    problems = _registry()[1]
    if problems:
        raise ParameterError(problems[0])


def label(controller: str) -> str:
    """How tables and figures name a controller: 'C' for 'c', and an external node's own
    name upper-cased too ('MINE')."""
    return CONTROLLERS[controller].label if controller in CONTROLLERS else controller.upper()


def node_name(controller: str) -> str:
    """The node of a controller given by its name ('c') or already as a node name."""
    return CONTROLLERS[controller].node_name if controller in CONTROLLERS else controller


# (package, executable) of each plant a run can have, by the `plant` axis's value: the
# Python node, the reference everywhere, and the C one on rcl (vdp_native), which runs the
# ideal loop on the wall clock (docs/real-time.md).
PLANTS = {'python': ('vdp_plant', 'plant'), 'native': ('vdp_native', 'native_plant')}
# (package, executable) of the other processes of a run.
RECORDER = ('vdp_plant', 'recorder')
COMPOSED = ('vdp_bringup', 'composed')
WORKER = ('vdp_bringup', 'worker')  # a persistent graph: composed runs one after another
