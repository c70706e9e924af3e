"""gear_sim's side of the closed loop: the actuator command input, loop latency, lockstep.

:class:`RigLink` owns what the rig needs of ROS (the rest is the core's
:class:`~shimmy_ros.core.run.rig.Rig`):

* the ``actuator/command`` input, a polled port like the node's other inputs (bounded work
  per tick, size checked before the bytes are copied, recorded as received, bad commands
  rejected and counted by kind): each command goes to the session's actuator, in effect
  from the next period;
* the loop latency: a command carries the stamp of the message it answers
  (``actuator.command_answers``), so the node matches it with the time that message went
  out: *round trip* to the command's reception by the middleware, and *applied* to the
  moment it is taken for the next period;
* the lockstep handshake (``as_fast_as_possible`` with ``actuator.lockstep``): after a
  period that published the answered message, the next period waits for the command
  answering it (an rcl wait on the command subscription, without the GIL). A wait longer
  than ``actuator.lockstep_timeout_s`` is given up: counted, logged, recorded as a
  ``lockstep_timeout`` event, and the run goes on with what the actuator has.

The protocol of the pair, step by step, is in docs/closed_loop.md.
"""

import struct
import time
from typing import Any, Dict, Optional, Sequence, Tuple

from shimmy_ros.core.errors import InputError, ShimmyError
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.inputs import command_from_cdr, MAX_COMMAND_BYTES
from shimmy_ros.core.run.rig import LoopLatency
from shimmy_ros.ros.inputs import InputPort, PolledSubscription
from shimmy_ros.ros.interfaces import message_class, to_qos

_STAMP = struct.Struct('<iI')


def _stamp_of(data: bytes) -> int:
    """header.stamp of an encoded message with a header, ns."""
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


def _command_size(length: int, head: bytes) -> Optional[ShimmyError]:
    if length > MAX_COMMAND_BYTES:
        return InputError(f'actuator command of {length} bytes is larger than the '
                          f'{MAX_COMMAND_BYTES}-byte limit', 'command_oversized')
    return None


class RigLink:
    """The command port, loop latency and lockstep handshake of gear_sim (see above)."""

    def __init__(self, node, sink, settings: Dict[str, Any], lockstep: bool):
        self.node = node
        self.session = node.session
        self.answers = settings['actuator.command_answers']
        self.max_command_nm = settings['actuator.max_command_nm']
        self.lockstep = lockstep
        self.timeout_ns = int(settings['actuator.lockstep_timeout_s'] * 1e9)
        self.latency = LoopLatency()
        topic = msgs.TOPICS['actuator_command']
        subscription = PolledSubscription(node, message_class(topic.type_name), topic.name,
                                          to_qos(topic.qos))
        self.port = InputPort(subscription, 'actuator command', topic.qos.depth,
                              _command_size, self._apply, sink)
        self._awaiting: Optional[int] = None      # stamp whose answer the next period needs
        self._wait_since: Optional[int] = None
        self.waits = 0
        self.timeouts = 0
        self._window = (0, 0)
        self._wait_max_ns = 0

    # the command input -------------------------------------------------------------------

    def _apply(self, data: bytes, wall_ns: int) -> None:
        stamp, torque = command_from_cdr(data, self.max_command_nm)
        self.session.command(torque)
        self.latency.answered(stamp, self.port.subscription.taker.received_ns(), wall_ns)
        if self._awaiting is not None and stamp >= self._awaiting:
            self._awaiting = None

    def published(self, items: Sequence[Tuple[str, bytes]], stamp_ns: int) -> None:
        """A period's messages went out: note the answered one (and await it in lockstep)."""
        if self.answers == 'gear_states':
            stamps = [stamp_ns]
        else:
            stamps = [_stamp_of(data) for key, data in items if key == self.answers]
        if not stamps:
            return
        steady, system = time.monotonic_ns(), time.time_ns()
        for stamp in stamps:
            self.latency.sent(stamp, steady, system)
        if self.lockstep:
            self._awaiting = stamps[-1]

    # lockstep ----------------------------------------------------------------------------

    def ready(self, outputs) -> bool:
        """Lockstep may start: a controller publishes commands and reads the answered topic."""
        if self.port.subscription.publisher_count() < 1:
            return False
        key = self.answers
        return outputs.subscriber_count(key) >= 1

    def wait(self, until_ns: int) -> str:
        """Lockstep: wait for the awaited command until ``until_ns`` (steady clock).

        Returns 'go' (answered, or nothing awaited), 'timeout' (given up: go on) or
        'pending' (not yet: come back in the next tick).
        """
        if self._awaiting is None:
            return 'go'
        node = self.node
        now = time.monotonic_ns()
        if self._wait_since is None:
            self._wait_since = now
            self.waits += 1
        while True:
            self.port.poll(node.now_ns(), now)
            now = time.monotonic_ns()
            if self._awaiting is None:
                self._wait_max_ns = max(self._wait_max_ns, now - self._wait_since)
                self._wait_since = None
                return 'go'
            deadline = self._wait_since + self.timeout_ns
            if now >= deadline:
                return self._timed_out(now)
            end = min(deadline, until_ns)
            if now >= end:
                return 'pending'
            self.port.subscription.wait(node.context, end - now)
            now = time.monotonic_ns()

    def _timed_out(self, now: int) -> str:
        stamp = self._awaiting
        self.timeouts += 1
        self._awaiting = None
        waited = (now - self._wait_since) * 1e-9
        self._wait_since = None
        self.node.log.warning(f'lockstep: no command answered the sample of {stamp * 1e-9:.6f} '
                              f's within {waited:.3f} s (actuator.lockstep_timeout_s): going '
                              f'on with what the actuator has; this run is no longer '
                              f'reproducible by a second run')
        self.node._event('lockstep_timeout', sample_stamp_ns=stamp, waited_s=waited)
        return 'timeout'

    # diagnostics -------------------------------------------------------------------------

    def report(self) -> Tuple[Dict[str, float], Optional[Dict[str, Any]]]:
        """(latency figures of the window, lockstep figures or None)."""
        latency = self.latency.window()
        latency['unmatched'] = self.latency.unmatched
        if not self.lockstep:
            return latency, None
        waits0, timeouts0 = self._window
        self._window = (self.waits, self.timeouts)
        figures = {'waits': self.waits, 'timeouts': self.timeouts,
                   'timeouts_window': self.timeouts - timeouts0,
                   'wait_max_ms': self._wait_max_ns * 1e-6}
        self._wait_max_ns = 0
        return latency, figures
