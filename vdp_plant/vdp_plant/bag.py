"""rosbag2 (MCAP storage) writing and reading, with rosbags; no rclpy here.

Bags are what `ros2 bag record -s mcap` writes: a directory holding
metadata.yaml and one .mcap file with the 'ros2' profile and ros2msg schemas,
message time = simulated time, its chunks compressed with zstd unless asked otherwise
(bag_storage.py).
"""

import json
import struct
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import yaml
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader

from .bag_storage import COMPRESSIONS, DEFAULT_COMPRESSION, bag_writer
from .errors import ParameterError
from .interrupts import WRITING
from .timebase import NS_PER_S
from .typestore import loop_typestore
from .validation import one_of

TYPESTORE = loop_typestore()  # Jazzy's definitions of the loop's types (typestore.py)
BAG_VERSION = 9  # rosbag2 Jazzy's metadata version
_NO_TIME = QosTime(0, 0)
_YAML_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
_INFINITE = QosTime(2147483647, 4294967295)


def offered_qos(history: str, depth: int, reliability: str, durability: str) -> Qos:
    """A QoS record for metadata.yaml from policy names ('keep_all', 'reliable', ...)."""
    return Qos(QosHistory[history.upper()], depth, QosReliability[reliability.upper()],
               QosDurability[durability.upper()], _INFINITE, _INFINITE,
               QosLiveliness.AUTOMATIC, _INFINITE, False)


def cdr_stamp_ns(raw: bytes) -> int:
    """Stamp in ns of a serialized message whose first field is a builtin_interfaces/Time.

    That holds for every step topic: Clock.clock and Header.stamp come first,
    right after the 4-byte CDR encapsulation header.
    """
    if raw[1] != 1:
        raise ValueError('expected little-endian CDR')
    sec, nanosec = struct.unpack_from('<iI', raw, 4)
    return sec * NS_PER_S + nanosec


def deserialize(raw: bytes, msgtype: str) -> Any:
    """A CDR message as a rosbags message object.

    Calls rosbags' generated deserializer directly: its `deserialize_cdr`
    refuses the 4 bytes of padding that Fast CDR writes after an empty float64
    sequence (JointState.effort), although the values decode correctly.
    """
    if raw[1] != 1:
        raise ValueError('expected little-endian CDR')
    msgdef = TYPESTORE.get_msgdef(msgtype)
    return msgdef.deserialize_cdr_le(raw[4:], 0, msgdef.cls, TYPESTORE)[0]


@cache
def message_definition(msgtype: str) -> tuple[str, str]:
    """(the ros2msg definition, the RIHS01 hash) of a loop type, as rosbags' Writer would
    make them from TYPESTORE for each bag: once a process."""
    return TYPESTORE.generate_msgdef(msgtype, ros_version=2)[0], TYPESTORE.hash_rihs01(msgtype)


class BagWriter:
    """A rosbag2 MCAP bag being written; refuses to replace an existing path."""

    def __init__(self, path: str | Path, compression: str = DEFAULT_COMPRESSION):
        one_of('compression', compression, tuple(COMPRESSIONS))
        self.path = Path(path)
        if self.path.exists():
            raise ParameterError(f'bag: {self.path} exists already; choose a new path')
        if not self.path.parent.is_dir():
            raise ParameterError(f'bag: the folder {self.path.parent} does not exist')
        self._writer = bag_writer(self.path, BAG_VERSION, compression)
        self._writer.open()
        # Written to past rosbags' Writer.write, which looks the connection up by equality
        # among all of them (a dataclass comparison each): `write` updates what that method
        # does, its storage, its counts and the bag's first and last time.
        self._storage, self._counts = self._writer.storage, self._writer.counts
        self._connections = {}

    def add_topic(self, topic: str, msgtype: str, qos: Qos) -> None:
        msgdef, rihs01 = message_definition(msgtype)
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, msgdef=msgdef, rihs01=rihs01, offered_qos_profiles=[qos])

    def write(self, topic: str, time_ns: int, raw: bytes) -> None:
        connection, writer = self._connections[topic], self._writer
        with WRITING:
            self._storage.write(connection, time_ns, raw)
            self._counts[connection.id] += 1
        if time_ns < writer.min_timestamp:
            writer.min_timestamp = time_ns
        if time_ns > writer.max_timestamp:
            writer.max_timestamp = time_ns

    def write_block(self, topic: str, times_ns, payloads) -> None:
        """Messages of `topic` at once: `payloads` (a numpy array, n x size bytes: one
        layout) at `times_ns` (int64, in time order), as `write` of each would write them."""
        if not len(times_ns):
            return
        connection, writer = self._connections[topic], self._writer
        with WRITING:
            self._storage.write_block(connection, times_ns, payloads)
            self._counts[connection.id] += len(times_ns)
        writer.min_timestamp = min(writer.min_timestamp, int(times_ns[0]))
        writer.max_timestamp = max(writer.max_timestamp, int(times_ns[-1]))

    def set_custom_data(self, key: str, value: Any) -> None:
        self._writer.set_custom_data(key, value if isinstance(value, str) else json.dumps(value))

    def close(self) -> None:
        if self._writer is not None:
            with WRITING:
                self._writer.close()  # metadata.yaml as bag_storage.LibyamlMetadata dumps it
                self._writer = None


def bag_metadata(path: str | Path) -> dict:
    """The rosbag2_bagfile_information mapping of a bag's metadata.yaml."""
    with open(Path(path, 'metadata.yaml')) as stream:  # libyaml's loader: ~10x faster
        return yaml.load(stream, Loader=_YAML_LOADER)['rosbag2_bagfile_information']


def bag_closed(path: str | Path) -> bool:
    """Whether the bag was closed: a bag whose recorder was killed has no metadata.yaml,
    and its MCAP files no summary."""
    return Path(path, 'metadata.yaml').exists()


def custom_data(path: str | Path, metadata: dict | None = None) -> dict[str, Any]:
    """The bag's custom data with our JSON values decoded ({} for a bag never closed),
    from its `metadata` (bag_metadata) where the caller has read it already."""
    if not bag_closed(path):
        return {}
    raw = (metadata if metadata is not None else bag_metadata(path)).get('custom_data') or {}
    decoded = {}
    for key, value in raw.items():
        try:
            decoded[key] = json.loads(value)
        except ValueError:
            decoded[key] = value
    return decoded


def stream_records(mcap_file: str | Path):
    """The records of an MCAP file read as a stream from the start, those of its chunks
    included, up to the last whole one: what survives of a file whose writer died."""
    from mcap.stream_reader import StreamReader
    with open(mcap_file, 'rb') as stream:
        try:
            yield from StreamReader(stream).records
        except Exception:  # noqa: BLE001 - a torn last chunk ends what can be read
            return


def salvageable_messages(path: str | Path) -> int:
    """How many messages the bag's MCAP files yield when read as a stream from the start:
    what survives of a bag whose writer died before finalizing it."""
    from mcap.records import Message
    return sum(isinstance(record, Message) for mcap_file in sorted(Path(path).glob('*.mcap'))
               for record in stream_records(mcap_file))


@dataclass
class TopicMessages:
    times_ns: list = field(default_factory=list)
    messages: list = field(default_factory=list)


def read_messages(path: str | Path) -> tuple[dict[str, 'TopicMessages'], dict[str, Any]]:
    """{topic: TopicMessages} of every message in the bag, deserialized, in time order,
    and the bag's custom data."""
    topics = {}
    with Reader(path) as reader:
        for connection, time_ns, raw in reader.messages():
            entry = topics.setdefault(connection.topic, TopicMessages())
            entry.times_ns.append(time_ns)
            entry.messages.append(deserialize(raw, connection.msgtype))
    return topics, custom_data(path)
