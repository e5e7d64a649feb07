"""The recorder's drained subscriptions (vdp_plant/drained.py): every message of a topic
reaches its callback once, in order, through the drain alone (the executor does not see
the subscription), and the node is destroyed with them."""

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.serialization import deserialize_message

from helpers import wait_for
from vdp_bringup.launcher.domains import domain_lease
from vdp_plant.drained import DrainedSubscriptions
from vdp_plant.protocol import STEP_QOS, LoopNode, state_message, write_state
from vdp_plant.topics import STATE


def test_every_message_comes_once_in_order_through_the_drain_alone():
    with domain_lease() as domain:
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        try:
            node = LoopNode('drained_test', context=context)
            taken = []
            drained = DrainedSubscriptions(node, period_s=0.005)
            drained.subscribe(type(state_message()), STATE, STEP_QOS, taken.append)
            assert list(node.subscriptions) == []  # nothing for the executor to dispatch
            publisher = node.create_publisher(type(state_message()), STATE, STEP_QOS)
            executor = EventsExecutor(context=context)
            executor.add_node(node)
            wait_for(lambda: publisher.get_subscription_count() == 1, 10)
            message = state_message()
            for k in range(2000):
                publisher.publish(write_state(message, k * 1_000_000, float(k), 0.0))

            def spun_all():
                executor.spin_once(timeout_sec=0.01)
                return len(taken) >= 2000
            wait_for(spun_all, 20)
            positions = [deserialize_message(raw, type(message)).position[0] for raw in taken]
            assert positions == [float(k) for k in range(2000)]
            drained.destroy()
            node.destroy_node()  # returns: the subscriptions no longer hold the node
            executor.shutdown()
        finally:
            rclpy.try_shutdown(context=context)
