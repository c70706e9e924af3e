"""Offline analysis of run files: time series, shimmy metrics, verdicts, comparisons.

Per run: the speed range; the peak shimmy angle; growth rate and dominant frequency of the
shimmy mode (from the peaks of psi over the final stretch at nearly constant speed, the
same estimator as the stability tests use); the verdict of each second and of the run's
end, and the onset of self-excited growth, both by :mod:`verdict` (the node's logic, with
the closed-loop analysis when the run's controller closed the loop); the analysed critical
velocity beside them. A run with an actuator in the loop (issue 10) also gives the
commanded and the applied strut-axis moment next to psi.
"""

import collections
import dataclasses
import json
import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple
import warnings

import numpy as np

from shimmy_ros.core import plants
from shimmy_ros.core.analysis import oscillation
from shimmy_ros.core.analysis import verdict as verdicts
from shimmy_ros.core.errors import brief, RunFileError, ShimmyError
from shimmy_ros.core.formats import fixed_layout as fl
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.formats.mcap_io import decode_run_metadata, RunScan, TruncatedRunWarning
from shimmy_ros.core.run.settings import defaults

#: A final stretch counts as constant speed while the speed stays within this fraction.
CONSTANT_SPEED_TOLERANCE = 0.01
#: Most fault events a report keeps of one run (a scenario has at most 100 events).
MAX_FAULTS = 400
#: The growth estimate skips the first part of the stretch (transients of other modes), s.
SKIP_S = 0.5
#: The growth estimate uses only the small-amplitude (linear) part of a growing response:
#: beyond this |psi| the tire force saturates and the growth slows, rad (about 1 deg).
LINEAR_LIMIT_RAD = verdicts.LINEAR_RANGE_RAD


@dataclasses.dataclass
class RunSeries:
    """The time series of a run (time from its first state, SI units)."""

    name: str
    time_s: np.ndarray
    psi_rad: np.ndarray
    delta_rad: np.ndarray
    speed_m_s: np.ndarray
    lateral_force_n: np.ndarray
    diverged: bool
    meta: Dict[str, Any]
    #: actuator commands (log time from the first state, s; torque.z, N m), if any
    command_time_s: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    command_nm: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    #: the moment the actuator applied (stamp from the first state, s; N m), if recorded
    applied_time_s: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    applied_nm: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    #: the fault scenario's events: (name, start, end or None while still active), s from
    #: the first state (their log times)
    fault_spans: List[Tuple[str, float, Optional[float]]] = dataclasses.field(
        default_factory=list)


class _Channel:
    """What the report keeps of one channel while streaming: a few numbers per message.

    Messages are analysed in (log time, sequence) order, as the recording is read back; a
    channel found in that order already (every run file of this package) is not sorted.
    Channels without columns (clock, diagnostics) keep only their count and newest time.
    """

    def __init__(self, topic: str, type_name: str):
        self.topic = topic
        self.type_name = type_name
        self.log: List[np.ndarray] = []
        self.seq: List[np.ndarray] = []
        self.columns: Dict[str, List[np.ndarray]] = collections.defaultdict(list)
        self.count = 0
        self.last_log: Optional[int] = None
        self._last_key: Optional[tuple] = None
        self.ordered = True
        self.error: Optional[str] = None
        self.diverged = False
        #: gear states without a ``wheel`` joint (their speed comes from the metadata)
        self.no_wheel = False
        #: events that change the speed source or the time base (speed_of_schedule)
        self.speed_events: List[str] = []
        self.faults: List[Tuple[int, str, str]] = []    # (log ns, start/end, fault name)

    def add(self, log: np.ndarray, seq: np.ndarray, **columns: np.ndarray) -> None:
        if log.size == 0:
            return
        if columns:
            for key, value in columns.items():
                self.columns[key].append(value)
            self.log.append(log)
            self.seq.append(seq)
            if self.ordered:
                later = (log[1:] > log[:-1]) | ((log[1:] == log[:-1]) & (seq[1:] > seq[:-1]))
                first = (int(log[0]), int(seq[0]))
                if not later.all() or (self._last_key is not None and first <= self._last_key):
                    self.ordered = False
                self._last_key = (int(log[-1]), int(seq[-1]))
        self.count += log.size
        newest = int(log.max())
        self.last_log = newest if self.last_log is None else max(self.last_log, newest)

    def sorted_columns(self) -> Dict[str, np.ndarray]:
        """Every column in (log time, sequence) order."""
        out = {key: np.concatenate(parts) for key, parts in self.columns.items()}
        self.columns.clear()
        if not self.ordered:
            order = np.lexsort((np.concatenate(self.seq), np.concatenate(self.log)))
            out = {key: value[order] for key, value in out.items()}
        self.log, self.seq = [], []
        return out


_WANTED = (msgs.JOINT_STATE, msgs.WRENCH_STAMPED, msgs.CLOCK, msgs.DIAGNOSTIC_ARRAY,
           msgs.STRING, msgs.TWIST_STAMPED)


def _joint_states(channel: _Channel, batch, select: np.ndarray, codec) -> None:
    layout = fl.joint_state_layout()
    fits = batch.data_length[select] == layout.size
    stamps = np.zeros(select.size, dtype=np.int64)
    values = np.zeros((select.size, 3))
    ok = np.zeros(select.size, dtype=bool)
    if fits.any():
        decoded, good = layout.decode_rows(batch.rows(select[fits], layout.size))
        where = np.flatnonzero(fits)
        ok[where] = good
        stamps[where] = fl.stamps_ns(decoded)
        values[where, 0] = decoded['position'][:, 0]
        values[where, 1] = decoded['position'][:, 1]
        values[where, 2] = decoded['velocity'][:, 5]
    for k in np.flatnonzero(~ok).tolist():       # another layout: the scalar codec
        try:
            m = codec.decode(batch.payload(int(select[k])))
            names = m['name']
            stamps[k] = msgs.stamp_to_ns(m['header']['stamp'])
            # a plant without lateral bending has none (delta = 0); without a wheel joint
            # the speed is the run's recorded schedule (NaN here: speed_of_schedule)
            values[k] = (m['position'][names.index('psi')],
                         m['position'][names.index('delta')] if 'delta' in names else 0.0,
                         m['velocity'][names.index('wheel')] if 'wheel' in names else math.nan)
            channel.no_wheel = channel.no_wheel or 'wheel' not in names
        except (ShimmyError, ValueError, IndexError) as exc:
            channel.error = channel.error or f'a {msgs.JOINT_STATE} message is not a gear ' \
                f'state ({type(exc).__name__}: {exc})'
    channel.add(batch.log_time[select], batch.sequence[select], stamp=stamps,
                psi=values[:, 0], delta=values[:, 1], wheel=values[:, 2])


def _wrenches(channel: _Channel, batch, select: np.ndarray, codec) -> None:
    layout = fl.wrench_layout()
    fits = batch.data_length[select] == layout.size
    force = np.zeros(select.size)
    torque = np.zeros(select.size)
    stamps = np.zeros(select.size, dtype=np.int64)
    ok = np.zeros(select.size, dtype=bool)
    if fits.any():
        decoded, good = layout.decode_rows(batch.rows(select[fits], layout.size))
        where = np.flatnonzero(fits)
        ok[where] = good
        force[where] = decoded['force'][:, 1]
        torque[where] = decoded['torque'][:, 2]
        stamps[where] = fl.stamps_ns(decoded)
    for k in np.flatnonzero(~ok).tolist():       # another frame: the scalar codec
        try:
            m = codec.decode(batch.payload(int(select[k])))
            force[k] = m['wrench']['force']['y']
            torque[k] = m['wrench']['torque']['z']
            stamps[k] = msgs.stamp_to_ns(m['header']['stamp'])
        except ShimmyError as exc:
            channel.error = channel.error or f'a {msgs.WRENCH_STAMPED} message: {exc}'
    channel.add(batch.log_time[select], batch.sequence[select], force=force, torque=torque,
                stamp=stamps, logged=batch.log_time[select].astype(np.int64))


def _diagnostics(channel: _Channel, batch, select: np.ndarray, codec) -> None:
    for k in select.tolist():
        try:
            for status in codec.decode(batch.payload(k))['status']:
                values = {kv['key']: kv['value'] for kv in status['values']}
                channel.diverged = channel.diverged or values.get('verdict') == 'diverged'
        except ShimmyError:
            pass
    channel.add(batch.log_time[select], batch.sequence[select])


def _events(channel: _Channel, batch, select: np.ndarray, codec) -> None:
    for k in select.tolist():
        try:
            event = json.loads(codec.decode(batch.payload(k))['data'])
        except (ShimmyError, ValueError, RecursionError, TypeError):
            continue
        if isinstance(event, dict) and event.get('event') in SPEED_EVENTS and \
                len(channel.speed_events) < MAX_FAULTS and (
                    event['event'] != 'parameters' or any(
                        str(key).startswith('velocity') for key in (
                            event.get('changes') if isinstance(event.get('changes'), dict)
                            else {'velocity': None}))):
            channel.speed_events.append(event['event'])
        channel.diverged = channel.diverged or (
            isinstance(event, dict) and event.get('event') == 'diverged')
        if isinstance(event, dict) and event.get('event') in ('fault_start', 'fault_end') \
                and isinstance(event.get('fault'), str) and len(channel.faults) < MAX_FAULTS:
            channel.faults.append((int(batch.log_time[k]), event['event'],
                                   event['fault'][:100]))
    channel.add(batch.log_time[select], batch.sequence[select])


def _choose(channels: Dict[int, _Channel], topics: Any, key: str,
            by_type: bool = True) -> Optional[_Channel]:
    """The channel of a role: the metadata's topic, else (``by_type``) the first of its type."""
    by_topic: Dict[str, _Channel] = {}
    for channel in channels.values():
        by_topic.setdefault(channel.topic, channel)
    if isinstance(topics, dict) and isinstance(topics.get(key), str) and \
            topics[key] in by_topic:
        return by_topic[topics[key]]
    if not by_type:
        return None
    for channel in by_topic.values():              # a file from elsewhere: match the type
        if channel.type_name == msgs.TOPICS[key].type_name:
            return channel
    return None


def _positive(value: Any) -> Optional[float]:
    if isinstance(value, float) and math.isfinite(value) and value > 0:
        return value
    if isinstance(value, int) and not isinstance(value, bool) and 0 < value < 2 ** 53:
        return float(value)
    return None


def _scan_run(path: Path, library: Optional[MessageLibrary], report,
              each_batch=None) -> tuple:
    """One pass over a run file: (scan, channels), the channels holding what was read.

    ``each_batch(scan, channels)`` is called after every batch (it may take the columns
    away).
    """
    library = library or MessageLibrary()
    scan = RunScan(path)
    channels: Dict[int, _Channel] = {}
    readers = {msgs.JOINT_STATE: _joint_states, msgs.WRENCH_STAMPED: _wrenches,
               msgs.DIAGNOSTIC_ARRAY: _diagnostics, msgs.STRING: _events}
    for batch in scan.batches():
        ids = batch.channel
        for cid in np.unique(ids).tolist():
            recorded = scan.channels.get(cid)
            if recorded is None:
                scan.unknown_channel_messages += int(np.count_nonzero(ids == cid))
                continue
            if recorded.type_name not in _WANTED:
                continue
            if recorded.type_name == msgs.STRING:          # only the run's own events
                named = decode_run_metadata(scan.metadata).get('topics')
                if not isinstance(named, dict) or named.get('events') != recorded.topic:
                    continue
            channel = channels.get(cid)
            if channel is None:
                channel = channels[cid] = _Channel(recorded.topic, recorded.type_name)
            select = np.flatnonzero(ids == cid)
            read = readers.get(channel.type_name)
            if read is None:
                channel.add(batch.log_time[select], batch.sequence[select])
            else:
                read(channel, batch, select, library.codec(channel.type_name))
        if each_batch is not None:
            each_batch(scan, channels)
    for text in scan.warnings():
        if report is None:
            warnings.warn(text, TruncatedRunWarning, stacklevel=3)
        else:
            report(text)
    return scan, channels


def _roles(path: Path, scan, channels, report):
    """(metadata, topics, the gear_states channel, wheel radius or None) of a scanned run."""
    meta = decode_run_metadata(scan.metadata)
    topics = meta.get('topics', {})
    states = _choose(channels, topics, 'gear_states')
    if states is None:
        raise RunFileError(f'{path}: no sensor_msgs/msg/JointState gear_states channel')
    if states.error:
        raise RunFileError(f'{path}: {states.error}')
    radius = _radius(meta)
    if states.no_wheel:
        _check_schedule(path, meta, channels, topics)
    elif radius is None and meta:
        message = f'{path}: its metadata has no usable wheel_radius_m: speeds are wheel rates'
        report(message) if report is not None else warnings.warn(message, TruncatedRunWarning)
    return meta, topics, states, radius


#: Events after which the recorded start schedule no longer gives a run's speed (a
#: ``parameters`` event counts when it changes a ``velocity*`` setting).
SPEED_EVENTS = ('parameters', 'reset', 'timebase')


def speed_schedule(meta: Dict[str, Any]):
    """(SpeedSchedule, epoch ns) of the run's start (its metadata's ``start``), or None.

    An external speed held at the start (``external_speed_m_s``) is a constant schedule.
    """
    from shimmy_ros.core.run.session import SpeedSchedule
    start = meta.get('start')
    if not isinstance(start, dict) or not isinstance(start.get('schedule'), dict):
        return None
    try:
        schedule = SpeedSchedule(**start['schedule'])
        external = start.get('external_speed_m_s')
        if external is not None:
            schedule = dataclasses.replace(schedule, kind='constant',
                                           constant_m_s=float(external))
    except (ShimmyError, TypeError, ValueError):
        return None
    epoch = meta.get('epoch_ns', 0)
    return schedule, int(epoch) if isinstance(epoch, int) and not isinstance(epoch, bool) \
        else 0


def _check_schedule(path, meta, channels, topics) -> None:
    """Refuse (one line) a run without a wheel joint whose speed the schedule does not give."""
    gear = meta.get('gear_parameters')
    plant = gear.get('model') if isinstance(gear, dict) else None
    what = f'{path}: its gear_states have no wheel joint (model {brief(plant)})'
    found = speed_schedule(meta)
    if found is None:
        raise RunFileError(f'{what} and its metadata records no start speed schedule: no '
                           'speed to report')
    velocity = _choose(channels, topics, 'velocity', by_type=False)
    if velocity is not None and velocity.count:
        raise RunFileError(f'{what} and {velocity.count} velocity messages set its speed: '
                           'the report reads the speed of such a run only from its schedule')
    events = _choose(channels, topics, 'events', by_type=False)
    moved = [] if events is None else [
        e for e in events.speed_events if found[0].kind != 'constant' or e == 'parameters']
    if moved:
        raise RunFileError(f'{what} and a {moved[0]!r} event changed its speed schedule or '
                           'time base: the report reads the speed only from the start schedule')


def speed_of_schedule(columns: Dict[str, np.ndarray], scale: float,
                      schedule) -> np.ndarray:
    """The speed of each gear state: wheel rate x radius, or the schedule where NaN.

    Gear states without a ``wheel`` joint (plants without a wheel radius) carry NaN; their
    speed is the recorded start schedule at the state's simulated time (stamp - epoch).
    """
    speed = columns['wheel'] * scale
    gaps = np.isnan(speed)
    if schedule is not None and gaps.any():
        sched, epoch = schedule
        speed[gaps] = sched.speeds_at((columns['stamp'][gaps] - epoch).astype(float) * 1e-9)
    return speed


def _radius(meta) -> Optional[float]:
    gear = meta.get('gear_parameters')
    return _positive(gear.get('wheel_radius_m')) if isinstance(gear, dict) else None


def _diverged(channels, topics, meta, last_state_s: Optional[float]) -> bool:
    """Whether the run diverged: its events or diagnostics say so, or the clock ran on."""
    diverged = False
    clock = _choose(channels, topics, 'clock')
    if clock is not None and last_state_s is not None and clock.count:
        # states stop at a divergence while the clock runs on
        period = meta.get('period_s', 0.0)
        period = float(period) if _positive(period) else 0.0
        diverged = clock.last_log * 1e-9 > last_state_s + 2.5 * period
    for key in ('diagnostics', 'events'):
        channel = _choose(channels, topics, key)
        if channel is not None:
            diverged = diverged or channel.diverged
    return bool(diverged)


def load_series(path: Path, library: Optional[MessageLibrary] = None,
                report=None) -> RunSeries:
    """Read a run file into time series, streaming (a truncated file up to its last chunk).

    Only what the analysis needs is kept (per gear state: stamp, psi, delta, wheel rate; per
    wrench: the lateral force), decoded chunk by chunk with the fixed layouts, so memory and
    time grow with the file's length at a few tens of bytes per message (for a report in
    memory flat in the run's length, :func:`summarize_file`). ``report`` receives the
    warnings' texts; without it they are issued as TruncatedRunWarning.
    """
    scan, channels = _scan_run(path, library, report)
    meta, topics, states, radius = _roles(path, scan, channels, report)
    columns = states.sorted_columns()
    t = columns['stamp'].astype(float) * 1e-9
    speed = speed_of_schedule(columns, radius or 1.0, speed_schedule(meta))
    wrench = _choose(channels, topics, 'tire_wrench')
    force = wrench.sorted_columns()['force'] if wrench is not None and wrench.count else \
        np.zeros(0)
    diverged = _diverged(channels, topics, meta, float(t[-1]) if t.size else None)
    t0 = int(columns['stamp'][0]) if t.size else 0
    if t.size:
        t = t - t[0]
    n = min(force.size, t.size)
    rig = {}
    for key, time_column in (('actuator_command', 'logged'), ('actuator_applied', 'stamp')):
        channel = _choose(channels, topics, key, by_type=False)
        if channel is not None and channel.count and not channel.error:
            cols = channel.sorted_columns()
            rig[key] = ((cols[time_column] - t0) * 1e-9, cols['torque'])
    empty = (np.zeros(0), np.zeros(0))
    command, applied = rig.get('actuator_command', empty), rig.get('actuator_applied', empty)
    events = _choose(channels, topics, 'events', by_type=False)
    return RunSeries(Path(path).name, t, columns['psi'], columns['delta'], speed,
                     force[:n] if n else np.zeros(0), bool(diverged), meta,
                     command[0], command[1], applied[0], applied[1],
                     fault_spans(events.faults if events is not None else [], t0))


def fault_spans(faults: List[Tuple[int, str, str]], t0_ns: int
                ) -> List[Tuple[str, float, Optional[float]]]:
    """(name, start, end) of each fault interval from its start and end events, s from t0.

    An event still active at the end of the file has end None.
    """
    spans: List[Tuple[str, float, Optional[float]]] = []
    open_at: Dict[str, int] = {}
    for log_ns, what, name in sorted(faults):
        t = (log_ns - t0_ns) * 1e-9
        if what == 'fault_start':
            open_at[name] = len(spans)
            spans.append((name, t, None))
        elif name in open_at:
            i = open_at.pop(name)
            spans[i] = (name, spans[i][1], t)
    return spans


class _Unordered(Exception):
    """A channel the report uses is not in (log time, sequence) order in the file."""


_ROLES = ('gear_states', 'tire_wrench', 'actuator_command', 'actuator_applied')


def summarize_file(path: Path, library: Optional[MessageLibrary] = None,
                   report=None) -> Dict[str, Any]:
    """:func:`summarize` of a run file, in memory flat in the run's length.

    The file is read once, keeping nothing per message, through a
    :class:`~shimmy_ros.core.analysis.run_stream.RunReduction` that guesses the final
    stretch at constant speed; where the guess does not hold (a run that ends accelerating),
    or the channels' roles became known only later in the file, it is read twice (first for
    its last speed). A file whose report channels are out of order (none of this package's)
    is read into memory instead (:func:`load_series`). ``report`` as for
    :func:`load_series`.
    """
    library = library or MessageLibrary()
    reduction, measurements = _reduction(None)
    fixed: Dict[str, Any] = {}         # the roles, scale and first stamp used while streaming

    def drop(channels):
        for channel in channels.values():
            channel.columns.clear()
            channel.log, channel.seq = [], []

    def stream(scan, channels):
        if fixed.get('late'):            # read twice instead: keep nothing now
            drop(channels)
            return
        if not fixed:
            meta = decode_run_metadata(scan.metadata)
            topics = meta.get('topics', {})
            states = _choose(channels, topics, 'gear_states')
            if states is None or not states.columns or states.error:
                if any(c.columns for c in channels.values()):
                    fixed['late'] = True
                drop(channels)
                return
            fixed['roles'] = {key: _choose(channels, topics, key,
                                           by_type=key in ('gear_states', 'tire_wrench'))
                              for key in _ROLES}
            fixed['scale'] = _radius(meta) or 1.0
            fixed['schedule'] = speed_schedule(meta)
            fixed['t0'] = None
        for key, channel in fixed['roles'].items():
            if channel is None or not channel.columns or not channel.ordered:
                continue
            columns = channel.sorted_columns()
            if key == 'gear_states':
                if fixed['t0'] is None:
                    fixed['t0_ns'] = int(columns['stamp'][0])
                    fixed['t0'] = float(columns['stamp'][0]) * 1e-9
                fixed['last_stamp'] = int(columns['stamp'][-1])
                reduction.states(columns['stamp'].astype(float) * 1e-9 - fixed['t0'],
                                 columns['psi'], speed_of_schedule(columns, fixed['scale'],
                                                                   fixed['schedule']))
            elif key == 'tire_wrench':
                reduction.force(columns['force'])
            elif key == 'actuator_command':
                reduction.commanded(columns['torque'])
                reduction.command_stamps(columns['logged'])
            else:
                reduction.applied_moments(columns['torque'])
        for channel in channels.values():     # the others: counts and flags only
            if channel.ordered:
                channel.columns.clear()
                channel.log, channel.seq = [], []
    scan, channels = _scan_run(path, library, report, stream)
    meta, topics, states, radius = _roles(path, scan, channels, report)
    roles = {key: _choose(channels, topics, key, by_type=key in ('gear_states', 'tire_wrench'))
             for key in _ROLES}
    held = (fixed and not fixed.get('late') and fixed['t0'] is not None
            and all(roles[k] is fixed['roles'][k] for k in _ROLES)
            and (radius or 1.0) == fixed['scale'] and reduction.exact()
            and all(c is None or (c.ordered and (k in ('gear_states', 'tire_wrench')
                                                 or not c.error)) for k, c in roles.items()))
    if not held:
        return _two_passes(path, library, lambda text: None)
    diverged = _diverged(channels, topics, meta, float(fixed['last_stamp']) * 1e-9)
    return _summary(Path(path).name, reduction, diverged, meta, measurements,
                    reduction.commands_s(fixed['t0_ns']))


def _two_passes(path: Path, library: MessageLibrary, report) -> Dict[str, Any]:
    """:func:`summarize_file` reading the file twice.

    First its channels, metadata and last speed, then the reductions against that speed.
    """
    ends = {}

    def last_rows(scan, channels):
        for cid, channel in channels.items():
            if channel.columns:
                columns = channel.sorted_columns()
                if 'stamp' in columns and columns['stamp'].size:
                    first = ends.get(cid, (None,))[0]
                    ends[cid] = (columns['stamp'][0] if first is None else first,
                                 {k: v[-1] for k, v in columns.items()})
    scan, channels = _scan_run(path, library, report, last_rows)
    meta, topics, states, radius = _roles(path, scan, channels, report)
    role = {key: _choose(channels, topics, key, by_type=key in ('gear_states', 'tire_wrench'))
            for key in _ROLES}
    if any(c is not None and not c.ordered for c in role.values()):
        return summarize(load_series(path, library, report=lambda text: None))
    usable = {key: c for key, c in role.items() if c is not None and c.count and (
        key in ('gear_states', 'tire_wrench') or not c.error)}     # as load_series takes them
    cids = {key: next(cid for cid, c in channels.items() if c is usable[key]) for key in usable}
    state_id = cids.get('gear_states')
    if state_id not in ends:
        return summarize(load_series(path, library, report=lambda text: None))
    first_stamp, last = ends[state_id]
    diverged = _diverged(channels, topics, meta, float(last['stamp']) * 1e-9)
    scale = radius or 1.0
    schedule = speed_schedule(meta)
    reduction, measurements = _reduction(float(speed_of_schedule(
        {k: np.array([last[k]]) for k in ('wheel', 'stamp')}, scale, schedule)[0]))
    t0 = float(first_stamp) * 1e-9

    def feed(scan, channels):
        for key, cid in cids.items():
            channel = channels.get(cid)
            if channel is None or not channel.columns:
                continue
            if not channel.ordered:
                raise _Unordered(key)
            columns = channel.sorted_columns()
            if key == 'gear_states':
                reduction.states(columns['stamp'].astype(float) * 1e-9 - t0, columns['psi'],
                                 speed_of_schedule(columns, scale, schedule))
            elif key == 'tire_wrench':
                reduction.force(columns['force'])
            elif not channel.error and key == 'actuator_command':
                reduction.commanded(columns['torque'])
                reduction.command_stamps(columns['logged'])
            elif not channel.error:
                reduction.applied_moments(columns['torque'])
        for channel in channels.values():     # the others: counts and flags only
            channel.columns.clear()
            channel.log, channel.seq = [], []
    try:
        _scan_run(path, library, lambda text: None, feed)
    except _Unordered:
        return summarize(load_series(path, library, report=lambda text: None))
    return _summary(Path(path).name, reduction, diverged, meta, measurements,
                    reduction.commands_s(int(first_stamp)))


def envelope(time_s: np.ndarray, signal: np.ndarray):
    """Peaks of |signal|: (times, values)."""
    from scipy.signal import find_peaks
    y = np.abs(signal)
    idx, _ = find_peaks(y)
    return time_s[idx], y[idx]


def onset_speed(time_s: np.ndarray, speed_m_s: np.ndarray, psi_rad: np.ndarray
                ) -> Optional[float]:
    """The speed where the envelope of psi stops shrinking (its minimum), m/s, or None.

    In a slow speed sweep through the onset on a flat runway d(log envelope)/dt is the
    growth rate at the current speed, so the envelope is smallest where the growth rate
    crosses zero: a measurement of the critical velocity that uses no analysis (tests
    check the analysis with it). None unless the envelope ends clearly (2x) above its
    minimum. On a rough runway the runway's response hides the minimum: a run's onset, as
    shimmy_report gives it, is :func:`verdict.onset`.
    """
    te, ye = envelope(time_s, psi_rad)
    if ye.size <= 4:
        return None
    k = int(np.argmin(ye[1:])) + 1
    if k < ye.size - 2 and ye[-1] > 2.0 * ye[k]:
        return float(np.interp(te[k], time_s, speed_m_s))
    return None


def linear_analysis(meta: Dict[str, Any]) -> Optional[verdicts.LinearAnalysis]:
    """The stability analysis of a recorded run (closed loop if its controller closed it).

    From the metadata's gear parameters and node parameters (an offline closed loop's
    ``damper`` record gives the gain of files written before the node parameter
    ``actuator.controller_gain_nm_s_per_rad``); None for a file without usable ones.
    """
    gear = meta.get('gear_parameters')
    node = meta.get('node_parameters')
    if not isinstance(gear, dict):
        return None
    try:          # (a plant other than the default is named by its 'model' key)
        plant, params = plants.from_recorded(gear, "the run's gear_parameters")
    except (ShimmyError, TypeError, ValueError):
        return None
    settings = defaults()
    if isinstance(node, dict):
        settings.update(node)
    damper = meta.get('damper')
    if isinstance(damper, dict) and not settings.get('actuator.controller_gain_nm_s_per_rad'):
        settings['actuator.controller_gain_nm_s_per_rad'] = damper.get('gain_nm_s_per_rad', 0.0)
    try:
        return plant.linear_analysis(params, settings)
    except (ShimmyError, KeyError, TypeError, ValueError, ZeroDivisionError):
        return None


def forced(meta: Dict[str, Any]) -> bool:
    """True unless the run's runway was flat (a profile with elevation forces a response)."""
    profile = meta.get('runway_profile')
    return not (isinstance(profile, dict) and profile.get('kind') == 'flat')


def summarize(series: RunSeries) -> Dict[str, Any]:
    """The per-run report (JSON-ready)."""
    v = series.speed_m_s
    reduction, measurements = _reduction(float(v[-1]) if v.size else 0.0)
    reduction.states(series.time_s, series.psi_rad, v)
    reduction.force(series.lateral_force_n)
    reduction.commanded(series.command_nm)
    reduction.applied_moments(series.applied_nm)
    return _summary(series.name, reduction, series.diverged, series.meta, measurements,
                    series.command_time_s)


def _reduction(final_speed_m_s: Optional[float]):
    """(a RunReduction for the report, the list its verdict windows' measurements go to).

    The windows are the node's: every second, the last WINDOW_S of the run
    (:func:`verdict.run_verdicts` on whole arrays).
    """
    from shimmy_ros.core.analysis.run_stream import RunReduction
    measurements: List[verdicts.Measurement] = []
    reduction = RunReduction(final_speed_m_s, CONSTANT_SPEED_TOLERANCE, LINEAR_LIMIT_RAD,
                             SKIP_S, tail_s=verdicts.WINDOW_S,
                             on_window=lambda t, psi, v: measurements.append(
                                 verdicts.measured(t, psi, v)))
    return reduction, measurements


def _summary(name: str, reduction, diverged: bool, meta: Dict[str, Any],
             measurements: List['verdicts.Measurement'],
             command_time_s: np.ndarray) -> Dict[str, Any]:
    """The per-run report from a run's reductions (run_stream.RunReduction).

    ``measurements``: its report windows' (:func:`_reduction`); ``command_time_s``: the
    controller's commands, s from the first state.
    """
    r = reduction
    r.finish()
    some = r.samples > 0
    out: Dict[str, Any] = {
        'run': name, 'samples': int(r.samples),
        'duration_s': r.t_end if some else 0.0,
        'speed_min_m_s': r.v_min if some else None,
        'speed_max_m_s': r.v_max if some else None,
        'peak_shimmy_angle_rad': r.psi_peak if some else None,
        'peak_lateral_force_n': r.force_peak if r.force_count else None,
        'growth_rate_per_s': None, 'frequency_hz': None, 'estimate_speed_m_s': None,
        'estimate_window_s': None, 'onset_speed_m_s': None,
        'limit_cycle_amplitude_rad': None, 'limit_cycle_frequency_hz': None,
        'verdict': 'unknown', 'loop': None, 'critical_velocity_m_s': None,
        'onset_rate_offset_per_s': None, 'verdict_windows': {}}
    if r.samples < 10:
        return out
    # the final stretch at nearly constant speed (before |psi| leaves the linear range)
    est, mean_speed, window = r.stretch.estimate()
    if est is not None:
        out.update(growth_rate_per_s=est.growth_rate_per_s, frequency_hz=est.frequency_hz,
                   estimate_speed_m_s=mean_speed, estimate_window_s=window)
    linear = linear_analysis(meta)
    windows = []
    if linear is not None:
        critical = linear.critical_velocity()
        out.update(loop=linear.describe_loop(),
                   critical_velocity_m_s=critical.speed_m_s if critical.found else None)
        node = meta.get('node_parameters')
        timeout = node.get('actuator.timeout_s') if isinstance(node, dict) else None
        windows = verdicts.judge_windows(
            measurements, linear, forced(meta), command_time_s=command_time_s,
            command_timeout_s=timeout if _positive(timeout) else math.inf)
        out['verdict_windows'] = dict(collections.Counter(w.verdict for w in windows))
        if float(r.v_max - r.v_min) > r.tol and r.samples >= 16 and \
                math.isfinite(r.psi_peak):
            onset = verdicts.onset_from_envelope(*r.envelope_peaks(), *r.speed_track(),
                                                 linear)
            if onset is not None:
                out.update(onset_speed_m_s=onset.speed_m_s,
                           onset_rate_offset_per_s=onset.rate_offset_per_s)
    if r.commands:
        out.update(commands=int(r.commands), peak_command_nm=r.command_peak,
                   rms_command_nm=float(np.sqrt(r.command_sq / r.commands)))
    if r.applied:
        out['peak_applied_nm'] = r.applied_peak
    # a run that ends in sustained shimmy: the settled limit cycle (oscillation module)
    t, psi, v = r.last()
    settled = oscillation.settled_limit_cycle(t, psi, v)
    if settled is not None:
        out.update(limit_cycle_amplitude_rad=settled.amplitude_rad,
                   limit_cycle_frequency_hz=settled.frequency_hz)
    if diverged:
        out['verdict'] = 'diverged'
    elif windows:
        out['verdict'] = windows[-1].verdict
    return out


def compare(a: Dict[str, Any], b: Dict[str, Any]) -> Dict[str, Any]:
    """Differences (b - a) of the numeric fields of two run summaries, and both verdicts."""
    diff = {'runs': [a['run'], b['run']], 'verdicts': [a['verdict'], b['verdict']]}
    for key, value in a.items():
        other = b.get(key)
        if isinstance(value, float) and isinstance(other, float):
            diff[f'delta_{key}'] = other - value
    return diff


def spectrum(series: RunSeries):
    """One-sided amplitude spectrum of psi (Hann window): (frequency Hz, amplitude rad)."""
    t, psi = series.time_s, series.psi_rad
    if t.size < 16:
        return np.zeros(0), np.zeros(0)
    dt = float(np.median(np.diff(t)))
    window = np.hanning(psi.size)
    amp = 2.0 * np.abs(np.fft.rfft((psi - psi.mean()) * window)) / window.sum()
    return np.fft.rfftfreq(psi.size, dt), amp
