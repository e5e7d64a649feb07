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
    msgtype: str
    log_ns: list = field(default_factory=list)
    data: list = field(default_factory=list)  # serialized CDR, in log-time order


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
            for cid, offset in index.message_index_offsets.items():
                if cid in wanted:
                    _add_messages(stream, offset, records, wanted[cid])
    for topic in wanted.values():
        order = np.argsort(np.array(topic.log_ns, dtype=np.int64), kind='stable').tolist()
        topic.log_ns = [topic.log_ns[i] for i in order]
        topic.data = [topic.data[i] for i in order]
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
                entry = raw.setdefault(topic, RawTopic(msgtype))
                entry.log_ns.append(record.log_time)
                entry.data.append(record.data)
    return raw, counts


def _add_messages(stream, index_offset, records, topic):
    """Add the messages that a MessageIndex record (at `index_offset` in the file) points
    to in the chunk's `records`."""
    stream.seek(index_offset + _RECORD_HEAD + 2)  # past the channel id
    size = int.from_bytes(stream.read(4), 'little')
    entries = np.frombuffer(stream.read(size), dtype='<u8').reshape(-1, 2)  # (log, offset)
    starts = entries[:, 1].astype(np.int64)
    buffer = np.frombuffer(records, dtype=np.uint8)
    if len(starts) and (starts.max() + _RECORD_HEAD > len(buffer) or
                        (buffer[starts] != _MESSAGE).any()):
        raise LayoutMismatch('a message index does not point to message records')
    lengths = buffer[starts[:, None] + np.arange(1, _RECORD_HEAD)].copy().view('<u8')[:, 0]
    view, head = memoryview(records), _RECORD_HEAD + _MESSAGE_HEAD
    topic.log_ns += entries[:, 0].tolist()
    topic.data += [view[start + head:start + _RECORD_HEAD + length]
                   for start, length in zip(starts.tolist(), lengths.tolist())]


def decode_columns(data: list, msgtype: str, wanted: set[str]) -> dict[str, np.ndarray]:
    """{path: column} of the fields `wanted` ('header.stamp.sec', 'position.0',
    'header.frame_id', ...) of every message in `data`; LayoutMismatch where the walk
    does not fit.  A string column is an object array of str."""
    columns, filled = {}, dict.fromkeys(wanted, 0)
    sizes = np.fromiter((len(d) for d in data), dtype=np.int64, count=len(data))
    for size in np.unique(sizes):
        rows = np.flatnonzero(sizes == size)
        block = np.frombuffer(b''.join(data[i] for i in rows), dtype=np.uint8)
        block = block.reshape(len(rows), int(size))
        if (block[:, 1] != 1).any():
            raise LayoutMismatch('not little-endian CDR')
        walk = _Walk(block[:, 4:], wanted)
        for group, found in walk.run([('message', msgtype, '')]):
            _check_against_rosbags(data, rows[group], msgtype, found)
            for path, values in found.items():
                columns.setdefault(path, np.empty(len(data), dtype=values.dtype))
                columns[path][rows[group]] = values
                filled[path] += len(group)
    # A field no message has (an element of an empty sequence, e.g. a state's effort in a
    # bag from before it was recorded) is left out; one that only some have is a mismatch.
    missing = sorted(path for path, count in filled.items() if 0 < count < len(data))
    if missing:
        raise LayoutMismatch(f'{msgtype} has no field {missing[0]} in some messages')
    return columns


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
        return np.ascontiguousarray(self.body[rows, offset:offset + width]).view(dtype)[:, 0]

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
        raw = np.ascontiguousarray(self.body[rows, offset:offset + length - 1])  # no NUL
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


def _check_against_rosbags(data, rows, msgtype, found):
    for position in {0, len(rows) - 1}:
        message = deserialize(bytes(data[rows[position]]), msgtype)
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
                merged = raw.setdefault(topic, RawTopic(part.msgtype))
                merged.log_ns += part.log_ns
                merged.data += part.data
            for topic, count in part_counts.items():
                counts[topic] = counts.get(topic, 0) + count
        columns = {topic: decode_columns(raw[topic].data, raw[topic].msgtype, wanted)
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
