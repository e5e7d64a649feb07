"""The loop's topics, node names and stamps, without rclpy: what the nodes, the recorder,
the launcher and the offline analysis all agree on.  protocol.py adds the message classes
and QoS."""

import json
from collections import deque
from typing import Any, Protocol

from .timebase import NS_PER_S

CLOCK = '/clock'
STATE = '/vdp/state'
COMMAND = '/vdp/command'
DESIRED = '/vdp/desired'
REFERENCE = '/vdp/reference'  # the PIDOC network's own trajectory
TRUE_STATE = '/vdp/true_state'  # the plant's state before sensor noise, when there is noise
MU_ESTIMATE = '/vdp/mu_estimate'  # the adaptive MPC's estimate of mu at each step
# On the wall clock: how each step went, the plant's measurement (timing.py)
TIMING = '/vdp/timing'
RUN_INFO = '/vdp/run_info'
RUN_STATUS = '/vdp/run_status'
# Wall-clock timings of a run: kept out of the recorded messages (they would make two
# runs of the same loop differ); the recorder files them under the bag's custom data.
RUN_STATS = '/vdp/run_stats'
# The recorder's heartbeat to the plant: the stamp of the last state it recorded, four
# times a second (not recorded).  A recorder that falls silent has hung, and the run ends.
RECORDER_PROGRESS = '/vdp/recorder_progress'

# Topics with one message per step, each starting with its stamp, by ROS type name.
STEP_TOPIC_TYPES: dict[str, str] = {
    CLOCK: 'rosgraph_msgs/msg/Clock',
    STATE: 'sensor_msgs/msg/JointState',
    COMMAND: 'geometry_msgs/msg/WrenchStamped',
    DESIRED: 'trajectory_msgs/msg/JointTrajectory',
    REFERENCE: 'trajectory_msgs/msg/JointTrajectory',
    TRUE_STATE: 'sensor_msgs/msg/JointState',
    MU_ESTIMATE: 'sensor_msgs/msg/JointState',  # name ['mu'], position [the estimate]
    TIMING: 'sensor_msgs/msg/JointState',  # name timing.TIMING_FIELDS, position their values
}
# The state's layout (sensor_msgs/JointState of the one joint x; /vdp/true_state too), as a
# bag's columns name its fields (bag_columns.py); protocol.py writes and reads it.
STATE_X, STATE_V = 'position.0', 'velocity.0'
STATE_EFFORT = 'effort.0'  # the force the actuator applied over the step before the state
STATE_ACTIVE = 'header.frame_id'  # the controller node that is to answer it ('': any)
# The step topics a controller publishes, one message for each state it answers.
CONTROLLER_STEP_TOPICS = (COMMAND, DESIRED, REFERENCE, MU_ESTIMATE)
LATCHED_TOPIC_TYPES: dict[str, str] = {RUN_INFO: 'std_msgs/msg/String',
                                       RUN_STATUS: 'std_msgs/msg/String'}
TOPIC_TYPES: dict[str, str] = {**STEP_TOPIC_TYPES, **LATCHED_TOPIC_TYPES}
PROTOCOL_TOPIC_TYPES: dict[str, str] = {RUN_STATS: 'std_msgs/msg/String',
                                        RECORDER_PROGRESS: 'rosgraph_msgs/msg/Clock'}
DEFAULT_RECORDED_TOPICS: list[str] = [CLOCK, STATE, COMMAND, DESIRED, RUN_INFO, RUN_STATUS]

PLANT_NODE = 'plant'
RECORDER_NODE = 'recorder'


def controller_node(controller: str) -> str:
    """The node name of a controller: 'c' runs as /c_controller."""
    return f'{controller}_controller'


FINAL_STATES = ('finished', 'failed', 'diverged')


class Stamp(Protocol):
    """builtin_interfaces/Time, as rclpy and rosbags both give it."""

    sec: int
    nanosec: int


def stamp_ns(stamp: Stamp) -> int:
    """A stamp in integer nanoseconds."""
    return stamp.sec * NS_PER_S + stamp.nanosec


class NewStamps:
    """Which messages of a step topic are new, by stamp: a resent message (the handshake's
    state 0, a stalled step) repeats a stamp already recorded.  The stamps are remembered,
    not only the last one: two writers of a topic (controllers side by side) deliver in no
    order between them, and the command of the step before a switch may arrive after the
    next controller's command of the step after it.  Resends are of the newest steps only,
    so the last `keep` stamps are enough."""

    def __init__(self, keep: int = 1024):
        self.last = -1  # the newest stamp so far
        self._recent: deque[int] = deque(maxlen=keep)
        self._seen: set[int] = set()

    def add(self, ns: int) -> bool:
        """Whether `ns` is new; remembered if it is."""
        if ns in self._seen:
            return False
        if len(self._recent) == self._recent.maxlen:
            self._seen.discard(self._recent[0])
        self._recent.append(ns)
        self._seen.add(ns)
        self.last = max(self.last, ns)
        return True

    def add_newest(self, stamps: list[int]) -> None:
        """Remember `stamps` (new ones, in time order) as `add` of each would."""
        if stamps:
            self._recent.extend(stamps[-self._recent.maxlen:])
            self._seen = set(self._recent)
            self.last = max(self.last, stamps[-1])


def split_ns(ns: int) -> tuple[int, int]:
    """(sec, nanosec) of a time in nanoseconds."""
    return divmod(ns, NS_PER_S)


def parse_json(text: str) -> dict[str, Any] | None:
    """The JSON object in a run info, status or stats message; None if it is not one."""
    try:
        payload = json.loads(text)
    except ValueError:
        return None
    return payload if isinstance(payload, dict) else None
