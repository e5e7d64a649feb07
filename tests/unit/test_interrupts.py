"""Ctrl-C and SIGTERM held off while a bag's records are written (vdp_plant.interrupts):
raised where the write ends, the bag whole, each message once."""

import os
import signal

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from vdp_plant.bag import BagWriter, offered_qos, read_messages
from vdp_plant.interrupts import WRITING, interrupt_on
from vdp_plant.protocol import stamp_from_ns


@pytest.fixture
def handlers():
    """The `vdp` command's handlers for the test, pytest's own back afterwards."""
    saved = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    interrupt_on(*saved)
    yield
    for signum, handler in saved.items():
        signal.signal(signum, handler)


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGINT])
def test_a_signal_in_a_write_is_raised_where_the_outermost_write_ends(handlers, signum):
    done = []
    with pytest.raises(KeyboardInterrupt):
        with WRITING:
            with WRITING:
                os.kill(os.getpid(), signum)
                done.append('inner')
            done.append('outer')  # the inner block's end does not raise it
    assert done == ['inner', 'outer'] and not WRITING.pending
    with pytest.raises(KeyboardInterrupt):  # and outside a write, at once
        os.kill(os.getpid(), signum)


def states(first, n):
    payloads = []
    for k in range(first, first + n):
        msg = JointState(name=['x'], position=[0.5 * k], velocity=[-1.0 * k])
        stamp_from_ns(k * 10_000_000, msg.header.stamp)
        payloads.append(serialize_message(msg))
    return np.array([k * 10_000_000 for k in range(first, first + n)]), \
        np.frombuffer(b''.join(payloads), np.uint8).reshape(n, -1)


def test_a_signal_while_a_block_closes_its_chunk_leaves_the_bag_whole(handlers, tmp_path):
    """SIGTERM while a block's full chunk is being compressed (where a direct run's last
    flush once wrote into the half-closed chunk again): the block is written whole, the
    interrupt comes after it, and the bag closed then holds every message once."""
    writer = BagWriter(tmp_path / 'bag')
    writer.add_topic('/vdp/state', 'sensor_msgs/msg/JointState',
                     offered_qos('keep_all', 0, 'reliable', 'volatile'))
    storage = writer._storage
    compress = storage.compressor

    def compressor(records):
        os.kill(os.getpid(), signal.SIGTERM)
        storage.compressor = compress  # once
        return compress(records)
    storage.compressor = compressor
    with pytest.raises(KeyboardInterrupt):
        writer.write_block('/vdp/state', *states(0, 20000))  # ~2.2 MB: a chunk closes
    writer.write_block('/vdp/state', *states(20000, 10))
    writer.close()
    topics, _ = read_messages(tmp_path / 'bag')
    assert topics['/vdp/state'].times_ns == [k * 10_000_000 for k in range(20010)]
    assert [m.position[0] for m in topics['/vdp/state'].messages] == \
        [0.5 * k for k in range(20010)]
