"""Plant, controller and recorder in one process on one executor.

Like ROS 2 composition: the same node classes, still talking over ROS
topics, but without process hops between them.  Usage:
  composed --controller ff --ros-args --params-file run.yaml
"""

import argparse
import sys

from rclpy.utilities import remove_ros_args

from vdp_plant.plant_node import PlantNode
from vdp_plant.protocol import run_nodes
from vdp_plant.recorder_node import RecorderNode

from .controllers import CONTROLLERS


def graph(args):
    """The node classes of a composed graph from its command line: recorder, the
    controllers, plant."""
    parser = argparse.ArgumentParser(prog='composed', description=__doc__.splitlines()[0])
    parser.add_argument('--controller', choices=sorted(CONTROLLERS), required=True,
                        action='append', help='repeat for controllers side by side')
    options = parser.parse_args(remove_ros_args(args)[1:])
    controllers = [CONTROLLERS[name].load_class() for name in dict.fromkeys(options.controller)]
    return [RecorderNode, *controllers, PlantNode]


def main(args=None):
    args = sys.argv if args is None else args
    sys.exit(run_nodes(graph(args), args))
