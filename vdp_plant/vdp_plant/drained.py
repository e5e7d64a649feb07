"""Subscriptions taken in batches on a timer, outside the executor: how the recorder reads
the step topics over DDS.

The recorder reads every step message of the run (five a step on the wall clock: /clock,
the state, the timing, the command, the desired trajectory), and rclpy's executor costs
about 25 us of CPU to dispatch each one to a callback (measured here at 20,000 messages a
second). Taken in a loop from subscriptions the executor does not see, the same message
costs 12-18 us. Nothing waits for it: a reliable writer's samples are acknowledged when
they reach the reader's history, not when the node takes them, so the loop is not held up
by the period.  rclpy has no public way to make a subscription its executor does not see:
this builds one from rclpy's own binding, as Node.create_subscription does.
"""

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.type_support import check_is_valid_msg_type

DRAIN_PERIOD_S = 0.005  # at 5 kHz, 25 messages a topic each time


class DrainedSubscriptions:
    """Raw subscriptions of one node, each message handed to its callback in arrival order
    within its topic by `drain()`, which a wall timer of the node calls every `period_s`."""

    def __init__(self, node, period_s: float = DRAIN_PERIOD_S):
        self._node = node
        self._subscriptions = []  # (rclpy's subscription, message type, callback)
        self._timer = node.wall_timer(period_s, self.drain)

    def subscribe(self, msg_type, topic: str, qos, callback) -> None:
        """`callback(raw)` gets each serialized message of `topic` from now on."""
        check_is_valid_msg_type(msg_type)  # imports its type support
        with self._node.handle:
            handle = _rclpy.Subscription(self._node.handle, msg_type, topic,
                                         qos.get_c_qos_profile())
        self._subscriptions.append((handle, msg_type, callback))

    def drain(self) -> None:
        """Hand every message that has arrived to its callback."""
        for handle, msg_type, callback in self._subscriptions:
            while (taken := handle.take_message(msg_type, True)) is not None:
                callback(taken[0])

    def destroy(self) -> None:
        """Release the subscriptions: the node cannot be destroyed while they hold it."""
        for handle, _, _ in self._subscriptions:
            handle.destroy_when_not_in_use()
        self._subscriptions = []
