"""Exact CDR of the fixed-layout messages of a gear run, vectorised and single-message.

The message types of a run's periods always encode to the same number of bytes, with every
byte except the numbers constant: ``sensor_msgs/JointState`` with given joints (the six of
:data:`~shimmy_ros.core.formats.messages.JOINT_NAMES`, or the encoder's one) and a given
frame (no efforts), ``geometry_msgs/WrenchStamped`` and ``sensor_msgs/Imu`` with a given
frame, and ``rosgraph_msgs/Clock``. A
:class:`Layout` holds such a type's template (the encoding of a message with zero numbers,
made by the scalar codec of :mod:`~shimmy_ros.core.formats.cdr`), the byte offset of every
number in it, and a numpy structured dtype over one message. With it:

* :meth:`Layout.encode_many` encodes a whole segment at once: an ``(N, size)`` uint8 array,
  one row per message (``.tobytes()`` is one contiguous buffer, message k at ``k * size``);
* :class:`JointStateEncoder`, :class:`WrenchEncoder` and :class:`ClockEncoder` encode one
  message into a reusable buffer (the constant bytes written once; ``struct.pack_into``
  writes only the numbers), for a loop that publishes every period;
* :meth:`Layout.decode_rows` / :meth:`Layout.decode_many` decode many messages at once, and
  say which of them really have the layout (the others go to the scalar codec).

Every layout is checked against the scalar codec when it is built (a probe message with
distinct numbers must encode to the same bytes both ways), so a changed installed message
definition is refused instead of encoded wrongly. The tests compare 10^4 random messages of
each type byte for byte.
"""

import functools
import struct
from typing import Dict, Sequence, Tuple

import numpy as np

from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import (
    CdrError, DefinitionError, ENCAPSULATION_CDR_LE, MessageLibrary)

NS_PER_S = 1_000_000_000
_INT32 = (-(2 ** 31), 2 ** 31 - 1)
#: Stamps a builtin_interfaces/Time can carry (int32 seconds), ns.
MIN_STAMP_NS = _INT32[0] * NS_PER_S
MAX_STAMP_NS = _INT32[1] * NS_PER_S + NS_PER_S - 1

_HEADER = len(ENCAPSULATION_CDR_LE)


def _align(pos: int, size: int) -> int:
    return pos + (-pos) % size


def _string(pos: int, text: str) -> int:
    """Position after a CDR string written at ``pos`` (relative to the CDR body)."""
    return _align(pos, 4) + 4 + len(text.encode('utf-8')) + 1


class Layout:
    """The fixed byte layout of one message type (see the module docstring).

    ``fields`` maps a field name to (byte offset in the message including the 4-byte
    encapsulation header, numpy format, shape); every other byte equals ``template``.
    """

    def __init__(self, type_name: str, template: bytes,
                 fields: Dict[str, Tuple[int, str, Tuple[int, ...]]]):
        self.type_name = type_name
        self.template = bytes(template)
        self.size = len(self.template)
        self.fields = dict(fields)
        names = list(fields)
        self.dtype = np.dtype({'names': names,
                               'formats': [(fmt, shape) if shape else fmt
                                           for _, fmt, shape in fields.values()],
                               'offsets': [off for off, _, _ in fields.values()],
                               'itemsize': self.size})
        self._template_row = np.frombuffer(self.template, dtype=np.uint8)
        constant = np.ones(self.size, dtype=bool)
        for off, fmt, shape in fields.values():
            constant[off:off + np.dtype(fmt).itemsize * int(np.prod(shape or (1,)))] = False
        self.constant = constant
        self._constant_index = np.flatnonzero(constant)

    # encoding ------------------------------------------------------------------------------

    def empty(self, n: int) -> np.ndarray:
        """n messages of template bytes, as a structured array whose fields can be set."""
        rows = np.empty((int(n), self.size), dtype=np.uint8)
        rows[:] = self._template_row
        return rows.reshape(-1).view(self.dtype)

    def encode_many(self, **columns) -> np.ndarray:
        """Encode N messages at once: an (N, size) uint8 array, one message per row.

        Each keyword is a field (``stamp_ns`` for the header stamp as integer nanoseconds,
        or ``sec`` and ``nanosec``), with N values (or N rows of the field's shape).
        """
        n = None
        for value in columns.values():
            n = len(value)
            break
        if n is None:
            raise CdrError(f'{self.type_name}: nothing to encode')
        out = self.empty(n)
        if 'stamp_ns' in columns:
            sec, nanosec = split_stamps(columns.pop('stamp_ns'))
            columns['sec'], columns['nanosec'] = sec, nanosec
        for name, value in columns.items():
            if name not in self.fields:
                raise CdrError(f'{self.type_name} has no fixed-layout field {name!r}')
            if len(value) != n:
                raise CdrError(f'{self.type_name}.{name}: {len(value)} values for {n} messages')
            out[name] = value
        return out.view(np.uint8).reshape(n, self.size)

    @staticmethod
    def messages(rows: np.ndarray) -> list:
        """One bytes object per row of :meth:`encode_many`."""
        data = rows.tobytes()
        size = rows.shape[1]
        return [data[i:i + size] for i in range(0, len(data), size)]

    # decoding ------------------------------------------------------------------------------

    def matches(self, rows: np.ndarray) -> np.ndarray:
        """Per row of an (N, size) uint8 array: True when all its constant bytes match."""
        if rows.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        return np.all(rows[:, self._constant_index] == self._template_row[self._constant_index],
                      axis=1)

    def decode_rows(self, rows: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """(structured array, ok) of an (N, size) uint8 array of candidate messages.

        ``ok[k]`` is False where row k is not a message of this layout (another frame, other
        joint names, other padding): decode those with the scalar codec.
        """
        rows = np.ascontiguousarray(rows, dtype=np.uint8)
        if rows.ndim != 2 or rows.shape[1] != self.size:
            raise CdrError(f'{self.type_name}: rows must be (N, {self.size}) bytes, got '
                           f'shape {rows.shape}')
        return rows.reshape(-1).view(self.dtype), self.matches(rows)

    def decode_many(self, messages: Sequence[bytes]) -> Tuple[np.ndarray, np.ndarray]:
        """(structured array, ok) of a sequence of encoded messages (any lengths).

        Messages of another length are not of this layout: their rows are zeros, not ok.
        """
        n = len(messages)
        rows = np.zeros((n, self.size), dtype=np.uint8)
        right = np.fromiter((len(m) == self.size for m in messages), dtype=bool, count=n)
        if right.all():
            rows = np.frombuffer(b''.join(messages), dtype=np.uint8).reshape(n, self.size)
        elif right.any():
            index = np.flatnonzero(right)
            rows[index] = np.frombuffer(b''.join(messages[i] for i in index),
                                        dtype=np.uint8).reshape(-1, self.size)
        structured, ok = self.decode_rows(rows)
        return structured, ok & right

    def check(self, codec, message: dict, **columns) -> None:
        """Raise DefinitionError unless the scalar codec encodes ``message`` as this layout."""
        expected = codec.encode(message)
        got = self.encode_many(**{k: [v] for k, v in columns.items()}).tobytes()
        if expected != got:
            raise DefinitionError(f'{self.type_name}: the installed definition does not have '
                                  f'the fixed layout this package encodes ({len(expected)} '
                                  f'bytes from the codec, {len(got)} from the layout)')


def split_stamps(stamp_ns) -> Tuple[np.ndarray, np.ndarray]:
    """(sec, nanosec) of integer-nanosecond stamps, as :func:`messages.stamp` splits them.

    Raises CdrError for a stamp whose seconds do not fit builtin_interfaces/Time's int32.
    """
    ns = np.asarray(stamp_ns)
    if ns.dtype.kind not in 'iu':
        raise CdrError(f'stamps must be integer nanoseconds, got dtype {ns.dtype}')
    ns = ns.astype(np.int64, copy=False)
    if ns.size and (ns.min() < MIN_STAMP_NS or ns.max() > MAX_STAMP_NS):
        bad = int(ns.min() if ns.min() < MIN_STAMP_NS else ns.max())
        raise CdrError(f'stamp {bad} ns does not fit builtin_interfaces/Time (int32 seconds)')
    sec, nanosec = np.divmod(ns, NS_PER_S)
    return sec.astype(np.int32), nanosec.astype(np.uint32)


# the three layouts ------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def _library() -> MessageLibrary:
    return MessageLibrary()


@functools.lru_cache(maxsize=16)
def joint_state_layout(frame_id: str = msgs.GEAR_FRAME,
                       names: Tuple[str, ...] = msgs.JOINT_NAMES) -> Layout:
    """sensor_msgs/JointState: stamp, ``frame_id``, ``names``, positions, velocities."""
    names = tuple(names)
    n = len(names)
    pos = 8                                  # header.stamp: int32 sec, uint32 nanosec
    pos = _string(pos, frame_id)
    pos = _align(pos, 4) + 4                 # name: sequence length
    for name in names:
        pos = _string(pos, name)
    pos = _align(pos, 4) + 4                 # position: sequence length, then float64s
    position = _align(pos, 8) if n else pos
    pos = position + 8 * n
    pos = _align(pos, 4) + 4                 # velocity
    velocity = _align(pos, 8) if n else pos
    pos = velocity + 8 * n
    pos = _align(pos, 4) + 4                 # effort: empty
    fields = {'sec': (_HEADER, '<i4', ()), 'nanosec': (_HEADER + 4, '<u4', ()),
              'position': (_HEADER + position, '<f8', (n,)),
              'velocity': (_HEADER + velocity, '<f8', (n,))}
    codec = _library().codec(msgs.JOINT_STATE)

    def message(sec, nanosec, position, velocity):
        return {'header': {'stamp': {'sec': sec, 'nanosec': nanosec}, 'frame_id': frame_id},
                'name': list(names), 'position': list(position), 'velocity': list(velocity),
                'effort': []}
    template = codec.encode(message(0, 0, [0.0] * n, [0.0] * n))
    if len(template) != _HEADER + pos:
        raise DefinitionError(f'{msgs.JOINT_STATE}: expected {_HEADER + pos} bytes, the codec '
                              f'gives {len(template)}')
    layout = Layout(msgs.JOINT_STATE, template, fields)
    probe_p = [1.5 + k for k in range(n)]
    probe_v = [-2.25 - k for k in range(n)]
    layout.check(codec, message(-7, 123456789, probe_p, probe_v), sec=-7, nanosec=123456789,
                 position=probe_p, velocity=probe_v)
    return layout


@functools.lru_cache(maxsize=16)
def wrench_layout(frame_id: str = msgs.CONTACT_FRAME) -> Layout:
    """geometry_msgs/WrenchStamped: stamp, ``frame_id``, force and torque (x, y, z)."""
    pos = _string(8, frame_id)
    force = _align(pos, 8)
    torque = force + 24
    fields = {'sec': (_HEADER, '<i4', ()), 'nanosec': (_HEADER + 4, '<u4', ()),
              'force': (_HEADER + force, '<f8', (3,)),
              'torque': (_HEADER + torque, '<f8', (3,))}
    codec = _library().codec(msgs.WRENCH_STAMPED)

    def message(sec, nanosec, f, t):
        return {'header': {'stamp': {'sec': sec, 'nanosec': nanosec}, 'frame_id': frame_id},
                'wrench': {'force': dict(zip('xyz', f)), 'torque': dict(zip('xyz', t))}}
    template = codec.encode(message(0, 0, [0.0] * 3, [0.0] * 3))
    if len(template) != _HEADER + torque + 24:
        raise DefinitionError(f'{msgs.WRENCH_STAMPED}: expected {_HEADER + torque + 24} '
                              f'bytes, the codec gives {len(template)}')
    layout = Layout(msgs.WRENCH_STAMPED, template, fields)
    layout.check(codec, message(5, 6, [1.0, 2.0, 3.0], [4.0, 5.0, 6.0]), sec=5, nanosec=6,
                 force=[1.0, 2.0, 3.0], torque=[4.0, 5.0, 6.0])
    return layout


#: The numbers of sensor_msgs/Imu after its header, in order: (field, count).
IMU_FIELDS = (('orientation', 4), ('orientation_covariance', 9), ('angular_velocity', 3),
              ('angular_velocity_covariance', 9), ('linear_acceleration', 3),
              ('linear_acceleration_covariance', 9))
#: float64 numbers of an Imu message.
IMU_NUMBERS = sum(count for _, count in IMU_FIELDS)


def _imu_message(frame_id: str, sec: int, nanosec: int, numbers: Sequence[float]) -> dict:
    """A decoded-form Imu from its numbers in IMU_FIELDS order."""
    values = {}
    k = 0
    for name, count in IMU_FIELDS:
        values[name] = list(numbers[k:k + count])
        k += count
    return {'header': {'stamp': {'sec': sec, 'nanosec': nanosec}, 'frame_id': frame_id},
            'orientation': dict(zip('xyzw', values['orientation'])),
            'orientation_covariance': values['orientation_covariance'],
            'angular_velocity': dict(zip('xyz', values['angular_velocity'])),
            'angular_velocity_covariance': values['angular_velocity_covariance'],
            'linear_acceleration': dict(zip('xyz', values['linear_acceleration'])),
            'linear_acceleration_covariance': values['linear_acceleration_covariance']}


@functools.lru_cache(maxsize=16)
def imu_layout(frame_id: str = msgs.IMU_FRAME) -> Layout:
    """sensor_msgs/Imu: stamp, ``frame_id``, then 37 float64 (see IMU_FIELDS)."""
    pos = _align(_string(8, frame_id), 8)
    fields = {'sec': (_HEADER, '<i4', ()), 'nanosec': (_HEADER + 4, '<u4', ())}
    for name, count in IMU_FIELDS:
        fields[name] = (_HEADER + pos, '<f8', (count,))
        pos += 8 * count
    codec = _library().codec(msgs.IMU)
    template = codec.encode(_imu_message(frame_id, 0, 0, [0.0] * IMU_NUMBERS))
    if len(template) != _HEADER + pos:
        raise DefinitionError(f'{msgs.IMU}: expected {_HEADER + pos} bytes, the codec gives '
                              f'{len(template)}')
    layout = Layout(msgs.IMU, template, fields)
    probe = [0.5 + k for k in range(IMU_NUMBERS)]
    columns = {}
    k = 0
    for name, count in IMU_FIELDS:
        columns[name] = probe[k:k + count]
        k += count
    layout.check(codec, _imu_message(frame_id, 11, 12, probe), sec=11, nanosec=12, **columns)
    return layout


@functools.lru_cache(maxsize=1)
def clock_layout() -> Layout:
    """rosgraph_msgs/Clock: one builtin_interfaces/Time."""
    codec = _library().codec(msgs.CLOCK)
    template = codec.encode(msgs.clock(0))
    layout = Layout(msgs.CLOCK, template, {'sec': (_HEADER, '<i4', ()),
                                           'nanosec': (_HEADER + 4, '<u4', ())})
    layout.check(codec, msgs.clock(-3 * NS_PER_S + 17), sec=-3, nanosec=17)
    return layout


# the values of a run's messages, vectorised (the same arithmetic as messages.joint_state) ---


def joint_columns(states: np.ndarray, rates: np.ndarray, speeds_m_s: np.ndarray,
                  distances_m: np.ndarray, wheel_radius_m: float, relaxation_length_m: float
                  ) -> Tuple[np.ndarray, np.ndarray]:
    """(position, velocity), each (N, 6), of N ``gear_states``: see messages.joint_state."""
    states = np.asarray(states, dtype=float)
    rates = np.asarray(rates, dtype=float)
    n = states.shape[0]
    position = np.empty((n, 6))
    velocity = np.empty((n, 6))
    S = msgs.State
    for j, (p, v) in enumerate(((S.PSI, S.PSI_DOT), (S.DELTA, S.DELTA_DOT),
                                (S.Z_T, S.Z_T_DOT), (S.Z_S, S.Z_S_DOT))):
        position[:, j] = states[:, p]
        velocity[:, j] = states[:, v]
    position[:, 4] = relaxation_length_m * states[:, S.ALPHA]
    velocity[:, 4] = relaxation_length_m * rates[:, S.ALPHA]
    position[:, 5] = np.asarray(distances_m, dtype=float) / wheel_radius_m
    velocity[:, 5] = np.asarray(speeds_m_s, dtype=float) / wheel_radius_m
    return position, velocity


def wrench_columns(outputs: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """(force, torque), each (N, 3), of N ``tire_wrench``: see messages.tire_wrench."""
    outputs = np.asarray(outputs, dtype=float)
    n = outputs.shape[0]
    force = np.zeros((n, 3))
    torque = np.zeros((n, 3))
    force[:, 1] = outputs[:, msgs.Output.LATERAL_FORCE]
    force[:, 2] = outputs[:, msgs.Output.VERTICAL_FORCE]
    torque[:, 2] = outputs[:, msgs.Output.STRUT_MOMENT]
    return force, torque


# single messages into a reusable buffer ---------------------------------------------------


class _SingleEncoder:
    """The constant bytes of a layout in a buffer; each call writes only the numbers."""

    def __init__(self, layout: Layout):
        self.layout = layout
        self.buffer = bytearray(layout.template)
        self._stamp = struct.Struct('<iI')

    def _write_stamp(self, time_ns: int) -> None:
        sec, nanosec = divmod(int(time_ns), NS_PER_S)
        try:
            self._stamp.pack_into(self.buffer, _HEADER, sec, nanosec)
        except struct.error:
            raise CdrError(f'stamp {time_ns} ns does not fit builtin_interfaces/Time '
                           f'(int32 seconds)') from None


class FieldsEncoder(_SingleEncoder):
    """One message of ``layout`` at a time, some fields constant and a few numbers variable.

    ``constant``: {field: one row of values}, written once (the other fields stay zero);
    ``variable``: the (field, element) of each number :meth:`encode` writes, in order. The
    bytes equal :meth:`Layout.encode_many`'s for the same values.
    """

    def __init__(self, layout: Layout, constant: Dict[str, np.ndarray],
                 variable: Sequence[Tuple[str, int]]):
        super().__init__(layout)
        columns = {name: np.zeros((1,) + shape) for name, (_, _, shape) in
                   layout.fields.items() if name not in ('sec', 'nanosec')}
        columns.update(constant)
        self.buffer = bytearray(layout.encode_many(stamp_ns=np.zeros(1, dtype=np.int64),
                                                   **columns).tobytes())
        self._offsets = [layout.fields[name][0] + 8 * element for name, element in variable]
        self._double = struct.Struct('<d')

    def encode(self, time_ns: int, *numbers: float) -> bytes:
        """The message with this stamp and these numbers, as a new bytes object."""
        self._write_stamp(time_ns)
        for offset, value in zip(self._offsets, numbers):
            self._double.pack_into(self.buffer, offset, value)
        return bytes(self.buffer)


class JointStateEncoder(_SingleEncoder):
    """One ``gear_states`` JointState at a time (see :func:`joint_state_layout`)."""

    def __init__(self, frame_id: str = msgs.GEAR_FRAME,
                 names: Tuple[str, ...] = msgs.JOINT_NAMES):
        layout = joint_state_layout(frame_id, tuple(names))
        super().__init__(layout)
        self._position = layout.fields['position'][0]
        self._velocity = layout.fields['velocity'][0]
        self._numbers = struct.Struct(f'<{len(names)}d')

    def encode_into(self, time_ns: int, position: Sequence[float],
                    velocity: Sequence[float]) -> bytearray:
        """Write the message into :attr:`buffer` and return it (valid until the next call)."""
        self._write_stamp(time_ns)
        self._numbers.pack_into(self.buffer, self._position, *position)
        self._numbers.pack_into(self.buffer, self._velocity, *velocity)
        return self.buffer

    def encode(self, time_ns: int, position: Sequence[float],
               velocity: Sequence[float]) -> bytes:
        """The message as a new bytes object."""
        return bytes(self.encode_into(time_ns, position, velocity))

    def sample(self, time_ns: int, sample, params) -> bytes:
        """The ``gear_states`` message of a session sample, as messages.joint_state builds it."""
        position, velocity = msgs.joint_values(
            sample.state, sample.rates, sample.speed_m_s, sample.distance_m,
            params.wheel_radius_m, params.relaxation_length_m)
        return self.encode(time_ns, position, velocity)


class WrenchEncoder(_SingleEncoder):
    """One ``tire_wrench`` WrenchStamped at a time (see :func:`wrench_layout`)."""

    def __init__(self, frame_id: str = msgs.CONTACT_FRAME):
        layout = wrench_layout(frame_id)
        super().__init__(layout)
        self._force = layout.fields['force'][0]
        self._numbers = struct.Struct('<6d')

    def encode_into(self, time_ns: int, force: Sequence[float],
                    torque: Sequence[float]) -> bytearray:
        """Write the message into :attr:`buffer` and return it (valid until the next call)."""
        self._write_stamp(time_ns)
        self._numbers.pack_into(self.buffer, self._force, *force, *torque)
        return self.buffer

    def encode(self, time_ns: int, force: Sequence[float], torque: Sequence[float]) -> bytes:
        """The message as a new bytes object."""
        return bytes(self.encode_into(time_ns, force, torque))

    def sample(self, time_ns: int, sample) -> bytes:
        """The ``tire_wrench`` message of a session sample, as messages.tire_wrench builds it."""
        out = sample.outputs
        return self.encode(time_ns,
                           (0.0, float(out[msgs.Output.LATERAL_FORCE]),
                            float(out[msgs.Output.VERTICAL_FORCE])),
                           (0.0, 0.0, float(out[msgs.Output.STRUT_MOMENT])))


class ClockEncoder(_SingleEncoder):
    """One rosgraph_msgs/Clock at a time."""

    def __init__(self):
        super().__init__(clock_layout())

    def encode(self, time_ns: int) -> bytes:
        """The message as a new bytes object."""
        self._write_stamp(time_ns)
        return bytes(self.buffer)


# decoding of a run's fixed-layout channels --------------------------------------------------


def stamps_ns(decoded: np.ndarray) -> np.ndarray:
    """Integer-nanosecond stamps of decoded messages (fields ``sec``, ``nanosec``)."""
    return decoded['sec'].astype(np.int64) * NS_PER_S + decoded['nanosec'].astype(np.int64)
