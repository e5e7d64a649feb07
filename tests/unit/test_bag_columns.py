"""The fast column reader against rosbags' message-by-message reading of the same bags."""

import numpy as np
import pytest
from geometry_msgs.msg import PoseWithCovarianceStamped, WrenchStamped
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from vdp_plant.bag import BagWriter, offered_qos
from vdp_plant.bag_columns import (
    LayoutMismatch,
    RawTopic,
    _read_columns_slowly,
    decode_columns,
    read_columns,
)
from vdp_plant.bag_storage import COMPRESSIONS
from vdp_plant.protocol import stamp_from_ns

QOS = offered_qos('keep_all', 0, 'reliable', 'volatile')
STAMP = {'header.stamp.sec', 'header.stamp.nanosec'}
FIELDS = {'/state': STAMP | {'position.0', 'velocity.0', 'header.frame_id'},
          '/command': STAMP | {'wrench.force.x'},
          '/desired': STAMP | {'points.0.positions.0', 'points.0.accelerations.0'}}


def stamped(msg, ns):
    stamp_from_ns(ns, msg.header.stamp)
    return msg


def write_bag(path, n=300, compression='zstd'):
    """States whose frame_id changes length (the layout changes), a command and a
    trajectory per step, a string topic, and a topic nobody asks for."""
    rng = np.random.default_rng(0)
    writer = BagWriter(path, compression)
    for topic, msgtype in (('/state', 'sensor_msgs/msg/JointState'),
                           ('/command', 'geometry_msgs/msg/WrenchStamped'),
                           ('/desired', 'trajectory_msgs/msg/JointTrajectory'),
                           ('/info', 'std_msgs/msg/String'),
                           ('/other', 'std_msgs/msg/String')):
        writer.add_topic(topic, msgtype, QOS)
    for k in range(n):
        ns = k * 10_000_000 + 3
        frame = ('', 'c_controller', 'ff_controller', 'mpc')[k // 50 % 4]
        x, v, f = rng.normal(size=3)
        state = stamped(JointState(name=['x'], position=[x], velocity=[v]), ns)
        state.header.frame_id = frame
        writer.write('/state', ns, serialize_message(state))
        command = stamped(WrenchStamped(), ns)
        command.wrench.force.x = f
        writer.write('/command', ns, serialize_message(command))
        point = JointTrajectoryPoint(positions=[x + 1], velocities=[v], accelerations=[-x])
        writer.write('/desired', ns, serialize_message(stamped(JointTrajectory(
            joint_names=['x'], points=[point]), ns)))
        writer.write('/other', ns, serialize_message(String(data='x' * (k % 7))))
    writer.write('/info', 0, serialize_message(String(data='{"role": "plant"}')))
    writer.close()


def assert_same(fast, slow):
    assert fast.counts == slow.counts
    assert fast.columns.keys() == slow.columns.keys()
    for topic, columns in slow.columns.items():
        assert fast.columns[topic].keys() == columns.keys()
        for path, values in columns.items():
            assert np.array_equal(fast.columns[topic][path], values), (topic, path)
    assert [m.data for m in fast.messages['/info']] == [m.data for m in slow.messages['/info']]


@pytest.mark.parametrize('compression', COMPRESSIONS)
def test_columns_equal_rosbags_message_by_message(tmp_path, compression):
    write_bag(tmp_path / 'bag', n=3000, compression=compression)  # several chunks
    fast = read_columns(tmp_path / 'bag', FIELDS, {'/info'})
    assert fast.read_by == 'columns'  # the walk, not the fallback, gave these columns
    assert_same(fast, _read_columns_slowly(tmp_path / 'bag', FIELDS, {'/info'}))
    assert fast.counts == {'/state': 3000, '/command': 3000, '/desired': 3000, '/info': 1,
                           '/other': 3000}
    frames = fast.columns['/state']['header.frame_id']
    assert set(frames) == {'', 'c_controller', 'ff_controller', 'mpc'}


def test_a_type_the_walk_does_not_fit_is_read_the_slow_way(tmp_path):
    """A fixed-size array (the covariance) is not walked: rosbags reads the bag instead."""
    writer = BagWriter(tmp_path / 'bag')
    writer.add_topic('/pose', 'geometry_msgs/msg/PoseWithCovarianceStamped', QOS)
    messages = []
    for k in range(5):
        msg = stamped(PoseWithCovarianceStamped(), k)
        msg.pose.pose.position.x = 0.5 * k
        messages.append(serialize_message(msg))
        writer.write('/pose', k, messages[-1])
    writer.close()
    with pytest.raises(LayoutMismatch, match='fixed-size arrays'):
        decode_columns(RawTopic.of('geometry_msgs/msg/PoseWithCovarianceStamped', messages),
                       {'pose.pose.position.x'})
    fields = {'/pose': {'pose.pose.position.x', 'header.stamp.nanosec'}}
    read = read_columns(tmp_path / 'bag', fields, set())
    assert read.read_by.startswith('rosbags: unsupported field') and 'fixed-size' in read.read_by
    columns = read.columns['/pose']
    assert columns['pose.pose.position.x'].tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert columns['header.stamp.nanosec'].tolist() == [0, 1, 2, 3, 4]


def test_a_field_missing_from_some_messages_is_a_mismatch():
    full = JointState(name=['x'], position=[1.0], velocity=[2.0])
    empty = JointState(name=['x'], position=[], velocity=[])
    data = [serialize_message(full), serialize_message(empty)]
    with pytest.raises(LayoutMismatch, match='no field position.0 in some messages'):
        decode_columns(RawTopic.of('sensor_msgs/msg/JointState', data), {'position.0'})


@pytest.mark.parametrize('count', [1, 10, 200])
def test_messages_apart_in_buffers_of_their_own_are_read_as_in_a_chunk(count):
    """Messages at no common stride (one buffer each): a strided run each up to
    MAX_STRIDED_RUNS, byte by byte beyond; the same columns as rosbags gives either way."""
    from vdp_plant.bag import deserialize
    from vdp_plant.bag_columns import MAX_STRIDED_RUNS, _columns_of
    assert 10 < MAX_STRIDED_RUNS < 200
    rng = np.random.default_rng(3)
    data = [serialize_message(stamped(JointState(name=['x'], position=[x], velocity=[-x]), k))
            for k, x in enumerate(rng.normal(size=count))]
    wanted = {'position.0', 'velocity.0', 'header.stamp.nanosec'}
    columns = decode_columns(RawTopic.of('sensor_msgs/msg/JointState', data), wanted)
    slow = _columns_of([deserialize(d, 'sensor_msgs/msg/JointState') for d in data], wanted)
    assert columns.keys() == slow.keys()
    for path in wanted:
        assert np.array_equal(columns[path], slow[path]), path


def test_message_rows_follow_each_change_of_stride_and_of_buffer():
    from vdp_plant.bag_columns import _message_rows
    first, second = np.arange(100, dtype=np.uint8), np.arange(100, 200, dtype=np.uint8)
    starts = np.array([0, 10, 20, 35, 45, 55, 0, 7, 60])
    which = np.array([0, 0, 0, 0, 0, 0, 1, 1, 0])
    rows = _message_rows([first, second], which, starts, 4)
    expected = [[b, b + 1, b + 2, b + 3] for b in (0, 10, 20, 35, 45, 55, 100, 107, 60)]
    assert rows.tolist() == expected
