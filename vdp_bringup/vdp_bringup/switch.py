"""Switch the active controller of a running loop, as ros2_control's switch_controller does:
the plant's `active_controller` parameter is set through its parameter service, and the
plant hands over at the next step boundary."""

import rclpy
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from vdp_plant.errors import ParameterError, RunError

from .controllers import node_name as controller_node_name


def switch_controller(controller: str, plant: str = '/plant', timeout: float = 5.0) -> str:
    """Make `controller` ('ff', 'fb', 'c', ... or a node name) the active one, in the
    current ROS domain."""
    node_name = controller_node_name(controller)
    rclpy.init()
    try:
        node = rclpy.create_node('vdp_switch')
        client = AsyncParameterClient(node, plant)
        if not client.wait_for_services(timeout_sec=timeout):
            raise RunError(f'plant: no node {plant} answers in this ROS domain '
                                 f'within {timeout:g} s')
        future = client.set_parameters([Parameter('active_controller', value=node_name)])
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
        if not future.done():
            raise RunError(f'plant: {plant} did not answer the switch within {timeout:g} s')
        result = future.result().results[0]
        if not result.successful:
            raise ParameterError(f'controller: {plant} refused the switch: {result.reason}')
        node.destroy_node()
        return node_name
    finally:
        rclpy.try_shutdown()
