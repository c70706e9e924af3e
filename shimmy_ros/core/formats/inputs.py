"""The node's inputs from their CDR bytes: sizes checked before anything is decoded.

:func:`speed_from_cdr` reads a ``geometry_msgs/TwistStamped`` forward speed and
:func:`profile_from_cdr` a ``nav_msgs/Path`` runway profile and :func:`command_from_cdr`
an actuator command (``geometry_msgs/WrenchStamped``) straight from the received bytes.
Each first checks what the serialized length allows (a velocity message is a few dozen
bytes; a path's pose count, read from its length field, must be within the limit and match
the byte length) and only then decodes, so an oversized or malformed message costs
microseconds and no allocation. Fixed-layout messages (every pose with a frame id of the same
length, the usual case) are decoded with numpy views; anything else goes through the
general codec of :mod:`~shimmy_ros.core.formats.cdr`, with the same outcome. A rejected
input raises an InputError or ProfileError whose ``kind`` names the reason (counted by the
node and by a replay alike).
"""

import struct
from typing import Optional, Tuple

import numpy as np

from shimmy_ros.core.control.actuator import check_command
from shimmy_ros.core.errors import InputError, ProfileError
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import CdrError, MessageLibrary
from shimmy_ros.core.physics.runway import RunwayProfile

#: Largest velocity message accepted, bytes (a TwistStamped with a 1 KB frame id).
MAX_VELOCITY_BYTES = 1100
#: Smallest serialized PoseStamped (stamp, empty frame id, 7 doubles), bytes.
MIN_POSE_BYTES = 8 + 4 + 1 + 56
#: Largest serialized PoseStamped accepted (frame id up to 256 bytes), bytes.
MAX_POSE_BYTES = 8 + 4 + 257 + 7 + 56
_U32 = struct.Struct('<I')
_F64 = struct.Struct('<d')
_HEADER = 4
_library: Optional[MessageLibrary] = None


def _codec(type_name: str):
    global _library
    if _library is None:
        _library = MessageLibrary()
    return _library.codec(type_name)


def _string_at(data: bytes, pos: int, what: str, kind: str):
    """(end position, length field) of the CDR string at 4-aligned body offset ``pos``."""
    if _HEADER + pos + 4 > len(data):
        raise InputError(f'{what}: cut off at byte {_HEADER + pos} of {len(data)}', kind)
    (n,) = _U32.unpack_from(data, _HEADER + pos)
    end = pos + 4 + n
    if n == 0 or _HEADER + end > len(data):
        raise InputError(f'{what}: a string of {n} bytes runs past the end of the '
                         f'{len(data)}-byte message', kind)
    return end, n


def _text(data: bytes, pos: int, n: int, what: str, kind: str) -> str:
    """The n - 1 characters of the CDR string whose length field is at body offset pos."""
    try:
        return bytes(data[_HEADER + pos + 4:_HEADER + pos + 3 + n]).decode('utf-8')
    except UnicodeDecodeError:
        raise InputError(f'{what} is not UTF-8 text', kind) from None


def _check_encapsulation(data: bytes, what: str, kind: str) -> None:
    if len(data) < _HEADER + 12 or data[0] != 0 or data[1] != 1:
        raise InputError(f'{what}: not a little-endian CDR message ({len(data)} bytes, '
                         f'header {bytes(data[:4])!r})', kind)


def _trailing_ok(data: bytes, end: int) -> bool:
    """True when the message ends at body offset ``end`` (up to 3 padding bytes)."""
    return 0 <= len(data) - (_HEADER + end) <= 3


def _fields_after_header(data: bytes, *, what: str, sized: str, frame: str, kind: str,
                         max_bytes: int, type_label: str, field_bytes: int,
                         utf8_frame: bool = True) -> int:
    """Body offset of the fixed fields after the std_msgs/Header of a stamped message.

    Checks, before anything is decoded: the size against ``max_bytes`` (kind
    ``{kind}_oversized``), the CDR encapsulation, the header's frame_id string (UTF-8 when
    ``utf8_frame``), and that ``field_bytes`` of 8-aligned fields end the message (kind
    ``{kind}_malformed``). ``what``, ``sized`` and ``frame`` name the message in errors.
    """
    if len(data) > max_bytes:
        raise InputError(f'{sized} of {len(data)} bytes is larger than the '
                         f'{max_bytes}-byte limit', f'{kind}_oversized')
    malformed = f'{kind}_malformed'
    _check_encapsulation(data, what, malformed)
    end, n = _string_at(data, 8, frame, malformed)
    if utf8_frame:
        _text(data, 8, n, frame, malformed)
    pos = end + (-end) % 8
    if not _trailing_ok(data, pos + field_bytes):
        raise InputError(f'{what}: {len(data)} bytes are not a {type_label}', malformed)
    return pos


def speed_from_cdr(data: bytes, max_speed_m_s: float = msgs.MAX_INPUT_SPEED_M_S) -> float:
    """Forward speed (twist.linear.x, m/s) of a serialized TwistStamped, validated."""
    pos = _fields_after_header(data, what='velocity', sized='velocity message',
                               frame='velocity header.frame_id', kind='velocity',
                               max_bytes=MAX_VELOCITY_BYTES, type_label='TwistStamped',
                               field_bytes=48)
    (v,) = _F64.unpack_from(data, _HEADER + pos)
    return msgs.check_forward_speed(v, max_speed_m_s)


def check_path_size(length: int, head: bytes, max_points: int) -> Optional[ProfileError]:
    """The error of a serialized Path too large for ``max_points``, or None if it may fit.

    Judged from the length and the first bytes only (:func:`profile_from_cdr` decides the
    rest). Refused: more bytes than ``max_points`` poses can take, or a pose count (read from its
    length field in ``head``) above the limit.
    """
    limit = 4096 + max_points * MAX_POSE_BYTES
    if length > limit:
        return ProfileError(f'runway profile of {length} bytes is larger than {max_points} '
                            f'poses can be ({limit} bytes)', 'profile_oversized')
    try:
        _check_encapsulation(head, 'runway profile', 'profile_malformed')
        end, _ = _string_at(head, 8, 'runway profile header.frame_id', 'profile_malformed')
        pos = end + (-end) % 4
        (count,) = _U32.unpack_from(head, _HEADER + pos)
    except (InputError, struct.error):
        return None                     # too short to tell here: the decoder decides
    if count > max_points:
        return ProfileError(f'runway profile path has {count} poses, more than the limit of '
                            f'{max_points}', 'profile_oversized')
    return None


def profile_from_cdr(data: bytes, max_points: int) -> RunwayProfile:
    """A runway profile (x = distance, z = elevation) from a serialized nav_msgs/Path.

    The pose count (its length field) and the byte length are checked against
    ``max_points`` before any array is made; the profile's own validation (monotonic,
    finite) follows.
    """
    kind = 'profile_malformed'
    _check_encapsulation(data, 'runway profile', kind)
    end, n = _string_at(data, 8, 'runway profile header.frame_id', kind)
    frame_id = _text(data, 8, n, 'runway profile header.frame_id', kind)
    pos = end + (-end) % 4
    if _HEADER + pos + 4 > len(data):
        raise ProfileError('runway profile: cut off before its pose count', kind)
    (count,) = _U32.unpack_from(data, _HEADER + pos)
    if count == 0:
        raise ProfileError('runway profile path is empty', 'profile_empty')
    if count > max_points:
        raise ProfileError(f'runway profile path has {count} poses, more than the limit of '
                           f'{max_points}', 'profile_oversized')
    if not count * MIN_POSE_BYTES <= len(data) <= 4096 + count * MAX_POSE_BYTES:
        raise ProfileError(f'runway profile: {len(data)} bytes cannot hold {count} poses',
                           kind)
    columns = _fixed_poses(data, pos + 4, count)
    if columns is None:                 # an irregular layout: the general codec decides
        try:
            message = _codec(msgs.PATH).decode(data)
        except CdrError as exc:
            raise ProfileError(f'runway profile: {exc}', kind) from None
        return msgs.profile_from_path(message, max_points)
    return RunwayProfile(columns[0], columns[1],
                         {'kind': 'topic', 'points': count, 'frame_id': frame_id})


def _pose_at(data: bytes, p: int):
    """(body offset of position.x, frame-id length field) of the PoseStamped at body p."""
    end, n = _string_at(data, p + 8, 'runway profile pose header.frame_id', 'profile_malformed')
    q = end + (-end) % 8
    if _HEADER + q + 56 > len(data):
        raise ProfileError('runway profile: a pose runs past the end of the message',
                           'profile_malformed')
    return q, n


def _fixed_poses(data: bytes, first: int, count: int):
    """(distance, elevation) when poses 1.. share one layout (the usual case), else None.

    Pose 0 starts 4-aligned at body offset ``first``, every later pose 8-aligned; with equal
    frame-id lengths they are ``stride`` bytes apart and numpy reads them as strided views.
    """
    q0, n0 = _pose_at(data, first)
    _text(data, first + 8, n0, 'runway profile pose header.frame_id', 'profile_malformed')
    s = np.empty(count)
    z = np.empty(count)
    s[0] = _F64.unpack_from(data, _HEADER + q0)[0]
    z[0] = _F64.unpack_from(data, _HEADER + q0 + 16)[0]
    if count == 1:
        return (s, z) if _trailing_ok(data, q0 + 56) else None
    p1 = q0 + 56
    q1, n1 = _pose_at(data, p1)
    stride = q1 + 56 - p1
    if not _trailing_ok(data, p1 + (count - 1) * stride):
        return None
    buf = np.frombuffer(data, dtype=np.uint8)

    def column(offset, dtype, width=None):
        shape = (count - 1,) if width is None else (count - 1, width)
        strides = (stride,) if width is None else (stride, 1)
        return np.ndarray(shape, dtype=dtype, buffer=buf, offset=_HEADER + offset,
                          strides=strides)
    if np.any(column(p1 + 8, '<u4') != n1):
        return None
    if n1 > 1 and np.any(column(p1 + 12, np.uint8, n1 - 1) >= 0x80):
        return None                          # non-ASCII frame ids: the codec checks UTF-8
    s[1:] = column(q1, '<f8')
    z[1:] = column(q1 + 16, '<f8')
    return s, z


#: Largest actuator command accepted, bytes (a WrenchStamped with a 1 KB frame id).
MAX_COMMAND_BYTES = 1100
_STAMP = struct.Struct('<iI')


def command_from_cdr(data: bytes, max_command_nm: float) -> Tuple[int, float]:
    """(header.stamp in ns, torque.z in N m) of a serialized WrenchStamped, validated.

    Only torque.z (the moment about the strut axis) is used; the frame id is not checked
    (any frame whose z is the strut axis). Raises InputError with a ``kind``: malformed,
    oversized, non-finite or beyond ``max_command_nm``.
    """
    pos = _fields_after_header(data, what='actuator command', sized='actuator command',
                               frame='actuator command header.frame_id', kind='command',
                               max_bytes=MAX_COMMAND_BYTES, type_label='WrenchStamped',
                               field_bytes=48)
    sec, nanosec = _STAMP.unpack_from(data, _HEADER)
    (torque,) = _F64.unpack_from(data, _HEADER + pos + 40)
    return sec * 1_000_000_000 + nanosec, check_command(torque, max_command_nm)


#: Largest sensor message accepted by a controller, bytes (an Imu or a JointState of a few
#: joints with 1 KB of names).
MAX_SENSOR_BYTES = 4096


def yaw_rate_from_imu_cdr(data: bytes) -> Tuple[int, float]:
    """(header.stamp in ns, angular_velocity.z in rad/s) of a serialized sensor_msgs/Imu.

    Raises InputError with a ``kind``: malformed or oversized (a non-finite rate is the
    controller's to judge).
    """
    pos = _fields_after_header(data, what='IMU message', sized='IMU message',
                               frame='IMU header.frame_id', kind='measurement',
                               max_bytes=MAX_SENSOR_BYTES, type_label='sensor_msgs/Imu',
                               field_bytes=37 * 8, utf8_frame=False)
    sec, nanosec = _STAMP.unpack_from(data, _HEADER)
    (rate,) = _F64.unpack_from(data, _HEADER + pos + (4 + 9 + 2) * 8)
    return sec * 1_000_000_000 + nanosec, rate


def joint_velocity_from_cdr(data: bytes, joint: str) -> Tuple[int, float]:
    """(header.stamp in ns, velocity of ``joint``) of a serialized sensor_msgs/JointState.

    Decoded with the general codec (a JointState's layout depends on its names). Raises
    InputError with a ``kind`` when it is malformed, oversized or has no such velocity.
    """
    if len(data) > MAX_SENSOR_BYTES:
        raise InputError(f'JointState of {len(data)} bytes is larger than the '
                         f'{MAX_SENSOR_BYTES}-byte limit', 'measurement_oversized')
    try:
        message = _codec(msgs.JOINT_STATE).decode(data)
    except CdrError as exc:
        raise InputError(f'JointState: {exc}', 'measurement_malformed') from None
    names = message['name']
    if joint not in names:
        raise InputError(f'JointState has no joint {joint!r} (joints: '
                         f'{", ".join(names)[:100]})', 'measurement_no_joint')
    i = names.index(joint)
    if i >= len(message['velocity']):
        raise InputError(f'JointState has no velocity for {joint!r}', 'measurement_no_joint')
    return msgs.stamp_to_ns(message['header']['stamp']), float(message['velocity'][i])
