"""The node of a plugin's control law (plugin.py): the controller node base over the law.

  plugin --controller NAME --ros-args ...   (ros2 run vdp_controllers plugin --controller pd)

One executable serves every plugin: the launcher starts it with the plugin's name, and
the composed mode and persistent graphs take the class that plugin_node_class makes.
"""

import argparse
import sys

from rclpy.utilities import remove_ros_args

from vdp_plant.errors import ParameterError
from vdp_plant.protocol import run_nodes

from .controller_node import ControllerNode
from .parameters import STEP
from .plugin import ENTRY_POINT_GROUP, find_controller_plugins, law_parameters


class PluginController(ControllerNode):
    """A controller node whose law is a plugin's class (`law_class`)."""

    law_class = None

    def make_force_law(self):
        values = self.declare(law_parameters(self.law_class))
        if getattr(self.law_class, 'holds_force_over_step', False):
            values.update(self.declare(STEP))
        try:
            self.law = self.law_class(mu=self.mu, lam=self.lam, **values)
        except ValueError as error:  # the law's own check of its parameters
            raise ParameterError(str(error)) from None
        return self.law.force

    def run_stats(self):
        stats = getattr(self.law, 'stats', None)
        return stats() if stats else {}


def plugin_node_class(name: str, law_class: type) -> type:
    """The node class of the plugin `name`, its node /NAME_controller."""
    return type(f'{name.capitalize()}PluginController', (PluginController,),
                {'controller': name, 'law_class': law_class})


def node_class_of(name: str) -> type:
    """The node class of the installed plugin `name` (its entry point, loaded)."""
    plugins, problems = find_controller_plugins({})
    if name not in plugins:
        clash = [p for p in problems if f'{name!r}' in p]
        raise ParameterError(clash[0] if clash else
                             f"controller: no plugin {name!r} installed (entry point group "
                             f"{ENTRY_POINT_GROUP}); installed: {', '.join(plugins) or 'none'}")
    return plugin_node_class(name, plugins[name].load())


def main(args=None):
    args = sys.argv if args is None else args
    parser = argparse.ArgumentParser(prog='plugin', description=__doc__.splitlines()[0])
    parser.add_argument('--controller', required=True, help="the plugin's name")
    options = parser.parse_args(remove_ros_args(args)[1:])
    try:
        node_class = node_class_of(options.controller)
    except ParameterError as error:
        print(f'error: {error}', file=sys.stderr)
        sys.exit(2)
    sys.exit(run_nodes([node_class], args))
