"""An active shimmy damper: velocity feedback on the measured yaw rate, no ROS.

The control law is M_a = -K r, saturated at +/- the torque limit, where r is the measured
shimmy (yaw) rate about the strut axis, rad/s, and K the gain, N m s/rad. On the linear
gear it adds K to the torsional damping C_psi of eq (8) (exactly so without delay, see
:mod:`~shimmy_ros.core.analysis.closed_loop`); the loop's delay takes some of it back.

:class:`YawRateDamper` is a pure function of its input sample, so the same measurements
give the same commands in every run: what a deterministic co-simulation needs.
"""

import dataclasses
import math
from typing import Any, Dict

from shimmy_ros.core.errors import brief, InputError
from shimmy_ros.core.run.settings import NodeParam

#: Longest ``command_frame`` accepted, bytes of UTF-8 (a ROS frame id is a short name; gear_sim
#: refuses commands larger than MAX_COMMAND_BYTES, which this keeps far away).
MAX_FRAME_BYTES = 256
#: Bounds of the gain (N m s/rad) and the torque limit (N m): 1000 times the shipped gear's
#: torsional damping (5 N m s/rad) and gear_sim's default actuator saturation (50 N m).
MAX_GAIN_NM_S_PER_RAD = 1e4
MAX_TORQUE_LIMIT_NM = 1e4

#: The parameters of the ``shimmy_damper`` node (declared by it; checked by the launch test).
DAMPER_PARAMS = [
    NodeParam('gain_nm_s_per_rad', 10.0, 'velocity-feedback gain K: M_a = -K r, N m s/rad',
              read_only=False, limits=(0.0, MAX_GAIN_NM_S_PER_RAD)),
    NodeParam('torque_limit_nm', 50.0, 'largest moment commanded, N m', read_only=False,
              limits=(1e-6, MAX_TORQUE_LIMIT_NM)),
    NodeParam('max_yaw_rate_rad_s', 200.0, 'a measured yaw rate beyond this magnitude is '
              'rejected as absurd, like a NaN (no command answers it), rad/s',
              read_only=False, limits=(1e-3, 1e4)),
    NodeParam('input_topic', 'sensors/imu', 'the topic of the measured yaw rate'),
    NodeParam('input_type', 'imu', "'imu': angular_velocity.z of a sensor_msgs/Imu; "
              "'joint_state': the velocity of input_joint in a sensor_msgs/JointState",
              choices=('imu', 'joint_state')),
    NodeParam('input_joint', 'psi', 'joint_state input: the joint whose velocity is the yaw '
              'rate'),
    NodeParam('command_topic', 'actuator/command', 'where the moment commands go '
              '(geometry_msgs/WrenchStamped, torque.z)'),
    NodeParam('command_frame', 'nose_gear_strut', 'frame_id of the commands (z along the '
              f'strut axis), at most {MAX_FRAME_BYTES} bytes'),
    NodeParam('applied_topic', 'actuator/applied', "what the actuator applied (gear_sim's "
              'actuator/applied): the status turns WARN when commands are not applied; empty: '
              'not watched'),
    NodeParam('diagnostics_period_s', 1.0, 'period of the /diagnostics status, s',
              limits=(0.05, 3600.0)),
    NodeParam('exit_with_plant', False, 'exit (status 0) when the plant leaves: the input '
              'topic had a publisher and has had none for plant_gone_s (the end of a lockstep '
              "run; the launch file's lockstep pair ends so)"),
    NodeParam('plant_gone_s', 1.0, 'exit_with_plant: how long the input topic must be without '
              'a publisher, s', limits=(0.05, 3600.0)),
]


@dataclasses.dataclass(frozen=True)
class YawRateDamper:
    """M_a = -K r, limited to +/- ``torque_limit_nm`` (see the module docstring)."""

    gain_nm_s_per_rad: float      #: K, N m s/rad (0: the damper commands nothing)
    torque_limit_nm: float        #: the largest moment it commands, N m
    #: a measured rate beyond this magnitude is absurd and rejected, rad/s
    max_yaw_rate_rad_s: float = 200.0

    def __post_init__(self):
        _check_number('damper gain', self.gain_nm_s_per_rad, 'N m s/rad', 0.0,
                      MAX_GAIN_NM_S_PER_RAD, zero_ok=True)
        _check_number('damper torque limit', self.torque_limit_nm, 'N m', 0.0,
                      MAX_TORQUE_LIMIT_NM)
        _check_number('damper max_yaw_rate_rad_s', self.max_yaw_rate_rad_s, 'rad/s', 0.0,
                      1e4)

    @classmethod
    def from_settings(cls, settings: Dict[str, Any]) -> 'YawRateDamper':
        """The damper named by the damper node's parameters."""
        return cls(settings['gain_nm_s_per_rad'], settings['torque_limit_nm'],
                   settings.get('max_yaw_rate_rad_s', 200.0))

    def command(self, yaw_rate_rad_s: float) -> float:
        """The moment to command for a measured yaw rate, N m.

        Raises InputError for a sample that must not be answered: kind
        ``measurement_non_finite`` (NaN, infinite) or ``measurement_implausible`` (beyond
        ``max_yaw_rate_rad_s``). The caller publishes nothing then: the last good command
        stands until the actuator's staleness rule takes over.
        """
        if not math.isfinite(yaw_rate_rad_s):
            raise InputError(f'measured yaw rate is not finite: {brief(yaw_rate_rad_s)}',
                             'measurement_non_finite')
        if abs(yaw_rate_rad_s) > self.max_yaw_rate_rad_s:
            raise InputError(f'measured yaw rate {yaw_rate_rad_s:.3g} rad/s is beyond '
                             f'max_yaw_rate_rad_s = {self.max_yaw_rate_rad_s:g}',
                             'measurement_implausible')
        limit = self.torque_limit_nm
        moment = -self.gain_nm_s_per_rad * yaw_rate_rad_s
        return min(max(moment, -limit), limit) + 0.0      # (+ 0.0: no -0.0 for r = 0)


def _check_number(what: str, value: Any, unit: str, lo: float, hi: float,
                  zero_ok: bool = False) -> None:
    """A finite number in (lo, hi] ([lo, hi] when ``zero_ok``), else InputError."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value) or not (value >= lo if zero_ok else value > lo) or \
            value > hi:
        low = '[' if zero_ok else '('
        raise InputError(f'{what} must be a finite number in {low}{lo:g}, {hi:g}] {unit}, got '
                         f'{brief(value)}', 'parameter')


def check_frame(frame: Any) -> str:
    """``frame`` if it is a frame id a command can carry (at most MAX_FRAME_BYTES), else raise."""
    if not isinstance(frame, str):
        raise InputError(f'command_frame must be a string, got {brief(frame)}', 'parameter')
    size = len(frame.encode('utf-8', 'surrogatepass'))
    if size > MAX_FRAME_BYTES:
        raise InputError(f'command_frame is {size} bytes long, more than {MAX_FRAME_BYTES} (a '
                         f'frame id is a short name)', 'parameter')
    return frame
