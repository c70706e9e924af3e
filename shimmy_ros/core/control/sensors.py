"""The rig's sensors: what an encoder, a gyro and an accelerometer on the gear measure.

Two sensors, each off unless enabled, each with its own rate and latency:

* the **IMU** on the axle (``sensor_msgs/Imu`` in frame ``sensors.imu.frame_id``, x forward,
  y left, z along the strut axis): a yaw-rate gyro, angular_velocity.z = psi_dot + bias +
  noise (rad/s), and a lateral accelerometer, linear_acceleration.y = the axle's lateral
  acceleration l_g delta'' - e psi'' (gravity excluded, see
  :func:`~shimmy_ros.core.physics.model.axle_lateral_acceleration`) + bias + noise (m/s^2).
  The noise is white with the given noise density N (unit/sqrt(Hz)); sampled at f_s its
  standard deviation is N sqrt(f_s), and that variance fills the covariance diagonal of the
  measured axis. The axes the rig does not measure read 0 with a variance of
  :data:`UNMEASURED_VARIANCE` (a fusion filter then ignores them); orientation is not
  measured (orientation_covariance[0] = -1, as sensor_msgs/Imu asks);
* the **yaw encoder** (``sensor_msgs/JointState``, joint ``psi``): psi quantised to the
  resolution (round to the nearest count), and its rate as the encoder interface of a rig
  computes it, the difference of two successive counts over the sample interval.

Timing is counted in publish periods, the node's grid: a sensor samples at the end of every
``publish_rate / rate`` th period (the rate must divide the publish rate) and its message
goes out ``latency / period`` periods later (a whole number), stamped with the time it was
sampled. Noise comes from a seed: the draw of sample i of a sensor depends only on (seed,
sensor, i) (:class:`NoiseStream`), so the same seed gives the same stream in every time
mode, and a replay repeats it.
"""

import collections
import dataclasses
import math
from typing import Any, Deque, Dict, List, Optional, Tuple

import numpy as np

from shimmy_ros.core.errors import brief, InputError
from shimmy_ros.core.formats import fixed_layout as fl
from shimmy_ros.core.formats import messages as msgs

#: Variance given to the IMU axes the rig does not measure ((rad/s)^2, (m/s^2)^2).
UNMEASURED_VARIANCE = 1.0e6
#: Noise stream numbers (part of the seed of each stream: never renumber them).
GYRO_STREAM = 1
ACCEL_STREAM = 2
#: Joint name of the encoder's JointState (the joint of gear_states it measures).
ENCODER_JOINT = 'psi'


class NoiseStream:
    """Standard normal draws of one sensor: draw i depends only on (seed, stream, i).

    Draws are made in blocks of :data:`BLOCK` from a PCG64 generator seeded with
    (seed, stream, block number), so any index is reached without drawing the ones before.
    """

    BLOCK = 4096

    def __init__(self, seed: int, stream: int):
        self.seed = int(seed)
        self.stream = int(stream)
        self._blocks: Dict[int, np.ndarray] = {}

    def _block(self, b: int) -> np.ndarray:
        block = self._blocks.get(b)
        if block is None:
            if len(self._blocks) > 4:
                self._blocks.clear()
            sequence = np.random.SeedSequence(self.seed, spawn_key=(self.stream, b))
            block = np.random.Generator(np.random.PCG64(sequence)).standard_normal(self.BLOCK)
            self._blocks[b] = block
        return block

    def normal(self, index: int) -> float:
        """The draw at one sample index."""
        b, i = divmod(int(index), self.BLOCK)
        return float(self._block(b)[i])

    def normals(self, indices: np.ndarray) -> np.ndarray:
        """The draws at these sample indices (non-negative integers)."""
        indices = np.asarray(indices, dtype=np.int64)
        out = np.empty(indices.shape[0])
        blocks = indices // self.BLOCK
        for b in np.unique(blocks):
            where = blocks == b
            out[where] = self._block(int(b))[indices[where] - b * self.BLOCK]
        return out


@dataclasses.dataclass(frozen=True)
class SensorTiming:
    """When a sensor samples and publishes, in publish periods."""

    every_periods: int        #: samples at the end of every this many periods
    latency_periods: int      #: its message goes out this many periods after sampling

    @classmethod
    def from_rates(cls, name: str, rate_hz: float, latency_s: float,
                   period_s: float) -> 'SensorTiming':
        """Timing of a sensor at ``rate_hz`` and ``latency_s`` on a grid of ``period_s``."""
        publish_hz = 1.0 / period_s
        if not (math.isfinite(rate_hz) and 0.0 < rate_hz):
            raise InputError(f'{name}.rate_hz must be positive, got {brief(rate_hz)}',
                             'parameter')
        every = round(publish_hz / rate_hz)
        if every < 1 or abs(every * rate_hz - publish_hz) > 1e-6 * publish_hz:
            raise InputError(f'{name}.rate_hz = {rate_hz:g} Hz must divide the publish rate '
                             f'{publish_hz:g} Hz (the sensors sample on its periods)',
                             'parameter')
        if not (math.isfinite(latency_s) and latency_s >= 0.0):
            raise InputError(f'{name}.latency_s must be non-negative, got {brief(latency_s)}',
                             'parameter')
        latency = round(latency_s / period_s)
        if abs(latency * period_s - latency_s) > 1e-9 + 1e-6 * latency_s:
            raise InputError(f'{name}.latency_s = {latency_s:g} s must be a whole number of '
                             f'publish periods of {period_s:g} s', 'parameter')
        return cls(int(every), int(latency))


@dataclasses.dataclass(frozen=True)
class ImuSpec:
    """The IMU's parameters (see the module docstring)."""

    timing: SensorTiming
    frame_id: str
    gyro_noise_density: float       #: rad/s/sqrt(Hz)
    gyro_bias_rad_s: float
    accel_noise_density: float      #: m/s^2/sqrt(Hz)
    accel_bias_m_s2: float


@dataclasses.dataclass(frozen=True)
class EncoderSpec:
    """The yaw encoder's parameters."""

    timing: SensorTiming
    resolution_rad: float           #: one count, rad


def _non_negative(settings: Dict[str, Any], name: str) -> float:
    value = settings[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value) or value < 0.0:
        raise InputError(f'{name} must be finite and non-negative, got {brief(value)}',
                         'parameter')
    return float(value)


def _finite(settings: Dict[str, Any], name: str) -> float:
    value = settings[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise InputError(f'{name} must be finite, got {brief(value)}', 'parameter')
    return float(value)


def imu_spec(settings: Dict[str, Any], period_s: float) -> Optional[ImuSpec]:
    """The IMU named by run settings (``sensors.imu.*``), or None when it is off."""
    if not settings['sensors.imu.enabled']:
        return None
    frame = settings['sensors.imu.frame_id']
    if not isinstance(frame, str) or not frame or len(frame) > 256:
        raise InputError(f'sensors.imu.frame_id must be a frame name, got {brief(frame)}',
                         'parameter')
    timing = SensorTiming.from_rates('sensors.imu', settings['sensors.imu.rate_hz'],
                                     settings['sensors.imu.latency_s'], period_s)
    return ImuSpec(timing, frame,
                   _non_negative(settings, 'sensors.imu.gyro_noise_density_rad_s_sqrt_hz'),
                   _finite(settings, 'sensors.imu.gyro_bias_rad_s'),
                   _non_negative(settings, 'sensors.imu.accel_noise_density_m_s2_sqrt_hz'),
                   _finite(settings, 'sensors.imu.accel_bias_m_s2'))


def encoder_spec(settings: Dict[str, Any], period_s: float) -> Optional[EncoderSpec]:
    """The yaw encoder named by run settings (``sensors.encoder.*``), or None when off."""
    if not settings['sensors.encoder.enabled']:
        return None
    resolution = _non_negative(settings, 'sensors.encoder.resolution_rad')
    if resolution <= 0.0:
        raise InputError('sensors.encoder.resolution_rad must be positive, got 0.0',
                         'parameter')
    timing = SensorTiming.from_rates('sensors.encoder', settings['sensors.encoder.rate_hz'],
                                     settings['sensors.encoder.latency_s'], period_s)
    return EncoderSpec(timing, resolution)


def sample_sd(noise_density: float, timing: SensorTiming, period_s: float) -> float:
    """Standard deviation of one sample of white noise of this density at this rate."""
    return noise_density * math.sqrt(1.0 / (timing.every_periods * period_s))


class SensorSuite:
    """The enabled sensors of a run: samples, noise, latency queue and encoded messages.

    :meth:`after_periods` is called with the periods just completed (their numbers, stamps
    and the measured quantities at their ends) and returns the messages due: (topic key,
    index of the period whose end publishes it, encoded bytes), in publishing order.
    """

    def __init__(self, imu: Optional[ImuSpec], encoder: Optional[EncoderSpec],
                 period_s: float, seed: int):
        self.imu = imu
        self.encoder = encoder
        self.period_s = float(period_s)
        self.seed = int(seed)
        self._gyro = NoiseStream(seed, GYRO_STREAM)
        self._accel = NoiseStream(seed, ACCEL_STREAM)
        self._pending: Deque[Tuple[int, str, bytes]] = collections.deque()
        self._last_counts: Optional[int] = None
        self.samples = {'imu': 0, 'yaw_encoder': 0}
        #: A fault scenario acting on the outputs (:class:`~shimmy_ros.core.run.scenario.
        #: ScenarioRun`), or None; only :meth:`after_period` applies it.
        self.faults = None
        if imu is not None:
            self._imu_layout = fl.imu_layout(imu.frame_id)
            self.gyro_sd = sample_sd(imu.gyro_noise_density, imu.timing, period_s)
            self.accel_sd = sample_sd(imu.accel_noise_density, imu.timing, period_s)
            self._imu_constant = self._imu_numbers()
            self._imu_one = fl.FieldsEncoder(
                self._imu_layout, self._imu_constant_columns(),
                [('angular_velocity', 2), ('linear_acceleration', 1)])
        if encoder is not None:
            self._encoder_layout = fl.joint_state_layout(msgs.GEAR_FRAME, (ENCODER_JOINT,))
            self._encoder_one = fl.FieldsEncoder(self._encoder_layout, {},
                                                 [('position', 0), ('velocity', 0)])

    @classmethod
    def from_settings(cls, settings: Dict[str, Any], period_s: float) -> 'SensorSuite':
        """The sensors named by run settings (``sensors.*``); check ``enabled`` after."""
        seed = settings['sensors.seed']
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 63:
            raise InputError(f'sensors.seed must be a non-negative integer, got '
                             f'{brief(seed)}', 'parameter')
        return cls(imu_spec(settings, period_s), encoder_spec(settings, period_s), period_s,
                   seed)

    @property
    def enabled(self) -> bool:
        """True when at least one sensor is on."""
        return self.imu is not None or self.encoder is not None

    def keys(self) -> Tuple[str, ...]:
        """Topic keys of the enabled sensors."""
        return tuple(key for key, spec in (('imu', self.imu), ('yaw_encoder', self.encoder))
                     if spec is not None)

    def _imu_numbers(self) -> np.ndarray:
        """The constant numbers of every IMU message (orientation, covariances)."""
        numbers = np.zeros(fl.IMU_NUMBERS)
        numbers[3] = 1.0                           # orientation: identity (not measured)
        numbers[4] = -1.0                          # orientation_covariance[0] = -1
        gyro_var, accel_var = self.gyro_sd ** 2, self.accel_sd ** 2
        numbers[16:25] = np.diag([UNMEASURED_VARIANCE, UNMEASURED_VARIANCE, gyro_var]).ravel()
        numbers[28:37] = np.diag([UNMEASURED_VARIANCE, accel_var, UNMEASURED_VARIANCE]).ravel()
        return numbers

    def _imu_constant_columns(self) -> Dict[str, np.ndarray]:
        c = self._imu_constant
        return {'orientation': c[None, 0:4], 'orientation_covariance': c[None, 4:13],
                'angular_velocity_covariance': c[None, 16:25],
                'linear_acceleration_covariance': c[None, 28:37]}

    def covariances(self) -> Dict[str, float]:
        """Variances of the measured channels (as the IMU messages carry them)."""
        if self.imu is None:
            return {}
        return {'gyro_variance': self.gyro_sd ** 2, 'accel_variance': self.accel_sd ** 2}

    # sampling --------------------------------------------------------------------------------

    def after_periods(self, periods: np.ndarray, stamps_ns: np.ndarray, psi: np.ndarray,
                      psi_dot: np.ndarray, axle_acceleration: np.ndarray
                      ) -> List[Tuple[str, int, bytes]]:
        """Sample what is due in these completed periods; the messages due, in order.

        ``periods``: the numbers of the completed periods (simulated time / period),
        increasing; ``stamps_ns``: their stamps; the other arrays: the quantities at their
        ends. Returns (key, i, data): data goes out at the end of periods[i].
        """
        periods = np.asarray(periods, dtype=np.int64)
        if periods.shape[0] == 0:
            return []
        new: List[Tuple[int, str, bytes]] = []
        if self.imu is not None:
            new.extend(self._imu(periods, stamps_ns, psi_dot, axle_acceleration))
        if self.encoder is not None:
            new.extend(self._encoder(periods, stamps_ns, psi))
        return [(key, int(np.searchsorted(periods, due)), data)
                for due, key, data in self._emit(new, int(periods[-1]))]

    def after_period(self, period: int, stamp_ns: int, psi: float, psi_dot: float,
                     axle_acceleration: float) -> List[Tuple[str, bytes]]:
        """:meth:`after_periods` for one period, without arrays (the same bytes, faster).

        Returns (key, data) of the messages that go out at the end of this period.
        """
        new: List[Tuple[int, str, bytes]] = []
        imu = self.imu
        if imu is not None and period % imu.timing.every_periods == 0:
            index = period // imu.timing.every_periods
            gyro = (psi_dot + imu.gyro_bias_rad_s) + self.gyro_sd * self._gyro.normal(index)
            lateral = (axle_acceleration + imu.accel_bias_m_s2) \
                + self.accel_sd * self._accel.normal(index)
            faults = self.faults
            if faults is None or not faults.dropped('imu'):
                if faults is not None:
                    gyro = faults.sensor_value('gyro', gyro, period)
                    lateral = faults.sensor_value('accel', lateral, period)
                self.samples['imu'] += 1
                new.append((period + imu.timing.latency_periods, 'imu',
                            self._imu_one.encode(stamp_ns, gyro, lateral)))
        encoder = self.encoder
        if encoder is not None and period % encoder.timing.every_periods == 0:
            res = encoder.resolution_rad
            faults = self.faults
            if faults is not None:
                psi = faults.sensor_value('encoder', psi, period)
                res = faults.resolution(res)
            counts = float(round(psi / res))
            previous = counts if self._last_counts is None else self._last_counts
            self._last_counts = counts
            interval = encoder.timing.every_periods * self.period_s
            last_res = res
            if faults is not None:        # (a scenario may have changed the resolution)
                last_res, self._last_res = getattr(self, '_last_res', res), res
            if last_res == res:
                rate = (counts - previous) * res / interval
            else:
                rate = (counts * res - previous * last_res) / interval
            if faults is None or not faults.dropped('yaw_encoder'):
                self.samples['yaw_encoder'] += 1
                new.append((period + encoder.timing.latency_periods, 'yaw_encoder',
                            self._encoder_one.encode(stamp_ns, counts * res, rate)))
        if not new and not self._pending:
            return []
        return [(key, data) for _, key, data in self._emit(new, period)]

    def _emit(self, new: List[Tuple[int, str, bytes]], last: int
              ) -> List[Tuple[int, str, bytes]]:
        """Queue new messages by the period they go out in; take those due by ``last``."""
        pending = self._pending
        if new:
            if pending:
                merged = sorted(list(pending) + new, key=lambda item: item[0])
                pending.clear()
                pending.extend(merged)
            else:
                pending.extend(sorted(new, key=lambda item: item[0]))
        out = []
        while pending and pending[0][0] <= last:
            out.append(pending.popleft())
        return out

    def _due(self, periods: np.ndarray, timing: SensorTiming) -> np.ndarray:
        return np.flatnonzero(periods % timing.every_periods == 0)

    def _imu(self, periods, stamps_ns, psi_dot, accel) -> List[Tuple[int, str, bytes]]:
        spec = self.imu
        rows = self._due(periods, spec.timing)
        if rows.size == 0:
            return []
        index = periods[rows] // spec.timing.every_periods
        gyro = (np.asarray(psi_dot, dtype=float)[rows] + spec.gyro_bias_rad_s) \
            + self.gyro_sd * self._gyro.normals(index)
        lateral = (np.asarray(accel, dtype=float)[rows] + spec.accel_bias_m_s2) \
            + self.accel_sd * self._accel.normals(index)
        k = rows.size
        angular = np.zeros((k, 3))
        angular[:, 2] = gyro
        linear = np.zeros((k, 3))
        linear[:, 1] = lateral
        layout = self._imu_layout
        constant = {name: np.broadcast_to(value, (k, value.shape[1]))
                    for name, value in self._imu_constant_columns().items()}
        encoded = layout.encode_many(stamp_ns=np.asarray(stamps_ns, dtype=np.int64)[rows],
                                     angular_velocity=angular, linear_acceleration=linear,
                                     **constant)
        self.samples['imu'] += k
        return [(int(p) + spec.timing.latency_periods, 'imu', data)
                for p, data in zip(periods[rows], layout.messages(encoded))]

    def _encoder(self, periods, stamps_ns, psi) -> List[Tuple[int, str, bytes]]:
        spec = self.encoder
        rows = self._due(periods, spec.timing)
        if rows.size == 0:
            return []
        res = spec.resolution_rad
        counts = np.rint(np.asarray(psi, dtype=float)[rows] / res)
        previous = np.empty_like(counts)
        previous[0] = counts[0] if self._last_counts is None else self._last_counts
        previous[1:] = counts[:-1]
        self._last_counts = float(counts[-1])
        interval = spec.timing.every_periods * self.period_s
        position = (counts * res)[:, None]
        velocity = ((counts - previous) * res / interval)[:, None]
        layout = self._encoder_layout
        encoded = layout.encode_many(stamp_ns=np.asarray(stamps_ns, dtype=np.int64)[rows],
                                     position=position, velocity=velocity)
        self.samples['yaw_encoder'] += rows.size
        return [(int(p) + spec.timing.latency_periods, 'yaw_encoder', data)
                for p, data in zip(periods[rows], layout.messages(encoded))]

    # replay ----------------------------------------------------------------------------------

    def snapshot(self) -> Dict[str, Any]:
        """What a replay needs to continue from here (JSON-ready; messages as hex)."""
        return {'last_counts': self._last_counts,
                'pending': [[due, key, data.hex()] for due, key, data in self._pending]}

    def restore(self, snapshot: Dict[str, Any]) -> None:
        """Continue from a :meth:`snapshot` (checked: a bad one raises InputError)."""
        counts = snapshot.get('last_counts')
        if counts is not None and (isinstance(counts, bool) or
                                   not isinstance(counts, (int, float)) or
                                   not math.isfinite(counts) or abs(counts) > 2.0 ** 52):
            raise InputError(f'sensor snapshot last_counts must be a count, got '
                             f'{brief(counts)}', 'snapshot')
        pending = snapshot.get('pending')
        if not isinstance(pending, list) or len(pending) > 100_000:
            raise InputError(f'sensor snapshot pending must be a list, got {brief(pending)}',
                             'snapshot')
        items = []
        sizes = {'imu': getattr(self, '_imu_layout', None),
                 'yaw_encoder': getattr(self, '_encoder_layout', None)}
        for item in pending:
            ok = (isinstance(item, list) and len(item) == 3 and isinstance(item[0], int)
                  and not isinstance(item[0], bool) and item[1] in sizes
                  and sizes[item[1]] is not None and isinstance(item[2], str))
            data = None
            if ok:
                try:
                    data = bytes.fromhex(item[2])
                except ValueError:
                    ok = False
            if not ok or len(data) != sizes[item[1]].size:
                raise InputError(f'sensor snapshot: a pending message is {brief(item)}',
                                 'snapshot')
            items.append((item[0], item[1], data))
        self._last_counts = None if counts is None else float(counts)
        self._pending = collections.deque(sorted(items, key=lambda it: it[0]))
