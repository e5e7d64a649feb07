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


class ChunkedMcapStorage(McapWriter):
    """rosbags' MCAP storage with the chunk codec of `compression`."""

    def __init__(self, path: Path, mode: CompressionMode, *, compression: str):
        super().__init__(path, mode)
        self.compression, self.compressor = COMPRESSIONS[compression]


def bag_writer(path: Path, version: int, compression: str) -> Writer:
    """rosbags' rosbag2 Writer of an MCAP bag whose chunks are compressed so."""
    writer = Writer(path, version=version, storage_plugin=StoragePlugin.MCAP)
    writer.STORAGE_PLUGINS = {StoragePlugin.MCAP: partial(ChunkedMcapStorage,
                                                          compression=compression)}
    return writer
