"""The controllers of the project, the one place that maps each name to the rest.

A controller has one name ('ff', 'fb', 'c', 'pidoc', 'mpc', 'dpc'): the `--controller` choice, the
executable (`ros2 run vdp_controllers c`), the node (`/c_controller`) and, in capitals,
its label in tables ('C').  The launcher starts executables by (package, executable),
exactly as `ros2 run` does; the composed mode imports the node classes instead.
"""

import importlib
from dataclasses import dataclass

from vdp_plant.topics import REFERENCE, controller_node


@dataclass(frozen=True)
class ControllerSpec:
    name: str
    package: str
    node_class: str  # 'module:Class'
    uses_gains: bool
    extra_topics: tuple = ()  # step topics this controller adds, recorded too
    needs_dt: bool = False  # its model holds the force over the loop's step
    checkpoints: str = ''  # the module that loads its trained checkpoints, if it has any

    @property
    def executable(self) -> str:
        return self.name

    @property
    def node_name(self) -> str:
        return controller_node(self.name)

    @property
    def label(self) -> str:
        return self.name.upper()

    def load_class(self) -> type:
        module, name = self.node_class.split(':')
        return getattr(importlib.import_module(module), name)


CONTROLLERS = {spec.name: spec for spec in (
    ControllerSpec('ff', 'vdp_controllers', 'vdp_controllers.ff_node:FeedforwardController',
                   False),
    ControllerSpec('fb', 'vdp_controllers', 'vdp_controllers.fb_node:FeedbackController', True),
    ControllerSpec('c', 'vdp_controllers', 'vdp_controllers.c_node:CombinedController', True),
    ControllerSpec('pidoc', 'vdp_pidoc', 'vdp_pidoc.pidoc_node:PidocController', True,
                   (REFERENCE,), checkpoints='vdp_pidoc.checkpoint'),
    ControllerSpec('mpc', 'vdp_controllers', 'vdp_controllers.mpc_node:MpcController', False,
                   needs_dt=True),
    ControllerSpec('dpc', 'vdp_dpc', 'vdp_dpc.dpc_node:DpcController', False, needs_dt=True,
                   checkpoints='vdp_dpc.checkpoint'),
)}


def label(controller: str) -> str:
    """How tables and figures name a controller: 'C' for 'c'; an unknown name as it is."""
    return CONTROLLERS[controller].label if controller in CONTROLLERS else controller


def node_name(controller: str) -> str:
    """The node of a controller given by its name ('c') or already as a node name."""
    return CONTROLLERS[controller].node_name if controller in CONTROLLERS else controller


# (package, executable) of the other processes of a run.
PLANT = ('vdp_plant', 'plant')
RECORDER = ('vdp_plant', 'recorder')
COMPOSED = ('vdp_bringup', 'composed')
WORKER = ('vdp_bringup', 'worker')  # a persistent graph: composed runs one after another
