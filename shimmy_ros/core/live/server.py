"""A Foxglove WebSocket server for one run's channels (no ROS here).

Each channel is advertised with its ``ros2msg`` schema (the very text a run file holds) and
``cdr`` message encoding, so Foxglove decodes the recorded bytes as they are. Latched
channels (offered ``transient_local``: a runway profile, a robot description, static
transforms) keep their newest message, sent to every client when it subscribes, as a late
ROS subscriber gets it. The server advertises the ``time`` capability and broadcasts the
run's time, so a client's clock follows the stream, not the wall.

The server is the ``foxglove-sdk`` package's (its own context, bound to 127.0.0.1). That
release speaks the ``foxglove.sdk.v1`` subprotocol: the Foxglove WebSocket protocol's
wire format (JSON control messages, binary message data) under its new name.
"""

import dataclasses
import threading
import time
from typing import Callable, Dict, Iterable, Optional

from shimmy_ros.core.errors import RunFileError, ShimmyError
from shimmy_ros.core.formats.yaml_strict import load_strict_yaml

#: The Foxglove WebSocket port a client tries first.
DEFAULT_PORT = 8765
#: Loopback only: nothing of a run leaves the machine.
HOST = '127.0.0.1'
#: Longest offered_qos_profiles text read from a channel, characters.
MAX_QOS_TEXT = 64 * 1024
#: Time broadcasts are sent at most this often, s.
TIME_BROADCAST_S = 0.01
#: How long a server with clients lives on after the last message, s: the SDK sends from
#: its own threads and drops what is still queued when it stops.
LINGER_S = 1.0


class LiveError(ShimmyError, OSError):
    """The live server cannot start (the port is taken, the package is missing)."""


@dataclasses.dataclass(frozen=True)
class LiveChannel:
    """One advertised channel: its topic, schema and whether it is latched."""

    topic: str
    schema_name: str
    schema: bytes
    latched: bool = False
    schema_encoding: str = 'ros2msg'


def latched_of(metadata: Dict[str, str]) -> bool:
    """True when a channel's ``offered_qos_profiles`` (rosbag2's YAML) says transient_local.

    The YAML comes from a file: anything unexpected reads as not latched, never an error.
    """
    text = metadata.get('offered_qos_profiles') if isinstance(metadata, dict) else None
    if not text or not isinstance(text, str) or len(text) > MAX_QOS_TEXT:
        return False
    try:
        profiles = load_strict_yaml(text, 'offered_qos_profiles', RunFileError, max_depth=8)
    except RunFileError:
        return False
    if not isinstance(profiles, list) or not profiles or not isinstance(profiles[0], dict):
        return False
    return profiles[0].get('durability') in ('transient_local', 1)


class LiveServer:
    """A Foxglove WebSocket server publishing CDR bytes on the given channels.

    ``port`` 0 takes a free one (:attr:`port` says which). :meth:`publish` is cheap and never
    blocks: a client too slow for the stream loses its oldest messages (the SDK's backlog).
    """

    def __init__(self, channels: Iterable[LiveChannel], port: int = DEFAULT_PORT,
                 name: str = 'shimmy_ros'):
        try:
            import foxglove
            from foxglove.websocket import Capability, ServerListener
        except ModuleNotFoundError as exc:
            raise LiveError(f'the live view needs the foxglove-sdk package ({exc})') from None
        self._lock = threading.Lock()
        self._latched: Dict[str, bytes] = {}
        self._latched_log: Dict[str, int] = {}
        self.subscribed = threading.Event()
        self.subscriptions = 0
        self._last_time_s = 0.0
        server = self

        class _Listener(ServerListener):
            def on_subscribe(self, client, channel):
                server._subscribed(client.id, channel.topic)

        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(
                name=name, host=HOST, port=int(port), context=self._context,
                server_listener=_Listener(), capabilities=[Capability.Time])
        except Exception as exc:  # noqa: B902 - the SDK raises its own kinds (port in use, ...)
            raise LiveError(f'cannot serve Foxglove WebSocket on {HOST}:{port}: '
                            f'{exc}'[:300]) from None
        self.port = int(self._server.port)
        self.channels: Dict[str, object] = {}
        self.specs: Dict[str, LiveChannel] = {}
        for spec in channels:
            self.add(spec)

    @property
    def url(self) -> str:
        """The address a Foxglove client opens."""
        return f'ws://{HOST}:{self.port}'

    def add(self, spec: LiveChannel) -> None:
        """Advertise one more channel (once per topic)."""
        import foxglove
        if spec.topic in self.channels:
            return
        schema = foxglove.Schema(name=spec.schema_name, encoding=spec.schema_encoding,
                                 data=bytes(spec.schema))
        self.channels[spec.topic] = foxglove.Channel(
            spec.topic, schema=schema, message_encoding='cdr', context=self._context)
        self.specs[spec.topic] = spec

    def _subscribed(self, client_id: int, topic: str) -> None:
        """A client subscribed: it gets the newest message of a latched channel at once."""
        with self._lock:
            self.subscriptions += 1
            data = self._latched.get(topic)
            log = self._latched_log.get(topic)
        if data is not None:
            self.channels[topic].log(data, log_time=log, sink_id=client_id)
        self.subscribed.set()

    def publish(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Send one message (its CDR bytes) to the clients subscribed to ``topic``."""
        channel = self.channels.get(topic)
        if channel is None:
            return
        log = max(0, int(log_time_ns))
        if self.specs[topic].latched:
            with self._lock:
                self._latched[topic] = bytes(data)
                self._latched_log[topic] = log
        channel.log(bytes(data), log_time=log)

    def broadcast_time(self, log_time_ns: int, force: bool = False) -> None:
        """Tell the clients the run's present time (at most every TIME_BROADCAST_S)."""
        now = time.monotonic()
        if force or now - self._last_time_s >= TIME_BROADCAST_S:
            self._last_time_s = now
            self._server.broadcast_time(max(0, int(log_time_ns)))

    def wait_for_client(self, report: Callable[[str], None], settle_s: float = 0.5,
                        poll_s: float = 0.1, check: Optional[Callable[[], None]] = None) -> None:
        """Block until a client subscribed to a channel, then ``settle_s`` more seconds.

        (A client subscribes to its panels' topics one after the other.) ``check`` runs every
        ``poll_s`` (a Ctrl-C that a library swallowed is raised there).
        """
        report(f'waiting for a Foxglove client on {self.url} (open it in Foxglove: '
               f'Open connection, Foxglove WebSocket)')
        while not self.subscribed.wait(poll_s):
            if check is not None:
                check()
        deadline = time.monotonic() + settle_s
        while time.monotonic() < deadline:
            time.sleep(min(poll_s, max(0.0, deadline - time.monotonic())))
            if check is not None:
                check()

    def close(self, linger_s: Optional[float] = None) -> None:
        """Stop serving (idempotent); with subscribed clients, ``linger_s`` later (LINGER_S)."""
        linger_s = LINGER_S if linger_s is None else linger_s
        server, self._server = getattr(self, '_server', None), None
        if server is not None:
            if self.subscribed.is_set() and linger_s > 0:
                time.sleep(linger_s)
            for channel in self.channels.values():
                channel.close()
            server.stop()
