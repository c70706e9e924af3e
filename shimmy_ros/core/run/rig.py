"""The rig around a gear run: its actuator and its sensors, as a session uses them.

:class:`Rig` joins the actuator (commands -> the moment over each model step) and the
sensors (states -> encoded sensor messages) of :mod:`~shimmy_ros.core.control` with the
run's settings, and encodes what the rig publishes each period: ``actuator/applied`` (the
moment applied over the period's last step) and the sensor messages that are due. The node,
an offline run and a replay call the same methods, so their messages are the same bytes.
"""

import collections
from typing import Any, Deque, Dict, List, Optional, Tuple

import numpy as np

from shimmy_ros.core.control.actuator import Actuator, ActuatorLimits
from shimmy_ros.core.control.sensors import SensorSuite
from shimmy_ros.core.errors import InputError
from shimmy_ros.core.formats import fixed_layout as fl
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.run.pacing import SampleRing


class Rig:
    """Actuator and sensors of one run (either may be None; see the module docstring)."""

    def __init__(self, actuator: Optional[Actuator], sensors: Optional[SensorSuite]):
        self.actuator = actuator
        self.sensors = sensors
        self._applied = fl.wrench_layout(msgs.STRUT_FRAME) if actuator is not None else None
        self._applied_one = fl.WrenchEncoder(msgs.STRUT_FRAME) if actuator is not None else None
        self._zero = (0.0, 0.0, 0.0)

    @classmethod
    def from_settings(cls, settings: Dict[str, Any], dt_s: float,
                      period_s: float) -> Optional['Rig']:
        """The rig the run settings enable (``actuator.*``, ``sensors.*``), or None."""
        actuator = (Actuator(ActuatorLimits.from_settings(settings), dt_s)
                    if settings['actuator.enabled'] else None)
        sensors = SensorSuite.from_settings(settings, period_s)
        if not sensors.enabled:
            sensors = None
        if actuator is None and sensors is None:
            return None
        return cls(actuator, sensors)

    def keys(self) -> Tuple[str, ...]:
        """Topic keys of what the rig publishes."""
        return (('actuator_applied',) if self.actuator is not None else ()) + (
            self.sensors.keys() if self.sensors is not None else ())

    def messages(self, periods: np.ndarray, stamps_ns: np.ndarray, psi: np.ndarray,
                 psi_dot: np.ndarray, axle_acceleration: np.ndarray, applied_nm: np.ndarray
                 ) -> List[Tuple[str, int, bytes]]:
        """The rig's messages of these completed periods: (key, i, data).

        data goes out at the end of periods[i]; per period the applied moment comes first,
        then the sensors.
        """
        out: List[Tuple[str, int, bytes]] = []
        if self.actuator is not None:
            n = len(periods)
            torque = np.zeros((n, 3))
            torque[:, 2] = applied_nm
            rows = self._applied.encode_many(stamp_ns=np.asarray(stamps_ns, dtype=np.int64),
                                             force=np.zeros((n, 3)), torque=torque)
            out.extend(('actuator_applied', i, data)
                       for i, data in enumerate(self._applied.messages(rows)))
        if self.sensors is not None:
            out.extend(self.sensors.after_periods(periods, stamps_ns, psi, psi_dot,
                                                  axle_acceleration))
            out.sort(key=lambda item: item[1])        # stable: applied first in its period
        return out

    def period_messages(self, period: int, stamp_ns: int, psi: float, psi_dot: float,
                        axle_acceleration: float, applied_nm: float
                        ) -> List[Tuple[str, bytes]]:
        """:meth:`messages` of one period (scalars; the same bytes, without arrays)."""
        out: List[Tuple[str, bytes]] = []
        if self._applied_one is not None:
            out.append(('actuator_applied', self._applied_one.encode(
                stamp_ns, self._zero, (0.0, 0.0, applied_nm))))
        if self.sensors is not None:
            out.extend(self.sensors.after_period(period, stamp_ns, psi, psi_dot,
                                                 axle_acceleration))
        return out

    def snapshot(self) -> Dict[str, Any]:
        """What a replay needs to continue from here (JSON-ready)."""
        snap: Dict[str, Any] = {}
        if self.actuator is not None:
            snap['actuator'] = self.actuator.snapshot()
        if self.sensors is not None:
            snap['sensors'] = self.sensors.snapshot()
        return snap

    def restore(self, snapshot: Dict[str, Any]) -> None:
        """Continue from a :meth:`snapshot` (checked: a bad one raises InputError)."""
        if not isinstance(snapshot, dict):
            raise InputError('rig snapshot must be a mapping', 'snapshot')
        for key, part in (('actuator', self.actuator), ('sensors', self.sensors)):
            if part is None:
                continue
            value = snapshot.get(key)
            if not isinstance(value, dict):
                raise InputError(f'rig snapshot has no {key} mapping', 'snapshot')
            part.restore(value)


class LoopLatency:
    """Loop latency of a controller in the loop: a sample out -> the command answering it.

    :meth:`sent` notes when a sample went out (steady and system clock, keyed by its stamp;
    the latest :data:`KEEP` are kept); :meth:`answered` takes a command's stamp with the
    time the middleware received it (system clock, when known) and the steady time it was
    applied, and keeps both latencies: ``round_trip`` (sample out -> command received) and
    ``applied`` (sample out -> command taken for the next period). Commands for unknown
    stamps are counted, not timed.
    """

    KEEP = 1024

    def __init__(self, history: int = 60_000):
        self._sent: Dict[int, Tuple[int, int]] = {}
        self._order: Deque[int] = collections.deque()
        self.applied = SampleRing(history)
        self.round_trip = SampleRing(history)
        self.answered_count = 0
        self.unmatched = 0
        self._window = (0, 0)

    def sent(self, stamp_ns: int, steady_ns: int, system_ns: int) -> None:
        """A sample stamped ``stamp_ns`` went out at these times (steady, system clock)."""
        if stamp_ns not in self._sent:
            self._order.append(stamp_ns)
            if len(self._order) > self.KEEP:
                self._sent.pop(self._order.popleft(), None)
        self._sent[stamp_ns] = (steady_ns, system_ns)

    def answered(self, stamp_ns: int, received_system_ns: Optional[int],
                 applied_steady_ns: int) -> None:
        """The command answering the sample ``stamp_ns`` arrived, and is applied now."""
        sent = self._sent.get(stamp_ns)
        if sent is None:
            self.unmatched += 1
            return
        self.answered_count += 1
        self.applied.add((applied_steady_ns - sent[0]) * 1e-9)
        if received_system_ns is not None:
            self.round_trip.add(max(0, received_system_ns - sent[1]) * 1e-9)

    def window(self) -> Dict[str, float]:
        """p50/p99/max of both latencies since the last call, ms, and the count."""
        applied0, round0 = self._window
        self._window = (self.applied.count, self.round_trip.count)
        figures: Dict[str, float] = {'answered': self.applied.count - applied0}
        for name, ring, since in (('applied', self.applied, applied0),
                                  ('round_trip', self.round_trip, round0)):
            for key, value in ring.percentiles(since).items():
                figures[f'{name}_{key}_ms'] = 1e3 * value
        return figures


def output_keys(settings: Dict[str, Any]) -> Tuple[str, ...]:
    """Topic keys of what the rig of these run settings publishes."""
    return tuple(key for key, name in (('actuator_applied', 'actuator.enabled'),
                                       ('imu', 'sensors.imu.enabled'),
                                       ('yaw_encoder', 'sensors.encoder.enabled'))
                 if settings[name])


def loop_margin(session, latency: Optional[Dict[str, float]]
                ) -> Tuple[Dict[str, Any], List[str]]:
    """(values, problems) of the damper loop's delay margin at the present speed.

    When a controller closes the loop (the run settings name its gain and its commands are
    in effect): the delay the analysis assumes, the margin (:func:`delay.delay_margin`:
    how much more delay the loop takes before it shimmies at this speed), and a problem when
    the measured loop latency's p99 (sample out -> command applied) exceeds the margin.
    """
    from shimmy_ros.core.analysis import delay
    linear = session.analysis
    if not linear.closed:
        return {}, []
    loop = linear.loop
    speed = session.speed_now()
    stable = linear.growth_rate_per_s(speed) < 0.0
    margin = delay.cached_margin(session.params, speed, loop.gain_nm_s_per_rad, loop.delay_s,
                                 stable)
    values: Dict[str, Any] = {'loop.modelled_delay_ms': 1e3 * loop.delay_s,
                              'loop.delay_margin_ms': 'none (unstable)' if not stable
                              else 'unbounded' if margin.margin_s is None
                              else 1e3 * margin.margin_s}
    problems: List[str] = []
    p99 = (latency or {}).get('applied_p99_ms')
    if stable and margin.margin_s is not None and p99 is not None and \
            p99 > 1e3 * margin.margin_s:
        problems.append(f'loop latency p99 {p99:.2f} ms exceeds the delay margin '
                        f'{1e3 * margin.margin_s:.2f} ms at {speed:.1f} m/s')
    return values, problems


def rig_status(session, latency: Optional[Dict[str, float]],
               lockstep: Optional[Dict[str, Any]]) -> Tuple[Dict[str, Any], List[str]]:
    """(values, problems) of the rig for the run's diagnostics.

    A problem: the actuator's command timed out (zero moment applied), or lockstep waits
    that timed out in the window.
    """
    rig = session.rig
    values: Dict[str, Any] = {}
    problems: List[str] = []
    if rig is None:
        return values, problems
    step = session.sim.steps
    actuator = rig.actuator
    if actuator is not None:
        age = actuator.command_age_s(step)
        stale = actuator.stale(step)
        values.update({
            'actuator.command_nm': 'none' if actuator.command_nm is None
            else actuator.command_nm,
            'actuator.applied_nm': actuator.applied_nm,
            'actuator.command_age_s': 'never' if age is None else age,
            'actuator.stale': stale,
            'actuator.commands_accepted': actuator.accepted,
            'actuator.stale_drops': actuator.stale_drops,
            'actuator.timeout_s': actuator.limits.timeout_s,
        })
        if stale and actuator.accepted:
            problems.append(f'actuator command stale ({age:.3f} s old, timeout '
                            f'{actuator.limits.timeout_s:g} s): zero moment applied')
    if latency is not None:
        for key, value in latency.items():
            values[f'loop.{key}'] = value
    margin_values, margin_problems = loop_margin(session, latency)
    values.update(margin_values)
    problems.extend(margin_problems)
    if lockstep is not None:
        for key, value in lockstep.items():
            values[f'lockstep.{key}'] = value
        if lockstep.get('timeouts_window'):
            problems.append(f'lockstep: {lockstep["timeouts_window"]} waits for a command '
                            f'timed out')
    sensors = rig.sensors
    if sensors is not None:
        for key, count in sensors.samples.items():
            if key in sensors.keys():
                values[f'sensors.{key}.samples'] = count
        for key, value in sensors.covariances().items():
            values[f'sensors.imu.{key}'] = value
    return values, problems
