"""The node's input topics, taken in its own loop with bounded work per tick.

An executor callback per received message lets a flood of input starve the simulation (each
message costs a callback, whatever is done with it). Instead each input topic is a
:class:`PolledSubscription`: an rcl subscription of the node that no executor sees, from
which the node takes at most the topic's QoS depth of messages per tick (the transport keeps
only the newest that many: keep last), so a tick's cost is bounded whatever the input rate.

A message is taken into a buffer reused from take to take (:class:`RawTaker`, rcl through
ctypes: no Python object is made for it, and the GIL is released while rcl copies it), and
its size is checked before anything else: an oversized input costs no copy into Python, is
not recorded (an ``input_refused`` event records what came instead) and is counted as
rejected. A message within its size limit is recorded as received, decoded from its bytes
(:mod:`~shimmy_ros.core.formats.inputs`) and applied or rejected (counted by kind, logged
without a log call per message).

The runway profile, whose messages may be megabytes, is taken by a background thread
(:class:`BackgroundPort`): rcl's copy of a large message runs without the GIL, so the
periods go on meanwhile; the tick only picks up what the thread prepared.

The node subscribes before it loads or compiles its model, and :meth:`InputPort.hold`
takes what comes meanwhile in a thread (the transport would keep only the topic's depth
of messages over a start of seconds): the first poll handles every held message in order,
so nothing published once the subscription is visible is lost.
"""

import ctypes
import threading
import time
from typing import Callable, List, Optional, Tuple

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.type_support import check_is_valid_msg_type

from shimmy_ros.core.errors import InputError, ShimmyError
from shimmy_ros.core.formats import inputs as cdr_inputs
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.run.inputs import InputCounter, RejectionLog
from shimmy_ros.ros.interfaces import message_class, to_qos

#: rcl return codes used here.
RCL_RET_OK = 0
RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401
#: How often the background port looks for a new message, s.
BACKGROUND_POLL_S = 0.01
#: Bytes of a message its size check sees (headers with their frame ids).
HEAD_BYTES = 4096
#: Most messages of one topic held over the start-up (later ones are counted as dropped).
HOLD_LIMIT = 10_000


class _Allocator(ctypes.Structure):
    _fields_ = [('allocate', ctypes.c_void_p), ('deallocate', ctypes.c_void_p),
                ('reallocate', ctypes.c_void_p), ('zero_allocate', ctypes.c_void_p),
                ('state', ctypes.c_void_p)]


class _Uint8Array(ctypes.Structure):
    """rcutils_uint8_array_t (rcl_serialized_message_t)."""

    _fields_ = [('buffer', ctypes.POINTER(ctypes.c_uint8)), ('buffer_length', ctypes.c_size_t),
                ('buffer_capacity', ctypes.c_size_t), ('allocator', _Allocator)]


_LIBS = None


def _libraries():
    """(librcl, librcutils) through ctypes, or None where they cannot be loaded."""
    global _LIBS
    if _LIBS is None:
        try:
            rcl = ctypes.CDLL('librcl.so')
            rcutils = ctypes.CDLL('librcutils.so')
            rcutils.rcutils_get_default_allocator.restype = _Allocator
            rcutils.rcutils_uint8_array_init.argtypes = [
                ctypes.POINTER(_Uint8Array), ctypes.c_size_t, ctypes.POINTER(_Allocator)]
            rcutils.rcutils_uint8_array_fini.argtypes = [ctypes.POINTER(_Uint8Array)]
            rcl.rcl_take_serialized_message.argtypes = [
                ctypes.c_void_p, ctypes.POINTER(_Uint8Array), ctypes.c_void_p, ctypes.c_void_p]
            rcl.rcl_take_serialized_message.restype = ctypes.c_int32
            _LIBS = (rcl, rcutils)
        except (OSError, AttributeError):
            _LIBS = False
    return _LIBS or None


class RawTaker:
    """Takes serialized messages of one rcl subscription into a reused buffer (ctypes).

    :meth:`take` returns the message length (the bytes stay in the buffer until the next
    take) and the publication sequence number, or None when nothing is waiting.
    """

    def __init__(self, handle, libraries):
        self._handle = handle
        self._rcl, self._rcutils = libraries
        self._array = _Uint8Array()
        self._allocator = self._rcutils.rcutils_get_default_allocator()
        if self._rcutils.rcutils_uint8_array_init(ctypes.byref(self._array), 0,
                                                  ctypes.byref(self._allocator)) != 0:
            raise MemoryError('rcutils_uint8_array_init failed')
        # rmw_message_info_t: two int64 stamps, then the publication sequence number
        self._info = ctypes.create_string_buffer(256)
        self._args = (handle.pointer, ctypes.byref(self._array), self._info, None)
        self._take = self._rcl.rcl_take_serialized_message

    def take(self) -> Optional[Tuple[int, Optional[int]]]:
        """(length, publication sequence number) of the next message, or None."""
        with self._handle:
            ret = self._take(*self._args)
        if ret == RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            return None
        if ret != RCL_RET_OK:
            raise InputError(f'rcl could not take a message (rcl_ret_t {ret})',
                             'take_failed')
        sequence = int.from_bytes(self._info.raw[16:24], 'little')
        return self._array.buffer_length, (None if sequence in (0, 2 ** 64 - 1) else sequence)

    def received_ns(self) -> Optional[int]:
        """When the middleware received the message taken last (system clock, ns), if known."""
        value = int.from_bytes(self._info.raw[8:16], 'little', signed=True)
        return value if value > 0 else None

    def publisher(self) -> Optional[bytes]:
        """The GID of the publisher of the message taken last (rmw_gid_t data), if known."""
        gid = self._info.raw[40:56]      # after the implementation identifier's pointer
        return gid if any(gid) else None

    def head(self, n: int) -> bytes:
        """The first n bytes of the message taken last."""
        return ctypes.string_at(self._array.buffer, min(n, self._array.buffer_length))

    def data(self) -> bytes:
        """The whole message taken last, as bytes."""
        return ctypes.string_at(self._array.buffer, self._array.buffer_length)

    def close(self) -> None:
        """Free the buffer."""
        if self._array.buffer_capacity:
            self._rcutils.rcutils_uint8_array_fini(ctypes.byref(self._array))


class _RclpyTaker:
    """The same interface through rclpy's own take (where ctypes cannot reach rcl)."""

    def __init__(self, handle, msg_type):
        self._handle = handle
        self._msg_type = msg_type
        self._data = b''
        self._received = None

    def take(self):
        with self._handle:
            item = self._handle.take_message(self._msg_type, True)
        if item is None:
            return None
        self._data, info = item
        self._received = info.get('received_timestamp')
        return len(self._data), info.get('publication_sequence_number')

    def received_ns(self):
        return self._received or None

    def publisher(self):
        return None

    def head(self, n: int) -> bytes:
        return self._data[:n]

    def data(self) -> bytes:
        return self._data

    def close(self) -> None:
        self._data = b''


class PolledSubscription:
    """A raw subscription of ``node`` taken from by the node itself (not by an executor).

    It is an ordinary rcl subscription of the node (the graph shows it, remapping applies);
    only no executor knows it, so nothing is taken unless the node asks.
    """

    def __init__(self, node, msg_type, topic: str, qos_profile):
        check_is_valid_msg_type(msg_type)            # imports the type support
        with node.handle:
            self._handle = _rclpy.Subscription(node.handle, msg_type, topic,
                                               qos_profile.get_c_qos_profile())
        self.topic_name = self._handle.get_topic_name()
        self._wait_set = None
        libraries = _libraries()
        self.taker = (RawTaker(self._handle, libraries) if libraries
                      else _RclpyTaker(self._handle, msg_type))

    def publisher_count(self) -> int:
        """Publishers matched with this subscription."""
        with self._handle:
            return self._handle.get_publisher_count()

    def wait(self, context, timeout_ns: int) -> None:
        """Block (without the GIL) until a message is waiting or ``timeout_ns`` passed."""
        with self._handle, context.handle:
            if self._wait_set is None:
                self._wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, context.handle)
            self._wait_set.clear_entities()
            self._wait_set.add_subscription(self._handle)
            self._wait_set.wait(max(0, int(timeout_ns)))

    def destroy(self) -> None:
        """Release the subscription and its buffer."""
        self._wait_set = None
        self.taker.close()
        self._handle.destroy_when_not_in_use()


class InputPort:
    """One input topic: taken (bounded), size-checked, recorded, decoded, applied.

    ``check_size(length, head)`` returns None or the ShimmyError of an input refused from
    its size alone (before its bytes are copied); ``apply(data, wall_ns)`` decodes and
    applies one message (raising a ShimmyError to reject it).
    """

    def __init__(self, subscription: PolledSubscription, what: str, budget: int,
                 check_size: Callable[[int, bytes], Optional[ShimmyError]],
                 apply: Callable[[bytes, int], None], sink: 'InputSink'):
        self.subscription = subscription
        self.what = what
        self.counter = InputCounter(subscription.topic_name, budget, time.monotonic_ns())
        self._check_size = check_size
        self._apply = apply
        self._sink = sink
        self._held: Optional[list] = None
        self._hold_stop = threading.Event()
        self._hold_thread: Optional[threading.Thread] = None
        #: Messages taken while held beyond HOLD_LIMIT (not handled).
        self.held_dropped = 0

    def hold(self) -> None:
        """Take this topic's messages in a thread until the first :meth:`poll` (start-up)."""
        self._held = []
        self._hold_thread = threading.Thread(target=self._take_held, daemon=True,
                                             name=f'hold {self.what}')
        self._hold_thread.start()

    def _take_held(self) -> None:
        taker = self.subscription.taker
        while not self._hold_stop.is_set():
            try:
                item = taker.take()
            except ShimmyError:
                item = None
            if item is None:
                self._hold_stop.wait(BACKGROUND_POLL_S)
                continue
            length, sequence = item
            refused = self._check_size(length, taker.head(HEAD_BYTES))
            if len(self._held) >= HOLD_LIMIT:
                self.held_dropped += 1
                continue
            self._held.append((length, sequence, refused,
                               None if refused is not None else taker.data()))

    def _release_held(self, log_ns: Optional[int], wall_ns: int) -> int:
        """Stop holding; handle what was held, in order; returns how many."""
        self._hold_stop.set()
        self._hold_thread.join()
        self._hold_thread = None
        held, self._held = self._held, None
        self.counter.offered += self.held_dropped         # reported as dropped
        for length, sequence, refused, data in held:
            self._handle(length, sequence, refused, data, log_ns, wall_ns)
        return len(held)

    def _handle(self, length: int, sequence: Optional[int], refused: Optional[ShimmyError],
                data: Optional[bytes], log_ns: Optional[int], wall_ns: int,
                publisher: Optional[bytes] = None) -> None:
        self.counter.took(sequence, publisher)
        if refused is not None:
            self._sink.refused(self, log_ns, length, refused)
            return
        self._sink.received(self, log_ns, data)
        try:
            self._apply(data, wall_ns)
        except ShimmyError as exc:
            self._sink.rejected(self, exc)

    @property
    def topic_name(self) -> str:
        """The fully qualified topic name."""
        return self.subscription.topic_name

    def poll(self, log_ns: Optional[int], wall_ns: int) -> int:
        """Take and handle up to ``budget`` waiting messages; returns how many.

        The first poll after :meth:`hold` handles every held message first.
        """
        held = 0 if self._hold_thread is None else self._release_held(log_ns, wall_ns)
        taker = self.subscription.taker
        counter = self.counter
        n = 0
        while n < counter.budget:
            item = taker.take()
            if item is None:
                break
            n += 1
            length, sequence = item
            publisher = taker.publisher()
            refused = self._check_size(length, taker.head(HEAD_BYTES))
            self._handle(length, sequence, refused,
                         None if refused is not None else taker.data(), log_ns, wall_ns,
                         publisher)
        counter.tick(n)
        return held + n

    def close(self) -> None:
        """Stop taking (and release the subscription)."""
        self._hold_stop.set()
        if self._hold_thread is not None:
            self._hold_thread.join()
            self._hold_thread = None
        self.subscription.destroy()


class BackgroundPort(InputPort):
    """An input port whose messages are taken and decoded by a thread of its own.

    ``prepare(data)`` runs in that thread (decoding, validation: a ShimmyError rejects),
    ``apply(prepared, data, wall_ns)`` in the node's tick. A tick handles at most one
    prepared message (the thread takes one at a time, and waits until it is picked up).
    """

    def __init__(self, subscription, what, check_size, prepare, apply, sink):
        super().__init__(subscription, what, 1, check_size, None, sink)
        self._prepare = prepare
        self._apply_prepared = apply
        self._ready = None                 # one prepared message, handed over to the tick
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f'take {what}', daemon=True)
        self._thread.start()

    def _run(self) -> None:
        taker = self.subscription.taker
        while not self._stop.is_set():
            try:
                item = taker.take()
            except ShimmyError:
                item = None
            if item is None:
                self._stop.wait(BACKGROUND_POLL_S)
                continue
            length, sequence = item
            publisher = taker.publisher()
            refused = self._check_size(length, taker.head(HEAD_BYTES))
            if refused is not None:
                result = ('refused', sequence, publisher, length, refused)
            else:
                data = taker.data()
                try:
                    result = ('ok', sequence, publisher, data, self._prepare(data))
                except ShimmyError as exc:
                    result = ('rejected', sequence, publisher, data, exc)
            while self._ready is not None and not self._stop.is_set():
                self._stop.wait(BACKGROUND_POLL_S)       # the tick has not picked it up yet
            self._ready = result

    def poll(self, log_ns: Optional[int], wall_ns: int) -> int:
        """Handle the message the thread prepared, if any."""
        ready = self._ready
        if ready is None:
            self.counter.tick(0)
            return 0
        self._ready = None
        kind, sequence, publisher, payload, outcome = ready
        self.counter.took(sequence, publisher)
        self.counter.tick(1)
        if kind == 'refused':
            self._sink.refused(self, log_ns, payload, outcome)
            return 1
        self._sink.received(self, log_ns, payload)
        if kind == 'rejected':
            self._sink.rejected(self, outcome)
        else:
            try:
                self._apply_prepared(outcome, payload, wall_ns)
            except ShimmyError as exc:
                self._sink.rejected(self, exc)
        return 1

    def close(self) -> None:
        """Stop the thread, then release the subscription."""
        self._stop.set()
        self._thread.join(timeout=5.0)
        super().close()


class InputSink:
    """Where the ports report: recording, rejection counts and logs, refused-input events."""

    def __init__(self, record: Callable[[str, Optional[int], bytes], None],
                 count: Callable[[ShimmyError], None], log: RejectionLog,
                 event: Callable[..., None]):
        self._record = record
        self._count = count
        self._log = log
        self._event = event

    def received(self, port: InputPort, log_ns: Optional[int], data: bytes) -> None:
        self._record(port.topic_name, log_ns, data)

    def rejected(self, port: InputPort, error: ShimmyError) -> None:
        self._count(error)
        self._log.rejected(port.what, error.kind or type(error).__name__, str(error))

    def refused(self, port: InputPort, log_ns: Optional[int], length: int,
                error: ShimmyError) -> None:
        """An input refused from its size: counted, logged, and an event instead of it."""
        self._event('input_refused', log_ns, topic=port.topic_name, bytes=int(length),
                    rejected_as=error.kind)
        self.rejected(port, error)


def _velocity_size(length: int, head: bytes) -> Optional[ShimmyError]:
    if length > cdr_inputs.MAX_VELOCITY_BYTES:
        return InputError(f'velocity message of {length} bytes is larger than the '
                          f'{cdr_inputs.MAX_VELOCITY_BYTES}-byte limit', 'velocity_oversized')
    return None


def input_ports(node, sink: InputSink, max_points: Callable[[], int],
                apply_velocity, prepare_profile, apply_profile) -> List[InputPort]:
    """The node's input ports: velocity (in the tick) and runway_profile (a thread)."""
    def subscription(key):
        topic = msgs.TOPICS[key]
        return PolledSubscription(node, message_class(topic.type_name), topic.name,
                                  to_qos(topic.qos))

    def profile_size(length: int, head: bytes) -> Optional[ShimmyError]:
        return cdr_inputs.check_path_size(length, head, max_points())
    velocity = InputPort(subscription('velocity'), 'velocity message',
                         msgs.TOPICS['velocity'].qos.depth, _velocity_size, apply_velocity,
                         sink)
    profile = BackgroundPort(subscription('runway_profile'), 'runway profile', profile_size,
                             prepare_profile, apply_profile, sink)
    return [velocity, profile]
