"""Streaming a run to the live server: paced on the steady clock, in log-time order.

:class:`Pacer` releases messages at their log time scaled by a speed factor (1: real time);
:func:`stream` sends a time-ordered sequence through it. The sources: a run file
(:func:`file_messages`, its channels with the schemas the file holds), an offline run being
written (:class:`TeeWriter`: every message the run file gets, collected per block of
simulated time), and the node (:class:`TappedRecorder`: every message it records, sent as
it is published).
"""

import time
from typing import Callable, Dict, Iterable, List, Optional, Sequence, Tuple

from shimmy_ros.core import interrupt
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.formats.mcap_io import Recorder, RunFile
from shimmy_ros.core.live.server import latched_of, LiveChannel, LiveServer

#: A message to stream: (log time ns, topic, CDR bytes).
Message = Tuple[int, str, bytes]
#: Longest single sleep of the pacer, s (a Ctrl-C is seen at least this often).
MAX_SLEEP_S = 0.1


class Pacer:
    """Waits until each log time is due: ``(log - first log) / rate`` after the start."""

    def __init__(self, rate: float = 1.0, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep,
                 check: Callable[[], None] = interrupt.check):
        if not rate > 0:
            raise ValueError(f'the speed factor must be positive, got {rate!r}')
        self.rate = float(rate)
        self.clock, self.sleep, self.check = clock, sleep, check
        self.first_ns: Optional[int] = None
        self.t0 = 0.0

    def restart(self) -> None:
        """The next log time given is the new start (a loop starting again)."""
        self.first_ns = None

    def wait(self, log_ns: int) -> None:
        """Return once ``log_ns`` is due (at once for the first one, or a late one)."""
        if self.first_ns is None:
            self.first_ns, self.t0 = int(log_ns), self.clock()
            return
        due = self.t0 + (int(log_ns) - self.first_ns) / 1e9 / self.rate
        while True:
            left = due - self.clock()
            if left <= 0:
                return
            self.sleep(min(MAX_SLEEP_S, left))
            self.check()


def stream(server: LiveServer, messages: Iterable[Message], pacer: Pacer) -> int:
    """Send time-ordered messages when they are due; returns how many were sent."""
    sent = 0
    log_ns = None
    for log_ns, topic, data in messages:
        pacer.wait(log_ns)
        server.publish(topic, log_ns, data)
        server.broadcast_time(log_ns)
        sent += 1
    if log_ns is not None:
        server.broadcast_time(log_ns, force=True)        # the newest time, not throttled
    return sent


def file_channels(run: RunFile, topics: Sequence[str],
                  library: Optional[MessageLibrary] = None) -> List[LiveChannel]:
    """The live channels of a run file's topics: the schema each channel has in the file.

    A channel whose schema record is empty gets the installed definition of its type.
    """
    out = []
    for topic in topics:
        channel = run.channels[topic]
        schema, encoding = channel.schema_data, channel.schema_encoding or 'ros2msg'
        if not schema:
            schema, encoding = (library or MessageLibrary()).schema(channel.type_name), 'ros2msg'
        out.append(LiveChannel(topic, channel.type_name, schema, latched_of(channel.metadata),
                               encoding))
    return out


def file_messages(run: RunFile, topics: Sequence[str]) -> List[Tuple[int, int, str, bytes]]:
    """(log time, sequence, topic, bytes) of the topics' messages in the file's order."""
    return sorted((t, seq, topic, data) for topic in topics
                  for (t, data), seq in zip(run.channels[topic].messages,
                                            run.channels[topic].sequences))


class TeeWriter:
    """A run writer's stand-in: writes everything to it and keeps a copy to stream.

    :meth:`take` returns the messages written since the last take, in log-time order (the
    order of writing among equal log times): an engine writes a block's periods before
    that block's rig messages, so streaming waits for whole blocks.
    """

    def __init__(self, writer):
        self.writer = writer
        self.specs: Dict[str, LiveChannel] = {}
        self._topics: Dict[int, str] = {}
        self._pending: List[Message] = []

    def __getattr__(self, name):
        return getattr(self.writer, name)

    def channel(self, topic: str, type_name: str, qos) -> int:
        """Register a topic on the writer and as a live channel."""
        cid = self.writer.channel(topic, type_name, qos)
        if topic not in self.specs:
            self._topics[cid] = topic
            self.specs[topic] = LiveChannel(topic, type_name, self.writer.library.schema(
                type_name), qos.durability == 'transient_local')
        return cid

    def write(self, channel_id: int, log_time_ns: int, data: bytes,
              publish_time_ns: Optional[int] = None) -> None:
        """Write one message and keep it."""
        self.writer.write(channel_id, log_time_ns, data, publish_time_ns)
        self._pending.append((int(log_time_ns), self._topics[channel_id], bytes(data)))

    def write_groups(self, channel_ids, log_times_ns, payloads) -> None:
        """Write P periods of K messages and keep them (period by period)."""
        self.writer.write_groups(channel_ids, log_times_ns, payloads)
        topics = [self._topics[cid] for cid in channel_ids]
        keep = self._pending.append
        for p, log in enumerate(log_times_ns.tolist()):
            for topic, payload in zip(topics, payloads):
                keep((int(log), topic, payload[p].tobytes()))

    def take(self) -> List[Message]:
        """The messages kept since the last take, in log-time order."""
        out, self._pending = self._pending, []
        out.sort(key=lambda m: m[0])                    # stable: writing order kept
        return out


class TappedRecorder(Recorder):
    """The node's recorder, also handing every message it is given to ``tap``.

    ``tap(topic, log_time_ns or None, data)`` sees each message once, recording or not, as
    it is published; messages kept for an unknown time base are not handed again when it
    becomes known.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.tap: Optional[Callable[[str, Optional[int], bytes], None]] = None
        self._replaying = False

    def write_period(self, topics: Tuple[str, ...], log_time_ns: int, *data: bytes) -> None:
        if self.tap is not None:
            for topic, payload in zip(topics, data):
                self.tap(topic, log_time_ns, payload)
        super().write_period(topics, log_time_ns, *data)

    def write(self, topic: str, log_time_ns: Optional[int], data: bytes) -> None:
        if self.tap is not None and not self._replaying:
            self.tap(topic, log_time_ns, data)
        super().write(topic, log_time_ns, data)

    def set_time_origin(self, log_time_ns: int) -> None:
        self._replaying = True
        try:
            super().set_time_origin(log_time_ns)
        finally:
            self._replaying = False


def node_tap(server: LiveServer, recorder: Recorder,
             library: MessageLibrary) -> Callable[[str, Optional[int], bytes], None]:
    """A :class:`TappedRecorder` tap publishing on ``server`` (an unknown time: 0).

    A topic registered with the recorder after the server started is advertised at its
    first message.
    """
    def tap(topic: str, log_time_ns: Optional[int], data: bytes) -> None:
        if topic not in server.channels and topic in recorder.topics:
            server.add(*recorder_channels({topic: recorder.topics[topic]}, library))
        log = 0 if log_time_ns is None else log_time_ns
        server.publish(topic, log, data)
        server.broadcast_time(log)
    return tap


def recorder_channels(topics: Dict[str, Tuple[str, object]],
                      library: MessageLibrary) -> List[LiveChannel]:
    """Live channels of a recorder's topics ({name: (type name, Qos)})."""
    return [LiveChannel(name, type_name, library.schema(type_name),
                        qos.durability == 'transient_local')
            for name, (type_name, qos) in topics.items()]
