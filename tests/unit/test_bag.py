"""Bags written by our writer read back with rosbags and with the mcap library."""

import json

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from vdp_plant.bag import (
    BagWriter,
    bag_metadata,
    cdr_stamp_ns,
    custom_data,
    offered_qos,
    read_messages,
)
from vdp_plant.bag_storage import COMPRESSIONS
from vdp_plant.errors import ParameterError
from vdp_plant.protocol import stamp_from_ns


def state(ns, x, v):
    msg = JointState(name=['x'], position=[x], velocity=[v])
    stamp_from_ns(ns, msg.header.stamp)
    return msg


def write_states(path, n=5, compression='zstd'):
    writer = BagWriter(path, compression)
    writer.add_topic('/vdp/state', 'sensor_msgs/msg/JointState',
                     offered_qos('keep_all', 0, 'reliable', 'volatile'))
    writer.add_topic('/vdp/run_info', 'std_msgs/msg/String',
                     offered_qos('keep_last', 16, 'reliable', 'transient_local'))
    for k in range(n):
        writer.write('/vdp/state', k * 10_000_000,
                     serialize_message(state(k * 10_000_000, 0.5 * k, -1.0 * k)))
    writer.write('/vdp/run_info', 0, serialize_message(String(data='{"role": "plant"}')))
    writer.set_custom_data('vdp.status', {'state': 'finished'})
    writer.close()


def test_stamp_is_read_from_the_serialized_message():
    raw = serialize_message(state(12 * 10**9 + 345, 1.0, 2.0))
    assert cdr_stamp_ns(raw) == 12 * 10**9 + 345


@pytest.mark.parametrize('compression', COMPRESSIONS)
def test_bag_round_trip_with_rosbags(tmp_path, compression):
    write_states(tmp_path / 'bag', compression=compression)
    topics, custom = read_messages(tmp_path / 'bag')
    states = topics['/vdp/state']
    assert states.times_ns == [k * 10_000_000 for k in range(5)]
    assert [m.position[0] for m in states.messages] == [0.5 * k for k in range(5)]
    assert custom['vdp.status'] == {'state': 'finished'}
    meta = bag_metadata(tmp_path / 'bag')
    assert meta['storage_identifier'] == 'mcap'
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert counts == {'/vdp/state': 5, '/vdp/run_info': 1}


@pytest.mark.parametrize('compression', COMPRESSIONS)
def test_bag_is_standard_mcap_readable_by_the_mcap_library(tmp_path, compression):
    write_states(tmp_path / 'bag', compression=compression)
    (mcap_file,) = (tmp_path / 'bag').glob('*.mcap')
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        chunks = reader.get_summary().chunk_indexes
        assert {c.compression for c in chunks} == {'' if compression == 'none' else compression}
        decoded = [(channel.topic, schema.encoding, msg.log_time, ros)
                   for schema, channel, msg, ros in reader.iter_decoded_messages()]
    states = [d for d in decoded if d[0] == '/vdp/state']
    assert {d[1] for d in decoded} == {'ros2msg'}
    assert [d[2] for d in states] == [k * 10_000_000 for k in range(5)]
    assert [d[3].velocity[0] for d in states] == [-1.0 * k for k in range(5)]
    info = [d[3] for d in decoded if d[0] == '/vdp/run_info'][0]
    assert json.loads(info.data) == {'role': 'plant'}
    # The MCAP file's copy of metadata.yaml, as rosbag2 writes it: for Jazzy, like the file.
    with open(mcap_file, 'rb') as stream:
        (record,) = make_reader(stream).iter_metadata()
    copy = yaml.safe_load(record.metadata['serialized_metadata'])
    assert copy['ros_distro'] == bag_metadata(tmp_path / 'bag')['ros_distro'] == 'jazzy'
    assert copy['message_count'] == 6


def test_existing_bag_is_never_overwritten(tmp_path):
    write_states(tmp_path / 'bag')
    with pytest.raises(ParameterError, match='bag: .* exists already'):
        BagWriter(tmp_path / 'bag')
    assert custom_data(tmp_path / 'bag')['vdp.status'] == {'state': 'finished'}


def test_an_unknown_compression_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(ParameterError, match=r'^compression: must be one of zstd, lz4, none, '
                       r"got 'gzip'$"):
        BagWriter(tmp_path / 'bag', 'gzip')
    assert not (tmp_path / 'bag').exists()


def test_zstd_makes_a_run_of_states_several_times_smaller(tmp_path):
    """Smooth trajectories: the same bag four ways, its MCAP file's size each way."""
    sizes = {}
    for compression in COMPRESSIONS:
        write_states(tmp_path / compression, n=5000, compression=compression)
        sizes[compression] = sum(f.stat().st_size for f in (tmp_path / compression).glob('*.mcap'))
    assert sizes['zstd'] < sizes['lz4'] < sizes['none']
    assert sizes['zstd'] * 3 < sizes['none']


def test_a_stamp_is_new_once_in_whatever_order_two_writers_deliver():
    """The recorder's filter of resent messages: the command of step 99 (the controller
    switched from) may arrive after step 100's (the one switched to); it is new, and kept.
    A stamp seen before (a resend) is not, as long as it is among the recent ones."""
    from vdp_plant.topics import NewStamps
    stamps = NewStamps(keep=4)
    assert [stamps.add(ns) for ns in (0, 0, 0, 1, 2)] == [True, False, False, True, True]
    assert stamps.add(4) and stamps.add(3)  # out of order: 3 after 4 is new
    assert not stamps.add(4) and not stamps.add(3) and stamps.last == 4
    assert stamps.add(5) and not stamps.add(5)  # 1 is forgotten now; resends are recent


@pytest.mark.parametrize('compression', COMPRESSIONS)
def test_a_block_written_at_once_reads_back_as_written_one_by_one(tmp_path, compression):
    """write_block, the direct backend's writer: messages of a topic at once, mixed with
    single ones in the same chunks, over several chunks (6,000 states of ~300 bytes are
    ~1.8 MB: chunks close at 1 MiB), give a bag that rosbags, the mcap library and the
    column reader read as the same messages written one at a time, with the same counts
    and times in its metadata."""
    import numpy as np

    from vdp_plant.bag_columns import read_columns
    n = 12000
    payloads = [serialize_message(state(k * 10_000_000, 0.5 * k, -1.0 * k)) for k in range(n)]
    payloads = [raw + bytes(-len(raw) % 4) for raw in payloads]  # one size
    assert len({len(raw) for raw in payloads}) == 1
    for how in ('single', 'block'):
        (tmp_path / how).mkdir()
        writer = BagWriter(tmp_path / how / 'bag', compression)
        writer.add_topic('/vdp/state', 'sensor_msgs/msg/JointState',
                         offered_qos('keep_all', 0, 'reliable', 'volatile'))
        writer.add_topic('/vdp/run_info', 'std_msgs/msg/String',
                         offered_qos('keep_last', 16, 'reliable', 'transient_local'))
        writer.write('/vdp/run_info', 0, serialize_message(String(data='{"role": "plant"}')))
        writer.write('/vdp/state', 0, payloads[0])
        if how == 'single':
            for k in range(1, n):
                writer.write('/vdp/state', k * 10_000_000, payloads[k])
        else:
            for part in (range(1, 2500), range(2500, n)):  # the first fits a chunk
                writer.write_block('/vdp/state', np.array([k * 10_000_000 for k in part]),
                                   np.frombuffer(b''.join(payloads[k] for k in part),
                                                 np.uint8).reshape(len(part), -1))
        writer.close()
    (single,), (block,) = ((tmp_path / how / 'bag').glob('*.mcap') for how in ('single', 'block'))
    assert single.read_bytes() == block.read_bytes()  # the same records, the same file
    topics, _ = read_messages(tmp_path / 'block' / 'bag')
    assert topics['/vdp/state'].times_ns == [k * 10_000_000 for k in range(n)]
    assert [m.position[0] for m in topics['/vdp/state'].messages] == [0.5 * k for k in range(n)]
    with open(block, 'rb') as stream:
        reader = make_reader(stream)
        assert len(reader.get_summary().chunk_indexes) == 2
        assert [m.log_time for _, c, m in reader.iter_messages(log_time_order=True)
                if c.topic == '/vdp/state'] == [k * 10_000_000 for k in range(n)]
    columns = read_columns(tmp_path / 'block' / 'bag', {'/vdp/state': {'velocity.0'}}, set())
    assert columns.read_by == 'columns'
    assert columns.columns['/vdp/state']['velocity.0'].tolist() == [-1.0 * k for k in range(n)]
    assert bag_metadata(tmp_path / 'block' / 'bag') == bag_metadata(tmp_path / 'single' / 'bag')


def test_zstd_chunks_are_compressed_at_the_mcap_librarys_default_level(tmp_path):
    """Level 1, as `ros2 bag record -s mcap` writes them (docs/sweeps-and-analysis.md):
    each chunk is its records compressed so, not at zstd's own default (3)."""
    from backports import zstd
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader
    write_states(tmp_path / 'bag', n=5000)
    with open(next((tmp_path / 'bag').glob('*.mcap')), 'rb') as stream:
        chunks = [r for r in StreamReader(stream, emit_chunks=True).records
                  if isinstance(r, Chunk)]
    assert chunks
    for chunk in chunks:
        records = zstd.decompress(chunk.data)
        assert chunk.data == zstd.compress(records, level=1)
        assert chunk.data != zstd.compress(records, level=3)
