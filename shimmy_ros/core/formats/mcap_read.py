"""A defensive MCAP reader: any file, however damaged, gives records or one clear reason.

Run files are data from elsewhere: a crash cuts them at any byte, a disk flips bits, anybody
can craft one. :class:`Scanner` reads a file sequentially and yields its data-section records
(header, schemas, channels, metadata, and the messages of each chunk as one
:class:`MessageBatch` of arrays), and guarantees:

* the file is opened without blocking and only read when it is a regular file (a FIFO,
  ``/dev/zero`` or a directory is refused at once);
* every declared length (record, chunk, string, map, compressed and uncompressed size) is
  checked against what the file still holds and against the limits below *before* anything
  is allocated, so a 180 KB file cannot make the reader allocate gigabytes;
* a chunk is decompressed with its output bounded by its declared size (a zstd bomb stops
  there), and its CRC-32 is checked when the writer stored one;
* the data-section CRC of a finalised file is checked (``crc_mismatch``);
* records inside a chunk are walked by a compiled loop (a 10-minute 1 kHz file has about
  two million), which checks that they tile the chunk exactly.

Where the file stops making sense (cut off, a length running past the end, a damaged chunk)
the scanner stops and says why in :attr:`Scanner.problem`: everything before that point was
complete and checked. Files that are not MCAP raise :class:`RunFileError`.
"""

import dataclasses
import os
import struct
from typing import Dict, Iterator, List, Optional, Union
import zlib

import numpy as np

from shimmy_ros.core.errors import brief, RunFileError
from shimmy_ros.core.formats import text
from shimmy_ros.core.physics.compiled import njit

MAGIC = b'\x89MCAP0\r\n'

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_ATTACHMENT = 0x09
OP_ATTACHMENT_INDEX = 0x0A
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

#: Largest chunk accepted, compressed or not, bytes (this package writes 4 MiB chunks).
MAX_CHUNK_BYTES = 64 * 1024 * 1024
#: Largest record other than a chunk or an attachment, bytes.
MAX_RECORD_BYTES = 64 * 1024 * 1024
#: Most messages read from one file: MESSAGES_PER_BYTE per byte of the file, at least
#: MIN_MESSAGE_LIMIT, at most MAX_MESSAGES. A message of a real run costs at least a few
#: compressed bytes (its stamps and sequence number change); millions of empty messages
#: in a 50 KB file are a flood that would cost the tools gigabytes.
MESSAGES_PER_BYTE = 4
MIN_MESSAGE_LIMIT = 100_000
MAX_MESSAGES = 50_000_000
#: Most bytes decompressed from one file: DECOMPRESSED_PER_BYTE per byte of the file, at
#: least MIN_DECOMPRESSED_LIMIT (the total work of reading it is bounded by the file's size).
DECOMPRESSED_PER_BYTE = 64
MIN_DECOMPRESSED_LIMIT = 256 * 1024 * 1024
#: Most entries in one metadata record or channel metadata map.
MAX_MAP_ENTRIES = 10_000
#: Longest name (topic, schema name, encoding, profile), bytes.
MAX_NAME_BYTES = 4096

_RECORD_HEAD = struct.Struct('<BQ')
_U16 = struct.Struct('<H')
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')
_READ_PIECE = 1 << 20


class _Bad(Exception):
    """A record's content contradicts its own lengths (internal)."""


class _Cursor:
    """Bounded little-endian reads from one record's content."""

    __slots__ = ('data', 'pos')

    def __init__(self, data: bytes):
        self.data = data
        self.pos = 0

    def _take(self, n: int) -> bytes:
        if n < 0 or self.pos + n > len(self.data):
            raise _Bad(f'a field of {n} bytes runs past the end of its record')
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return _U16.unpack(self._take(2))[0]

    def u32(self) -> int:
        return _U32.unpack(self._take(4))[0]

    def u64(self) -> int:
        return _U64.unpack(self._take(8))[0]

    def blob(self, limit: int) -> bytes:
        n = self.u32()
        if n > limit:
            raise _Bad(f'a field declares {n} bytes, more than the limit of {limit}')
        return self._take(n)

    def string(self, limit: int = MAX_NAME_BYTES) -> str:
        raw = self.blob(limit)
        try:
            return raw.decode('utf-8')
        except UnicodeDecodeError:
            raise _Bad(f'a string is not UTF-8: {brief(raw)}') from None

    def string_map(self) -> Dict[str, str]:
        n = self.u32()
        if n > len(self.data) - self.pos:
            raise _Bad(f'a map of {n} bytes runs past the end of its record')
        end = self.pos + n
        out: Dict[str, str] = {}
        while self.pos < end:
            if len(out) >= MAX_MAP_ENTRIES:
                raise _Bad(f'a map has more than {MAX_MAP_ENTRIES} entries')
            key = self.string(MAX_RECORD_BYTES)
            out[key] = self.string(MAX_RECORD_BYTES)
        if self.pos != end:
            raise _Bad('a map runs past its declared length')
        return out

    def rest(self) -> bytes:
        return self._take(len(self.data) - self.pos)


@dataclasses.dataclass(frozen=True)
class Header:
    """The MCAP header record."""

    profile: str
    library: str


@dataclasses.dataclass(frozen=True)
class Schema:
    """A schema record."""

    schema_id: int
    name: str
    encoding: str
    data: bytes


@dataclasses.dataclass(frozen=True)
class Channel:
    """A channel record."""

    channel_id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: Dict[str, str]


@dataclasses.dataclass(frozen=True)
class Metadata:
    """A metadata record."""

    name: str
    metadata: Dict[str, str]


@dataclasses.dataclass
class MessageBatch:
    """The messages of one chunk (or one message outside chunks), as arrays.

    ``raw`` holds the records; message k's payload is ``raw[data_start[k]:][:data_length[k]]``.
    """

    raw: bytes
    channel: np.ndarray          # uint16
    sequence: np.ndarray         # uint32
    log_time: np.ndarray         # uint64, ns
    publish_time: np.ndarray     # uint64, ns
    data_start: np.ndarray       # int64
    data_length: np.ndarray      # int64

    def __len__(self) -> int:
        return int(self.channel.size)

    def payload(self, k: int) -> bytes:
        """Message k's payload bytes."""
        start = int(self.data_start[k])
        return self.raw[start:start + int(self.data_length[k])]

    def rows(self, index: np.ndarray, size: int) -> np.ndarray:
        """(len(index), size) uint8 rows: the first ``size`` payload bytes of those messages.

        The caller selects messages whose payload is exactly ``size`` bytes.
        """
        buf = np.frombuffer(self.raw, dtype=np.uint8)
        starts = self.data_start[index]
        if starts.size == 0:
            return np.zeros((0, size), dtype=np.uint8)
        steps = np.diff(starts)
        if steps.size and np.all(steps == steps[0]) and steps[0] >= size:
            first = int(starts[0])       # evenly spaced: a strided view, no gather
            view = np.lib.stride_tricks.as_strided(buf[first:], shape=(starts.size, size),
                                                   strides=(int(steps[0]), 1), writeable=False)
            return np.array(view)
        return buf[starts[:, None] + np.arange(size)[None, :]]


# the compiled walk over a chunk's records ---------------------------------------------------


@njit
def _u64_at(buf, pos):
    value = np.uint64(0)
    for i in range(8):
        value |= np.uint64(buf[pos + i]) << np.uint64(8 * i)
    return value


@njit
def _count_records(buf):
    """(messages, schema/channel records, offset of the first bad record or -1)."""
    n = buf.shape[0]
    pos = 0
    messages = 0
    others = 0
    while pos < n:
        if n - pos < 9:
            return messages, others, pos
        op = buf[pos]
        length = _u64_at(buf, pos + 1)
        if length > np.uint64(n - pos - 9):
            return messages, others, pos
        if op == 5:
            if length < np.uint64(22):
                return messages, others, pos
            messages += 1
        elif op == 3 or op == 4:
            others += 1
        else:
            return messages, others, pos
        pos += 9 + np.int64(length)
    return messages, others, -1


@njit
def _index_records(buf, n_messages, n_others):
    channel = np.empty(n_messages, np.uint16)
    sequence = np.empty(n_messages, np.uint32)
    log_time = np.empty(n_messages, np.uint64)
    publish_time = np.empty(n_messages, np.uint64)
    data_start = np.empty(n_messages, np.int64)
    data_length = np.empty(n_messages, np.int64)
    other_op = np.empty(n_others, np.uint8)
    other_start = np.empty(n_others, np.int64)
    other_length = np.empty(n_others, np.int64)
    n = buf.shape[0]
    pos = 0
    m = 0
    o = 0
    while pos < n:
        op = buf[pos]
        length = np.int64(_u64_at(buf, pos + 1))
        body = pos + 9
        if op == 5:
            channel[m] = np.uint16(buf[body]) | (np.uint16(buf[body + 1]) << np.uint16(8))
            seq = np.uint32(0)
            for i in range(4):
                seq |= np.uint32(buf[body + 2 + i]) << np.uint32(8 * i)
            sequence[m] = seq
            log_time[m] = _u64_at(buf, body + 6)
            publish_time[m] = _u64_at(buf, body + 14)
            data_start[m] = body + 22
            data_length[m] = length - 22
            m += 1
        else:
            other_op[o] = op
            other_start[o] = body
            other_length[o] = length
            o += 1
        pos = body + length
    return (channel, sequence, log_time, publish_time, data_start, data_length,
            other_op, other_start, other_length)


# records ------------------------------------------------------------------------------------


def _schema(content: bytes) -> Schema:
    c = _Cursor(content)
    sid = c.u16()
    name = c.string()
    encoding = c.string()
    data = c.blob(MAX_RECORD_BYTES)
    return Schema(sid, name, encoding, data)


def _channel(content: bytes) -> Channel:
    c = _Cursor(content)
    cid = c.u16()
    schema_id = c.u16()
    topic = c.string()
    encoding = c.string()
    metadata = c.string_map()
    return Channel(cid, schema_id, topic, encoding, metadata)


def _metadata(content: bytes) -> Metadata:
    c = _Cursor(content)
    name = c.string()
    return Metadata(name, c.string_map())


def _single_message(content: bytes) -> MessageBatch:
    if len(content) < 22:
        raise _Bad(f'a message record of {len(content)} bytes is shorter than its header')
    cid, = _U16.unpack_from(content, 0)
    seq, = _U32.unpack_from(content, 2)
    log, pub = struct.unpack_from('<QQ', content, 6)
    return MessageBatch(content, np.array([cid], np.uint16), np.array([seq], np.uint32),
                        np.array([log], np.uint64), np.array([pub], np.uint64),
                        np.array([22], np.int64), np.array([len(content) - 22], np.int64))


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == '':
        return data
    if compression == 'zstd':
        import zstandard
        declared = zstandard.frame_content_size(data)
        if declared not in (-1, size):
            raise _Bad(f'its zstd frame declares {declared} bytes, the chunk {size}')
        reader = zstandard.ZstdDecompressor().stream_reader(data, read_across_frames=True)
        return reader.read(size + 1)
    if compression == 'lz4':
        try:
            import lz4.frame
        except ImportError:
            raise _Bad('it is lz4-compressed and the lz4 module is not installed') from None
        return lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size + 1)
    raise _Bad(f'its compression {brief(compression)} is not supported')


def limits_for(size: int):
    """(most messages, most decompressed bytes) read from a file of ``size`` bytes."""
    return (min(MAX_MESSAGES, max(MIN_MESSAGE_LIMIT, MESSAGES_PER_BYTE * size)),
            max(MIN_DECOMPRESSED_LIMIT, DECOMPRESSED_PER_BYTE * size))


def open_regular(path):
    """Open a run file for reading only if it is a regular file (never blocks on a FIFO)."""
    return text.open_regular(path, 'run file', RunFileError)


Record = Union[Header, Schema, Channel, Metadata, MessageBatch]


class Scanner:
    """Sequential reader of one MCAP file (see the module docstring).

    After :meth:`records` is exhausted: ``complete`` is True for a finalised file read to its
    end (footer and closing magic) with nothing wrong; ``problem`` says why reading stopped
    early (None otherwise); ``crc_mismatch`` is True when a finalised file's data-section
    CRC does not match (something outside the chunks was changed); ``notes`` lists harmless
    oddities (unknown records, a damaged summary).
    """

    def __init__(self, path, check_crcs: bool = True):
        self.path = path
        self.check_crcs = check_crcs
        self.complete = False
        self.data_end = False
        self.crc_mismatch = False
        self.problem: Optional[str] = None
        self.notes: List[str] = []
        self.chunks = 0
        self.messages = 0
        self.decompressed = 0
        self.message_limit = MIN_MESSAGE_LIMIT
        self.decompressed_limit = MIN_DECOMPRESSED_LIMIT

    def records(self) -> Iterator[Record]:
        """The data-section records, in file order (see the class docstring)."""
        handle = open_regular(self.path)
        with handle:
            size = os.fstat(handle.fileno()).st_size
            self.message_limit = limits_for(size)[0]
            self.decompressed_limit = limits_for(size)[1]
            head = handle.read(len(MAGIC))
            if head != MAGIC:
                raise RunFileError(f'{brief(str(self.path), 200)} is not an MCAP file (it starts '
                                   f'with {brief(head, 20)})')
            yield from self._records(handle, size)

    def _stop(self, offset: int, why: str) -> None:
        self.problem = f'{why} (at byte {offset})'

    def _records(self, handle, size: int) -> Iterator[Record]:
        pos = len(MAGIC)
        crc = zlib.crc32(MAGIC)
        first = True
        while True:
            if pos == size:
                self._stop(pos, 'it is cut off: no footer')
                return
            if size - pos < 9:
                self._stop(pos, f'it is cut off inside a record header ({size - pos} bytes left)')
                return
            head = handle.read(9)
            if len(head) < 9:
                self._stop(pos, 'it is cut off (the file shrank while being read)')
                return
            op, length = _RECORD_HEAD.unpack(head)
            left = size - pos - 9
            if length > left:
                self._stop(pos, f'it is cut off: a record declares {length} bytes, '
                                f'{left} are left')
                return
            if first and op != OP_HEADER:
                raise RunFileError(f'{brief(str(self.path), 200)}: not a valid MCAP file (the '
                                   f'first record has opcode {op:#04x}, not a header)')
            limit = MAX_CHUNK_BYTES + 4096 if op == OP_CHUNK else MAX_RECORD_BYTES
            if op in (OP_ATTACHMENT, OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_METADATA_INDEX,
                      OP_ATTACHMENT_INDEX, OP_SUMMARY_OFFSET) or op >= 0x10:
                if op >= 0x10 and op < 0x80 and length:
                    self.notes.append(f'an unknown record (opcode {op:#04x}) was skipped')
                crc = self._skip(handle, head, length, crc)
                pos += 9 + length
                continue
            if op == 0:
                self._stop(pos, 'it is damaged: a record has opcode 0')
                return
            if length > limit:
                self._stop(pos, f"a record declares {length} bytes, more than the reader's "
                                f'limit of {limit}')
                return
            content = handle.read(length)
            if len(content) < length:
                self._stop(pos, 'it is cut off (the file shrank while being read)')
                return
            record_start = pos
            pos += 9 + length
            if op == OP_DATA_END:
                self.data_end = True
                try:
                    stored = _Cursor(content).u32()
                except _Bad:
                    stored = 0
                if self.check_crcs and stored and stored != crc:
                    self.crc_mismatch = True
                self._summary(handle, size, pos)
                return
            crc = zlib.crc32(content, zlib.crc32(head, crc))
            try:
                if op == OP_HEADER:
                    c = _Cursor(content)
                    if not first:
                        self.notes.append('a second header record was ignored')
                    else:
                        first = False
                        yield Header(c.string(), c.string())
                elif op == OP_SCHEMA:
                    yield _schema(content)
                elif op == OP_CHANNEL:
                    yield _channel(content)
                elif op == OP_METADATA:
                    yield _metadata(content)
                elif op == OP_MESSAGE:
                    batch = _single_message(content)
                    if self.messages + 1 > self.message_limit:
                        self._stop(record_start, self._too_many())
                        return
                    self.messages += 1
                    yield batch
                elif op == OP_CHUNK:
                    yield from self._chunk(content, record_start)
                    if self.problem:
                        return
                elif op == OP_FOOTER:
                    self._stop(record_start, 'it has a footer but no data end record')
                    return
                else:
                    self.notes.append(f'a summary record (opcode {op:#04x}) in the data '
                                      f'section was skipped')
            except _Bad as exc:
                self._stop(record_start, f'it is damaged: {exc}')
                return

    @staticmethod
    def _skip(handle, head: bytes, length: int, crc: int) -> int:
        crc = zlib.crc32(head, crc)
        while length:
            piece = handle.read(min(length, _READ_PIECE))
            if not piece:
                break
            crc = zlib.crc32(piece, crc)
            length -= len(piece)
        return crc

    def _chunk(self, content: bytes, offset: int) -> Iterator[Record]:
        c = _Cursor(content)
        c.u64()                                   # message start time
        c.u64()                                   # message end time
        size = c.u64()
        stored_crc = c.u32()
        compression = c.string(64)
        compressed = c.u64()
        if compressed != len(content) - c.pos:
            raise _Bad(f'a chunk declares {compressed} compressed bytes and holds '
                       f'{len(content) - c.pos}')
        if size > MAX_CHUNK_BYTES:
            raise _Bad(f"a chunk declares {size} bytes uncompressed, more than the reader's "
                       f'limit of {MAX_CHUNK_BYTES}')
        if self.decompressed + size > self.decompressed_limit:
            self._stop(offset, f'its chunks declare more than {self.decompressed_limit} bytes '
                               f"uncompressed, the reader's limit for a file of its size")
            return
        self.decompressed += size
        try:
            data = _decompress(compression, c.rest(), size)
        except _Bad as exc:
            raise _Bad(f'a chunk cannot be used: {exc}') from None
        except Exception as exc:  # noqa: B902 - any decompressor failure means damage
            raise _Bad(f'a chunk does not decompress ({type(exc).__name__})') from None
        if len(data) != size:
            raise _Bad(f'a chunk declares {size} bytes uncompressed and holds '
                       f'{"more" if len(data) > size else len(data)}')
        if self.check_crcs and stored_crc and zlib.crc32(data) != stored_crc:
            raise _Bad('a chunk fails its CRC check')
        buf = np.frombuffer(data, dtype=np.uint8)
        n_messages, n_others, bad = _count_records(buf)
        if bad >= 0:
            raise _Bad(f'the records of a chunk do not fit it (at byte {bad} of {size})')
        if self.messages + n_messages > self.message_limit:
            self._stop(offset, self._too_many())
            return
        (channel, sequence, log_time, publish_time, data_start, data_length,
         other_op, other_start, other_length) = _index_records(buf, n_messages, n_others)
        for op, start, length in zip(other_op.tolist(), other_start.tolist(),
                                     other_length.tolist()):
            record = data[start:start + length]
            yield _schema(record) if op == OP_SCHEMA else _channel(record)
        self.chunks += 1
        self.messages += n_messages
        if n_messages:
            yield MessageBatch(data, channel, sequence, log_time, publish_time, data_start,
                               data_length)

    def _too_many(self) -> str:
        return (f'it holds more than {self.message_limit} messages, the reader'
                f"'s limit for a file of its size (a flood of tiny messages?)")

    def _summary(self, handle, size: int, pos: int) -> None:
        """After the data end: skip the summary, check the footer and the closing magic."""
        tail = size - pos
        if tail < 9 + 20 + len(MAGIC):
            self.problem = (f'it is cut off after its data section (at byte {pos}): no '
                            f'footer')
            return
        handle.seek(size - len(MAGIC) - 29)
        footer = handle.read(29 + len(MAGIC))
        op, length = _RECORD_HEAD.unpack_from(footer, 0)
        if op != OP_FOOTER or length != 20 or footer[29:] != MAGIC:
            self.problem = (f'it is cut off or damaged after its data section (at byte {pos}): '
                            f'no valid footer')
            return
        self.complete = True
