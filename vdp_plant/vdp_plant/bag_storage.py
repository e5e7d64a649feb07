"""The MCAP file of a bag, its chunks compressed with zstd, lz4 or nothing.

rosbags' Writer keeps the bag (connections, counts, metadata.yaml) and its MCAP storage
writes the file; that storage compresses chunks with zstd or not at all.  This one is the
same storage with the chunk codec chosen, as rosbag2's MCAP storage does
(`ros2 bag record -s mcap --storage-preset-profile zstd_fast`): the compression is inside
the MCAP file, metadata.yaml says none, and every MCAP reader (rosbags, mcap, Foxglove,
rosbag2) decompresses the chunks itself.  Measured (docs/benchmark.md): mcap's own writer
costs ~7 us a step more than rosbags' (it builds each record in Python objects), so the
recorder keeps rosbags'.
"""

import struct
from collections import defaultdict
from functools import cache, partial
from io import BytesIO, StringIO
from pathlib import Path

import lz4.frame
import numpy as np
import yaml
from backports import zstd  # what rosbags compresses and decompresses zstd with
from rosbags.rosbag2 import CompressionMode, StoragePlugin, Writer, storage_mcap
from rosbags.rosbag2 import writer as rosbags_writer
from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk

# The chunk record's compression field, as the MCAP specification names it, and its codec.
# zstd at level 1, the MCAP library's Default level (what `ros2 bag record -s mcap`
# writes): 30% less time than zstd's own default (3), for bags 8% larger.
COMPRESSIONS = {'zstd': ('zstd', partial(zstd.compress, level=1)),
                'lz4': ('lz4', lz4.frame.compress), 'none': ('', bytes)}
DEFAULT_COMPRESSION = 'zstd'
YAML_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)
ROS_DISTRO = 'jazzy'


# An MCAP Message record's opcode and length, then its channel, sequence, log and publish time.
MESSAGE_RECORD = struct.Struct('<BQHIQQ')
MESSAGE_OPCODE = 0x05
CHUNK_SIZE = 2**20  # where rosbags' writer closes a chunk
# The other records a chunk brings: Chunk (its times, sizes, CRC 0: not computed, as
# rosbags writes it), MessageIndex (channel, then (log time, offset) pairs), and the
# ChunkIndex kept for the summary (times, where the chunk lies, its message indexes, ...).
CHUNK_OPCODE, MESSAGE_INDEX_OPCODE = 0x06, 0x07
CHUNK_HEAD = struct.Struct('<BQQQQI')
MESSAGE_INDEX_HEAD = struct.Struct('<BQHI')
CHUNK_INDEX_HEAD = struct.Struct('<QQQQI')


def message_records(channel: int, timestamps: np.ndarray, payloads: np.ndarray) -> np.ndarray:
    """The Message records of `payloads` (n x size bytes) at `timestamps`, as one array:
    the bytes `write` makes of each, in a row."""
    count, size = payloads.shape
    records = np.empty(count, np.dtype([  # packed: numpy adds no padding unless asked
        ('opcode', 'u1'), ('length', '<u8'), ('channel', '<u2'), ('sequence', '<u4'),
        ('log_time', '<u8'), ('publish_time', '<u8'), ('data', 'u1', (size,))]))
    records['opcode'], records['length'], records['channel'] = MESSAGE_OPCODE, 22 + size, channel
    records['sequence'] = 0
    records['log_time'] = records['publish_time'] = timestamps
    records['data'] = payloads
    return records


class ChunkedMcapStorage(McapWriter):
    """rosbags' MCAP storage with the chunk codec of `compression`, and its `write` with
    each record's header packed at once: rosbags writes it field by field (six calls), which
    made the writer's cost a step larger than the loop's on the direct backend."""

    def __init__(self, path: Path, mode: CompressionMode, *, compression: str):
        super().__init__(path, mode)
        self.compression, self.compressor = COMPRESSIONS[compression]

    def write(self, connection, timestamp: int, data: bytes) -> None:
        """rosbags' McapWriter.write, the same records and bookkeeping."""
        chunk, channel = self.chunk, connection.id
        if timestamp < self.message_start_time:
            self.message_start_time = timestamp
        if timestamp > self.message_end_time:
            self.message_end_time = timestamp
        if timestamp < chunk.message_start_time:
            chunk.message_start_time = timestamp
        if timestamp > chunk.message_end_time:
            chunk.message_end_time = timestamp
        self.channel_stats[channel] += 1
        chunk.msgs[channel].append((timestamp, chunk.bio.tell()))
        chunk.bio.write(MESSAGE_RECORD.pack(MESSAGE_OPCODE, 22 + len(data), channel, 0,
                                            timestamp, timestamp))
        chunk.bio.write(data)
        if chunk.bio.tell() > CHUNK_SIZE:
            self.close_chunk()


    def write_block(self, connection, timestamps: np.ndarray, payloads: np.ndarray) -> None:
        """Messages of one channel at once (`payloads`, n x size bytes, at `timestamps`,
        in time order): the records and bookkeeping of `write` called for each, its chunks
        closed where it would close them, at a cost per block rather than per message."""
        channel, done = connection.id, 0
        records = message_records(channel, timestamps, payloads)
        size = records.dtype.itemsize
        while done < len(records):
            chunk = self.chunk
            # As many as fit, and one more: `write` closes a chunk once it is over the size.
            count = min(len(records) - done, (CHUNK_SIZE - chunk.bio.tell()) // size + 1)
            part = timestamps[done:done + count]
            first, last = int(part[0]), int(part[-1])
            self.message_start_time = min(self.message_start_time, first)
            self.message_end_time = max(self.message_end_time, last)
            chunk.message_start_time = min(chunk.message_start_time, first)
            chunk.message_end_time = max(chunk.message_end_time, last)
            self.channel_stats[channel] += count
            offsets = chunk.bio.tell() + size * np.arange(count, dtype=np.uint64)
            chunk.msgs[channel].append(np.column_stack([part.astype(np.uint64), offsets]))
            chunk.bio.write(records[done:done + count].tobytes())
            done += count
            if chunk.bio.tell() > CHUNK_SIZE:
                self.close_chunk()

    def close_chunk(self) -> None:
        """rosbags' McapWriter.close_chunk, the same records, with message indexes whose
        entries are (log time, offset) tuples from `write` or arrays from `write_block`."""
        chunk = self.chunk
        records = chunk.bio.getvalue()
        compressed = self.compressor(records)
        codec = self.compression.encode()
        chunk_start = self.bio.tell()
        body = 8 + 8 + 8 + 4 + 4 + len(codec) + 8 + len(compressed)
        self.bio.write(CHUNK_HEAD.pack(CHUNK_OPCODE, body, chunk.message_start_time,
                                       chunk.message_end_time, len(records), 0))
        self.bio.write(struct.pack('<I', len(codec)) + codec)
        self.bio.write(struct.pack('<Q', len(compressed)))
        self.bio.write(compressed)
        chunk_end = self.bio.tell()
        offsets = []
        for channel, entries in chunk.msgs.items():
            offsets.append((channel, self.bio.tell()))
            table = index_entries(entries)
            self.bio.write(MESSAGE_INDEX_HEAD.pack(MESSAGE_INDEX_OPCODE, 2 + 4 + len(table),
                                                   channel, len(table)))
            self.bio.write(table)
        index = BytesIO()
        index.write(CHUNK_INDEX_HEAD.pack(chunk.message_start_time, chunk.message_end_time,
                                          chunk_start, chunk_end - chunk_start, len(offsets) * 10))
        for channel, offset in offsets:
            index.write(struct.pack('<HQ', channel, offset))
        index.write(struct.pack('<Q', self.bio.tell() - chunk_end))
        index.write(struct.pack('<I', len(codec)) + codec)
        index.write(struct.pack('<QQ', len(compressed), len(records)))
        self.chunks.append(index)
        self.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))


def index_entries(entries: list) -> bytes:
    """A message index's (log time, offset) pairs as uint64 bytes, in the order written:
    `entries` holds tuples (one message each) and arrays (a block each)."""
    parts, singles = [], []
    for entry in entries:
        if isinstance(entry, tuple):
            singles.append(entry)
            continue
        if singles:
            parts.append(np.array(singles, dtype='<u8'))
            singles = []
        parts.append(entry.astype('<u8'))
    if singles:
        parts.append(np.array(singles, dtype='<u8'))
    return b''.join(part.tobytes() for part in parts)


class LibyamlMetadata:
    """What rosbags' Writer dumps metadata.yaml (and the MCAP file's copy of it, and each
    connection's QoS profiles) with, in place of ruamel.yaml: the same document through
    PyYAML's libyaml dumper.  ruamel's representer is pure Python (its tags are decoded
    for every node): closing a bag took 65 ms of its 240 ms on the direct backend; with
    libyaml 3 ms.  It also names the
    distribution the bag is for, as rosbag2 of ROS 2 Jazzy writes it, where rosbags
    names itself."""

    def __init__(self, typ='safe'):
        self.default_flow_style = False

    def dump(self, data, stream):
        if isinstance(data, list):  # a connection's QoS profiles: the same few every bag
            stream.write(self.dumped_qos(data))
            return
        # The metadata: the file's, or the MCAP file's copy.
        information = data.get('rosbag2_bagfile_information', data) \
            if isinstance(data, dict) else {}
        if information.get('ros_distro') == 'rosbags':
            information['ros_distro'] = ROS_DISTRO
        self.write(data, stream)

    def write(self, data, stream):
        yaml.dump(data, stream, Dumper=YAML_DUMPER, default_flow_style=self.default_flow_style,
                  sort_keys=False)

    def dumped_qos(self, profiles: list) -> str:
        """The YAML of QoS profiles, dumped once a process."""
        key = (self.default_flow_style, repr(profiles))
        if key not in DUMPED_QOS:
            stream = StringIO()
            self.write(profiles, stream)
            DUMPED_QOS[key] = stream.getvalue()
        return DUMPED_QOS[key]


DUMPED_QOS = {}  # (flow style, repr of a connection's QoS profiles): their YAML


rosbags_writer.YAML = LibyamlMetadata
# rosbags' MCAP storage names its version in every file's header, looked up among the
# installed distributions for each bag (0.45 ms a bag on a persistent graph): once a
# process.
storage_mcap.version = cache(storage_mcap.version)


def bag_writer(path: Path, version: int, compression: str) -> Writer:
    """rosbags' rosbag2 Writer of an MCAP bag whose chunks are compressed so."""
    writer = Writer(path, version=version, storage_plugin=StoragePlugin.MCAP)
    writer.STORAGE_PLUGINS = {StoragePlugin.MCAP: partial(ChunkedMcapStorage,
                                                          compression=compression)}
    return writer
