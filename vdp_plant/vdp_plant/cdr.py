"""Messages serialized as a DDS writer serializes them, for the direct backend.

rclpy's serialize_message costs ~16 us a message (it converts the Python message to C
first), more than a step of the loop itself.  The loop's step messages have a fixed
layout once their strings and the lengths of their arrays are known, so each such
layout is serialized once by rclpy, with marked values, to find where its numbers lie;
after that a message is that template with its stamp and numbers written in.  (Fast CDR
leaves its alignment padding as it finds the buffer, so two DDS samples of the same
message may differ there: what is equal, over DDS as here, is every field.)  A message
of another layout, or of another type, goes through rclpy as it is.
"""

import struct

import numpy as np
from rclpy.serialization import serialize_message

from .bag import TYPESTORE, deserialize
from .topics import STEP_TOPIC_TYPES, TOPIC_TYPES

STAMP = struct.Struct('<iI')  # builtin_interfaces/Time, right after the CDR header
STAMP_OFFSET = 4
DOUBLE = struct.Struct('<d')


# Each layout function reads a message once: (layout key, sec, nanosec, numbers).  It reads
# the slots rosidl's generated classes keep every field in (the field's name after an
# underscore), not the properties in front of them: those cost ~1 us a message, a third of
# its serialization here.  tests/unit/test_cdr.py holds the result to a whole serialization.

def joint_state_layout(msg):
    """sensor_msgs/JointState."""
    header = msg._header
    stamp = header._stamp
    return ((header._frame_id, tuple(msg._name), len(msg._position), len(msg._velocity),
             len(msg._effort)), stamp._sec, stamp._nanosec,
            (*msg._position, *msg._velocity, *msg._effort))


def wrench_layout(msg):
    """geometry_msgs/WrenchStamped."""
    header, wrench = msg._header, msg._wrench
    stamp, force, torque = header._stamp, wrench._force, wrench._torque
    return ((header._frame_id,), stamp._sec, stamp._nanosec,
            (force._x, force._y, force._z, torque._x, torque._y, torque._z))


def trajectory_layout(msg):
    """trajectory_msgs/JointTrajectory of points without durations: every number but
    time_from_start (a template constant, in the key)."""
    header = msg._header
    stamp = header._stamp
    points, numbers = [], []
    for point in msg._points:
        positions, velocities = point._positions, point._velocities
        accelerations, effort = point._accelerations, point._effort
        duration = point._time_from_start
        points.append((len(positions), len(velocities), len(accelerations), len(effort),
                       duration._sec, duration._nanosec))
        numbers += positions
        numbers += velocities
        numbers += accelerations
        numbers += effort
    return (header._frame_id, tuple(msg._joint_names), tuple(points)), stamp._sec, \
        stamp._nanosec, numbers


def clock_layout(msg):
    """rosgraph_msgs/Clock: its stamp is all it holds."""
    stamp = msg._clock
    return (), stamp._sec, stamp._nanosec, ()


LAYOUTS = {'sensor_msgs/msg/JointState': joint_state_layout,
           'geometry_msgs/msg/WrenchStamped': wrench_layout,
           'trajectory_msgs/msg/JointTrajectory': trajectory_layout,
           'rosgraph_msgs/msg/Clock': clock_layout}


# Each reader binds a message written in place (its stamp and arrays are set, not
# replaced, protocol.py) and gives a function of no argument: (sec, nanosec, *numbers) of
# what the message holds now, in its layout's order.  The computed loop calls it once a
# step for every recorded message, ~0.3 us where the layout function and keeping its
# result cost ~1.2 us; it checks a reader against the layout (same_as_layout) as it goes.

def joint_state_reader(msg):
    stamp, position, velocity, effort = msg._header._stamp, msg._position, msg._velocity, \
        msg._effort
    lengths = len(position), len(velocity), len(effort)
    if lengths == (1, 1, 1):  # a state
        return lambda: (stamp._sec, stamp._nanosec, position[0], velocity[0], effort[0])
    if lengths == (1, 1, 0):  # a true state
        return lambda: (stamp._sec, stamp._nanosec, position[0], velocity[0])
    return lambda: (stamp._sec, stamp._nanosec, *position, *velocity, *effort)


def wrench_reader(msg):
    stamp, force, torque = msg._header._stamp, msg._wrench._force, msg._wrench._torque
    return lambda: (stamp._sec, stamp._nanosec, force._x, force._y, force._z,
                    torque._x, torque._y, torque._z)


def trajectory_reader(msg):
    stamp, points = msg._header._stamp, msg._points
    if len(points) == 1 and not len(points[0]._effort):  # the desired point
        point = points[0]
        positions, velocities, accelerations = point._positions, point._velocities, \
            point._accelerations
        if (len(positions), len(velocities), len(accelerations)) == (1, 1, 1):
            return lambda: (stamp._sec, stamp._nanosec, positions[0], velocities[0],
                            accelerations[0])
    return lambda: (stamp._sec, stamp._nanosec, *trajectory_layout(msg)[3])


def clock_reader(msg):
    stamp = msg._clock
    return lambda: (stamp._sec, stamp._nanosec)


READERS = {'sensor_msgs/msg/JointState': joint_state_reader,
           'geometry_msgs/msg/WrenchStamped': wrench_reader,
           'trajectory_msgs/msg/JointTrajectory': trajectory_reader,
           'rosgraph_msgs/msg/Clock': clock_reader}


def same_as_layout(row: tuple, layout: tuple) -> bool:
    """Whether a reader's row says what the layout function read of the same message
    (its stamp and numbers; NaN equal to NaN)."""
    _, sec, nanosec, numbers = layout
    return row[:2] == (sec, nanosec) and len(row) == 2 + len(numbers) and \
        np.array_equal(row[2:], numbers, equal_nan=True)


class Template:
    """One layout's serialized bytes and where its numbers go."""

    def __init__(self, msg, msgtype, layout):
        numbers = layout(msg)[3]
        marked = [float(1e300 * (i + 1.5)) for i in range(len(numbers))]
        raw = dds_sample(self.with_numbers(msg, marked), msgtype)
        self.offsets = [raw.index(DOUBLE.pack(mark)) for mark in marked]
        self.raw = raw

    @staticmethod
    def with_numbers(msg, numbers):
        """A copy of `msg` with its numbers (in the layout's order) set to `numbers`."""
        import copy
        marked = copy.deepcopy(msg)
        values = iter(numbers)
        for name in ('position', 'velocity', 'effort'):
            if hasattr(marked, name):
                setattr(marked, name, [next(values) for _ in getattr(marked, name)])
        if hasattr(marked, 'wrench'):
            for vector in (marked.wrench.force, marked.wrench.torque):
                vector.x, vector.y, vector.z = next(values), next(values), next(values)
        for point in getattr(marked, 'points', ()):
            for name in ('positions', 'velocities', 'accelerations', 'effort'):
                setattr(point, name, [next(values) for _ in getattr(point, name)])
        return marked

    def fill(self, sec, nanosec, numbers) -> bytes:
        buffer = bytearray(self.raw)
        STAMP.pack_into(buffer, STAMP_OFFSET, sec, nanosec)
        for offset, number in zip(self.offsets, numbers):
            DOUBLE.pack_into(buffer, offset, number)
        return bytes(buffer)

    def fill_block(self, sec: np.ndarray, nanosec: np.ndarray, numbers: np.ndarray) -> np.ndarray:
        """fill() of n messages at once (their stamps, and their numbers as n rows): the
        messages' bytes as the rows of an n x size array."""
        rows = np.tile(np.frombuffer(self.raw, dtype=np.uint8), (len(sec), 1))
        rows[:, STAMP_OFFSET:STAMP_OFFSET + 4] = column_bytes(sec, '<i4')
        rows[:, STAMP_OFFSET + 4:STAMP_OFFSET + 8] = column_bytes(nanosec, '<u4')
        for i, offset in enumerate(self.offsets):
            rows[:, offset:offset + 8] = column_bytes(numbers[:, i], '<f8')
        return rows


def column_bytes(values: np.ndarray, dtype: str) -> np.ndarray:
    """The little-endian bytes of each value, a row each."""
    return np.ascontiguousarray(values, dtype=dtype).view(np.uint8).reshape(len(values), -1)


def dds_sample(msg, msgtype: str | None) -> bytes:
    """The CDR bytes of the rclpy message `msg` as a Fast DDS sample carries them."""
    raw = serialize_message(msg)
    if msgtype is None:  # a type the bags do not know: as rclpy gives it
        return raw
    clean = bytes(TYPESTORE.serialize_cdr(deserialize(raw, msgtype), msgtype))
    return clean + bytes(-len(clean) % 4)


class Serializer:
    """serialize(topic, msg): the CDR bytes of `msg`, from a template for the step topics."""

    def __init__(self):
        self.templates = {}

    def serialize(self, topic, msg) -> bytes:
        layout = LAYOUTS.get(STEP_TOPIC_TYPES.get(topic))
        if layout is None:
            return dds_sample(msg, TOPIC_TYPES.get(topic))
        key, sec, nanosec, numbers = layout(msg)
        return self.template(topic, key, msg).fill(sec, nanosec, numbers)

    def template(self, topic, key, msg) -> Template:
        """The template of the step topic's layout `key`, made from `msg` (of that layout)
        the first time."""
        template = self.templates.get((topic, key))
        if template is None:
            template = self.templates[(topic, key)] = Template(
                msg, STEP_TOPIC_TYPES[topic], LAYOUTS[STEP_TOPIC_TYPES[topic]])
        return template
