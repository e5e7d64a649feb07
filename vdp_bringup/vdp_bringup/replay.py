"""Replay a recorded run on its topics, with /clock, like `ros2 bag play --clock`.

Messages go out serialized, exactly as recorded, paced by their recorded time
(`rate` times real time; 0 = as fast as possible), with each topic's original
QoS.  The run's timings in the bag's metadata go out on /vdp/run_stats at the
end, so a recorder fed by the replay writes the same bag.
"""

import time
from collections.abc import Callable

import rclpy
import rclpy.duration
from rosbags.rosbag2 import Reader
from std_msgs.msg import String

from vdp_plant.bag import custom_data
from vdp_plant.errors import ParameterError
from vdp_plant.protocol import LATCHED_QOS, json_message, message_type, qos_for
from vdp_plant.run_info import stats_key
from vdp_plant.topics import RUN_STATS, TOPIC_TYPES

MATCH_SETTLE_S = 0.5  # after the writers see their readers, for the readers to see them


def replay(bag: str, rate: float = 1.0, topics: list[str] | None = None, wait_for: int = 0,
           wait_timeout: float = 30.0, log: Callable[[str], None] = print) -> int:
    """Publish the bag's messages in the current ROS domain; returns how many."""
    try:
        reader = Reader(bag)
        reader.open()
    except Exception as error:  # noqa: BLE001 - any unreadable bag is refused alike
        raise ParameterError(f'bag: cannot read {bag}: {error}') from None
    selected = [c for c in reader.connections if topics is None or c.topic in topics]
    unknown = sorted({c.topic for c in selected if c.topic not in TOPIC_TYPES})
    if unknown:
        log(f'replay: skipping topics of unknown type: {", ".join(unknown)}')
    selected = [c for c in selected if c.topic in TOPIC_TYPES]
    if not selected:
        raise ParameterError(f'topics: none of the requested topics is in {bag}')
    rclpy.init()
    try:
        node = rclpy.create_node('replay')
        publishers = {c.topic: node.create_publisher(message_type(c.topic), c.topic,
                                                     qos_for(c.topic)) for c in selected}
        stats = node.create_publisher(String, RUN_STATS, LATCHED_QOS)
        deadline = time.monotonic() + wait_timeout
        while wait_for and min(p.get_subscription_count() for p in publishers.values()) < \
                wait_for:
            if time.monotonic() > deadline:
                raise ParameterError(f'wait_for: fewer than {wait_for} subscribers after '
                                     f'{wait_timeout:g} s')
            time.sleep(0.01)
        if wait_for:
            time.sleep(MATCH_SETTLE_S)
        count, started, first = 0, time.monotonic(), None
        for connection, time_ns, raw in reader.messages(connections=selected):
            first = time_ns if first is None else first
            if rate > 0:
                delay = started + (time_ns - first) / 1e9 / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            publishers[connection.topic].publish(bytes(raw))
            count += 1
        for key, value in custom_data(bag).items():
            if key.startswith(stats_key('')) and isinstance(value, dict):
                stats.publish(json_message(value))
        for publisher in [*publishers.values(), stats]:
            publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
        node.destroy_node()
        return count
    finally:
        reader.close()
        rclpy.try_shutdown()
