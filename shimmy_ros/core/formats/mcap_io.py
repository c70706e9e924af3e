"""Runs as MCAP files in the ROS 2 profile, written and read without rclpy.

:class:`RunWriter` writes what rosbag2 (Jazzy) writes: header profile ``ros2``, one
``ros2msg`` schema per type built from the installed definitions, channels with ``cdr``
encoding and the ``offered_qos_profiles`` and ``topic_type_hash`` metadata, zstd chunks with
message indexes, a summary with statistics. It adds one metadata record, ``shimmy_ros``,
with what is needed to reproduce the run, and a CRC-32 of that record's own entries
(``metadata_crc32``), so that a damaged record is told apart from a good one even in a file
cut off by a crash. A new file is created exclusively (never overwritten). Chunks close when
full, and at least every ``flush_interval_s``: of the wall clock for a live recording (the
file is then synced, so a killed recorder loses at most that much), of the messages' log
time for an offline run (``flush_clock='log'``: the file's bytes then depend only on what
is recorded, so two offline runs with the same arguments give the same file).

:func:`read_run` reads a run sequentially with :class:`~.mcap_read.Scanner`: a file cut
off by a crash, or damaged, is read up to its last complete and intact chunk, with a
:class:`TruncatedRunWarning`; a file that is not MCAP, or whose run metadata is damaged,
raises :class:`~shimmy_ros.core.errors.RunFileError`.
"""

import dataclasses
import datetime
import json
import os
from pathlib import Path
import threading
import time
from typing import Any, Callable, Dict, Iterator, List, Optional, Tuple
import warnings
import zlib

import numpy as np

from shimmy_ros import __version__
from shimmy_ros.core.errors import brief, RecordingError, RunFileError
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.formats.mcap_read import (
    Channel, Header, MessageBatch, Metadata, Scanner, Schema)
from shimmy_ros.core.formats.mcap_write import McapWriter
from shimmy_ros.core.formats.messages import Qos

METADATA_NAME = 'shimmy_ros'
#: A later metadata record with the time base, when it was not known at the start (lockstep).
TIMEBASE_METADATA = 'shimmy_ros.timebase'
#: Key of the CRC-32 of a shimmy_ros metadata record's other entries.
METADATA_CRC_KEY = 'metadata_crc32'
DEFAULT_FLUSH_INTERVAL_S = 1.0
CHUNK_SIZE_BYTES = 4 * 1024 * 1024
#: Most payload bytes :func:`read_run` keeps in memory (the report streams instead).
MAX_KEPT_BYTES = 1 << 30


class TruncatedRunWarning(UserWarning):
    """A run file ended before its summary, or is damaged: read up to its last good chunk."""


def new_run_path(directory: Path, prefix: str = 'gear_sim') -> Path:
    """A fresh ``<prefix>_<UTC timestamp>.mcap`` path in ``directory`` (created if missing).

    The name is only a proposal: :class:`RunWriter` creates the file exclusively and adds a
    counter when the name is taken.
    """
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RecordingError(f'cannot create recording directory {str(directory)!r}: '
                             f'{exc.strerror}') from None
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime('%Y%m%dT%H%M%S.%fZ')
    return directory / f'{prefix}_{stamp}.mcap'


def _open_exclusive(path: Path):
    stem, suffix = path.stem, path.suffix or '.mcap'
    for attempt in range(1000):
        candidate = path if attempt == 0 else path.with_name(f'{stem}_{attempt}{suffix}')
        try:
            return candidate, open(candidate, 'xb', buffering=1 << 20)
        except FileExistsError:
            continue
        except OSError as exc:
            raise RecordingError(f'cannot create recording {str(candidate)!r}: '
                                 f'{exc.strerror}') from None
    raise RecordingError(f'no free file name next to {str(path)!r}')


def metadata_crc(values: Dict[str, str]) -> str:
    """The CRC-32 (8 hex digits) of metadata entries, the checksum key itself left out."""
    crc = 0
    for key in sorted(values):
        if key != METADATA_CRC_KEY:
            crc = zlib.crc32(key.encode('utf-8') + b'\0' + values[key].encode('utf-8') + b'\0',
                             crc)
    return f'{crc:08x}'


def encode_metadata(metadata: Dict[str, Any]) -> Dict[str, str]:
    """String entries of a ``shimmy_ros`` record (JSON for non-strings), with its checksum."""
    values = {k: v if isinstance(v, str) else json.dumps(v, sort_keys=True)
              for k, v in metadata.items()}
    values[METADATA_CRC_KEY] = metadata_crc(values)
    return values


class RunWriter:
    """An MCAP file of one run being written (see the module docstring).

    :meth:`close` adds rosbag2's own metadata record (:func:`rosbag2_metadata`, complete:
    every channel with its message count, the time span) before the summary, as rosbag2
    does when it closes a bag; :class:`Recorder` writes it itself (also at the start).
    """

    #: Write the ``rosbag2`` record at :meth:`close`.
    ROSBAG2_AT_CLOSE = True

    def __init__(self, path: Path, metadata: Dict[str, Any],
                 library: Optional[MessageLibrary] = None,
                 flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
                 exclusive_suffix: bool = True, flush_clock: str = 'wall'):
        if flush_clock not in ('wall', 'log'):
            raise ValueError(f"flush_clock must be 'wall' or 'log', got {flush_clock!r}")
        self.library = library or MessageLibrary()
        path = Path(path)
        if exclusive_suffix:
            self.path, self._file = _open_exclusive(path)
        else:
            try:
                self.path, self._file = path, open(path, 'xb', buffering=1 << 20)
            except OSError as exc:
                raise RecordingError(f'cannot create recording {str(path)!r}: '
                                     f'{exc.strerror}') from None
        self.flush_interval_s = float(flush_interval_s)
        self.flush_clock = flush_clock
        self._schemas: Dict[str, int] = {}
        self._channels: Dict[str, int] = {}
        self._channel_types: Dict[str, Tuple[str, Qos]] = {}
        self.messages = 0
        self.closed = False
        try:
            span = int(round(self.flush_interval_s * 1e9)) if flush_clock == 'log' else None
            self._writer = McapWriter(self._file, chunk_size=CHUNK_SIZE_BYTES,
                                      chunk_span_ns=span)
            self._writer.start('ros2', f'shimmy_ros {__version__}')
            self._writer.add_metadata(METADATA_NAME, encode_metadata(metadata))
            self._sync()
        except OSError as exc:
            self._abort()
            raise RecordingError(f'cannot write recording {str(self.path)!r}: '
                                 f'{exc.strerror}') from None
        self._last_flush = time.monotonic()

    def add_metadata(self, name: str, values: Dict[str, str]) -> None:
        """Add a metadata record (string values)."""
        try:
            self._writer.add_metadata(name, values)
        except OSError as exc:
            self._abort()
            raise RecordingError(f'recording {str(self.path)!r} failed: {exc.strerror}') from None

    def channel(self, topic: str, type_name: str, qos: Qos) -> int:
        """Register a topic (once); returns its channel id."""
        if topic in self._channels:
            return self._channels[topic]
        if type_name not in self._schemas:
            schema_id = len(self._schemas) + 1
            self._writer.add_schema(schema_id, type_name, 'ros2msg',
                                    self.library.schema(type_name))
            self._schemas[type_name] = schema_id
        channel_id = len(self._channels) + 1
        self._writer.add_channel(channel_id, self._schemas[type_name], topic, 'cdr',
                                 {'offered_qos_profiles': qos.to_yaml(),
                                  'topic_type_hash': self.library.type_hash(type_name)})
        self._channels[topic] = channel_id
        self._channel_types[topic] = (type_name, qos)
        return channel_id

    def _failed(self, exc: OSError) -> RecordingError:
        self._abort()
        return RecordingError(f'recording {str(self.path)!r} failed: {exc.strerror}; '
                              f'{self.messages} messages kept')

    def write(self, channel_id: int, log_time_ns: int, data: bytes,
              publish_time_ns: Optional[int] = None) -> None:
        """Add one message; raises RecordingError when the disk refuses it."""
        if self.closed:
            raise RecordingError(f'recording {str(self.path)!r} is closed')
        try:
            log = int(log_time_ns)
            self._writer.add_message(channel_id, log,
                                     log if publish_time_ns is None else int(publish_time_ns),
                                     data, self.messages)
            self.messages += 1
            self._sync_when_due()
        except OSError as exc:
            raise self._failed(exc) from None

    def write_groups(self, channel_ids, log_times_ns: np.ndarray, payloads) -> None:
        """Add P periods of K messages at once (see McapWriter.add_message_groups)."""
        if self.closed:
            raise RecordingError(f'recording {str(self.path)!r} is closed')
        n = len(log_times_ns) * len(channel_ids)
        try:
            self._writer.add_message_groups(channel_ids, log_times_ns, payloads, self.messages)
            self.messages += n
            self._sync_when_due()
        except OSError as exc:
            raise self._failed(exc) from None

    def _sync_when_due(self) -> None:
        """On the wall clock: sync when ``flush_interval_s`` passed since the last sync."""
        if self.flush_clock == 'wall':
            now = time.monotonic()
            if now - self._last_flush >= self.flush_interval_s:
                self._last_flush = now
                self._sync()

    def _sync(self) -> None:
        self._writer.flush()
        self._file.flush()
        os.fsync(self._file.fileno())

    def _abort(self) -> None:
        self.closed = True
        try:
            self._file.close()
        except OSError:
            pass

    def _add_rosbag2_metadata(self) -> None:
        counts, first, last = self._writer.counts()
        hashes = {type_name: self.library.type_hash(type_name)
                  for type_name, _ in self._channel_types.values()}
        self._writer.add_metadata(ROSBAG2_METADATA, rosbag2_metadata(
            self.path.name, self._channel_types, hashes,
            {topic: counts.get(cid, 0) for topic, cid in self._channels.items()},
            first, last if first is not None else None))

    def close(self) -> None:
        """Write the summary (indexes, statistics) and close the file. Idempotent."""
        if self.closed:
            return
        self.closed = True
        try:
            if self.ROSBAG2_AT_CLOSE:
                self._add_rosbag2_metadata()
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
        except OSError as exc:
            raise RecordingError(f'cannot finalise recording {str(self.path)!r}: '
                                 f'{exc.strerror}') from None
        finally:
            self._file.close()


@dataclasses.dataclass
class RecordedChannel:
    """One channel of a run file, with its messages as (log time ns, CDR bytes).

    ``sequences`` holds each message's sequence number: the writer numbers messages in the
    order they were written, across channels, so inputs with equal log times keep their
    order of arrival. ``count`` and ``last_log_ns`` cover every message of the channel, also
    when :func:`read_run` was told not to keep its payloads. ``schema_encoding`` and
    ``schema_data`` are the channel's schema record (the live view advertises them).
    """

    topic: str
    type_name: str
    metadata: Dict[str, str]
    messages: List[Tuple[int, bytes]] = dataclasses.field(default_factory=list)
    sequences: List[int] = dataclasses.field(default_factory=list)
    count: int = 0
    last_log_ns: Optional[int] = None
    kept: bool = True
    schema_encoding: str = ''
    schema_data: bytes = b''


@dataclasses.dataclass
class RunFile:
    """A run file read back: metadata records, channels by topic, completeness."""

    path: Path
    profile: str
    metadata: Dict[str, Dict[str, str]]
    channels: Dict[str, RecordedChannel]
    complete: bool
    problem: Optional[str] = None

    @property
    def run_metadata(self) -> Dict[str, Any]:
        """The ``shimmy_ros`` metadata with JSON values decoded (time base record merged)."""
        return decode_run_metadata(self.metadata)

    def decoded(self, topic: str, library: Optional[MessageLibrary] = None
                ) -> Iterator[Tuple[int, dict]]:
        """(log time ns, decoded dict) of every message on a topic."""
        channel = self.channels[topic]
        codec = (library or MessageLibrary()).codec(channel.type_name)
        for log_time, data in channel.messages:
            yield log_time, codec.decode(data)


def decode_run_metadata(records: Dict[str, Dict[str, str]]) -> Dict[str, Any]:
    """The ``shimmy_ros`` record's entries, JSON decoded, the time base record merged."""
    raw = dict(records.get(METADATA_NAME, {}))
    raw.pop(METADATA_CRC_KEY, None)
    raw.update(records.get(TIMEBASE_METADATA, {}))
    out = {}
    for key, value in raw.items():
        try:
            out[key] = json.loads(value)
        except (ValueError, RecursionError):
            out[key] = value
    return out


def check_metadata(path: Path, records: Dict[str, Dict[str, str]]) -> None:
    """Raise RunFileError when the shimmy_ros record's checksum does not match."""
    values = records.get(METADATA_NAME)
    if values and METADATA_CRC_KEY in values and \
            values[METADATA_CRC_KEY] != metadata_crc(values):
        raise RunFileError(f'{brief(str(path), 200)}: its shimmy_ros metadata record is '
                           f'damaged (checksum mismatch): the run cannot be trusted')


class RunScan:
    """One pass over a run file: header, metadata and channels, and its message batches.

    Iterate :meth:`batches` once; afterwards ``complete``, ``problem`` and ``notes`` describe
    the file (see :class:`~.mcap_read.Scanner`), ``metadata`` and ``channels`` (by id, with
    their schema's name as ``type_name``) what it declared.
    """

    def __init__(self, path: Path):
        self.path = Path(path)
        self.scanner = Scanner(self.path)
        self.profile = ''
        self.metadata: Dict[str, Dict[str, str]] = {}
        self.schemas: Dict[int, Schema] = {}
        self.channels: Dict[int, RecordedChannel] = {}
        self.unknown_channel_messages = 0

    def batches(self) -> Iterator[MessageBatch]:
        """The message batches, after the records that declare their channels."""
        for record in self.scanner.records():
            if isinstance(record, MessageBatch):
                yield record
            elif isinstance(record, Schema):
                self.schemas.setdefault(record.schema_id, record)
            elif isinstance(record, Channel):
                if record.channel_id not in self.channels:
                    schema = self.schemas.get(record.schema_id)
                    self.channels[record.channel_id] = RecordedChannel(
                        record.topic, schema.name if schema else '', dict(record.metadata),
                        schema_encoding=schema.encoding if schema else '',
                        schema_data=schema.data if schema else b'')
            elif isinstance(record, Metadata):
                if record.name == METADATA_NAME and METADATA_NAME in self.metadata:
                    continue                 # the first run record is the run's
                self.metadata[record.name] = dict(record.metadata)
                if record.name == METADATA_NAME:
                    check_metadata(self.path, self.metadata)
            elif isinstance(record, Header):
                self.profile = record.profile

    @property
    def complete(self) -> bool:
        """True for a finalised, intact file read to its end."""
        return self.scanner.complete and self.scanner.problem is None

    def warnings(self) -> List[str]:
        """What a reader should be told about this file (empty for a good one)."""
        s = self.scanner
        out = []
        if s.problem is not None:
            out.append(f'{self.path}: {s.problem}; the recording was not finalised or is '
                       f'damaged; read up to its last complete record')
        elif s.crc_mismatch:
            out.append(f'{self.path}: its data-section CRC does not match: a record outside '
                       f'the chunks changed (the chunks and the run metadata are checked '
                       f'and intact); shimmy_repair rewrites its indexes')
        if self.unknown_channel_messages:
            out.append(f'{self.path}: {self.unknown_channel_messages} messages on undeclared '
                       f'channels were ignored')
        return out


def read_run(path: Path, keep: Optional[Callable[[RecordedChannel], bool]] = None
             ) -> RunFile:
    """Read a run file sequentially; a truncated or damaged file up to its last good chunk.

    ``keep`` chooses the channels whose payloads are kept (all by default); the others
    only count their messages and their newest log time.
    """
    scan = RunScan(path)
    kept_bytes = 0
    for batch in scan.batches():
        ids = batch.channel
        for cid in np.unique(ids).tolist():
            channel = scan.channels.get(cid)
            select = np.flatnonzero(ids == cid)
            if channel is None:
                scan.unknown_channel_messages += int(select.size)
                continue
            logs = batch.log_time[select]
            channel.count += int(select.size)
            newest = int(logs.max())
            channel.last_log_ns = newest if channel.last_log_ns is None else max(
                channel.last_log_ns, newest)
            if keep is not None and not keep(channel):
                channel.kept = False
                continue
            kept_bytes += int(batch.data_length[select].sum())
            if kept_bytes > MAX_KEPT_BYTES:
                raise RunFileError(f'{brief(str(path), 200)}: more than {MAX_KEPT_BYTES} bytes '
                                   f'of messages to keep in memory')
            channel.messages.extend(zip(logs.tolist(), (batch.payload(k) for k in select)))
            channel.sequences.extend(batch.sequence[select].tolist())
    for text in scan.warnings():
        warnings.warn(text, TruncatedRunWarning, stacklevel=2)
    by_topic: Dict[str, RecordedChannel] = {}
    for channel in scan.channels.values():
        by_topic.setdefault(channel.topic, channel)
    for channel in by_topic.values():
        order = sorted(range(len(channel.messages)),
                       key=lambda i: (channel.messages[i][0], channel.sequences[i]))
        channel.messages = [channel.messages[i] for i in order]
        channel.sequences = [channel.sequences[i] for i in order]
    return RunFile(Path(path), scan.profile, scan.metadata, by_topic, scan.complete,
                   scan.scanner.problem)


def reporting(report: Callable[[str], None], read: Callable, *args, **kwargs):
    """Call ``read(*args, **kwargs)``, passing TruncatedRunWarning texts to ``report``."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always', TruncatedRunWarning)
        result = read(*args, **kwargs)
    for warning in caught:
        if issubclass(warning.category, TruncatedRunWarning):
            report(str(warning.message))
        else:
            warnings.warn_explicit(warning.message, warning.category, warning.filename,
                                   warning.lineno)
    return result


def read_run_reporting(path: Path, report, keep=None) -> RunFile:
    """:func:`read_run`, passing the truncation warning's text to ``report`` (for tools)."""
    return reporting(report, read_run, path, keep)


#: A live recording closes a chunk this often (short compressions in the node's loop), s.
LIVE_CHUNK_PERIOD_S = 0.1


class _Syncer:
    """fsync of one file by a thread of its own, at most every ``interval_s`` s.

    The node's loop closes chunks and hands them to the OS; the thread makes them durable
    (fsync can take milliseconds to seconds on a busy disk, which the loop must not wait
    for). An fsync error is kept in ``error`` for the writer to raise.
    """

    def __init__(self, fileno: int, interval_s: float):
        self._fd = fileno
        self._interval_s = interval_s
        self._wanted = threading.Event()
        self._stopping = threading.Event()
        self.error: Optional[OSError] = None
        self._thread = threading.Thread(target=self._run, name='recording fsync', daemon=True)
        self._thread.start()

    def request(self) -> None:
        """Make what was written so far durable (soon)."""
        self._wanted.set()

    def _run(self) -> None:
        last = time.monotonic()
        while not self._stopping.is_set():
            self._wanted.wait()
            if self._stopping.is_set():
                return
            self._stopping.wait(max(0.0, last + self._interval_s - time.monotonic()))
            self._wanted.clear()
            try:
                os.fsync(self._fd)
            except OSError as exc:
                self.error = exc
                return
            last = time.monotonic()

    def close(self) -> None:
        """Stop the thread (before the file is closed)."""
        self._stopping.set()
        self._wanted.set()
        self._thread.join()


class LiveRunWriter(RunWriter):
    """A RunWriter for a live node: small chunks, the periodic fsync in a thread.

    A chunk closes every LIVE_CHUNK_PERIOD_S (its compression is short); what is closed is
    synced at least every ``sync_interval_s`` by :class:`_Syncer`, the most a power loss can
    lose. The summary is written and synced at :meth:`close`, as by RunWriter. Its
    :class:`Recorder` writes the ``rosbag2`` record (at the start, and complete at the end).
    """

    ROSBAG2_AT_CLOSE = False

    def __init__(self, path: Path, metadata: Dict[str, Any], library: MessageLibrary,
                 sync_interval_s: float = DEFAULT_FLUSH_INTERVAL_S):
        self._syncer: Optional[_Syncer] = None
        super().__init__(path, metadata, library, flush_interval_s=min(
            LIVE_CHUNK_PERIOD_S, sync_interval_s))
        self._syncer = _Syncer(self._file.fileno(), sync_interval_s)

    def _sync(self) -> None:
        if self._syncer is None:                 # the file's first records: synced at once
            super()._sync()
            return
        if self._syncer.error is not None:
            raise self._syncer.error
        self._writer.flush()
        self._file.flush()
        self._syncer.request()

    def _stop_syncer(self) -> None:
        syncer, self._syncer = getattr(self, '_syncer', None), None
        if syncer is not None:
            syncer.close()

    def _abort(self) -> None:
        self._stop_syncer()
        super()._abort()

    def close(self) -> None:
        """Write the summary, sync and close the file. Idempotent."""
        self._stop_syncer()
        super().close()


#: Name of the metadata record rosbag2 (Jazzy, rosbag2_storage_mcap) writes, and its key.
ROSBAG2_METADATA = 'rosbag2'
ROSBAG2_METADATA_KEY = 'serialized_metadata'
#: The BagMetadata version rosbag2 Jazzy writes.
ROSBAG2_METADATA_VERSION = 9


def rosbag2_metadata(file_name: str, topics: Dict[str, Tuple[str, Qos]],
                     type_hashes: Dict[str, str], counts: Dict[str, int],
                     first_ns: Optional[int], last_ns: Optional[int],
                     ros_distro: Optional[str] = None) -> Dict[str, str]:
    """The ``rosbag2`` metadata record as rosbag2 Jazzy's MCAP storage writes it.

    rosbag2's writer puts the bag's BagMetadata, YAML-serialised (version 9: QoS profiles
    as a list of maps with string enums), under ``serialized_metadata``: once when it opens
    the file and again, complete, when it closes it; ``ros2 bag info`` reads the last one
    (and takes counts and times from the summary). ``ros_distro`` defaults to ROS_DISTRO,
    else ``jazzy`` (the distribution of these wheels).
    """
    import yaml
    distro = ros_distro or os.environ.get('ROS_DISTRO') or 'jazzy'
    start = first_ns if first_ns is not None else 0
    duration = (last_ns - first_ns) if first_ns is not None and last_ns is not None else 0
    entries = []
    for topic, (type_name, qos) in topics.items():
        entries.append({'topic_metadata': {
            'name': topic, 'type': type_name, 'serialization_format': 'cdr',
            'offered_qos_profiles': yaml.safe_load(qos.to_yaml()),
            'type_description_hash': type_hashes.get(type_name, '')},
            'message_count': int(counts.get(topic, 0))})
    total = int(sum(counts.values()))
    bag = {'version': ROSBAG2_METADATA_VERSION, 'storage_identifier': 'mcap',
           'duration': {'nanoseconds': int(duration)},
           'starting_time': {'nanoseconds_since_epoch': int(start)},
           'message_count': total, 'topics_with_message_count': entries,
           'compression_format': '', 'compression_mode': '',
           'relative_file_paths': [file_name],
           'files': [{'path': file_name,
                      'starting_time': {'nanoseconds_since_epoch': int(start)},
                      'duration': {'nanoseconds': int(duration)}, 'message_count': total}],
           'custom_data': {}, 'ros_distro': distro}
    return {ROSBAG2_METADATA_KEY: yaml.safe_dump(bag, default_flow_style=False,
                                                 sort_keys=False)}


class Recorder:
    """Recording that never stops the simulation: a failure is reported, and recording ends.

    ``topics`` maps recorded topic names to (type name, Qos). ``status`` is 'off',
    'recording <path>' or 'failed: <reason>'. Messages written with ``log_time_ns`` None
    (their time base is not known yet: lockstep before the first ``/clock``) are kept and
    written at :meth:`set_time_origin`. The file carries rosbag2's own metadata record
    (:func:`rosbag2_metadata`), written at the start and, complete, at the end.
    """

    #: Most messages kept while the time base is unknown (the rest are counted as lost).
    MAX_PENDING = 10_000
    #: Most periods, and most log time, batched by :meth:`write_period` before they are
    #: written in one go.
    MAX_BATCH = 100
    MAX_BATCH_NS = 50_000_000

    def __init__(self, topics: Dict[str, Tuple[str, Qos]], library: MessageLibrary,
                 on_error=None):
        self.topics = dict(topics)
        self.library = library
        self.on_error = on_error or (lambda message: None)
        self.writer: Optional[RunWriter] = None
        self._ids: Dict[str, int] = {}
        self.status = 'off'
        self.files: List[Path] = []
        self._pending: List[Tuple[str, bytes]] = []
        self.pending_lost = 0
        self._counts: Dict[str, int] = {}
        self._first_ns: Optional[int] = None
        self._last_ns: Optional[int] = None
        self._batch_topics: Tuple[str, ...] = ()
        self._batch_stamps: List[int] = []
        self._batch_data: List[List[bytes]] = []
        self._singles: List[Tuple[str, Optional[int], bytes]] = []

    @property
    def active(self) -> bool:
        """True while a file is open."""
        return self.writer is not None

    def start(self, directory: Path, metadata: Dict[str, Any],
              flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S) -> Path:
        """Open a new run file in ``directory``; raises RecordingError (status 'failed')."""
        self.stop()
        try:
            writer = LiveRunWriter(new_run_path(directory), metadata, self.library,
                                   flush_interval_s)
            self._ids = {topic: writer.channel(topic, type_name, qos)
                         for topic, (type_name, qos) in self.topics.items()}
        except RecordingError as exc:
            self.status = f'failed: {exc}'
            raise
        self.writer = writer
        self._counts = dict.fromkeys(self.topics, 0)
        self._first_ns = self._last_ns = None
        self.files.append(writer.path)
        self.status = f'recording {writer.path}'
        self._write_rosbag2_metadata()
        return writer.path

    def add_metadata(self, name: str, values: Dict[str, str]) -> None:
        """Add a metadata record to the open file (no-op when not recording)."""
        if self.writer is None:
            return
        try:
            self.writer.add_metadata(name, values)
        except RecordingError as exc:
            self._fail(exc)

    def write_period(self, topics: Tuple[str, ...], log_time_ns: int, *data: bytes) -> None:
        """Record one period's fixed-size messages (one per topic, all at ``log_time_ns``).

        Periods are batched and written together (MAX_BATCH at most, or MAX_BATCH_NS of
        log time; a stamp going back or :meth:`stop` writes the batch first). Messages
        written one at a time (:meth:`write`: inputs, events) while a batch is open are
        kept and written right after it, so every channel holds its messages in the order
        they were written (what readers and re-simulation compare), while the batch stays
        one write even with a 1 kHz input recorded every period.
        """
        if self.writer is None:
            return
        stamps = self._batch_stamps
        if stamps and (topics != self._batch_topics or log_time_ns < stamps[-1]):
            self.flush_batch()
            stamps = self._batch_stamps         # (a new list: the period starts a batch)
        if not stamps:
            self._batch_topics = topics
            self._batch_data = [[] for _ in topics]
        stamps.append(log_time_ns)
        for column, payload in zip(self._batch_data, data):
            column.append(payload)
        if len(stamps) >= self.MAX_BATCH or log_time_ns - stamps[0] >= self.MAX_BATCH_NS:
            self.flush_batch()

    def flush_batch(self) -> None:
        """Write the batched periods (see :meth:`write_period`)."""
        stamps, self._batch_stamps = self._batch_stamps, []
        singles, self._singles = self._singles, []
        if not stamps or self.writer is None:
            return
        columns, self._batch_data = self._batch_data, []
        self._write_batch(self._batch_topics, stamps, columns)
        for topic, log_time_ns, data in singles:
            self._write_one(topic, log_time_ns, data)

    def _write_batch(self, topics, stamps: List[int], columns: List[List[bytes]]) -> None:
        payloads = []
        for column in columns:
            size = len(column[0])
            if any(len(d) != size for d in column):      # not fixed size: one at a time
                for k, stamp in enumerate(stamps):
                    for topic, col in zip(topics, columns):
                        self._write_one(topic, stamp, col[k])
                return
            payloads.append(np.frombuffer(b''.join(column), dtype=np.uint8).reshape(-1, size))
        try:
            self.writer.write_groups([self._ids[t] for t in topics],
                                     np.asarray(stamps, dtype=np.uint64), payloads)
        except RecordingError as exc:
            self._fail(exc)
            return
        for topic in topics:
            self._counts[topic] += len(stamps)
        self._note(min(stamps), max(stamps))

    def _note(self, lo: int, hi: int) -> None:
        if self._first_ns is None or lo < self._first_ns:
            self._first_ns = lo
        if self._last_ns is None or hi > self._last_ns:
            self._last_ns = hi

    def write(self, topic: str, log_time_ns: Optional[int], data: bytes) -> None:
        """Record one message of a registered topic (no-op when not recording)."""
        if self.writer is None:
            return
        if self._batch_stamps:
            self._singles.append((topic, log_time_ns, data))     # after the batch
            if len(self._singles) >= self.MAX_BATCH * 4:
                self.flush_batch()
            return
        self._write_one(topic, log_time_ns, data)

    def _write_one(self, topic: str, log_time_ns: Optional[int], data: bytes) -> None:
        if self.writer is None:
            return
        if log_time_ns is None:
            if len(self._pending) < self.MAX_PENDING:
                self._pending.append((topic, data))
            else:
                self.pending_lost += 1
            return
        try:
            self.writer.write(self._ids[topic], log_time_ns, data)
        except RecordingError as exc:
            self._fail(exc)
            return
        self._counts[topic] += 1
        self._note(log_time_ns, log_time_ns)

    def set_time_origin(self, log_time_ns: int) -> None:
        """The time base is known: write the kept messages at ``log_time_ns``."""
        pending, self._pending = self._pending, []
        for topic, data in pending:
            self.write(topic, log_time_ns, data)

    def _write_rosbag2_metadata(self) -> None:
        writer = self.writer
        hashes = {type_name: self.library.type_hash(type_name)
                  for type_name, _ in self.topics.values()}
        self.add_metadata(ROSBAG2_METADATA, rosbag2_metadata(
            writer.path.name, self.topics, hashes, self._counts, self._first_ns,
            self._last_ns))

    def stop(self) -> Optional[Path]:
        """Finalise the open file (if any); returns its path."""
        if self.writer is None:
            return None
        self.flush_batch()
        self.set_time_origin(self._last_ns or 0)     # never lose what was kept
        self._write_rosbag2_metadata()
        writer, self.writer = self.writer, None
        if writer is None:                           # the metadata write failed
            return self.files[-1] if self.files else None
        try:
            writer.close()
            self.status = 'off'
        except RecordingError as exc:
            self._fail(exc)
        return writer.path

    def _fail(self, exc: RecordingError) -> None:
        self.writer = None
        self.status = f'failed: {exc}'
        self.on_error(str(exc))
