"""gear_sim: the real-time ROS 2 node of the nose-gear shimmy model.

A thin adapter over the core: ROS parameters -> :class:`GearParameters` and the session
configuration (:mod:`.node_params`), input topics taken with bounded work per tick
(:mod:`.inputs`), a reference clock (the steady clock, or ``/clock``) -> publish periods and
their stamps (:mod:`~shimmy_ros.core.run.pacing`), one compiled call per period -> both
output messages encoded into reusable buffers, published and recorded byte for byte
(:mod:`.outputs`). See docs/node.md for topics, parameters, services, modes and what each
mode does on pause, reset, divergence and clock jumps.
"""

import gc
import json
from pathlib import Path
import sys
import time
from typing import Dict, Optional

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import SetBool, Trigger

from shimmy_ros import __version__
from shimmy_ros.core import plants, precompile
from shimmy_ros.core.errors import brief, capped, InputError, ShimmyError
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.formats.inputs import profile_from_cdr, speed_from_cdr
from shimmy_ros.core.formats.mcap_io import Recorder
from shimmy_ros.core.live.server import LiveError, LiveServer
from shimmy_ros.core.live.stream import node_tap, recorder_channels, TappedRecorder
from shimmy_ros.core.physics import runway
from shimmy_ros.core.physics.parameters import default_parameter_file
from shimmy_ros.core.run import rig
from shimmy_ros.core.run.inputs import RejectionLog
from shimmy_ros.core.run.monitor import run_status, RunReport, STATUS_SUFFIX
from shimmy_ros.core.run.pacing import Pacer, TimingStats
from shimmy_ros.core.run.replay import run_metadata
from shimmy_ros.core.run.scenario import load_scenario
from shimmy_ros.core.run.session import (
    GearSession, LOOP_SETTINGS, SpeedSchedule, VELOCITY_SETTINGS)
from shimmy_ros.core.text import MODE_NAMES, runway_phrase
from shimmy_ros.ros import node_params
from shimmy_ros.ros.analysis import BackgroundAnalysis
from shimmy_ros.ros.drive import (
    AFAP_SLICE_S, Drive, LOCKSTEP_TICK_S, MAX_PERIODS_PER_TICK)
from shimmy_ros.ros.inputs import input_ports, InputSink
from shimmy_ros.ros.interfaces import message_class, to_qos
from shimmy_ros.ros.node_params import StartupError
from shimmy_ros.ros.outputs import create_publishers, PeriodOutputs, Reports
from shimmy_ros.ros.process import EXIT_OK, run_node
from shimmy_ros.ros.rig import RigLink
from shimmy_ros.ros.visual import Visualisation

__all__ = ['GearSimNode', 'main', 'message_class', 'StartupError', 'to_qos']

#: Default log time of an event: the run's current time.
_NOW = object()
#: Topic keys of the input ports, in the order of ``GearSimNode.ports``.
INPUT_KEYS = ('velocity', 'runway_profile', 'actuator_command')
DIAGNOSTICS_PERIOD_S = 1.0


class GearSimNode(Drive, Node):
    """The gear_sim node (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('gear_sim', **kwargs)
        self.log = self.get_logger()
        gear_values = self._declare_parameters()
        use_sim_time = self.get_parameter('use_sim_time').value
        self.mode = ('external' if use_sim_time else
                     'as_fast_as_possible' if self.p['as_fast_as_possible'] else 'realtime')
        self.batch = self.mode == 'as_fast_as_possible' or self.p['duration_s'] > 0.0
        # inputs first, taken from now on and handled by the first period: a message sent
        # once the subscription is visible is not lost however long the model takes to load
        self._init_inputs()
        self.ports[0].hold()
        cold = not precompile.cache_warm(('period step',))
        try:
            with precompile.CompileNotice(self.log.info, cold):
                self.session = self._make_session(gear_values)   # (loads or compiles the model)
        except BaseException:
            for port in self.ports:            # no thread left taking from a dying node
                port.close()
            raise
        # the outputs are advertised once the node can publish them
        library = MessageLibrary()
        publishers = create_publishers(self, self.mode == 'as_fast_as_possible' or (
            self.mode == 'realtime' and self.p['publish_clock']), rig.output_keys(self.p))
        self.profile_source = json.dumps(self.session.sim.profile.source, sort_keys=True)
        self._init_time_base()
        self._init_topics(publishers, library)
        self.add_pre_set_parameters_callback(self._convert_parameters)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.create_service(Trigger, '~/reset', self._srv_reset)
        self.create_service(Trigger, '~/disturb', self._srv_disturb)
        self.create_service(SetBool, '~/pause', self._srv_pause)
        self.create_service(SetBool, '~/record', self._srv_record)
        self._start_clock()
        self.analysis = BackgroundAnalysis(self.session, self.log)
        self._log_start()

    def _declare_parameters(self) -> Dict:
        """Declare the node's and the gear's parameters; returns the gear values."""
        self.p = node_params.declare_node_params(self)
        gear_file = Path(self.p['gear_file']) if self.p['gear_file'] else default_parameter_file()
        self.gear_file = gear_file
        try:          # the file's ``model:`` key names the plant (default dsj2023)
            self.plant, gear_defaults = plants.load_file(gear_file)
        except ShimmyError as exc:
            raise StartupError(str(exc)) from None
        gear_values = node_params.declare_gear_params(self, gear_defaults, self.plant)
        node_params.warn_ignored_overrides(self, 'gear_sim')
        return gear_values

    def _init_time_base(self) -> None:
        self.period_ns = int(round(self.session.period_s * 1e9))
        self.pacer = Pacer(self.period_ns, MAX_PERIODS_PER_TICK,
                           max(1, int(round(self.p['max_catch_up_s'] / self.session.period_s))))
        self.timing = TimingStats(self.period_ns)
        self.duration_steps = int(round(self.p['duration_s'] / self.session.sim.dt_s))
        # the run's time base: stamp of grid period k = epoch_ns + k period_ns (real time:
        # set just before the clock starts; lockstep: the first /clock)
        self.epoch_ns: Optional[int] = 0 if self.mode == 'as_fast_as_possible' else None
        self.start_steady_ns = 0
        self._announced_epoch = self.epoch_ns      # stamps = this + simulated time (replay)
        self._timebase_dirty = False
        self.finished = False
        self.exit_code = EXIT_OK
        self.on_finish = lambda: None          # main() sets it: wakes the spinning loop
        self._ready_since = None
        self._divergence_logged = False
        self._backlog_since_ns = 0
        self._last_clock_ns: Optional[int] = None
        self._anchored = False
        self.clock_jumps = {'forward': 0, 'back': 0}
        self.velocity_received_ns: Optional[int] = None
        self.profile_received_ns: Optional[int] = None
        self._profile_bytes: Optional[bytes] = None
        self._first_publish_s: Optional[float] = None

    def _init_inputs(self) -> None:
        """The velocity and runway-profile ports (their messages reach a session later)."""
        self.rejection_log = RejectionLog(self.log.warning)
        sink = InputSink(lambda topic, log_ns, data: self.recorder.write(topic, log_ns, data),
                         lambda error: self.session.reject(error), self.rejection_log,
                         self._event)
        self._sink = sink
        self.ports = input_ports(self, sink, lambda: self.p['runway.max_points'],
                                 self._apply_velocity, self._prepare_profile,
                                 self._apply_profile)

    def _init_topics(self, publishers: Dict, library: MessageLibrary) -> None:
        """Recorder, outputs, reports and the rig's port; everything recorded is registered."""
        recorded = {pub.topic_name: (msgs.TOPICS[key].type_name, msgs.TOPICS[key].qos)
                    for key, pub in publishers.items()}
        self.recorder = (TappedRecorder if self.p['foxglove_port'] else Recorder)(
            recorded, library, on_error=lambda m: self.log.error(
                f'recording stopped, the simulation goes on: {m}'))
        self.outputs = PeriodOutputs(publishers, self.recorder, self.session.joint_names,
                                     self.session.message_slices)
        self.visual = Visualisation(self, self.session, self.p, self.recorder, library,
                                    self.log)
        self.outputs.visual = self.visual
        recorded.update(self.visual.recorded())
        self.reports = Reports(publishers, self.recorder, library)
        self.rig_link = None
        if self.session.actuator is not None:
            self.rig_link = RigLink(self, self._sink, self.p, self.lockstep)
            self.ports.append(self.rig_link.port)
        self._names = dict(self.outputs.names)
        self._names.update({key: self.visual.names[key] for key in msgs.TF_KEYS
                            if key in self.visual.names})
        for key, port in zip(INPUT_KEYS, self.ports):
            self._names[key] = port.topic_name
            recorded[port.topic_name] = (msgs.TOPICS[key].type_name, msgs.TOPICS[key].qos)
        if self.mode == 'external':
            self._names['clock_input'] = '/clock'
            recorded['/clock'] = (msgs.CLOCK, msgs.CLOCK_QOS)
        self.recorder.topics = recorded
        self._start_live_view(library)

    def _start_live_view(self, library: MessageLibrary) -> None:
        """foxglove_port: every message published and recorded also goes to a live server."""
        self.live = None
        port = self.p['foxglove_port']
        if not port:
            return
        try:
            self.live = LiveServer(recorder_channels(self.recorder.topics, library), port,
                                   'gear_sim')
        except LiveError as exc:
            for input_port in self.ports:      # no thread left taking from a dying node
                input_port.close()
            raise StartupError(f'foxglove_port = {port}: {exc}') from None
        self.recorder.tap = node_tap(self.live, self.recorder, library)
        self.log.info(f'serving Foxglove WebSocket on {self.live.url} (docs/live_view.md)')

    def _start_clock(self) -> None:
        """Anchor the time base, open the recording, start the timers."""
        if self.mode == 'realtime':
            self.epoch_ns = self._announced_epoch = self.get_clock().now().nanoseconds
            self.start_steady_ns = time.monotonic_ns()
        if self.p['record']:
            self._start_recording(announce=False)      # the start line says where
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._window_cpu = (time.monotonic(), time.process_time())
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics, clock=steady)
        if self.mode == 'external':
            self.create_subscription(message_class(msgs.CLOCK), '/clock', self._on_clock,
                                     to_qos(msgs.CLOCK_QOS), raw=True)
            self.create_timer(LOCKSTEP_TICK_S, self._on_tick_lockstep, clock=steady)
        elif self.mode == 'as_fast_as_possible':
            self.pacer.start(0)
            self.create_timer(AFAP_SLICE_S, self._on_tick_fast, clock=steady)
        else:
            self.pacer.start(self.start_steady_ns)      # ticked by paced_loop (drive.py)
            self.timing.reference(self.start_steady_ns, False)

    def _make_session(self, gear_values: Dict) -> GearSession:
        try:
            params = self.plant.gear(gear_values)
            rate = self.p['publish_rate_hz']
            dt = self.p['model_step_s']
            steps = round(1.0 / (rate * dt))
            if steps < 1 or abs(steps * dt * rate - 1.0) > 1e-6:
                raise StartupError(f'publish period 1/{rate:g} Hz is not a whole number of '
                                   f'model steps of {dt:g} s')
            profile = runway.from_settings(self.p)
            session = self.plant.new_session(params, SpeedSchedule.from_settings(self.p),
                                             profile, dt, steps,
                                             self.p['initial_disturbance_rad'])
            session.configure_rig(self.p)
            if self.p['scenario_file']:
                session.set_scenario(load_scenario(Path(self.p['scenario_file'])))
        except ShimmyError as exc:
            raise StartupError(str(exc)) from None
        self.lockstep = self._lockstep_wanted(session)
        return session

    def _lockstep_wanted(self, session: GearSession) -> bool:
        """True for a lockstep co-simulation; its settings checked (StartupError)."""
        if not self.p['actuator.lockstep']:
            return False
        if session.actuator is None:
            raise StartupError('actuator.lockstep needs actuator.enabled: true (the node '
                               'waits for actuator commands)')
        answers = self.p['actuator.command_answers']
        if answers != 'gear_states' and answers not in session.rig.keys():
            raise StartupError(f'actuator.command_answers is {answers!r}, which the node does '
                               f'not publish: enable it (sensors.*.enabled) or answer '
                               f'gear_states')
        if self.mode != 'as_fast_as_possible':
            self.log.warning(f'actuator.lockstep is for as_fast_as_possible runs (the node is '
                             f'the clock); ignored in {self.mode} mode')
            return False
        return True

    # helpers ---------------------------------------------------------------------------------

    def _log_start(self) -> None:
        s = self.session
        rec = self.recorder.status if self.recorder.active else 'recording off'
        critical = 'computed aside, logged when ready'
        self.log.info(
            f'shimmy_ros {__version__}: {self.plant.label} {self.gear_file.name} on '
            f'{runway_phrase(s.sim.profile.source)}, {s.schedule.describe()} until a velocity '
            f'message arrives; {MODE_NAMES[self.mode]} at {1.0 / s.period_s:g} Hz '
            f'({s.steps_per_period} x {s.sim.dt_s * 1e3:g} ms RK4 steps); critical velocity '
            f'{critical}; {rec}')

    def publish_fault_events(self, log_ns: int) -> None:
        """Publish, record and log the scenario's starts and ends (of the period just run)."""
        for fields in self.session.take_fault_events():
            fields = dict(fields)
            kind = fields.pop('event')
            message = msgs.event(kind, sim_time_s=fields['t_s'], **fields)
            self.reports.publish('events', message, log_ns)
            self.log.info(f'scenario: {fields["fault"]} ({fields["fault_kind"]}) '
                          f'{"starts" if kind == "fault_start" else "ends"} at t = '
                          f'{fields["t_s"]:.3f} s')

    def _event(self, kind: str, log_ns=_NOW, **fields) -> None:
        """Publish and record a state-changing event (what a replay must repeat)."""
        message = msgs.event(kind, sim_time_s=self.session.sim.time_s, **fields)
        self.reports.publish('events', message, self.now_ns() if log_ns is _NOW else log_ns)

    # inputs ------------------------------------------------------------------------------------

    def _poll_inputs(self, wall_ns: int) -> None:
        log_ns = self.now_ns()
        for port in self.ports:
            port.poll(log_ns, wall_ns)

    def _apply_velocity(self, data: bytes, wall_ns: int) -> None:
        self.session.set_external_speed(speed_from_cdr(data, self.p['max_input_speed_m_s']))
        self.velocity_received_ns = wall_ns

    def _prepare_profile(self, data: bytes):
        """Decode a runway profile (in the input thread)."""
        return profile_from_cdr(data, self.p['runway.max_points'])

    def _apply_profile(self, profile, data: bytes, wall_ns: int) -> None:
        self.session.set_profile(profile)
        self._profile_bytes = data
        self.profile_received_ns = wall_ns
        self.profile_source = json.dumps(profile.source, sort_keys=True)
        self.log.info(f'runway profile received: {len(profile.distance_m)} points over '
                      f'{profile.length_m:.1f} m')

    # parameters --------------------------------------------------------------------------------

    def set_parameters_atomically(self, parameter_list):
        """Set parameters (the parameter services call this for every request).

        Each refusal is counted and logged by kind, whichever check refused it: rclpy's
        (undeclared, read-only, type, range) or the node's own validation.
        """
        sim_time = [p for p in parameter_list if p.name == 'use_sim_time']
        if sim_time:
            result = SetParametersResult(successful=False, reason=(
                'use_sim_time chooses the time mode at start-up; restart the node to change '
                'it'))
        else:
            result = (node_params.undeclared_refusal(self, 'gear_sim', parameter_list)
                      or node_params.gear_value_refusal(parameter_list, self.plant))
        if result is None:
            try:
                result = super().set_parameters_atomically(parameter_list)
            except ParameterNotDeclaredException as exc:
                result = SetParametersResult(successful=False, reason=str(exc))
        if not result.successful:
            undeclared = [p for p in parameter_list if not self.has_parameter(p.name)]
            culprit = (undeclared or sim_time or parameter_list or [None])[0]
            kind = ('parameter_invalid' if culprit is None else
                    node_params.rejection_kind(self, culprit, result.reason))
            self.session.reject(InputError(result.reason, kind))
            names = ', '.join(f'{brief(p.name, 80)} = {brief(p.value)}'
                              for p in parameter_list[:4])
            self.rejection_log.rejected('parameter change', kind,
                                        capped(f'{names}: {result.reason}'))
        return result

    def _convert_parameters(self, parameters):
        """An integer for a double parameter is taken as that double (as at start-up)."""
        out = []
        for param in parameters:
            if self.has_parameter(param.name) and param.type_ == Parameter.Type.INTEGER and \
                    self.get_parameter(param.name).type_ == Parameter.Type.DOUBLE:
                param = Parameter(param.name, Parameter.Type.DOUBLE, float(param.value))
            out.append(param)
        return out

    def _validate_parameters(self, parameters) -> SetParametersResult:
        try:
            self.session.changed_settings(self.p, {p.name: p.value for p in parameters})
        except ShimmyError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        changes = {p.name: p.value for p in parameters}
        own = {k: v for k, v in changes.items() if k in self.p or k.startswith('gear.')}
        if not own:
            return
        self._event('parameters', changes=own)
        self.p = self.session.apply_changes(self.p, own)
        if any(name.startswith('gear.') or name in LOOP_SETTINGS for name in own) and \
                self.analysis.ready:
            self.log.info(f'gear parameters or loop changed: critical velocity '
                          f'{self.session.critical.describe()} (loop '
                          f'{self.session.linear.describe_loop()})')
        if any(name in VELOCITY_SETTINGS for name in own):
            self.log.info(f'velocity source: {self.session.schedule.describe()}')

    # services ----------------------------------------------------------------------------------

    def _srv_reset(self, request, response):
        self.session.reset()
        self._event('reset')
        self._divergence_logged = False
        response.success = True
        response.message = f'reset to straight rolling at t = {self.session.sim.time_s:.3f} s'
        self.log.info(response.message)
        return response

    def _srv_disturb(self, request, response):
        psi = self.p['disturbance_rad']
        try:
            self.session.disturb(psi)
        except ShimmyError as exc:
            response.success, response.message = False, str(exc)
            return response
        self._event('disturb', psi_rad=psi)
        response.success = True
        response.message = f'psi += {psi:g} rad at t = {self.session.sim.time_s:.3f} s'
        return response

    def _srv_pause(self, request, response):
        paused = bool(request.data)
        if paused != self.session.paused:
            self.session.paused = paused
            self._event('pause' if paused else 'resume')
            self.log.info(f'{"paused" if paused else "resumed"} at t = '
                          f'{self.session.sim.time_s:.3f} s')
        response.success = True
        response.message = 'paused' if self.session.paused else 'running'
        return response

    def _srv_record(self, request, response):
        if request.data:
            previous = self.recorder.writer.path if self.recorder.active else None
            if previous is not None:
                self.recorder.stop()
                self.log.info(f'recording finalised: {previous} (a new file follows)')
            ok = self._start_recording()
            response.success, response.message = ok, self.recorder.status
            if previous is not None:
                response.message = f'closed {previous}; {response.message}'
        else:
            path = self.recorder.stop()
            response.success = True
            response.message = f'stopped, wrote {path}' if path else 'was not recording'
        return response

    def _start_recording(self, announce: bool = True) -> bool:
        try:
            path = self.recorder.start(Path(self.p['record_dir']), self._run_metadata(),
                                       self.p['record_flush_interval_s'])
        except ShimmyError as exc:
            self.log.error(f'cannot record, the simulation goes on without: {exc}')
            return False
        self.visual.write_statics(self.now_ns())    # (a new file after the first one)
        if self._profile_bytes is not None:      # the profile in use came from the topic
            self.recorder.write(self._names['runway_profile'], self.now_ns(),
                                self._profile_bytes)
        if announce:
            self.log.info(f'recording to {path}')
        return True

    def _run_metadata(self) -> Dict:
        node = {name: self.get_parameter(name).value for name in self.p}
        node['use_sim_time'] = self.get_parameter('use_sim_time').value
        epoch = self._announced_epoch
        return run_metadata(self.session, node, epoch, self._names, self.mode,
                            {'gear_file': str(self.gear_file)})

    # diagnostics -------------------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        wall = time.monotonic_ns()
        self.analysis.poll()
        self._check_system_clock()
        wall_s, cpu = time.monotonic(), time.process_time()
        cpu_share = (cpu - self._window_cpu[1]) / max(wall_s - self._window_cpu[0], 1e-9)
        self._window_cpu = (wall_s, cpu)
        figures = self.timing.window(wall, self.pacer.skipped, self.pacer.late_ticks)
        tick_hz = 1.0 / self.session.period_s if self.mode == 'realtime' else None
        ages = [None if t is None else (wall - t) * 1e-9
                for t in (self.velocity_received_ns, self.profile_received_ns)]
        report = RunReport(
            mode=self.mode, timing=figures, pacer=self.pacer, cpu_share=cpu_share,
            rtf_tolerance=self.p['real_time_factor_tolerance'],
            velocity_age_s=ages[0], velocity_timeout_s=self.p['velocity_timeout_s'],
            profile_source=self.profile_source, profile_age_s=ages[1],
            recording=self.recorder.status,
            inputs={key: port.counter.window(wall, tick_hz)
                    for key, port in zip(INPUT_KEYS, self.ports)},
            clock_jumps=dict(self.clock_jumps), first_state_s=self._first_publish_s,
            started=self.pacer.started and self.pacer.index > 0,
            analysis_ready=self.analysis.ready)
        if self.session.rig is not None:
            latency, lockstep = (self.rig_link.report() if self.rig_link is not None
                                 else (None, None))
            report.rig_values, report.rig_problems = rig.rig_status(self.session, latency,
                                                                    lockstep)
        if self.session.faults is not None:
            report.rig_values.update(self.session.faults.report())
        level, text, values = run_status(self.session, report)
        now = self.now_ns()
        status = (level, self.get_fully_qualified_name() + STATUS_SUFFIX, text, values)
        stamp = now if now is not None else self.get_clock().now().nanoseconds
        self.reports.publish('diagnostics', msgs.diagnostics(stamp, [status]), now,
                             record=now is not None)
        self.rejection_log.flush()

    def close(self) -> None:
        """Finalise the recording (on shutdown)."""
        path = self.recorder.stop() if hasattr(self, 'recorder') else None
        if path:
            self.log.info(f'recording finalised: {path}')
        for port in getattr(self, 'ports', ()):
            port.close()
        if getattr(self, 'analysis', None) is not None:
            self.analysis.close()
        if getattr(self, 'live', None) is not None:
            self.live.close(linger_s=0.0)


def main(args=None) -> int:
    """Entry point of ``gear_sim`` (``ros2 run shimmy_ros gear_sim``).

    SIGINT and SIGTERM only set a flag: the loop ends between callbacks, so a tick is never
    cut between publishing a message and recording it, and the recording is finalised.
    Exit status: 0 (ended by a signal or after duration_s), 1 (a batch run diverged),
    2 (the parameters do not allow a start: one line says why).
    """

    def make(done):
        node = GearSimNode()
        node.on_finish = lambda: done.done() or done.set_result(node.exit_code)
        gc.freeze()            # the start-up's objects: never scanned again by the collector
        return node
    return run_node('gear_sim', make, args)


if __name__ == '__main__':
    sys.exit(main())
