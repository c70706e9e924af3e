"""Runs without a ROS graph: offline simulation and re-simulation of a recorded run.

Both drive a :class:`GearSession` exactly as the node does, period by period, and write the
same MCAP format. Inputs are applied as the node applies them: an input the node received
when the last completed period was k (its log time is the stamp of period k) acts from
period k + 1. So re-simulating a recording with unchanged parameters gives the recorded
``gear_states`` and ``tire_wrench`` byte for byte.

Between two inputs nothing can change the run, so :class:`RunEngine` integrates the whole
stretch in one call of the compiled integrator, encodes its messages as arrays
(:mod:`~shimmy_ros.core.formats.fixed_layout`) and writes them as one block: the same bytes
as the period-by-period loop (:meth:`RunEngine.run_by_period`, kept as the reference), at
the speed of the model.

A recording is data, never instructions: :func:`session_from_run` checks every metadata
value it uses (type, range, consistency) and never opens a file a recording names. A run
whose runway is not one of the built-in kinds carries its profile points in its metadata
(:func:`run_metadata`); a replay uses those, or a CSV the user names.
"""

import base64
import dataclasses
import json
import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from shimmy_ros import __version__
from shimmy_ros.core import plants
from shimmy_ros.core.errors import brief, InputError, RunFileError, ShimmyError
from shimmy_ros.core.formats import fixed_layout as fl
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.formats.inputs import command_from_cdr, profile_from_cdr, speed_from_cdr
from shimmy_ros.core.formats.mcap_io import RunFile, RunWriter
from shimmy_ros.core.geometry.tf import geometry_of, RunTf
from shimmy_ros.core.physics import runway
from shimmy_ros.core.physics.integrate import Status
from shimmy_ros.core.physics.model import N_STATES, State
from shimmy_ros.core.physics.parameters import GearParameters
from shimmy_ros.core.progress import Progress
from shimmy_ros.core.run import stepper
from shimmy_ros.core.run.scenario import Scenario
from shimmy_ros.core.run.session import GearSession, SpeedSchedule
from shimmy_ros.core.run.settings import defaults, NODE_PARAMS
from shimmy_ros.core.text import plural

#: Topic names of an offline run (the node's, in the root namespace).
OFFLINE_TOPICS = {'gear_states': '/gear_states', 'tire_wrench': '/tire_wrench',
                  'clock': '/clock', 'velocity': '/velocity',
                  'runway_profile': '/runway_profile', 'events': '/gear_sim/events'}
#: Topic names of the rig's interface in an offline run (those the run enables).
RIG_TOPICS = {'actuator_command': '/actuator/command', 'actuator_applied': '/actuator/applied',
              'imu': '/sensors/imu', 'yaw_encoder': '/sensors/yaw_encoder'}
INPUT_KEYS = ('velocity', 'runway_profile', 'events', 'actuator_command')
OUTPUT_KEYS = ('gear_states', 'tire_wrench', 'clock') + msgs.HIL_OUTPUT_KEYS + msgs.TF_KEYS
#: Topic names of the tf outputs in an offline run (``tf.enabled``).
TF_TOPICS = {'robot_description': '/robot_description', 'tf_static': '/tf_static',
             'tf': '/tf'}
#: Periods integrated and encoded in one block (bounded memory, few Python calls).
SEGMENT_PERIODS = 8192
#: Profile kinds rebuilt from the run settings alone; any other carries its points.
BUILT_IN_PROFILES = ('flat', 'bump', 'iso8608')
#: Most model steps in one publish period (1 Hz at the smallest step, 0.1 ms).
MAX_STEPS_PER_PERIOD = 10_000
#: Most periods a replay runs (a year at 1 kHz): a bound on what metadata can ask for.
MAX_PERIODS = 365 * 24 * 3600 * 1000
POINTS_ENCODING = 'float64le-base64'
#: Events a run's scenario writes (a replay writes its own: the recorded ones are not copied).
FAULT_EVENTS = ('fault_start', 'fault_end')


@dataclasses.dataclass(order=True)
class TimedInput:
    """An input of a run: applied before the first period that starts at or after log_ns.

    ``order`` breaks ties between equal log times: the recording's sequence number.
    """

    log_ns: int
    order: int
    key: str = dataclasses.field(compare=False)      # 'velocity' | 'runway_profile' | 'events'
    data: bytes = dataclasses.field(compare=False)
    #: The log time it is written at, when not ``log_ns`` (a timebase event: due at the
    #: simulated time it records, logged at the stamp it describes; see recorded_inputs)
    written_ns: Optional[int] = dataclasses.field(default=None, compare=False)

    @property
    def write_ns(self) -> int:
        """The log time to record it at."""
        return self.log_ns if self.written_ns is None else self.written_ns


def offline_topics(session: GearSession, tf: bool = True) -> Dict[str, str]:
    """The topics of an offline run of this session (the rig's when it has one; tf's)."""
    topics = dict(OFFLINE_TOPICS)
    if tf and geometry_of(session.params) is not None:      # (a plant may declare none)
        topics.update(TF_TOPICS)
    if session.rig is not None:
        if session.actuator is not None:
            topics['actuator_command'] = RIG_TOPICS['actuator_command']
        for key in session.rig.keys():
            topics[key] = RIG_TOPICS[key]
    return topics


class RunEngine:
    """A session, its node-parameter view and its output file: the node's loop, offline."""

    def __init__(self, session: GearSession, node_params: Dict[str, Any], epoch_ns: int,
                 writer: RunWriter, topics: Dict[str, str], library: MessageLibrary):
        self.session = session
        self.node = dict(node_params)
        self.epoch_ns = int(epoch_ns)
        self.writer = writer
        topics = dict(topics)
        for key in session.rig.keys() if session.rig is not None else ():
            topics.setdefault(key, RIG_TOPICS[key])     # (a file naming none: the defaults)
        self.topics = topics
        self.library = library
        self._codec = {key: library.codec(msgs.TOPICS[key].type_name) for key in topics}
        self._ids = {key: writer.channel(name, msgs.TOPICS[key].type_name, msgs.TOPICS[key].qos)
                     for key, name in topics.items()}
        self._clock = 'clock' in topics
        self._states = fl.joint_state_layout(names=tuple(session.joint_names))
        self._wrench = fl.wrench_layout()
        self._clocks = fl.clock_layout()
        #: the run's /robot_description, /tf_static and /tf (None: tf.enabled is false)
        self.tf: Optional[RunTf] = None
        if ('tf' in topics and self.node.get('tf.enabled', True)
                and geometry_of(session.params) is not None):     # (a plant without one: no tf)
            imu = self.node.get('sensors.imu.frame_id', msgs.IMU_FRAME)
            self.tf = RunTf(session.params, session.period_s, self.node.get('tf.rate_hz', 0.0),
                            library, [(msgs.IMU_FRAME, imu)])

    def stamp_ns(self) -> int:
        return self.epoch_ns + int(round(self.session.sim.time_s * 1e9))

    def _stamps(self, steps: np.ndarray) -> np.ndarray:
        """stamp_ns at each of these step counts (the same arithmetic, vectorised)."""
        return self.epoch_ns + np.rint(steps * self.session.sim.dt_s * 1e9).astype(np.int64)

    def write(self, key: str, log_ns: int, data: bytes) -> None:
        self.writer.write(self._ids[key], log_ns, data)

    # inputs ---------------------------------------------------------------------------------

    def apply(self, item: TimedInput) -> None:
        """Apply one recorded input; rejected ones are counted, as in the node.

        A recorded fault event is not copied: the replay's scenario makes its own.
        """
        if item.key == 'events' and b'fault_' in item.data and \
                _event_of(self._codec['events'], item)['event'] in FAULT_EVENTS:
            return
        self.write(item.key, item.write_ns, item.data)
        s = self.session
        try:
            if item.key == 'velocity':
                s.set_external_speed(speed_from_cdr(item.data,
                                                    self.node['max_input_speed_m_s']))
            elif item.key == 'actuator_command':
                s.command(command_from_cdr(item.data, self.node['actuator.max_command_nm'])[1])
            elif item.key == 'runway_profile':
                s.set_profile(profile_from_cdr(item.data, self.node['runway.max_points']))
            else:
                self._apply_event(item)
        except RunFileError:
            raise
        except ShimmyError as exc:
            s.reject(exc)

    def _apply_event(self, item: TimedInput) -> None:
        event = _event_of(self._codec['events'], item)
        s = self.session
        kind = event['event']
        where = f'{kind} event at {item.log_ns} ns'
        if kind == 'reset':
            s.reset()
        elif kind == 'disturb':
            s.disturb(_number(event, 'psi_rad', -0.5, 0.5, where))
        elif kind == 'parameters':
            changes = event.get('changes')
            if not isinstance(changes, dict) or not changes:
                raise RunFileError(f'{where} has no changes')
            check_changes(changes, where)
            self.node = s.apply_changes(self.node, changes)
        elif kind == 'timebase':
            # the node held or skipped periods: its stamps moved against simulated time
            self.epoch_ns = _int(event, 'epoch_ns', 0, fl.MAX_STAMP_NS, where)
        elif kind == 'input_refused':
            # refused by the node from its size alone (so not recorded): counted the same
            s.reject(InputError(f'{where}: {brief(str(event.get("topic")), 100)} refused',
                                str(event.get('rejected_as') or 'input_refused')[:60]))
        # 'diverged', 'clock_jump', 'pause', 'resume': what the node saw; the model repeats
        # the divergence by itself, and the time base follows the 'timebase' events

    def _apply_due(self, pending: Sequence[TimedInput], i: int) -> int:
        """Apply the inputs due at the start of the next period; returns the next index."""
        while i < len(pending) and pending[i].log_ns <= self.stamp_ns():
            self.apply(pending[i])
            i += 1
        return i

    # the loop -------------------------------------------------------------------------------

    def run(self, n_periods: int, inputs: Sequence[TimedInput] = (),
            progress: Optional[Progress] = None, until_ns: Optional[int] = None,
            end_on_divergence: bool = False) -> int:
        """Run up to n periods, applying the inputs at their periods; returns periods published.

        Stops early once a period's stamp reaches ``until_ns``, or when the model diverged
        and no input can come due any more (simulated time stands still). Whole stretches
        between inputs are integrated and written as blocks; the file is the one
        :meth:`run_by_period` writes.
        """
        if self.session.faults is not None:
            return self.run_stepped(n_periods, inputs, progress, until_ns)
        pending = sorted(inputs)
        i = 0
        done = 0
        published = 0
        s = self.session
        while done < n_periods and (until_ns is None or self.stamp_ns() < until_ns):
            i = self._apply_due(pending, i)
            if s.diverged or s.paused:
                break                        # time stands still: nothing later comes due
            m = min(n_periods - done, SEGMENT_PERIODS)
            if i < len(pending):
                m = self._periods_before(pending[i].log_ns, m)
            if until_ns is not None:
                m = self._periods_before(until_ns, m)
            ran, out = self._segment(m)
            published += out
            done += ran
            if progress is not None:
                progress.update(s.sim.time_s)
            if s.diverged and end_on_divergence:
                break
        self.ran = done
        for item in pending[i:]:             # inputs after the last period: kept in the file
            self.write(item.key, item.write_ns, item.data)
        return published

    def _periods_before(self, log_ns: int, limit: int) -> int:
        """Periods to run before an input of this log time comes due (at least 1)."""
        s = self.session
        n = s.steps_per_period
        ends = self._stamps(s.sim.steps + n * np.arange(1, limit + 1, dtype=np.int64))
        return max(1, min(limit, int(np.searchsorted(ends, log_ns, side='left')) + 1))

    def _segment(self, m: int) -> Tuple[int, int]:
        """Run up to m periods in one integration; returns (periods run, periods published)."""
        s = self.session
        sim = s.sim
        n = s.steps_per_period
        steps0 = sim.steps
        if s.external_speed_m_s is not None:
            speeds = np.full(m * n, s.external_speed_m_s)
        else:
            starts = (steps0 + n * np.arange(m, dtype=np.int64)) * sim.dt_s
            t = (starts[:, None] + sim.dt_s * np.arange(n)[None, :]).reshape(-1)
            speeds = s.schedule.speeds_at(t)
        actuator = s.actuator
        moments = np.zeros(m * n)
        if actuator is not None:
            before = actuator.snapshot()
            actuator.fill(steps0, moments)
        seg = sim.advance_schedule(speeds, record_every=n, moments_nm=moments)
        k = seg.states.shape[0]                   # periods completed
        if actuator is not None and k < m:
            # diverged in period k + 1: the node's actuator ran only up to its end
            actuator.restore(before)
            actuator.fill(steps0, np.zeros(min(m, k + 1) * n))
        if k:
            last_speeds = speeds.reshape(m, n)[:k, -1]
            last_moments = moments.reshape(m, n)[:k, -1]
            position, velocity, force, torque, accel = s.period_columns(seg, last_speeds,
                                                                        last_moments)
            stamps = self._stamps(steps0 + n * np.arange(1, k + 1, dtype=np.int64))
            ids = [self._ids['gear_states'], self._ids['tire_wrench']]
            rows = [self._states.encode_many(stamp_ns=stamps, position=position,
                                             velocity=velocity),
                    self._wrench.encode_many(stamp_ns=stamps, force=force, torque=torque)]
            if self._clock:
                ids.append(self._ids['clock'])
                rows.append(self._clocks.encode_many(stamp_ns=stamps))
            tf = self._tf_rows(stamps, position) if self.tf is not None else None
            if tf is not None and len(tf[0]) == k:       # /tf every period: in the group
                ids.append(self._ids['tf'])
                rows.append(tf[1])
                tf = None
            self.writer.write_groups(ids, stamps, rows)
            if tf is not None and len(tf[0]):
                self.writer.write_groups([self._ids['tf']], tf[0], [tf[1]])
            if s.rig is not None:
                periods = steps0 // n + np.arange(1, k + 1, dtype=np.int64)
                for key, i, data in s.rig.messages(periods, stamps, seg.states[:, State.PSI],
                                                   seg.states[:, State.PSI_DOT], accel,
                                                   last_moments):
                    self.write(key, int(stamps[i]), data)
            amp = s.amplitude_index
            s._peaks.extend(np.abs(seg.states[-s._peaks.maxlen:, amp]).tolist())
            tail = slice(max(0, k - s._psi.maxlen), k)
            s._psi.extend(zip(((steps0 + n * np.arange(1, k + 1)[tail]) * sim.dt_s).tolist(),
                              seg.states[tail, amp].tolist()))
        if sim.status != Status.OK:
            s.diverged_at_s = sim.time_s
            if self._clock:
                stamp = np.array([self.stamp_ns()], dtype=np.int64)
                self.writer.write_groups([self._ids['clock']], stamp,
                                         [self._clocks.encode_many(stamp_ns=stamp)])
            return k + 1, k
        return k, k

    def run_stepped(self, n_periods: int, inputs: Sequence[TimedInput] = (),
                    progress: Optional[Progress] = None, until_ns: Optional[int] = None
                    ) -> int:
        """The node's loop period by period (a run under a fault scenario); as :meth:`run`.

        Each period is one call of the session's period step (which applies the
        scenario), its messages encoded as the node encodes them, and the scenario's
        starts and ends written to ``events`` at the stamp of the period they begin.
        """
        pending = sorted(inputs)
        i = 0
        done = 0
        published = 0
        s = self.session
        states, wrench, clock = fl.JointStateEncoder(), fl.WrenchEncoder(), fl.ClockEncoder()
        while done < n_periods and (until_ns is None or self.stamp_ns() < until_ns):
            i = self._apply_due(pending, i)
            if s.diverged or s.paused:
                break
            before = self.stamp_ns()
            values = s.step_period()
            self.write_fault_events(before)
            done += 1
            stamp = self.stamp_ns()
            if values is None:
                if self._clock:
                    self.write('clock', stamp, clock.encode(stamp))
                break
            v = values.tolist()
            self.write('gear_states', stamp, states.encode(stamp, v[stepper.POSITION],
                                                           v[stepper.VELOCITY]))
            if self.tf is not None:
                for tf_key, data in self.tf.messages(stamp, v[stepper.POSITION]):
                    self.write(tf_key, stamp, data)
            self.write('tire_wrench', stamp, wrench.encode(stamp, v[stepper.FORCE],
                                                           v[stepper.TORQUE]))
            if self._clock:
                self.write('clock', stamp, clock.encode(stamp))
            for key, data in s.rig_messages(stamp):
                self.write(key, stamp, data)
            published += 1
            if progress is not None and done % 1000 == 0:
                progress.update(s.sim.time_s)
        self.ran = done
        for item in pending[i:]:
            self.write(item.key, item.write_ns, item.data)
        return published

    def write_fault_events(self, log_ns: int) -> None:
        """Write the scenario's starts and ends the last period step made."""
        for fields in self.session.take_fault_events():
            fields = dict(fields)
            kind = fields.pop('event')
            self.write('events', log_ns, self._codec['events'].encode(
                msgs.event(kind, sim_time_s=fields['t_s'], **fields)))

    def _tf_rows(self, stamps: np.ndarray, positions: np.ndarray):
        """(stamps, rows) of the /tf messages of these periods; the statics are written."""
        due_stamps, rows = [], []
        for stamp, row in zip(stamps.tolist(), positions.tolist()):
            for key, data in self.tf.messages(stamp, row):
                if key == 'tf':
                    due_stamps.append(stamp)
                    rows.append(data)
                else:
                    self.write(key, stamp, data)
        size = self.tf.encoder.size
        return (np.asarray(due_stamps, dtype=np.int64),
                np.frombuffer(b''.join(rows), dtype=np.uint8).reshape(len(rows), size))

    def run_by_period(self, n_periods: int, inputs: Sequence[TimedInput] = (),
                      until_ns: Optional[int] = None) -> int:
        """The period-by-period loop of the node, with the scalar codec (the reference)."""
        pending = sorted(inputs)
        i = 0
        published = 0
        s = self.session
        for _ in range(n_periods):
            if until_ns is not None and self.stamp_ns() >= until_ns:
                break
            i = self._apply_due(pending, i)
            if s.diverged or s.paused:
                break
            before = self.stamp_ns()
            sample = s.run_period()
            if s.fault_events:
                self.write_fault_events(before)
            stamp = self.stamp_ns()
            if sample is not None:
                for key, message in s.sample_messages(stamp, sample):
                    self.write(key, stamp, self._codec[key].encode(message))
                    if key == 'gear_states' and self.tf is not None:
                        for tf_key, data in self.tf.messages(stamp, message['position']):
                            self.write(tf_key, stamp, data)
                for key, data in s.rig_messages(stamp):
                    self.write(key, stamp, data)
                published += 1
            if self._clock:
                self.write('clock', stamp, self._codec['clock'].encode(msgs.clock(stamp)))
        for item in pending[i:]:
            self.write(item.key, item.write_ns, item.data)
        return published


# recorded events --------------------------------------------------------------------------


def _event_of(codec, item: TimedInput) -> Dict[str, Any]:
    where = f'event at {item.log_ns} ns'
    try:
        text = codec.decode(item.data)['data']
        event = json.loads(text)
    except (ShimmyError, ValueError, RecursionError):
        raise RunFileError(f'{where} is not a JSON event message') from None
    if not isinstance(event, dict) or not isinstance(event.get('event'), str):
        raise RunFileError(f'{where} is not a JSON object with an "event" name')
    return event


def _number(values: Dict[str, Any], key: str, lo: float, hi: float, where: str) -> float:
    value = values.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RunFileError(f'{where}: {key} must be a number, got {brief(value)}')
    try:
        value = float(value)
    except OverflowError:
        value = math.inf
    if not (math.isfinite(value) and lo <= value <= hi):
        raise RunFileError(f'{where}: {key} = {brief(value)} is outside [{lo:g}, {hi:g}]')
    return value


_PARAMS = {p.name: p for p in NODE_PARAMS}


def check_setting(name: str, value: Any, where: str, error=RunFileError) -> Any:
    """A run setting's value checked against its declaration (type, range, choices).

    Unknown names pass unchanged; a bad value raises ``error`` naming it.
    """
    p = _PARAMS.get(name)
    if p is None:
        return value
    default = p.default
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(default, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if ok:
            try:
                value = float(value)
            except OverflowError:
                value = math.inf
            ok = math.isfinite(value)
    else:
        ok = isinstance(value, str) and len(value) <= 4096
    if not ok:
        raise error(f'{where}: {name} must be a {type(default).__name__}, got {brief(value)}')
    if p.limits is not None and not p.limits[0] <= value <= p.limits[1]:
        raise error(f'{where}: {name} = {brief(value)} is outside '
                    f'[{p.limits[0]:g}, {p.limits[1]:g}]')
    if p.choices is not None and value not in p.choices:
        raise error(f'{where}: {name} must be one of {", ".join(p.choices)}, got '
                    f'{brief(value)}')
    return value


def check_changes(changes: Dict[str, Any], where: str) -> None:
    """Names and value types of a recorded parameter change (values checked when applied)."""
    for name, value in changes.items():
        if not isinstance(name, str):
            raise RunFileError(f'{where}: a parameter name is {brief(name)}')
        if name.startswith('gear.'):
            if not isinstance(value, (bool, int, float, str)) or (
                    isinstance(value, str) and len(value) > 256):
                raise RunFileError(f'{where}: {brief(name)} = {brief(value)} is not a value')
        elif name in _PARAMS:
            check_setting(name, value, where)
        else:
            raise RunFileError(f'{where}: unknown parameter {brief(name)}')


# metadata -----------------------------------------------------------------------------------


def _points_to_text(values: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(values, dtype='<f8').tobytes()).decode('ascii')


def profile_points(profile: runway.RunwayProfile) -> Dict[str, Any]:
    """The exact points of a profile, for a run's metadata (base64 little-endian doubles)."""
    return {'encoding': POINTS_ENCODING, 'points': int(profile.distance_m.size),
            'distance_m': _points_to_text(profile.distance_m),
            'elevation_m': _points_to_text(profile.elevation_m)}


def profile_from_points(value: Any, source: Dict[str, Any], where: str) -> runway.RunwayProfile:
    """The profile a run's ``runway_points`` carries (checked before decoding)."""
    if not isinstance(value, dict) or value.get('encoding') != POINTS_ENCODING:
        raise RunFileError(f'{where}: runway_points must be {POINTS_ENCODING} points')
    n = value.get('points')
    if isinstance(n, bool) or not isinstance(n, int) or not 2 <= n <= runway.MAX_PROFILE_POINTS:
        raise RunFileError(f'{where}: runway_points.points = {brief(n)} is outside '
                           f'[2, {runway.MAX_PROFILE_POINTS}]')
    columns = []
    for key in ('distance_m', 'elevation_m'):
        text = value.get(key)
        if not isinstance(text, str) or len(text) != 4 * math.ceil(8 * n / 3):
            raise RunFileError(f'{where}: runway_points.{key} is not {n} encoded doubles')
        try:
            raw = base64.b64decode(text.encode('ascii'), validate=True)
        except (ValueError, UnicodeEncodeError):
            raise RunFileError(f'{where}: runway_points.{key} is not base64') from None
        columns.append(np.frombuffer(raw, dtype='<f8').astype(float))
    try:
        return runway.RunwayProfile(columns[0], columns[1], source)
    except ShimmyError as exc:
        raise RunFileError(f'{where}: runway_points: {exc}') from None


def run_metadata(session: GearSession, node: Dict[str, Any], epoch_ns: int,
                 topics: Dict[str, str], source: str, extra: Optional[dict] = None) -> dict:
    """The ``shimmy_ros`` metadata record of a run (the node writes the same keys).

    A profile that the run settings do not rebuild (a CSV, a ``runway_profile`` message)
    goes in as its points, so that a replay never needs (nor opens) the file it came from.
    """
    profile = session.base_profile
    meta = {'package_version': __version__, 'gear_parameters': session.params.to_dict(),
            'node_parameters': node, 'runway_profile': profile.source,
            'mode': source, 'topics': topics, 'model_step_s': session.sim.dt_s,
            'steps_per_period': session.steps_per_period,
            'initial_disturbance_rad': node.get('initial_disturbance_rad', 0.0),
            'epoch_ns': epoch_ns, 'period_s': session.period_s, 'start': session.snapshot()}
    if profile.source.get('kind') not in BUILT_IN_PROFILES:
        meta['runway_points'] = profile_points(profile)
    if session.faults is not None:
        meta['scenario'] = session.faults.scenario.to_dict()
    meta.update(extra or {})
    return meta


def _int(meta: Dict[str, Any], key: str, lo: int, hi: int, where: str) -> int:
    value = meta.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise RunFileError(f'{where}: {key} must be an integer in [{lo}, {hi}], got '
                           f'{brief(value)}')
    return value


def run_settings(meta: Dict[str, Any], where: str) -> Dict[str, Any]:
    """The recorded node parameters, each checked; missing ones take their defaults."""
    node = meta.get('node_parameters')
    if not isinstance(node, dict):
        raise RunFileError(f'{where}: node_parameters must be a mapping, got {brief(node)}')
    settings = dict(node)
    for name, default in defaults().items():
        settings[name] = check_setting(name, node[name], where) if name in node else default
    return settings


def _snapshot(meta: Dict[str, Any], where: str, n_states: int = N_STATES) -> Dict[str, Any]:
    start = meta.get('start')
    if not isinstance(start, dict):
        raise RunFileError(f'{where}: start must be a mapping, got {brief(start)}')
    where = f'{where} start'
    _int(start, 'steps', 0, MAX_PERIODS * MAX_STEPS_PER_PERIOD, where)
    _number(start, 'distance_m', -1e12, 1e12, where)
    state = start.get('state')
    if not isinstance(state, list) or len(state) != n_states or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
            for x in state):
        raise RunFileError(f'{where}: state must be {n_states} finite numbers, got '
                           f'{brief(state)}')
    if not isinstance(start.get('status'), str) or start['status'] not in Status.__members__:
        raise RunFileError(f'{where}: status must be one of {", ".join(Status.__members__)}, '
                           f'got {brief(start.get("status"))}')
    if start.get('external_speed_m_s') is not None:
        _number(start, 'external_speed_m_s', 0.0, 1000.0, where)
    schedule = start.get('schedule')
    names = [f.name for f in dataclasses.fields(SpeedSchedule)]
    if not isinstance(schedule, dict) or sorted(schedule) != sorted(names):
        raise RunFileError(f'{where}: schedule must have exactly {", ".join(names)}')
    if not isinstance(schedule['kind'], str):
        raise RunFileError(f'{where}: schedule kind must be a string')
    for name in names[1:]:
        _number(schedule, name, 0.0, 1000.0, where)
    try:
        SpeedSchedule(**schedule)
    except ShimmyError as exc:
        raise RunFileError(f'{where}: schedule: {exc}') from None
    return start


def session_from_run(run: RunFile, overrides: Sequence[str] = (),
                     gear: Optional[GearParameters] = None,
                     runway_csv: Optional[Path] = None) -> Tuple[GearSession, dict]:
    """A session in the state the recording started from (parameters optionally changed).

    Every metadata value used is checked; a bad one raises RunFileError naming it. The
    runway comes from the recorded points, the built-in kinds' settings, or ``runway_csv``
    (a path the user gives); never from a path in the recording.
    """
    where = f'{run.path} metadata'
    meta = run.run_metadata
    for key in ('gear_parameters', 'node_parameters', 'start', 'steps_per_period', 'epoch_ns'):
        if key not in meta:
            raise RunFileError(f'{run.path}: no {key!r} in its shimmy_ros metadata: not a '
                               f'run file of this version, cannot re-simulate')
    if gear is None:
        if not isinstance(meta['gear_parameters'], dict):
            raise RunFileError(f'{where}: gear_parameters must be a mapping')
        try:
            # a file of a version before tire_law: recorded with the paper's cubic law;
            # a plant other than the default is named by the mapping's 'model' key
            plant, gear = plants.from_recorded(meta['gear_parameters'], where)
        except ShimmyError as exc:
            raise RunFileError(str(exc)) from None
    else:
        plant = plants.plant_of(gear)
    params = plant.override(gear, overrides)
    node = run_settings(meta, where)
    steps = _int(meta, 'steps_per_period', 1, MAX_STEPS_PER_PERIOD, where)
    dt = _number(meta, 'model_step_s', *_PARAMS['model_step_s'].limits, where)
    period = dt * steps
    if abs(period * node['publish_rate_hz'] - 1.0) > 1e-6:
        raise RunFileError(f'{where}: steps_per_period {steps} x model_step_s {dt!r} does not '
                           f'match publish_rate_hz {node["publish_rate_hz"]!r}')
    if 'period_s' in meta and not (isinstance(meta['period_s'], float)
                                   and abs(meta['period_s'] - period) <= 1e-12 * period):
        raise RunFileError(f'{where}: period_s {brief(meta["period_s"])} is not '
                           f'{steps} x {dt!r} s')
    _int(meta, 'epoch_ns', 0, fl.MAX_STAMP_NS, where)
    topics = meta.get('topics')
    if not isinstance(topics, dict) or not all(isinstance(k, str) and isinstance(v, str)
                                               for k, v in topics.items()):
        raise RunFileError(f'{where}: topics must map names to topics')
    start = _snapshot(meta, where, plant.n_states)
    source = meta.get('runway_profile')
    source = dict(source) if isinstance(source, dict) else {'kind': 'unknown'}
    if runway_csv is not None:
        profile = runway.from_csv(runway_csv)
    elif 'runway_points' in meta:
        profile = profile_from_points(meta['runway_points'], source, where)
    elif node['runway.kind'] in BUILT_IN_PROFILES and source.get('kind') in (
            node['runway.kind'], 'unknown'):
        profile = runway.from_settings(node)
    else:
        raise RunFileError(f'{run.path}: the recording does not carry its runway profile '
                           f'points (runway.kind {node["runway.kind"]!r}, profile '
                           f'{brief(source.get("kind"))}): pass the profile with --runway-csv')
    try:
        session = plant.new_session(params, SpeedSchedule.from_settings(node), profile, dt,
                                    steps, 0.0)
        session.configure_rig(node)
        if 'scenario' in meta:
            session.set_scenario(Scenario.from_data(meta['scenario'], f'{where} scenario'))
        session.restore(start)
    except ShimmyError as exc:
        raise RunFileError(f'{where} start: {exc}') from None
    return session, dict(meta, node_parameters=node)


def recorded_inputs(run: RunFile, topics: Dict[str, str],
                    epoch_ns: Optional[int] = None) -> List[TimedInput]:
    """The inputs of a recording (velocity, runway profile, events), in recorded order.

    With the run's ``epoch_ns``, each ``timebase`` event comes due at the simulated time it
    records (``sim_time_s``) in the time base before it: the node logs the event at the
    stamp of the first period it describes, in the new time base, while a replay stamps
    with the base it has until it applies the event. Files whose events were logged in the
    old base come due at the same time; an event without a usable ``sim_time_s`` keeps its
    log time.
    """
    items = []
    for key in INPUT_KEYS:
        name = topics.get(key)
        if name is None or name not in run.channels:
            continue
        channel = run.channels[name]
        for (log_ns, data), seq in zip(channel.messages, channel.sequences):
            items.append(TimedInput(log_ns, seq, key, data))
    items.sort()
    if epoch_ns is None:
        return items
    codec = MessageLibrary().codec(msgs.STRING)
    epoch = int(epoch_ns)
    due = []
    for item in items:
        event = None
        if item.key == 'events':
            try:
                event = json.loads(codec.decode(item.data)['data'])
            except (ShimmyError, ValueError, RecursionError, TypeError, KeyError):
                event = None
        if isinstance(event, dict) and event.get('event') == 'timebase':
            sim, new = event.get('sim_time_s'), event.get('epoch_ns')
            if isinstance(sim, float) and math.isfinite(sim) and sim >= 0.0 and \
                    isinstance(new, int) and not isinstance(new, bool):
                at = epoch + int(round(sim * 1e9))
                if at != item.log_ns:
                    item = TimedInput(at, item.order, item.key, item.data, item.log_ns)
                epoch = new
        due.append(item)
    return sorted(due)


def replay_bounds(run: RunFile, topics: Dict[str, str]) -> Tuple[int, int]:
    """(stamp of the last recorded state, most periods a replay may need to reach it).

    Simulated time only advances in periods that publish a state (pause and divergence
    stop it), so reaching the last state never takes more periods than the recording holds
    states and inputs: log times that claim more are damage or forgery, not a run to
    simulate for ever.
    """
    states = run.channels.get(topics.get('gear_states', ''))
    last = states.last_log_ns if states is not None and states.last_log_ns is not None else None
    inputs = sum(run.channels[name].count for key, name in topics.items()
                 if key in INPUT_KEYS and name in run.channels)
    count = states.count if states is not None else 0
    return (last if last is not None else -1), min(count + inputs + 16, MAX_PERIODS)


def resimulate(run: RunFile, out_path: Path, overrides: Sequence[str] = (),
               progress: bool = True, runway_csv: Optional[Path] = None,
               stats: Optional[dict] = None) -> Tuple[Path, int]:
    """Re-run a recording's inputs through the model into a new run file.

    The replay runs until its stamps reach the recording's last state (or the model
    diverged for good). ``stats``, when given, receives the rejected inputs by kind.
    """
    session, meta = session_from_run(run, overrides, runway_csv=runway_csv)
    topics = {key: name for key, name in meta['topics'].items()
              if key in OUTPUT_KEYS + INPUT_KEYS}
    if 'gear_states' not in topics or 'tire_wrench' not in topics:
        raise RunFileError(f'{run.path} metadata: topics must name gear_states and tire_wrench')
    until_ns, bound = replay_bounds(run, topics)
    library = MessageLibrary()
    new_meta = dict(meta, resimulated_from=str(run.path), overrides=list(overrides),
                    gear_parameters=session.params.to_dict(), package_version=__version__)
    if runway_csv is not None:
        new_meta['runway_profile'] = session.sim.profile.source
        new_meta['runway_points'] = profile_points(session.sim.profile)
    writer = RunWriter(out_path, new_meta, library, exclusive_suffix=False, flush_clock='log')
    try:
        engine = RunEngine(session, meta['node_parameters'], meta['epoch_ns'], writer, topics,
                           library)
        span = max(0, until_ns - engine.stamp_ns()) * 1e-9
        bar = Progress.simulated(span, 'resimulating', progress)
        published = engine.run(bound, recorded_inputs(run, topics, meta['epoch_ns']), bar,
                               until_ns=until_ns)
        bar.close(session.sim.time_s)
    finally:
        writer.close()
    if engine.ran >= bound and engine.stamp_ns() < until_ns and not session.diverged:
        raise RunFileError(f'{run.path}: its last state is logged at {until_ns} ns, beyond '
                           f'what its {bound} states and inputs can cover: the log times are '
                           f'damaged (the {plural(published, "period")} re-simulated are in '
                           f'{out_path})')
    if stats is not None:
        stats['rejections'] = dict(session.rejections)
        stats['periods'] = engine.ran
        stats['diverged_at_s'] = session.diverged_at_s if session.diverged else None
    return writer.path, published
