"""The loop's typestore, parsed from the ROS wheels' .msg files, equals rosbags' Jazzy store
for every type it holds (so a bag's schemas and type hashes are Jazzy's), and knows any
other type by that store."""

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from vdp_plant.bag import TYPESTORE
from vdp_plant.topics import TOPIC_TYPES
from vdp_plant.typestore import LOOP_TYPES, loop_typestore, message_definitions

JAZZY = get_typestore(Stores.ROS2_JAZZY)


def test_it_holds_the_topics_types_and_what_they_contain():
    store = loop_typestore()
    assert set(TOPIC_TYPES.values()) <= set(LOOP_TYPES)
    assert sorted(dict.keys(store.fielddefs)) == [
        'builtin_interfaces/msg/Duration', 'builtin_interfaces/msg/Time',
        'geometry_msgs/msg/Vector3', 'geometry_msgs/msg/Wrench',
        'geometry_msgs/msg/WrenchStamped', 'rosgraph_msgs/msg/Clock',
        'sensor_msgs/msg/JointState', 'std_msgs/msg/Header', 'std_msgs/msg/String',
        'trajectory_msgs/msg/JointTrajectory', 'trajectory_msgs/msg/JointTrajectoryPoint']


@pytest.mark.parametrize('msgtype', sorted(message_definitions(LOOP_TYPES)))
def test_each_type_is_jazzys_field_for_field_schema_and_hash(msgtype):
    store = loop_typestore()
    assert dict.__getitem__(store.fielddefs, msgtype) == JAZZY.fielddefs[msgtype]
    assert store.generate_msgdef(msgtype) == JAZZY.generate_msgdef(msgtype)
    assert store.hash_rihs01(msgtype) == JAZZY.hash_rihs01(msgtype)


def test_a_message_round_trips_as_in_jazzys_store():
    msgtype = 'sensor_msgs/msg/JointState'
    message = JAZZY.types[msgtype](
        header=JAZZY.types['std_msgs/msg/Header'](
            stamp=JAZZY.types['builtin_interfaces/msg/Time'](sec=3, nanosec=7), frame_id='c'),
        name=['x'], position=np.array([1.5]), velocity=np.array([-2.0]),
        effort=np.array([0.25]))
    raw = bytes(JAZZY.serialize_cdr(message, msgtype))
    assert bytes(TYPESTORE.serialize_cdr(TYPESTORE.deserialize_cdr(raw, msgtype), msgtype)) \
        == raw


def test_another_type_is_looked_up_in_the_whole_jazzy_store():
    store = loop_typestore()
    assert not store.fielddefs.complete
    msgtype = 'rcl_interfaces/msg/Log'
    assert msgtype in store.fielddefs and store.fielddefs.complete
    message = JAZZY.types[msgtype](
        stamp=JAZZY.types['builtin_interfaces/msg/Time'](sec=1, nanosec=2), level=20,
        name='n', msg='m', file='f', function='g', line=3)
    raw = bytes(JAZZY.serialize_cdr(message, msgtype))
    assert store.deserialize_cdr(raw, msgtype).msg == 'm'
    assert store.hash_rihs01(msgtype) == JAZZY.hash_rihs01(msgtype)
    fresh = loop_typestore()
    assert fresh.generate_msgdef('geometry_msgs/msg/Twist') == \
        JAZZY.generate_msgdef('geometry_msgs/msg/Twist')
    assert 'no_msgs/msg/Nothing' not in fresh.fielddefs
    with pytest.raises(KeyError):
        fresh.fielddefs['no_msgs/msg/Nothing']


def test_without_the_msg_files_it_is_the_whole_jazzy_store(monkeypatch, tmp_path):
    from vdp_plant import typestore
    monkeypatch.setattr(typestore, 'SHARE', tmp_path)
    with pytest.raises(OSError):
        message_definitions(LOOP_TYPES, tmp_path)
    store = typestore.loop_typestore()
    assert type(store.fielddefs) is dict and len(store.fielddefs) == len(JAZZY.fielddefs)
