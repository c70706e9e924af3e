"""The topics of a gear run, their QoS, and conversions between core values and messages.

Messages are plain dicts with the fields of the ROS 2 types (encoded exactly by
:mod:`shimmy_ros.core.formats.cdr`), so live runs (the node publishes the encoded bytes) and
offline runs (written straight to MCAP) carry the same data without rclpy here.

Conventions (REP-103): the contact frame ``nose_gear_contact`` has x forward, y left, z up.
``tire_wrench`` carries force.y = F_R (lateral tire force, eq 10, on the tire, positive to
the left for a positive slip angle), force.z = F_v (eq 11, the dynamic vertical load about
the static one, positive when the ground pushes up), torque.z = the moment of the tire
forces about the strut axis (F_v A tau - F_R (R tau + e), positive counter-clockwise seen
from above, the sense of psi).

The rig's interface (issue 10; off unless enabled by parameter): ``actuator/command`` takes a
moment about the strut axis in torque.z of a WrenchStamped (frame ``nose_gear_strut``: z
along the strut axis, up; positive in the sense of psi); ``actuator/applied`` says what the
actuator applied; ``sensors/imu`` and ``sensors/yaw_encoder`` are what a rig measures (see
:mod:`~shimmy_ros.core.control.sensors`).
"""

import dataclasses
import json
import math
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from shimmy_ros.core.errors import brief, InputError, ProfileError
from shimmy_ros.core.physics.model import Output, State
from shimmy_ros.core.physics.runway import MAX_PROFILE_POINTS, RunwayProfile

JOINT_STATE = 'sensor_msgs/msg/JointState'
WRENCH_STAMPED = 'geometry_msgs/msg/WrenchStamped'
TWIST_STAMPED = 'geometry_msgs/msg/TwistStamped'
PATH = 'nav_msgs/msg/Path'
CLOCK = 'rosgraph_msgs/msg/Clock'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
STRING = 'std_msgs/msg/String'
IMU = 'sensor_msgs/msg/Imu'
TF_MESSAGE = 'tf2_msgs/msg/TFMessage'
MARKER_ARRAY = 'visualization_msgs/msg/MarkerArray'

#: Joint names of ``gear_states``: the five generalised coordinates, then the wheel spin.
JOINT_NAMES = ('psi', 'delta', 'z_t', 'z_s', 'lambda', 'wheel')
CONTACT_FRAME = 'nose_gear_contact'
GEAR_FRAME = 'nose_gear'
RUNWAY_FRAME = 'runway'
#: The frame of actuator commands and of the applied moment: on the strut axis, z along it.
STRUT_FRAME = 'nose_gear_strut'
#: Default frame of the rig's IMU (on the axle; x forward, y left, z along the strut).
IMU_FRAME = 'nose_gear_imu'


@dataclasses.dataclass(frozen=True)
class Qos:
    """A QoS profile in plain terms, for the ROS layer and for recorded channel metadata."""

    reliability: str      # 'reliable' | 'best_effort'
    durability: str       # 'volatile' | 'transient_local'
    depth: int

    def to_yaml(self) -> str:
        """The ``offered_qos_profiles`` YAML that rosbag2 (Jazzy) writes for one publisher."""
        infinite = '\n    sec: 9223372036\n    nsec: 854775807'
        return ('- history: keep_last\n'
                f'  depth: {self.depth}\n'
                f'  reliability: {self.reliability}\n'
                f'  durability: {self.durability}\n'
                f'  deadline:{infinite}\n'
                f'  lifespan:{infinite}\n'
                '  liveliness: automatic\n'
                f'  liveliness_lease_duration:{infinite}\n'
                '  avoid_ros_namespace_conventions: false')


SENSOR_DATA = Qos('best_effort', 'volatile', 5)
STREAM = Qos('reliable', 'volatile', 10)
LATCHED = Qos('reliable', 'transient_local', 1)
CLOCK_QOS = Qos('best_effort', 'volatile', 1)


@dataclasses.dataclass(frozen=True)
class Topic:
    """A topic of a gear run: relative name (resolved in the node's namespace), type, QoS."""

    name: str
    type_name: str
    qos: Qos
    direction: str        # 'in' | 'out'
    description: str


TOPICS = {
    'velocity': Topic('velocity', TWIST_STAMPED, SENSOR_DATA, 'in',
                      'aircraft forward speed in twist.linear.x, m/s'),
    'runway_profile': Topic('runway_profile', PATH, LATCHED, 'in',
                            'runway: pose.position.x = distance (m), .z = elevation (m)'),
    'gear_states': Topic('gear_states', JOINT_STATE, STREAM, 'out',
                         'psi, delta (rad), z_t, z_s, lambda (m), wheel (rad): positions, rates'),
    'tire_wrench': Topic('tire_wrench', WRENCH_STAMPED, STREAM, 'out',
                         'force.y = F_R, force.z = F_v (N), torque.z = strut-axis moment (N m)'),
    'clock': Topic('/clock', CLOCK, Qos('reliable', 'volatile', 10), 'out',
                   'simulated time, when the node is the time source'),
    'diagnostics': Topic('/diagnostics', DIAGNOSTIC_ARRAY, STREAM, 'out',
                         'about 1 Hz: timing, inputs, rejections, stability verdict'),
    'events': Topic('~/events', STRING, Qos('reliable', 'volatile', 100), 'out',
                    'JSON: resets, disturbances, parameter changes (what a replay needs)'),
    'actuator_command': Topic('actuator/command', WRENCH_STAMPED, STREAM, 'in',
                              'torque.z = moment about the strut axis to apply, N m; '
                              'header.stamp = the sample it answers (actuator.enabled)'),
    'actuator_applied': Topic('actuator/applied', WRENCH_STAMPED, STREAM, 'out',
                              'torque.z = moment the actuator applied over the last step, N m '
                              '(actuator.enabled)'),
    'imu': Topic('sensors/imu', IMU, STREAM, 'out',
                 'yaw-rate gyro (angular_velocity.z, rad/s) and lateral acceleration at the '
                 'axle (linear_acceleration.y, m/s^2) with noise (sensors.imu.enabled)'),
    'yaw_encoder': Topic('sensors/yaw_encoder', JOINT_STATE, STREAM, 'out',
                         'psi quantised to the encoder resolution (rad) and its rate by '
                         'difference (sensors.encoder.enabled)'),
    'robot_description': Topic('robot_description', STRING, LATCHED, 'out',
                               "the gear's URDF, from the gear file (tf.enabled)"),
    'tf_static': Topic('/tf_static', TF_MESSAGE, LATCHED, 'out',
                       "the URDF's fixed joints, stamped with the first state (tf.enabled)"),
    'tf': Topic('/tf', TF_MESSAGE, Qos('reliable', 'volatile', 100), 'out',
                "the URDF's moving joints at gear_states' positions and stamps, and runway -> "
                'base_link (tf.enabled, tf.rate_hz)'),
    'markers': Topic('~/markers', MARKER_ARRAY, Qos('reliable', 'volatile', 10), 'out',
                     'lateral tire force arrow, contact-patch trace, runway profile '
                     '(markers.enabled)'),
}

#: Topic keys of the visualisation outputs recorded with a run (tf.enabled).
TF_KEYS = ('robot_description', 'tf_static', 'tf')

#: Topic keys of the rig's outputs (issue 10), in a run's order.
HIL_OUTPUT_KEYS = ('actuator_applied', 'imu', 'yaw_encoder')


def stamp(time_ns: int) -> Dict[str, int]:
    """builtin_interfaces/Time from integer nanoseconds."""
    sec, nanosec = divmod(int(time_ns), 1_000_000_000)
    return {'sec': sec, 'nanosec': nanosec}


def stamp_to_ns(value: Dict[str, int]) -> int:
    """Integer nanoseconds from a decoded builtin_interfaces/Time."""
    return int(value['sec']) * 1_000_000_000 + int(value['nanosec'])


def joint_values(state: np.ndarray, rates: np.ndarray, speed_m_s: float, distance_m: float,
                 wheel_radius_m: float, relaxation_length_m: float
                 ) -> Tuple[List[float], List[float]]:
    """(position, velocity) of ``gear_states`` in JOINT_NAMES order, SI.

    lambda = sigma alpha (eq 17) and its rate sigma alpha_dot; wheel angle s / R and rate v / R.
    """
    return ([float(state[State.PSI]), float(state[State.DELTA]),
             float(state[State.Z_T]), float(state[State.Z_S]),
             float(relaxation_length_m * state[State.ALPHA]),
             float(distance_m / wheel_radius_m)],
            [float(state[State.PSI_DOT]), float(state[State.DELTA_DOT]),
             float(state[State.Z_T_DOT]), float(state[State.Z_S_DOT]),
             float(relaxation_length_m * rates[State.ALPHA]),
             float(speed_m_s / wheel_radius_m)])


def joint_state(time_ns: int, state: np.ndarray, rates: np.ndarray, speed_m_s: float,
                distance_m: float, wheel_radius_m: float, relaxation_length_m: float) -> dict:
    """``gear_states``: generalised coordinates and rates, SI, plus the wheel spin.

    See :func:`joint_values`.
    """
    position, velocity = joint_values(state, rates, speed_m_s, distance_m, wheel_radius_m,
                                      relaxation_length_m)
    return {
        'header': {'stamp': stamp(time_ns), 'frame_id': GEAR_FRAME},
        'name': list(JOINT_NAMES),
        'position': position,
        'velocity': velocity,
        'effort': [],
    }


def tire_wrench(time_ns: int, outputs: np.ndarray) -> dict:
    """``tire_wrench``: the tire forces in the contact frame (see the module docstring)."""
    zero = 0.0
    return {
        'header': {'stamp': stamp(time_ns), 'frame_id': CONTACT_FRAME},
        'wrench': {
            'force': {'x': zero, 'y': float(outputs[Output.LATERAL_FORCE]),
                      'z': float(outputs[Output.VERTICAL_FORCE])},
            'torque': {'x': zero, 'y': zero, 'z': float(outputs[Output.STRUT_MOMENT])},
        },
    }


def sample_messages(time_ns: int, sample, params) -> List[Tuple[str, dict]]:
    """The messages of one published period: (topic key, message) pairs."""
    return [('gear_states', joint_state(time_ns, sample.state, sample.rates, sample.speed_m_s,
                                        sample.distance_m, params.wheel_radius_m,
                                        params.relaxation_length_m)),
            ('tire_wrench', tire_wrench(time_ns, sample.outputs))]


def event(kind: str, **fields) -> dict:
    """An ``events`` message: std_msgs/String with a JSON object {"event": kind, ...}."""
    return {'data': json.dumps(dict(event=kind, **fields), sort_keys=True)}


def clock(time_ns: int) -> dict:
    """rosgraph_msgs/Clock."""
    return {'clock': stamp(time_ns)}


def twist(time_ns: int, speed_m_s: float) -> dict:
    """A ``velocity`` message (for tools that drive the node)."""
    zero = {'x': 0.0, 'y': 0.0, 'z': 0.0}
    return {'header': {'stamp': stamp(time_ns), 'frame_id': 'base_link'},
            'twist': {'linear': {'x': float(speed_m_s), 'y': 0.0, 'z': 0.0}, 'angular': zero}}


#: Largest forward speed accepted from the ``velocity`` topic, m/s (about 1.6 x the take-off
#: speed of the fastest jets): anything above is a unit or sign error, not an aircraft.
MAX_INPUT_SPEED_M_S = 150.0


def check_forward_speed(v: float, max_speed_m_s: float = MAX_INPUT_SPEED_M_S) -> float:
    """A received forward speed, m/s, validated; raises InputError with a ``kind``."""
    if not math.isfinite(v):
        raise InputError(f'velocity twist.linear.x is not finite: {brief(v)}',
                         'velocity_non_finite')
    if v < 0.0:
        raise InputError(f'velocity twist.linear.x is negative: {v!r} m/s', 'velocity_negative')
    if v > max_speed_m_s:
        raise InputError(f'velocity twist.linear.x = {v!r} m/s is above the limit '
                         f'{max_speed_m_s:g} m/s', 'velocity_absurd')
    return float(v)


def speed_from_twist(message: dict, max_speed_m_s: float = MAX_INPUT_SPEED_M_S) -> float:
    """Forward speed from a decoded TwistStamped; raises InputError with a ``kind``."""
    return check_forward_speed(message['twist']['linear']['x'], max_speed_m_s)


def profile_from_path(message: dict, max_points: int = MAX_PROFILE_POINTS) -> RunwayProfile:
    """A runway profile from a decoded nav_msgs/Path (x = distance, z = elevation)."""
    poses = message['poses']
    if not poses:
        raise ProfileError('runway profile path is empty', 'profile_empty')
    if len(poses) > max_points:
        raise ProfileError(f'runway profile path has {len(poses)} poses, more than the limit '
                           f'of {max_points}', 'profile_oversized')
    s = np.fromiter((p['pose']['position']['x'] for p in poses), float, len(poses))
    z = np.fromiter((p['pose']['position']['z'] for p in poses), float, len(poses))
    return RunwayProfile(s, z, {'kind': 'topic', 'points': len(poses),
                                'frame_id': message['header']['frame_id']})


def path_from_profile(time_ns: int, profile: RunwayProfile) -> dict:
    """A nav_msgs/Path carrying a runway profile (for tools that feed the node)."""
    def pose(s, z):
        return {'header': {'stamp': stamp(time_ns), 'frame_id': RUNWAY_FRAME},
                'pose': {'position': {'x': float(s), 'y': 0.0, 'z': float(z)},
                         'orientation': {'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}}}
    return {'header': {'stamp': stamp(time_ns), 'frame_id': RUNWAY_FRAME},
            'poses': [pose(s, z) for s, z in zip(profile.distance_m, profile.elevation_m)]}


LEVELS = {'OK': 0, 'WARN': 1, 'ERROR': 2, 'STALE': 3}


def diagnostics(time_ns: int, statuses: List[Tuple[str, str, str, Dict[str, Any]]]) -> dict:
    """DiagnosticArray from (level name, status name, message, {key: value}) tuples."""
    return {
        'header': {'stamp': stamp(time_ns), 'frame_id': ''},
        'status': [{'level': LEVELS[level], 'name': name, 'message': text,
                    'hardware_id': 'shimmy_ros',
                    'values': [{'key': k, 'value': _format(v)} for k, v in values.items()]}
                   for level, name, text, values in statuses],
    }


def _format(value: Any) -> str:
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


def diagnostic_values(message: dict, name: Optional[str] = None) -> Dict[str, str]:
    """{key: value} of the first status (or the one named) in a decoded DiagnosticArray."""
    for status in message['status']:
        if name is None or status['name'] == name:
            return {kv['key']: kv['value'] for kv in status['values']}
    raise KeyError(name)
