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

#: The parameters of the ``shimmy_damper`` node (declared by it; checked by the launch test).
DAMPER_PARAMS = [
    NodeParam('gain_nm_s_per_rad', 10.0, 'velocity-feedback gain K: M_a = -K r, N m s/rad',
              read_only=False, limits=(0.0, 1e6)),
    NodeParam('torque_limit_nm', 50.0, 'largest moment commanded, N m', read_only=False,
              limits=(1e-6, 1e6)),
    NodeParam('input_topic', 'sensors/imu', 'the topic of the measured yaw rate'),
    NodeParam('input_type', 'imu', "'imu': angular_velocity.z of a sensor_msgs/Imu; "
              "'joint_state': the velocity of input_joint in a sensor_msgs/JointState",
              choices=('imu', 'joint_state')),
    NodeParam('input_joint', 'psi', 'joint_state input: the joint whose velocity is the yaw '
              'rate'),
    NodeParam('command_topic', 'actuator/command', 'where the moment commands go '
              '(geometry_msgs/WrenchStamped, torque.z)'),
    NodeParam('command_frame', 'nose_gear_strut', 'frame_id of the commands (z along the '
              'strut axis)'),
    NodeParam('diagnostics_period_s', 1.0, 'period of the /diagnostics status, s',
              limits=(0.05, 3600.0)),
]


@dataclasses.dataclass(frozen=True)
class YawRateDamper:
    """M_a = -K r, limited to +/- ``torque_limit_nm`` (see the module docstring)."""

    gain_nm_s_per_rad: float      #: K, N m s/rad (0: the damper commands nothing)
    torque_limit_nm: float        #: the largest moment it commands, N m

    def __post_init__(self):
        gain, limit = self.gain_nm_s_per_rad, self.torque_limit_nm
        if isinstance(gain, bool) or not isinstance(gain, (int, float)) or \
                not math.isfinite(gain) or gain < 0.0:
            raise InputError(f'damper gain must be finite and non-negative, got '
                             f'{brief(gain)} N m s/rad', 'parameter')
        if isinstance(limit, bool) or not isinstance(limit, (int, float)) or \
                not math.isfinite(limit) or limit <= 0.0:
            raise InputError(f'damper torque limit must be positive and finite, got '
                             f'{brief(limit)} N m', 'parameter')

    @classmethod
    def from_settings(cls, settings: Dict[str, Any]) -> 'YawRateDamper':
        """The damper named by the damper node's parameters."""
        return cls(settings['gain_nm_s_per_rad'], settings['torque_limit_nm'])

    def command(self, yaw_rate_rad_s: float) -> float:
        """The moment to command for a measured yaw rate, N m.

        Raises InputError (kind ``measurement_non_finite``) for a NaN or infinite rate.
        """
        if not math.isfinite(yaw_rate_rad_s):
            raise InputError(f'measured yaw rate is not finite: {brief(yaw_rate_rad_s)}',
                             'measurement_non_finite')
        limit = self.torque_limit_nm
        moment = -self.gain_nm_s_per_rad * yaw_rate_rad_s
        return min(max(moment, -limit), limit) + 0.0      # (+ 0.0: no -0.0 for r = 0)
