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
from functools import partial
from pathlib import Path

import lz4.frame
from backports import zstd  # what rosbags compresses and decompresses zstd with
from rosbags.rosbag2 import CompressionMode, StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter

# The chunk record's compression field, as the MCAP specification names it, and its codec.
COMPRESSIONS = {'zstd': ('zstd', zstd.compress), 'lz4': ('lz4', lz4.frame.compress),
                'none': ('', bytes)}
DEFAULT_COMPRESSION = 'zstd'


# An MCAP Message record's opcode and length, then its channel, sequence, log and publish time.
MESSAGE_RECORD = struct.Struct('<BQHIQQ')
MESSAGE_OPCODE = 0x05
CHUNK_SIZE = 2**20  # where rosbags' writer closes a chunk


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


def bag_writer(path: Path, version: int, compression: str) -> Writer:
    """rosbags' rosbag2 Writer of an MCAP bag whose chunks are compressed so."""
    writer = Writer(path, version=version, storage_plugin=StoragePlugin.MCAP)
    writer.STORAGE_PLUGINS = {StoragePlugin.MCAP: partial(ChunkedMcapStorage,
                                                          compression=compression)}
    return writer
