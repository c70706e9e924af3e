"""shimmy_damper: an active shimmy damper as a ROS 2 node of its own, like a rig's controller.

It reads the measured yaw rate (``input_topic``: a ``sensor_msgs/Imu``'s angular_velocity.z,
or a joint's velocity in a ``sensor_msgs/JointState``), and answers every measurement with
a moment command M_a = -K r, saturated at ``torque_limit_nm``, on ``command_topic``
(``geometry_msgs/WrenchStamped``, torque.z about the strut axis, in ``command_frame``)
whose header.stamp is the stamp of the measurement it answers: gear_sim matches the two to
measure the loop latency and, in lockstep, to know its command has come. The control law is
the core's :class:`~shimmy_ros.core.control.damper.YawRateDamper` (a pure function of the
sample, so the pair is deterministic in lockstep).

QoS: the input is taken reliable, depth 10 (gear_sim publishes its sensors reliable; a
best-effort publisher would not reach it), the commands go out reliable, depth 10 (what
gear_sim's actuator input asks for). A measurement that is malformed, not finite or absurd
(beyond ``max_yaw_rate_rad_s``) is rejected (counted by kind, logged once and then
summarised) and answered with no command: the last good command stands until the
actuator's staleness rule (gear_sim's ``actuator.timeout_s``) takes over, so a flood of bad
samples cannot switch the damper off or to full torque. ``gain_nm_s_per_rad``,
``torque_limit_nm`` and ``max_yaw_rate_rad_s`` can change at run time, within bounds;
``command_frame`` is at most 256 bytes. It watches ``applied_topic`` (gear_sim's
``actuator/applied``): when the actuator applies nothing over a window in which the damper
commanded a moment, its commands are being refused or lost downstream and the status turns
WARN. /diagnostics about once a second: inputs, commands, rejections, the last command, the
applied moments, the input's age, compute time and CPU.
SIGINT/SIGTERM end it with exit status 0; parameters that do not allow a start exit 2.
"""

import sys
import time
from typing import Any, Dict, Optional

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from shimmy_ros import __version__
from shimmy_ros.core.control.damper import check_frame, DAMPER_PARAMS, YawRateDamper
from shimmy_ros.core.errors import InputError, ShimmyError
from shimmy_ros.core.formats import fixed_layout as fl
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.formats.inputs import (
    command_from_cdr, joint_velocity_from_cdr, yaw_rate_from_imu_cdr)
from shimmy_ros.core.run.inputs import RejectionLog
from shimmy_ros.core.run.pacing import SampleRing
from shimmy_ros.ros import node_params
from shimmy_ros.ros.interfaces import message_class, to_qos
from shimmy_ros.ros.node_params import StartupError
from shimmy_ros.ros.process import run_node

STATUS_SUFFIX = ': damper'


class DamperNode(Node):
    """The shimmy_damper node (see the module docstring)."""

    def __init__(self, done=None, **kwargs):
        super().__init__('shimmy_damper', **kwargs)
        self.log = self.get_logger()
        self.p = node_params.declare_node_params(self, DAMPER_PARAMS)
        node_params.warn_ignored_overrides(self, 'shimmy_damper')
        try:
            self.damper = YawRateDamper.from_settings(self.p)
            check_frame(self.p['command_frame'])
        except ShimmyError as exc:
            raise StartupError(str(exc)) from None
        joint = self.p['input_joint']
        if self.p['input_type'] == 'imu':
            self._read = yaw_rate_from_imu_cdr
            in_type = msgs.IMU
        else:
            self._read = lambda data: joint_velocity_from_cdr(data, joint)
            in_type = msgs.JOINT_STATE
        self._encoder = fl.WrenchEncoder(self.p['command_frame'])
        self._zero = (0.0, 0.0, 0.0)
        self.publisher = self.create_publisher(message_class(msgs.WRENCH_STAMPED),
                                               self.p['command_topic'], to_qos(msgs.STREAM))
        self._publish = self.publisher.handle.publish_raw
        self.create_subscription(message_class(in_type), self.p['input_topic'], self._on_input,
                                 to_qos(msgs.STREAM), raw=True)
        self.applied_seen = 0
        self._downstream = _Downstream()
        if self.p['applied_topic']:
            self.create_subscription(message_class(msgs.WRENCH_STAMPED), self.p['applied_topic'],
                                     self._on_applied, to_qos(msgs.STREAM), raw=True)
        self._diagnostics = self.create_publisher(message_class(msgs.DIAGNOSTIC_ARRAY),
                                                  '/diagnostics', to_qos(msgs.STREAM))
        self._codec = MessageLibrary().codec(msgs.DIAGNOSTIC_ARRAY)
        self.rejections: Dict[str, int] = {}
        self.rejection_log = RejectionLog(self.log.warning)
        self.received = 0
        self.commands = 0
        self.last_command_nm: Optional[float] = None
        self._last_input_ns: Optional[int] = None
        self._compute = SampleRing(4096)
        self._compute_since = 0
        self._window = (time.monotonic(), time.process_time(), 0)
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        self.create_timer(self.p['diagnostics_period_s'], self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._done = done
        self._plant_seen = False
        self._plant_gone_at: Optional[float] = None
        if self.p['exit_with_plant'] and done is not None:
            self.create_timer(0.1, self._watch_plant,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.log.info(f'shimmy_ros {__version__}: shimmy damper M_a = -K r, K = '
                      f'{self.damper.gain_nm_s_per_rad:g} N m s/rad, limit '
                      f'{self.damper.torque_limit_nm:g} N m; reads {self.p["input_type"]} on '
                      f'{self._resolved(self.p["input_topic"])}, commands on '
                      f'{self.publisher.topic_name}')

    def _resolved(self, topic: str) -> str:
        return self.resolve_topic_name(topic)

    def _watch_plant(self) -> None:
        """exit_with_plant: end the node once the input topic lost its last publisher."""
        if self.count_publishers(self._resolved(self.p['input_topic'])) > 0:
            self._plant_seen, self._plant_gone_at = True, None
            return
        if not self._plant_seen or self._done.done():
            return
        now = time.monotonic()
        if self._plant_gone_at is None:
            self._plant_gone_at = now
        elif now - self._plant_gone_at >= self.p['plant_gone_s']:
            self.log.info(f'the plant left ({self._resolved(self.p["input_topic"])} has had no '
                          f'publisher for {self.p["plant_gone_s"]:g} s): exiting')
            self._done.set_result(True)

    # the loop ------------------------------------------------------------------------------

    def _on_input(self, data: bytes) -> None:
        start = time.perf_counter_ns()
        self.received += 1
        self._last_input_ns = time.monotonic_ns()
        try:
            stamp, rate = self._read(data)
        except ShimmyError as exc:           # malformed: nothing to answer
            self._reject(exc)
            return
        try:
            torque = self.damper.command(rate)
        except InputError as exc:            # not finite or absurd: no command answers it
            self._reject(exc)
            return
        self._publish(bytes(self._encoder.encode_into(stamp, self._zero,
                                                      (0.0, 0.0, torque))))
        self.commands += 1
        self.last_command_nm = torque
        self._downstream.commanded(torque)
        self._compute.add((time.perf_counter_ns() - start) * 1e-9)

    def _on_applied(self, data: bytes) -> None:
        try:
            _, torque = command_from_cdr(data, float('inf'))
        except ShimmyError:
            return                           # not a moment: nothing learnt
        self.applied_seen += 1
        self._downstream.applied(torque)

    def _reject(self, exc: ShimmyError) -> None:
        kind = exc.kind or type(exc).__name__
        self.rejections[kind] = self.rejections.get(kind, 0) + 1
        self.rejection_log.rejected('measurement', kind, str(exc))

    # parameters ----------------------------------------------------------------------------

    def _changed(self, parameters) -> Dict[str, Any]:
        values = dict(self.p)
        values.update({p.name: p.value for p in parameters if p.name in values})
        return values

    def _validate(self, parameters) -> SetParametersResult:
        try:
            YawRateDamper.from_settings(self._changed(parameters))
        except ShimmyError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def set_parameters_atomically(self, parameter_list):
        """Set parameters; an undeclared name is refused with the closest declared one."""
        refusal = node_params.undeclared_refusal(self, 'shimmy_damper', parameter_list)
        if refusal is not None:
            return refusal
        return super().set_parameters_atomically(parameter_list)

    def _apply(self, parameters) -> None:
        self.p = self._changed(parameters)
        self.damper = YawRateDamper.from_settings(self.p)
        self.log.info(f'damper K = {self.damper.gain_nm_s_per_rad:g} N m s/rad, limit '
                      f'{self.damper.torque_limit_nm:g} N m')

    # diagnostics ---------------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        wall, cpu = time.monotonic(), time.process_time()
        wall0, cpu0, received0 = self._window
        self._window = (wall, cpu, self.received)
        span = max(wall - wall0, 1e-9)
        compute = self._compute.percentiles(self._compute_since)
        self._compute_since = self._compute.count
        age = (None if self._last_input_ns is None
               else (time.monotonic_ns() - self._last_input_ns) * 1e-9)
        values = {
            'gain_nm_s_per_rad': self.damper.gain_nm_s_per_rad,
            'torque_limit_nm': self.damper.torque_limit_nm,
            'input_topic': self._resolved(self.p['input_topic']),
            'inputs_received': self.received,
            'input_rate_hz': (self.received - received0) / span,
            'input_age_s': 'never' if age is None else age,
            'commands_published': self.commands,
            'last_command_nm': 'none' if self.last_command_nm is None else self.last_command_nm,
            'compute_p50_ms': 1e3 * compute['p50'],
            'compute_p99_ms': 1e3 * compute['p99'],
            'compute_max_ms': 1e3 * compute['max'],
            'cpu_share_of_one_core': (cpu - cpu0) / span,
            'rejected_total': sum(self.rejections.values()),
            'applied_seen': self.applied_seen,
        }
        downstream = self._downstream.window()
        values.update(downstream)
        for kind, count in sorted(self.rejections.items()):
            values[f'rejected.{kind}'] = count
        if self.received == 0:
            level, text = 'WARN', f'no measurement yet on {values["input_topic"]}'
        elif downstream['applied_window'] == 'none':
            level, text = 'WARN', (
                f'commands not applied downstream: {downstream["applied_messages_window"]} '
                f'{self.p["applied_topic"]} messages of the last window all 0 N m while '
                f'commanding up to {downstream["commanded_max_nm_window"]:.3g} N m (rejected '
                f'by the actuator, or timed out: see its diagnostics)')
        elif self.rejections:
            level, text = 'WARN', f'{values["rejected_total"]} measurements rejected'
        else:
            level, text = 'OK', f'{self.commands} commands, last {self.last_command_nm:+.3g} N m'
        status = (level, self.get_fully_qualified_name() + STATUS_SUFFIX, text, values)
        message = msgs.diagnostics(self.get_clock().now().nanoseconds, [status])
        self._diagnostics.publish(self._codec.encode(message))
        self.rejection_log.flush()


class _Downstream:
    """Whether the moments commanded over a window were applied (from ``actuator/applied``)."""

    #: A moment below this magnitude, N m, is not a command the actuator must show.
    FLOOR_NM = 1e-9

    def __init__(self):
        self._commanded_max = 0.0
        self._applied = 0
        self._nonzero = 0

    def commanded(self, torque: float) -> None:
        self._commanded_max = max(self._commanded_max, abs(torque))

    def applied(self, torque: float) -> None:
        self._applied += 1
        self._nonzero += abs(torque) > self.FLOOR_NM

    def window(self) -> Dict[str, Any]:
        """The figures of the window now ending; ``applied_window``: yes, none or unknown."""
        if self._applied == 0 or self._commanded_max <= self.FLOOR_NM:
            state = 'unknown'
        else:
            state = 'yes' if self._nonzero else 'none'
        out = {'applied_window': state, 'applied_messages_window': self._applied,
               'commanded_max_nm_window': self._commanded_max}
        self.__init__()
        return out


def main(args=None) -> int:
    """Entry point of ``shimmy_damper`` (``ros2 run shimmy_ros shimmy_damper``).

    SIGINT and SIGTERM end it with exit status 0 (between callbacks), and so does the
    plant's leaving with ``exit_with_plant``; parameters that do not allow a start: one line,
    exit status 2.
    """
    return run_node('shimmy_damper', lambda done: DamperNode(done), args)


if __name__ == '__main__':
    sys.exit(main())
