"""vdp_plant.cdr: step messages serialized from templates, as a Fast DDS sample carries
them (zero padding, a length a multiple of 4), equal to a whole serialization of the same
message, for every layout the loop sends and for values that fill every bit."""

import random
import struct

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from vdp_controllers.controller_node import fill_trajectory_point, trajectory_message
from vdp_plant.bag import TYPESTORE, deserialize
from vdp_plant.cdr import Serializer, dds_sample
from vdp_plant.protocol import message_type, stamp_from_ns, state_message, write_state
from vdp_plant.topics import STEP_TOPIC_TYPES

SAMPLES = 200


def messages(rng):
    """(topic, message) of each step topic, filled with random stamps and values."""
    ns = rng.randrange(0, 2**31) * 10**9 + rng.randrange(0, 10**9)
    x, v, e = (rng.uniform(-1e6, 1e6) for _ in range(3))
    state = write_state(state_message(), ns, x, v, e,
                        frame_id=rng.choice(['', 'ff_controller', 'c_controller', 'a' * 7]))
    command = message_type('/vdp/command')()
    command.header.frame_id = 'x'
    stamp_from_ns(ns, command.header.stamp)
    command.wrench.force.x = x
    desired = trajectory_message()
    fill_trajectory_point(desired, command.header.stamp, (x, v, e))
    clock = message_type('/clock')()
    stamp_from_ns(ns, clock.clock)
    estimate = message_type('/vdp/mu_estimate')(name=['mu'], position=[v])
    stamp_from_ns(ns, estimate.header.stamp)
    timing = message_type('/vdp/timing')(name=['a', 'b', 'c', 'd'], position=[x, v, e, 0.0])
    return [('/vdp/state', state), ('/vdp/true_state', write_state(state_message(False), ns, x, v)),
            ('/vdp/command', command), ('/vdp/desired', desired), ('/vdp/reference', desired),
            ('/clock', clock), ('/vdp/mu_estimate', estimate), ('/vdp/timing', timing)]


def test_every_step_message_is_its_whole_serialization():
    rng, serializer = random.Random(7), Serializer()
    for _ in range(SAMPLES):
        for topic, msg in messages(rng):
            raw = serializer.serialize(topic, msg)
            assert raw == dds_sample(msg, STEP_TOPIC_TYPES[topic]), topic
            assert deserialize_message(raw, type(msg)) == msg, topic
    assert len(serializer.templates) >= 8  # one layout a topic, one a state's frame_id


def test_a_sample_is_what_rosbags_writes_padded_to_four_bytes():
    """The layout a Fast DDS sample has (a DDS bag's messages are such): zero padding
    inside, and after the last field up to a multiple of 4 bytes."""
    msg = write_state(state_message(), 10**9 + 5, 1.5, -2.5, 3.0, frame_id='c_controller')
    raw = dds_sample(msg, 'sensor_msgs/msg/JointState')
    again = bytes(TYPESTORE.serialize_cdr(deserialize(raw, 'sensor_msgs/msg/JointState'),
                                          'sensor_msgs/msg/JointState'))
    assert len(raw) % 4 == 0 and raw[:len(again)] == again and set(raw[len(again):]) <= {0}
    # the doubles' alignment padding is zero: 'x\0' then two zero bytes, the count, four
    at = raw.index(b'x\x00')
    assert raw[at + 2:at + 4] == b'\x00\x00' and struct.unpack_from('<I', raw, at + 4) == (1,)


def test_a_layout_it_has_no_template_for_is_serialized_whole():
    msg = JointTrajectory(joint_names=['x', 'y'])
    assert Serializer().serialize('/vdp/desired', msg) == \
        dds_sample(msg, 'trajectory_msgs/msg/JointTrajectory')
    state = JointState(name=['x', 'y'], position=[1.0, 2.0], velocity=[], effort=[])
    assert Serializer().serialize('/vdp/state', state) == \
        dds_sample(state, 'sensor_msgs/msg/JointState')


@pytest.mark.parametrize('value', [0.0, -0.0, float('inf'), float('nan'), 5e-324, 1.5e300])
def test_every_double_is_written_bit_for_bit(value):
    msg = write_state(state_message(), 0, value, value, value)
    raw = Serializer().serialize('/vdp/state', msg)
    assert raw == dds_sample(msg, 'sensor_msgs/msg/JointState')
    back = deserialize_message(raw, JointState)
    assert struct.pack('<d', back.position[0]) == struct.pack('<d', value)


def test_a_block_of_messages_is_each_ones_serialization():
    """fill_block, the computed loop's serializer: n messages of one layout at once, each
    row the bytes of serialize() for that message (stamps and values at random)."""
    from vdp_plant.cdr import LAYOUTS
    rng, serializer = random.Random(11), Serializer()
    for topic in STEP_TOPIC_TYPES:
        rows, expected = [], []
        for _ in range(50):
            msg = dict(messages(rng))[topic]
            if topic == '/vdp/state':  # one layout: the frame_id is in it
                msg.header.frame_id = 'c_controller'
            key, sec, nanosec, numbers = LAYOUTS[STEP_TOPIC_TYPES[topic]](msg)
            rows.append((sec, nanosec, tuple(numbers)))
            expected.append(serializer.serialize(topic, msg))
        template = serializer.template(topic, key, msg)
        sec, nanosec, numbers = zip(*rows)
        block = template.fill_block(np.array(sec), np.array(nanosec),
                                    np.array(numbers, dtype=np.float64).reshape(50, -1))
        assert [bytes(row) for row in block] == expected, topic


def written_again(rng, bound):
    """Write new stamps and values into the messages of messages(), in place, as the nodes
    write them each step."""
    ns = rng.randrange(0, 2**31) * 10**9 + rng.randrange(0, 10**9)
    x, v, e = (rng.uniform(-1e6, 1e6) for _ in range(3))
    for topic, msg in bound:
        if topic == '/vdp/state':
            write_state(msg, ns, x, v, e)
        elif topic == '/vdp/true_state':
            write_state(msg, ns, v, x)
        elif topic == '/vdp/command':
            stamp_from_ns(ns, msg.header.stamp)
            msg.wrench.force.x = e
        elif topic in ('/vdp/desired', '/vdp/reference'):
            fill_trajectory_point(msg, stamp_from_ns(ns), (e, x, v))
        elif topic == '/clock':
            stamp_from_ns(ns, msg.clock)
        else:  # the estimate, the timing: arrays of other lengths, written element-wise
            stamp_from_ns(ns, msg.header.stamp)
            msg._position[0] = x


def test_a_reader_reads_what_the_layout_reads_of_a_message_written_in_place():
    """The computed loop's readers (cdr.READERS), bound once to each message, then read
    after every step's writes: the stamp and numbers the layout function reads, bit for
    bit, for every step topic (the lengths the loop sends and others)."""
    from vdp_plant.cdr import LAYOUTS, READERS
    rng = random.Random(5)
    bound = messages(rng)
    bound.append(('/vdp/desired', message_type('/vdp/desired')(
        joint_names=['x'], points=[trajectory_message().points[0]] * 2)))  # two points
    readers = [READERS[STEP_TOPIC_TYPES[topic]](msg) for topic, msg in bound]
    for _ in range(SAMPLES):
        written_again(rng, bound)
        for (topic, msg), read in zip(bound, readers):
            _, sec, nanosec, numbers = LAYOUTS[STEP_TOPIC_TYPES[topic]](msg)
            row = read()
            assert row[:2] == (sec, nanosec), topic
            assert struct.pack(f'<{len(numbers)}d', *row[2:]) == \
                struct.pack(f'<{len(numbers)}d', *numbers), topic


def test_the_computed_loop_notices_a_field_replaced_rather_than_written_in_place():
    """A reader holds the message's arrays: a node that replaced one (msg.position = [...])
    would be recorded with the old values.  TopicRows.check, run on each block's first
    rows, says so."""
    from vdp_plant.computed_steps import TopicRows
    state = write_state(state_message(), 10**9, 1.0, 2.0, 3.0, frame_id='c_controller')
    rows = TopicRows('/vdp/state', Serializer())
    rows.use(state)
    read = rows.reader(state)
    rows.rows.extend(read())
    rows.check(state)  # as written
    write_state(state, 2 * 10**9, 4.0, 5.0, 6.0)
    rows.rows.extend(read())
    rows.check(state)  # written in place
    state.position = [7.0]
    rows.rows.extend(read())
    with pytest.raises(RuntimeError, match='not what its message holds'):
        rows.check(state)


def test_a_command_is_written_as_its_property_would_write_it(monkeypatch):
    """ControllerNode.fill_messages writes a Python float into the force's slot and hands
    anything else to rosidl's property: a numpy float is kept, and with rosidl's field
    checks on (ROS_PYTHON_CHECK_FIELDS=1) an int is refused, as before the slot; the
    desired point and the command's stamp follow the state's stamp."""
    from types import SimpleNamespace

    from geometry_msgs.msg import _vector3

    from vdp_controllers.controller_node import ControllerNode
    monkeypatch.setattr(_vector3, 'ros_python_check_fields', '1')  # read by each new Vector3
    from vdp_controllers.laws import desired_trajectory
    node = SimpleNamespace(desired_msg=trajectory_message(), lam=2.0,
                           command_msg=message_type('/vdp/command')())
    stamp = stamp_from_ns(3 * 10**9 + 7)
    for force in (1.25, np.float64(-0.5)):
        ControllerNode.fill_messages(node, stamp, 3.000000007, force)
        assert node.command_msg.wrench.force.x == force
        assert type(node.command_msg.wrench.force.x) is type(force)
        assert (node.command_msg.header.stamp.sec, node.command_msg.header.stamp.nanosec) == \
            (3, 7)
        assert node.command_msg.header.stamp is not stamp  # copied, not shared
    point = node.desired_msg.points[0]
    assert (point.positions[0], point.velocities[0], point.accelerations[0]) == \
        desired_trajectory(3.000000007, 2.0)
    with pytest.raises(AssertionError, match="'x' field must be of type 'float'"):
        ControllerNode.fill_messages(node, stamp, 3.0, 2)


def test_a_state_takes_its_stamp_from_nanoseconds_or_a_time():
    stamp = stamp_from_ns(5 * 10**9 + 11)
    by_time = write_state(state_message(), stamp, 1.0, 2.0)
    by_ns = write_state(state_message(), 5 * 10**9 + 11, 1.0, 2.0)
    assert by_time == by_ns and by_time.header.stamp is not stamp
