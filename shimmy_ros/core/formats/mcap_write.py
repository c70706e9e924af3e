"""An MCAP writer for run files: one message at a time, or whole segments as arrays.

The records are those of the MCAP specification as the reference ``mcap`` writer lays them
out (schemas and channels inside the chunks, zstd chunks with their uncompressed CRC-32,
message indexes after each chunk, a summary with schemas, channels, statistics, chunk and
metadata indexes and summary offsets, the footer with the summary CRC). In addition the
data-section CRC is written, so a reader can tell a finalised file was not changed.

Why not the ``mcap`` library's writer: it builds each message record in Python (5-10 us a
message); an offline run at 1 kHz writes three messages a period and must run at 200x real
time. :meth:`McapWriter.add_message_groups` writes P periods of K fixed-size messages from
arrays in one go, and gives the same bytes as P*K calls of :meth:`McapWriter.add_message`:
chunks close at the same messages (when their records exceed ``chunk_size`` bytes, or, with
``chunk_span_ns``, when a message's log time is that far after the chunk's first), so a
file does not depend on how its writer cut its segments.
"""

import struct
from typing import Dict, List, Optional, Sequence, Tuple
import zlib

import numpy as np

from shimmy_ros.core.formats.mcap_read import (
    MAGIC, OP_CHANNEL, OP_CHUNK, OP_CHUNK_INDEX, OP_DATA_END, OP_FOOTER, OP_HEADER,
    OP_MESSAGE, OP_MESSAGE_INDEX, OP_METADATA, OP_METADATA_INDEX, OP_SCHEMA, OP_STATISTICS,
    OP_SUMMARY_OFFSET)

_MESSAGE_HEAD = struct.Struct('<BQHIQQ')
_MESSAGE_HEAD_BYTES = _MESSAGE_HEAD.size          # 31
_U32_MAX = 0xFFFFFFFF


def _string(text: str) -> bytes:
    raw = text.encode('utf-8')
    return struct.pack('<I', len(raw)) + raw


def _string_map(values: Dict[str, str]) -> bytes:
    body = b''.join(_string(k) + _string(v) for k, v in values.items())
    return struct.pack('<I', len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return struct.pack('<BQ', op, len(body)) + body


def _group_dtype(sizes: Sequence[int]) -> np.dtype:
    """One period's K message records, packed: header fields then payload, per message."""
    names, formats, offsets = [], [], []
    pos = 0
    for k, size in enumerate(sizes):
        for name, fmt, width in (('op', 'u1', 1), ('len', '<u8', 8), ('ch', '<u2', 2),
                                 ('seq', '<u4', 4), ('log', '<u8', 8), ('pub', '<u8', 8)):
            names.append(f'{name}{k}')
            formats.append(fmt)
            offsets.append(pos)
            pos += width
        names.append(f'data{k}')
        formats.append(('u1', (int(size),)))
        offsets.append(pos)
        pos += int(size)
    return np.dtype({'names': names, 'formats': formats, 'offsets': offsets, 'itemsize': pos})


class McapWriter:
    """Writes one MCAP file to a binary file object (see the module docstring)."""

    def __init__(self, handle, chunk_size: int = 4 * 1024 * 1024,
                 chunk_span_ns: Optional[int] = None, compression_level: int = 1):
        import zstandard
        self._handle = handle
        self.chunk_size = int(chunk_size)
        self.chunk_span_ns = None if chunk_span_ns is None else int(chunk_span_ns)
        self._compressor = zstandard.ZstdCompressor(level=compression_level)
        self._offset = 0
        self._crc = 0
        self._schemas: Dict[int, bytes] = {}
        self._channels: Dict[int, bytes] = {}
        self._channel_counts: Dict[int, int] = {}
        self._metadata_index: List[bytes] = []
        self._chunk_index: List[bytes] = []
        self.message_count = 0
        self._start_time: Optional[int] = None
        self._end_time = 0
        self._new_chunk()
        self.finished = False

    # low level ------------------------------------------------------------------------------

    def _write(self, data: bytes) -> None:
        self._handle.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self._offset += len(data)

    def _new_chunk(self) -> None:
        self._chunk = bytearray()
        self._chunk_messages = 0
        self._chunk_first: Optional[int] = None
        self._chunk_min = 0
        self._chunk_max = 0
        self._singles: Dict[int, List[int]] = {}
        self._pieces: Dict[int, List[Tuple[np.ndarray, np.ndarray]]] = {}

    def start(self, profile: str, library: str) -> None:
        """Magic and header."""
        self._write(MAGIC)
        self._write(_record(OP_HEADER, _string(profile) + _string(library)))

    def add_schema(self, schema_id: int, name: str, encoding: str, data: bytes) -> None:
        """A schema record (in the next chunk, and in the summary)."""
        body = struct.pack('<H', schema_id) + _string(name) + _string(encoding) + \
            struct.pack('<I', len(data)) + data
        self._schemas[schema_id] = body
        self._chunk += _record(OP_SCHEMA, body)

    def add_channel(self, channel_id: int, schema_id: int, topic: str, encoding: str,
                    metadata: Dict[str, str]) -> None:
        """A channel record (in the next chunk, and in the summary)."""
        body = struct.pack('<HH', channel_id, schema_id) + _string(topic) + _string(encoding) \
            + _string_map(metadata)
        self._channels[channel_id] = body
        self._channel_counts.setdefault(channel_id, 0)
        self._chunk += _record(OP_CHANNEL, body)

    def add_metadata(self, name: str, values: Dict[str, str]) -> None:
        """A metadata record, written at once outside the chunks."""
        offset = self._offset
        record = _record(OP_METADATA, _string(name) + _string_map(values))
        self._write(record)
        self._metadata_index.append(struct.pack('<QQ', offset, len(record)) + _string(name))

    # messages -------------------------------------------------------------------------------

    def _note_times(self, lo: int, hi: int, count: int) -> None:
        if self._chunk_messages == 0:
            self._chunk_min, self._chunk_max = lo, hi
        else:
            self._chunk_min = min(self._chunk_min, lo)
            self._chunk_max = max(self._chunk_max, hi)
        if self._start_time is None:
            self._start_time, self._end_time = lo, hi
        else:
            self._start_time = min(self._start_time, lo)
            self._end_time = max(self._end_time, hi)
        self._chunk_messages += count
        self.message_count += count

    def add_message(self, channel_id: int, log_time: int, publish_time: int, data: bytes,
                    sequence: int) -> None:
        """One message; the chunk closes after it when full (see the module docstring)."""
        offset = len(self._chunk)
        if self._chunk_messages == 0:
            self._chunk_first = log_time
        self._chunk += _MESSAGE_HEAD.pack(OP_MESSAGE, 22 + len(data), channel_id,
                                          sequence & _U32_MAX, log_time, publish_time)
        self._chunk += data
        single = self._singles.get(channel_id)
        if single is None:
            single = self._singles[channel_id] = []
        single.append(log_time)
        single.append(offset)
        self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + 1
        self._note_times(log_time, log_time, 1)
        if len(self._chunk) > self.chunk_size or (
                self.chunk_span_ns is not None
                and log_time - self._chunk_first >= self.chunk_span_ns):
            self.close_chunk()

    def add_message_groups(self, channel_ids: Sequence[int], log_times: np.ndarray,
                           payloads: Sequence[np.ndarray], first_sequence: int,
                           publish_times: Optional[np.ndarray] = None) -> None:
        """P periods of K messages each, from arrays; the bytes of P K add_message calls.

        Period p writes, for each k, a message on ``channel_ids[k]`` with payload
        ``payloads[k][p]`` (a (P, size_k) uint8 array), log time ``log_times[p]`` and
        sequence ``first_sequence + p K + k``. Log times must not decrease.
        """
        log = np.ascontiguousarray(log_times, dtype=np.uint64)
        pub = log if publish_times is None else np.ascontiguousarray(publish_times, np.uint64)
        p_count, k_count = log.size, len(channel_ids)
        if p_count == 0:
            return
        if p_count > 1 and np.any(log[1:] < log[:-1]):
            raise ValueError('add_message_groups needs non-decreasing log times')
        sizes = [int(payload.shape[1]) for payload in payloads]
        dtype = _group_dtype(sizes)
        block = np.zeros(p_count, dtype=dtype)
        seq = (np.uint64(first_sequence) + np.arange(p_count, dtype=np.uint64)
               * np.uint64(k_count))
        for k, (cid, size) in enumerate(zip(channel_ids, sizes)):
            block[f'op{k}'] = OP_MESSAGE
            block[f'len{k}'] = 22 + size
            block[f'ch{k}'] = cid
            block[f'seq{k}'] = (seq + np.uint64(k)) & np.uint64(_U32_MAX)
            block[f'log{k}'] = log
            block[f'pub{k}'] = pub
            block[f'data{k}'] = payloads[k]
        raw = block.tobytes()
        group = dtype.itemsize
        # per message (p-major): start and end offset in raw, log time, channel index
        starts_in_group = np.cumsum([0] + [_MESSAGE_HEAD_BYTES + s for s in sizes])
        base = np.arange(p_count, dtype=np.int64)[:, None] * group
        starts = (base + starts_in_group[None, :-1]).reshape(-1)
        ends = (base + starts_in_group[None, 1:]).reshape(-1)
        logs = np.repeat(log, k_count)
        which = np.tile(np.arange(k_count), p_count)
        total = starts.size
        j = 0
        while j < total:
            chunk_before = len(self._chunk) - int(starts[j])
            first = int(logs[j]) if self._chunk_messages == 0 else self._chunk_first
            # the first message after which this chunk closes (or the last of the block)
            stop = int(np.searchsorted(ends, self.chunk_size - chunk_before, side='right'))
            if self.chunk_span_ns is not None:
                stop = min(stop, int(np.searchsorted(logs, first + self.chunk_span_ns,
                                                     side='left')))
            stop = max(stop, j)
            closes = stop < total
            last = stop if closes else total - 1
            if self._chunk_messages == 0:
                self._chunk_first = first
            lo, hi = int(starts[j]), int(ends[last])
            self._chunk += raw[lo:hi]
            for k, cid in enumerate(channel_ids):
                sel = slice(j, last + 1)
                mask = which[sel] == k
                self._pieces.setdefault(cid, []).append(
                    (logs[sel][mask], (starts[sel][mask] + chunk_before).astype(np.uint64)))
                self._channel_counts[cid] = self._channel_counts.get(cid, 0) + int(
                    np.count_nonzero(mask))
            self._note_times(int(logs[j]), int(logs[last]), last + 1 - j)
            if closes:
                self.close_chunk()
            j = last + 1

    # chunks and the end ---------------------------------------------------------------------

    def close_chunk(self, force: bool = False) -> None:
        """Write the open chunk and its message indexes.

        A chunk without messages is kept open (its schema and channel records go into the next
        one) unless ``force``: the last chunk of a file without messages still carries them.
        """
        if self._chunk_messages == 0 and not (force and self._chunk):
            return
        data = bytes(self._chunk)
        compressed = self._compressor.compress(data)
        body = struct.pack('<QQQI', self._chunk_min, self._chunk_max, len(data),
                           zlib.crc32(data)) + _string('zstd') + \
            struct.pack('<Q', len(compressed)) + compressed
        chunk_start = self._offset
        chunk_record = _record(OP_CHUNK, body)
        self._write(chunk_record)
        index_start = self._offset
        offsets = []
        records = []
        pos = index_start
        for cid in sorted(set(self._singles) | set(self._pieces)):
            logs = [np.asarray(self._singles.get(cid, [])[0::2], dtype=np.uint64)]
            offs = [np.asarray(self._singles.get(cid, [])[1::2], dtype=np.uint64)]
            for piece_logs, piece_offs in self._pieces.get(cid, []):
                logs.append(piece_logs)
                offs.append(piece_offs)
            log = np.concatenate(logs)
            off = np.concatenate(offs)
            order = np.argsort(off, kind='stable')
            pairs = np.empty((log.size, 2), dtype='<u8')
            pairs[:, 0] = log[order]
            pairs[:, 1] = off[order]
            record = _record(OP_MESSAGE_INDEX, struct.pack('<HI', cid, pairs.nbytes)
                             + pairs.tobytes())
            offsets.append(struct.pack('<HQ', cid, pos))
            records.append(record)
            pos += len(record)
        index = b''.join(records)
        self._write(index)
        self._chunk_index.append(
            struct.pack('<QQQQI', self._chunk_min, self._chunk_max, chunk_start,
                        len(chunk_record), 10 * len(offsets)) + b''.join(offsets)
            + struct.pack('<Q', len(index)) + _string('zstd')
            + struct.pack('<QQ', len(compressed), len(data)))
        self._new_chunk()

    def flush(self) -> None:
        """Close the open chunk and hand everything to the file object."""
        self.close_chunk()
        self._handle.flush()

    def counts(self) -> Tuple[Dict[int, int], Optional[int], int]:
        """(messages per channel id, first log time or None, last log time) so far."""
        return dict(self._channel_counts), self._start_time, self._end_time

    def finish(self) -> None:
        """Close the chunk, write data end, summary, footer and the closing magic."""
        self.close_chunk(force=True)
        self._write(_record(OP_DATA_END, struct.pack('<I', self._crc)))
        summary_start = self._offset
        groups = []

        def group(op, records):
            if records:
                data = b''.join(_record(op, r) for r in records)
                groups.append((op, summary_start + sum(len(g[2]) for g in groups), data))
        group(OP_SCHEMA, [self._schemas[k] for k in sorted(self._schemas)])
        group(OP_CHANNEL, [self._channels[k] for k in sorted(self._channels)])
        counts = b''.join(struct.pack('<HQ', cid, n)
                          for cid, n in sorted(self._channel_counts.items()))
        group(OP_STATISTICS, [struct.pack('<QHIIIIQQI', self.message_count, len(self._schemas),
                                          len(self._channels), 0, len(self._metadata_index),
                                          len(self._chunk_index), self._start_time or 0,
                                          self._end_time, len(counts)) + counts])
        group(OP_CHUNK_INDEX, self._chunk_index)
        group(OP_METADATA_INDEX, self._metadata_index)
        summary = b''.join(g[2] for g in groups)
        offsets_start = summary_start + len(summary)
        offsets = b''.join(_record(OP_SUMMARY_OFFSET, struct.pack('<BQQ', op, start, len(data)))
                           for op, start, data in groups)
        summary += offsets
        footer_head = struct.pack('<BQQQ', OP_FOOTER, 20, summary_start, offsets_start)
        summary_crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._handle.write(summary + footer_head + struct.pack('<I', summary_crc) + MAGIC)
        self._handle.flush()
        self.finished = True
