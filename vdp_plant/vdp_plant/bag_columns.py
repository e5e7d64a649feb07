"""A bag's messages as numpy columns, read without a Python object per message.

rosbags' reader and deserializer cost ~30 us a message (a run of 5,000 steps has 20,000):
most of the analysis of a sweep.  Here mcap reads the summary and each chunk, the chunk's
message indexes give each message's offset (a topic not asked for costs nothing), and
the CDR of all messages of a topic is decoded at once: the messages of one topic have
the same layout but where a string or a sequence differs in length, so the walk over
the type's fields (from the rosbags type store) reads each length for all messages
together and splits them where lengths differ.  Every group of messages with one layout
is checked against rosbags' own deserializer (its first and last message); a bag the
walk does not fit is read with rosbags, message by message.
"""

import struct
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import get_chunk_data_stream
from rosbags.interfaces import Nodetype

from .bag import TYPESTORE, bag_closed, deserialize, read_messages, stream_records

_PRIMITIVES = {'bool': '<u1', 'byte': '<u1', 'char': '<u1', 'int8': '<i1', 'uint8': '<u1',
               'int16': '<i2', 'uint16': '<u2', 'int32': '<i4', 'uint32': '<u4',
               'float32': '<f4', 'int64': '<i8', 'uint64': '<u8', 'float64': '<f8'}
_MESSAGE = 0x05  # the opcode of a Message record
_RECORD_HEAD = 9  # opcode (1) and record length (8)
_MESSAGE_HEAD = struct.calcsize('<HIQQ')  # channel id, sequence, log time, publish time


class LayoutMismatch(Exception):
    """The messages of a topic do not fit the walk: read them the slow way."""


@dataclass
class RawTopic:
    """A topic's serialized messages: slices of byte buffers (the chunks' records), kept
    as arrays of where each message starts and how long it is, not a Python object each;
    `data` gives them one by one."""

    msgtype: str
    log_ns: list = field(default_factory=list)  # per buffer: its messages' log times
    buffers: list = field(default_factory=list)  # numpy uint8 arrays
    starts: list = field(default_factory=list)  # per buffer: its messages' offsets
    lengths: list = field(default_factory=list)  # per buffer: their lengths

    @classmethod
    def of(cls, msgtype: str, data: list, log_ns: list | None = None) -> 'RawTopic':
        """A topic of the serialized messages `data` (at `log_ns`, by default in order)."""
        topic = cls(msgtype)
        for i, raw in enumerate(data):
            topic.add(np.frombuffer(bytes(raw), dtype=np.uint8),
                      [log_ns[i] if log_ns else i], [0], [len(raw)])
        return topic

    def add(self, buffer: np.ndarray, log_ns, starts: np.ndarray, lengths: np.ndarray):
        self.log_ns.append(log_ns)
        self.buffers.append(buffer)
        self.starts.append(np.asarray(starts, dtype=np.int64))
        self.lengths.append(np.asarray(lengths, dtype=np.int64))

    def extend(self, other: 'RawTopic'):
        for part in zip(other.buffers, other.log_ns, other.starts, other.lengths):
            self.add(*part)

    def gathered(self) -> tuple[list, np.ndarray, np.ndarray, np.ndarray]:
        """(the buffers, each message's buffer, its start there, its length), in log-time
        order.  The buffers are left apart: joining them copied every chunk for each topic."""
        empty = np.empty(0, dtype=np.int64)
        if not self.buffers:
            return [], empty, empty, empty
        which = np.concatenate([np.full(len(s), i) for i, s in enumerate(self.starts)])
        log_ns = np.concatenate([np.asarray(part, dtype=np.int64) for part in self.log_ns])
        order = np.argsort(log_ns, kind='stable')
        return self.buffers, which[order], np.concatenate(self.starts)[order], \
            np.concatenate(self.lengths)[order]

    @property
    def data(self) -> list:
        """The messages' CDR bytes, in log-time order."""
        buffers, which, starts, lengths = self.gathered()
        views = [memoryview(buffer) for buffer in buffers]
        return [views[b][a:a + n]
                for b, a, n in zip(which.tolist(), starts.tolist(), lengths.tolist())]


def read_raw(mcap_path: str | Path, topics: set[str]) -> tuple[dict[str, RawTopic],
                                                                dict[str, int]]:
    """({topic: RawTopic} of the `topics`, {topic: message count} of all) of an indexed
    MCAP file (a finished bag); LayoutMismatch for a file without a summary."""
    with open(mcap_path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
        if summary is None or not summary.chunk_indexes or summary.statistics is None:
            raise LayoutMismatch(f'{mcap_path}: no summary with chunk indexes')
        channels = summary.channels
        wanted = {cid: RawTopic(summary.schemas[c.schema_id].name)
                  for cid, c in channels.items() if c.topic in topics}
        for index in summary.chunk_indexes:
            if not wanted.keys() & index.message_index_offsets.keys():
                continue
            stream.seek(index.chunk_start_offset + _RECORD_HEAD)
            chunk = Chunk.read(ReadDataStream(BytesIO(
                stream.read(index.chunk_length - _RECORD_HEAD))))
            reader, size = get_chunk_data_stream(chunk)
            records = reader.read(size)
            buffer = np.frombuffer(records, dtype=np.uint8)
            for cid, offset in index.message_index_offsets.items():
                if cid in wanted:
                    _add_messages(stream, offset, buffer, wanted[cid])
    counts = {channels[cid].topic: count
              for cid, count in summary.statistics.channel_message_counts.items()}
    return {channels[cid].topic: topic for cid, topic in wanted.items()}, counts


def read_stream(mcap_path: str | Path, topics: set[str]) -> tuple[dict[str, RawTopic],
                                                                   dict[str, int]]:
    """read_raw's answer for an MCAP file that was never finished (its recorder was
    killed): its records read as a stream from the start, up to the last whole chunk."""
    schemas, channels, raw, counts = {}, {}, {}, {}
    for record in stream_records(mcap_path):
        if isinstance(record, Schema):
            schemas[record.id] = record.name
        elif isinstance(record, Channel):
            channels[record.id] = (record.topic, schemas[record.schema_id])
        elif isinstance(record, Message) and record.channel_id in channels:
            topic, msgtype = channels[record.channel_id]
            counts[topic] = counts.get(topic, 0) + 1
            if topic in topics:
                raw.setdefault(topic, RawTopic(msgtype)).extend(
                    RawTopic.of(msgtype, [record.data], [record.log_time]))
    return raw, counts


def _add_messages(stream, index_offset, buffer, topic):
    """Add the messages that a MessageIndex record (at `index_offset` in the file) points
    to in the chunk's records (`buffer`)."""
    stream.seek(index_offset + _RECORD_HEAD + 2)  # past the channel id
    size = int.from_bytes(stream.read(4), 'little')
    entries = np.frombuffer(stream.read(size), dtype='<u8').reshape(-1, 2)  # (log, offset)
    starts = entries[:, 1].astype(np.int64)
    if len(starts) and (starts.max() + _RECORD_HEAD > len(buffer) or
                        (buffer[starts] != _MESSAGE).any()):
        raise LayoutMismatch('a message index does not point to message records')
    lengths = buffer[starts[:, None] + np.arange(1, _RECORD_HEAD)].copy().view('<u8')[:, 0]
    topic.add(buffer, entries[:, 0], starts + _RECORD_HEAD + _MESSAGE_HEAD,
              lengths.astype(np.int64) - _MESSAGE_HEAD)


def decode_columns(topic: RawTopic, wanted: set[str]) -> dict[str, np.ndarray]:
    """{path: column} of the fields `wanted` ('header.stamp.sec', 'position.0',
    'header.frame_id', ...) of every message of `topic`; LayoutMismatch where the walk
    does not fit.  A string column is an object array of str."""
    columns, filled = {}, dict.fromkeys(wanted, 0)
    buffers, which, starts, sizes = topic.gathered()
    for size in np.unique(sizes):
        rows = np.flatnonzero(sizes == size)
        block = _message_rows(buffers, which[rows], starts[rows], int(size))
        if (block[:, 1] != 1).any():
            raise LayoutMismatch('not little-endian CDR')
        walk = _Walk(block[:, 4:], wanted)
        for group, found in walk.run([('message', topic.msgtype, '')]):
            _check_against_rosbags(block[group], topic.msgtype, found)
            for path, values in found.items():
                columns.setdefault(path, np.empty(len(sizes), dtype=values.dtype))
                columns[path][rows[group]] = values
                filled[path] += len(group)
    # A field no message has (an element of an empty sequence, e.g. a state's effort in a
    # bag from before it was recorded) is left out; one that only some have is a mismatch.
    missing = sorted(path for path, count in filled.items() if 0 < count < len(sizes))
    if missing:
        raise LayoutMismatch(f'{topic.msgtype} has no field {missing[0]} in some messages')
    return columns


MAX_STRIDED_RUNS = 64  # more runs of one stride than this: gathered byte by byte


def _message_rows(buffers: list, which: np.ndarray, starts: np.ndarray,
                  size: int) -> np.ndarray:
    """The messages of `size` bytes at `starts` in `buffers[which]`, a message a row.  A
    topic's messages in a chunk most often lie at one stride (a step writes the same
    records): each such run is a strided view of its buffer, copied once into the block.
    Gathering every byte by index from the buffers joined made a bag's analysis twice as
    slow."""
    runs, first, count = [], 0, len(starts)
    while first < count and len(runs) < MAX_STRIDED_RUNS:
        last = first
        if first + 1 < count and which[first + 1] == which[first]:
            stride = int(starts[first + 1] - starts[first])
            if stride > 0:
                off = np.flatnonzero((np.diff(starts[first:]) != stride)
                                     | (which[first + 1:] != which[first]))
                last = first + (int(off[0]) if len(off) else count - 1 - first)
        runs.append(np.lib.stride_tricks.as_strided(
            buffers[which[first]][starts[first]:], shape=(last - first + 1, size),
            strides=(max(int(starts[min(first + 1, last)] - starts[first]), 1), 1),
            writeable=False))
        first = last + 1
    if first < count:  # no runs to speak of: byte by byte
        offsets = np.cumsum([0] + [len(buffer) for buffer in buffers[:-1]])
        return np.concatenate(buffers)[(offsets[which] + starts)[:, None] + np.arange(size)]
    return runs[0] if len(runs) == 1 else np.concatenate(runs)


class _Walk:
    """The walk over a type's fields for a block of same-size messages (rows x bytes)."""

    def __init__(self, body: np.ndarray, wanted: set[str]):
        self.body, self.wanted = body, wanted

    def run(self, todo):
        """Yields (row indices, {path: values}) for each group of one layout."""
        stack = [(np.arange(len(self.body)), 0, list(todo), {})]
        while stack:
            rows, offset, todo, found = stack.pop()
            split = None
            while todo and split is None:
                kind, what, path = todo.pop(0)
                if kind == 'message':
                    todo[:0] = [_field_item(node, f'{path}{name}')
                                for name, node in TYPESTORE.fielddefs[what][1]]
                    continue
                if kind == 'primitive':
                    offset = self.primitive(rows, offset, what, path, found)
                    continue
                offset = _align(offset, 4)
                counts = self.column(rows, offset, '<u4')
                offset += 4
                if (counts != counts[0]).any():
                    split = counts
                    todo.insert(0, (kind, what, path))
                    offset -= 4
                    break
                count = int(counts[0])
                if kind == 'string':
                    if path in self.wanted:
                        found[path] = self.strings(rows, offset, count)
                    offset += count
                else:  # a sequence: its elements, then what follows
                    element, typename = _element_item(what)
                    dot = '.' if element == 'message' else ''
                    todo[:0] = [(element, typename, f'{path}.{i}{dot}') for i in range(count)]
            if split is not None:
                for value in np.unique(split):
                    stack.append((rows[split == value], offset, list(todo), dict(
                        (path, values[split == value]) for path, values in found.items())))
                continue
            if offset > self.body.shape[1]:
                raise LayoutMismatch('the walk runs past the message')
            yield rows, found

    def column(self, rows, offset, dtype):
        width = np.dtype(dtype).itemsize
        if offset + width > self.body.shape[1]:
            raise LayoutMismatch('the walk runs past the message')
        return self.cells(rows, offset, offset + width).view(dtype)[:, 0]

    def cells(self, rows, start, stop):
        """Bytes start:stop of the block's `rows` (ascending), contiguous: of all rows, most
        often, a slice (indexing by row numbers costs several times more)."""
        whole = len(rows) == len(self.body)
        return np.ascontiguousarray(self.body[:, start:stop] if whole else
                                    self.body[rows, start:stop])

    def primitive(self, rows, offset, typename, path, found):
        if typename not in _PRIMITIVES:
            raise LayoutMismatch(f'unsupported type {typename}')
        width = np.dtype(_PRIMITIVES[typename]).itemsize
        offset = _align(offset, width)
        if path in self.wanted:
            found[path] = self.column(rows, offset, _PRIMITIVES[typename])
        return offset + width

    def strings(self, rows, offset, length):
        if length <= 1:
            return np.full(len(rows), '', dtype=object)
        raw = self.cells(rows, offset, offset + length - 1)  # no NUL
        distinct, which = np.unique(raw.view(f'S{length - 1}')[:, 0], return_inverse=True)
        return np.array([text.decode() for text in distinct], dtype=object)[which]


def _align(offset, width):
    return offset + (-offset) % width


def _field_item(node, path):
    nodetype, details = node
    if nodetype == Nodetype.NAME:
        return ('message', details, f'{path}.')
    if nodetype == Nodetype.BASE:
        return ('string' if details[0] == 'string' else 'primitive', details[0], path)
    if nodetype == Nodetype.SEQUENCE:
        return ('sequence', details[0], path)
    raise LayoutMismatch(f'unsupported field {path} (fixed-size arrays are read the slow way)')


def _element_item(node):
    nodetype, details = node
    if nodetype == Nodetype.NAME:
        return 'message', details
    if nodetype == Nodetype.BASE:
        return ('string' if details[0] == 'string' else 'primitive'), details[0]
    raise LayoutMismatch('unsupported sequence element')


def _check_against_rosbags(block, msgtype, found):
    """The first and last message of a group of one layout (rows of `block`), read by
    rosbags, hold the values the walk found."""
    for position in {0, len(block) - 1}:
        message = deserialize(block[position].tobytes(), msgtype)
        for path, values in found.items():
            want, got = _attribute(message, path), values[position]
            if want != got and not (want != want and got != got):  # NaN is NaN
                raise LayoutMismatch(f'{msgtype}.{path} differs from rosbags\' reading')


def _attribute(message, path):
    for part in path.split('.'):
        message = message[int(part)] if part.isdigit() else getattr(message, part)
    return message


@dataclass
class BagColumns:
    columns: dict  # {topic: {field path: column}} of the topics asked for by field
    messages: dict  # {topic: [message]} of the topics asked for whole, deserialized
    counts: dict  # {topic: number of messages} of every topic
    # 'columns' (the fast walk), or 'rosbags: why the walk did not fit' (message by message)
    read_by: str = 'columns'


def read_columns(bag: str | Path, fields: dict[str, set[str]], whole: set[str]) -> BagColumns:
    """The `fields` of each topic as columns and the messages of the `whole` topics, fast;
    where the walk does not fit, every message is deserialized with rosbags instead."""
    try:
        raw, counts = {}, {}
        files = sorted(Path(bag).glob('*.mcap'))
        if not files:
            raise LayoutMismatch('no MCAP file')
        read = read_raw if bag_closed(bag) else read_stream
        for mcap_file in files:
            parts, part_counts = read(mcap_file, set(fields) | whole)
            for topic, part in parts.items():
                raw.setdefault(topic, RawTopic(part.msgtype)).extend(part)
            for topic, count in part_counts.items():
                counts[topic] = counts.get(topic, 0) + count
        columns = {topic: decode_columns(raw[topic], wanted)
                   for topic, wanted in fields.items() if topic in raw}
        messages = {topic: [deserialize(bytes(d), raw[topic].msgtype) for d in raw[topic].data]
                    for topic in whole if topic in raw}
        return BagColumns(columns, messages, counts)
    except LayoutMismatch as mismatch:
        return _read_columns_slowly(bag, fields, whole, f'rosbags: {mismatch}')


def _read_columns_slowly(bag, fields, whole, why='rosbags'):
    topics, _ = read_messages(bag)
    columns = {topic: _columns_of(topics[topic].messages, wanted)
               for topic, wanted in fields.items() if topic in topics}
    return BagColumns(columns, {t: topics[t].messages for t in whole if t in topics},
                      {t: len(entry.messages) for t, entry in topics.items()}, why)


def _columns_of(messages, wanted):
    """{path: column} of the `wanted` fields that the messages have, as decode_columns."""
    columns = {}
    for path in wanted:
        try:
            columns[path] = _column([_attribute(m, path) for m in messages])
        except IndexError:  # an element of a sequence some message lacks
            if any(_has(m, path) for m in messages):
                raise LayoutMismatch(f'some messages have no field {path}') from None
    return columns


def _has(message, path):
    try:
        _attribute(message, path)
        return True
    except IndexError:
        return False


def _column(values):
    return np.array(values, dtype=object if values and isinstance(values[0], str) else None)
