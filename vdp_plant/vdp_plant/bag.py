"""rosbag2 (MCAP storage) writing and reading, with rosbags; no rclpy here.

Bags are what `ros2 bag record -s mcap` writes: a directory holding
metadata.yaml and one .mcap file with the 'ros2' profile and ros2msg schemas,
message time = simulated time.
"""

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from .validation import ParameterError

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
BAG_VERSION = 9  # rosbag2 Jazzy's metadata version
ROS_DISTRO = 'jazzy'
_NO_TIME = QosTime(0, 0)
_INFINITE = QosTime(2147483647, 4294967295)


def offered_qos(history, depth, reliability, durability):
    """A QoS record for metadata.yaml from policy names ('keep_all', 'reliable', ...)."""
    return Qos(QosHistory[history.upper()], depth, QosReliability[reliability.upper()],
               QosDurability[durability.upper()], _INFINITE, _INFINITE,
               QosLiveliness.AUTOMATIC, _INFINITE, False)


def cdr_stamp_ns(raw):
    """Stamp in ns of a serialized message whose first field is a builtin_interfaces/Time.

    That holds for every step topic: Clock.clock and Header.stamp come first,
    right after the 4-byte CDR encapsulation header.
    """
    if raw[1] != 1:
        raise ValueError('expected little-endian CDR')
    sec, nanosec = struct.unpack_from('<iI', raw, 4)
    return sec * 1_000_000_000 + nanosec


def deserialize(raw, msgtype):
    """A CDR message as a rosbags message object.

    Calls rosbags' generated deserializer directly: its `deserialize_cdr`
    refuses the 4 bytes of padding that Fast CDR writes after an empty float64
    sequence (JointState.effort), although the values decode correctly.
    """
    if raw[1] != 1:
        raise ValueError('expected little-endian CDR')
    msgdef = TYPESTORE.get_msgdef(msgtype)
    return msgdef.deserialize_cdr_le(raw[4:], 0, msgdef.cls, TYPESTORE)[0]


class BagWriter:
    """A rosbag2 MCAP bag being written; refuses to replace an existing path."""

    def __init__(self, path):
        self.path = Path(path)
        if self.path.exists():
            raise ParameterError(f'bag: {self.path} exists already; choose a new path')
        if not self.path.parent.is_dir():
            raise ParameterError(f'bag: the folder {self.path.parent} does not exist')
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections = {}

    def add_topic(self, topic, msgtype, qos):
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=TYPESTORE, offered_qos_profiles=[qos])

    def write(self, topic, time_ns, raw):
        self._writer.write(self._connections[topic], time_ns, raw)

    def set_custom_data(self, key, value):
        self._writer.set_custom_data(key, value if isinstance(value, str) else json.dumps(value))

    def close(self):
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            # rosbags names itself as the distribution; say what the bag is for, as
            # rosbag2 of ROS 2 Jazzy writes it.
            meta_path = self.path / 'metadata.yaml'
            with open(meta_path) as stream:
                document = yaml.safe_load(stream)
            document['rosbag2_bagfile_information']['ros_distro'] = ROS_DISTRO
            with open(meta_path, 'w') as stream:
                yaml.safe_dump(document, stream, sort_keys=False)


def bag_metadata(path):
    """The rosbag2_bagfile_information mapping of a bag's metadata.yaml."""
    with open(Path(path, 'metadata.yaml')) as stream:
        return yaml.safe_load(stream)['rosbag2_bagfile_information']


def custom_data(path):
    """The bag's custom data with our JSON values decoded."""
    raw = bag_metadata(path).get('custom_data') or {}
    decoded = {}
    for key, value in raw.items():
        try:
            decoded[key] = json.loads(value)
        except ValueError:
            decoded[key] = value
    return decoded


def salvageable_messages(path):
    """How many messages the bag's MCAP files yield when read as a stream from the start:
    what survives of a bag whose writer died before finalizing it."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader
    count = 0
    for mcap_file in sorted(Path(path).glob('*.mcap')):
        with open(mcap_file, 'rb') as stream:
            try:
                for record in StreamReader(stream).records:
                    count += isinstance(record, Message)
            except Exception:  # noqa: BLE001 - a torn last chunk ends what can be read
                pass
    return count


@dataclass
class TopicMessages:
    times_ns: list = field(default_factory=list)
    messages: list = field(default_factory=list)


def read_messages(path):
    """{topic: TopicMessages} of every message in the bag, deserialized, in time order,
    and the bag's custom data."""
    topics = {}
    with Reader(path) as reader:
        for connection, time_ns, raw in reader.messages():
            entry = topics.setdefault(connection.topic, TopicMessages())
            entry.times_ns.append(time_ns)
            entry.messages.append(deserialize(raw, connection.msgtype))
    return topics, custom_data(path)


@dataclass
class RunRecord:
    """One recorded run as arrays, aligned on the state stamps."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    force: np.ndarray
    xd: np.ndarray
    vd: np.ndarray
    ad: np.ndarray
    xp: np.ndarray  # the PIDOC network's trajectory (/vdp/reference); NaN for other controllers
    vp: np.ndarray
    ap: np.ndarray
    x_measured: np.ndarray  # what the controller saw: x and v plus sensor noise, if any
    v_measured: np.ndarray
    active: list  # the controller node that was to answer each state ('' = any)
    run_info: dict
    status: dict
    counts: dict
    custom: dict  # the bag's custom data (recorder's completeness, the nodes' timings)


def _stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def read_run(path):
    """The run recorded in the bag at `path`.  Commands and desired values are matched to
    states by stamp; a step without one holds NaN."""
    topics, custom = read_messages(path)
    measured = topics.get('/vdp/state', TopicMessages()).messages
    # With sensor noise the plant's true state has a topic of its own.
    states = topics.get('/vdp/true_state', TopicMessages()).messages or measured
    stamps = [_stamp_ns(m) for m in states]
    index = {ns: i for i, ns in enumerate(stamps)}

    def aligned(topic, value):
        out = np.full(len(stamps), np.nan)
        for msg in topics.get(topic, TopicMessages()).messages:
            i = index.get(_stamp_ns(msg))
            if i is not None:
                out[i] = value(msg)
        return out

    point = lambda attr: lambda m: getattr(m.points[0], attr)[0]  # noqa: E731
    infos = {}
    for msg in topics.get('/vdp/run_info', TopicMessages()).messages:
        info = json.loads(msg.data)
        infos[info.get('role', '?')] = info
    statuses = topics.get('/vdp/run_status', TopicMessages()).messages
    return RunRecord(
        t=np.array(stamps, dtype=float) / 1e9,
        x=np.array([m.position[0] for m in states]),
        v=np.array([m.velocity[0] for m in states]),
        force=aligned('/vdp/command', lambda m: m.wrench.force.x),
        xd=aligned('/vdp/desired', point('positions')),
        vd=aligned('/vdp/desired', point('velocities')),
        ad=aligned('/vdp/desired', point('accelerations')),
        xp=aligned('/vdp/reference', point('positions')),
        vp=aligned('/vdp/reference', point('velocities')),
        ap=aligned('/vdp/reference', point('accelerations')),
        x_measured=np.array([m.position[0] for m in measured]),
        v_measured=np.array([m.velocity[0] for m in measured]),
        active=[m.header.frame_id for m in measured],
        run_info=infos,
        status=json.loads(statuses[-1].data) if statuses else {},
        counts={topic: len(entry.messages) for topic, entry in topics.items()},
        custom=custom)
