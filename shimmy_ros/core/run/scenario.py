"""Fault scenarios: sensor, actuator and runway events, triggered by time, speed or state.

A scenario file (YAML, read by the strict loader
:func:`~shimmy_ros.core.formats.yaml_strict.load_strict_yaml`) lists events; each has a
``kind``, a ``trigger`` and, where it makes sense, a ``duration_s`` or ``end_s``::

    seed: 7
    events:
      - name: gyro freeze
        kind: sensor_freeze
        sensor: gyro
        trigger: {time_s: 2.0}
        duration_s: 1.0

Triggers (exactly one key): ``time_s`` (simulated time, s), ``speed_above_m_s``,
``speed_below_m_s``, or ``state`` with ``abs_above`` (|state| above the value, in the state's
unit: ``{state: psi, abs_above: 0.01}``). An event fires once, at the first publish period
whose start satisfies its trigger, and acts from that period on; it ends at the first period
that starts ``duration_s`` after it began (or at ``end_s``), never when neither is given.
Runway events end when the wheel has crossed them (their length).

Kinds (what the rig sees while the event is active):

* sensors (``sensor``: ``gyro`` = the IMU yaw rate, ``accel`` = its lateral acceleration,
  ``encoder`` = the yaw encoder's angle): ``sensor_freeze`` (the output repeats the first
  value it had in the interval), ``sensor_bias`` (``bias`` added, in the sensor's unit),
  ``sensor_drift`` (``rate_per_s`` x the time since the start added), ``sensor_dropout``
  (no message: a gyro or accel dropout loses the whole IMU message), ``sensor_noise``
  (white noise of standard deviation ``sd`` added, seeded), ``sensor_quantisation`` (the
  output rounded to ``step``; the encoder's resolution becomes ``step``);
* the actuator: ``actuator_stuck`` (the moment stays at the last one applied before the
  event), ``actuator_saturation`` (the applied moment clipped to +/- ``max_torque_nm``),
  ``actuator_latency`` (commands received take effect ``delay_s`` later, in whole model
  steps), ``actuator_command_loss`` (commands received are dropped, counted), and
  ``actuator_sign_flip`` (the applied moment reversed: a wiring error);
* the runway, placed under the wheel when it fires (``offset_m`` ahead): ``runway_bump``
  (a 1-cosine bump of ``height_m`` over ``length_m``) and ``runway_patch`` (``length_m`` of
  ISO 8608 class ``iso_class`` roughness from ``seed``, detrended to meet the runway at
  both ends, in place of the runway there).

Everything is counted in model steps and publish periods, and the noise is drawn from
(scenario seed, event number, sample), so a scenario applied to the same run gives the same
trajectory in the node, in ``shimmy_simulate`` and in a re-simulation. The scenario a run
used is recorded in its metadata (:meth:`Scenario.to_dict`); starts and ends are published
as ``fault_start`` / ``fault_end`` events on ``~/events``.
"""

import dataclasses
import math
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from shimmy_ros.core.control.sensors import NoiseStream
from shimmy_ros.core.errors import brief, InputError, ProfileError
from shimmy_ros.core.physics import runway
from shimmy_ros.core.physics.model import State

#: Largest scenario file accepted, bytes, and most events in one scenario.
MAX_SCENARIO_BYTES = 256 * 1024
MAX_EVENTS = 100
#: Longest time, speed, distance or duration a scenario may name.
MAX_TIME_S = 1e7
#: Noise stream numbers of the events' noise: this + the event number.
NOISE_STREAM_BASE = 1000
#: Profile points of a scenario's bump, and the spacing of a patch's points, m.
BUMP_POINTS = 201
PATCH_SPACING_M = 0.05
SENSORS = ('gyro', 'accel', 'encoder')
#: Which message each sensor channel travels in.
SENSOR_MESSAGE = {'gyro': 'imu', 'accel': 'imu', 'encoder': 'yaw_encoder'}
STATE_NAMES = tuple(s.name.lower() for s in State)

_FINITE = (-1e6, 1e6)
#: kind -> {field: (lo, hi) or a tuple of choices, or None for a free integer seed}
KINDS: Dict[str, Dict[str, Any]] = {
    'sensor_freeze': {},
    'sensor_bias': {'bias': _FINITE},
    'sensor_drift': {'rate_per_s': _FINITE},
    'sensor_dropout': {},
    'sensor_noise': {'sd': (0.0, 1e6)},
    'sensor_quantisation': {'step': (1e-12, 1e3)},
    'actuator_stuck': {},
    'actuator_saturation': {'max_torque_nm': (0.0, 1e6)},
    'actuator_latency': {'delay_s': (0.0, 10.0)},
    'actuator_command_loss': {},
    'actuator_sign_flip': {},
    'runway_bump': {'height_m': (-1.0, 1.0), 'length_m': (0.01, 1000.0),
                    'offset_m': (0.0, 1e4)},
    'runway_patch': {'iso_class': tuple('ABCDEFGH'), 'length_m': (1.0, 2000.0),
                     'seed': (0, 2 ** 31 - 1), 'offset_m': (0.0, 1e4)},
}
OPTIONAL = {'offset_m': 0.0}
TRIGGERS = ('time_s', 'speed_above_m_s', 'speed_below_m_s', 'state')


def group_of(kind: str) -> str:
    """'sensor', 'actuator' or 'runway'."""
    return kind.split('_', 1)[0]


class ScenarioError(InputError):
    """A scenario is malformed: one line naming the bad value."""

    def __init__(self, message: str):
        super().__init__(message, 'scenario')


def _number(value: Any, where: str, lo: float, hi: float, integer: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            (integer and not isinstance(value, int)):
        raise ScenarioError(f'{where} must be {"an integer" if integer else "a number"}, got '
                            f'{brief(value)}')
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not (math.isfinite(number) and lo <= number <= hi):
        raise ScenarioError(f'{where} = {brief(value)} is outside [{lo:g}, {hi:g}]')
    return int(value) if integer else number


def _mapping(value: Any, where: str, allowed: Tuple[str, ...]) -> Dict[str, Any]:
    if not isinstance(value, dict):
        raise ScenarioError(f'{where} must be a mapping, got {brief(value)}')
    for key in value:
        if key not in allowed:
            raise ScenarioError(f'{where}: unknown key {brief(key)} (allowed: '
                                f'{", ".join(allowed)})')
    return value


@dataclasses.dataclass(frozen=True)
class Trigger:
    """When an event fires: ``kind`` in TRIGGERS ('state': |state| above ``value``)."""

    kind: str
    value: float
    state: Optional[str] = None

    def to_dict(self) -> Dict[str, Any]:
        """The trigger as a scenario file writes it."""
        if self.kind == 'state':
            return {'state': self.state, 'abs_above': self.value}
        return {self.kind: self.value}

    @classmethod
    def from_data(cls, data: Any, where: str) -> 'Trigger':
        """A trigger from its mapping (checked)."""
        data = _mapping(data, where, TRIGGERS + ('abs_above',))
        keys = [k for k in TRIGGERS if k in data]
        if len(keys) != 1:
            raise ScenarioError(f'{where} must have exactly one of {", ".join(TRIGGERS)}, got '
                                f'{brief(sorted(data))}')
        key = keys[0]
        if key == 'state':
            name = data['state']
            if name not in STATE_NAMES:
                raise ScenarioError(f'{where}.state must be one of {", ".join(STATE_NAMES)}, '
                                    f'got {brief(name)}')
            if 'abs_above' not in data:
                raise ScenarioError(f'{where}: a state trigger needs abs_above')
            return cls('state', _number(data['abs_above'], f'{where}.abs_above', 0.0, 1e6),
                       name)
        if 'abs_above' in data:
            raise ScenarioError(f'{where}: abs_above belongs to a state trigger')
        hi = MAX_TIME_S if key == 'time_s' else 1000.0
        return cls(key, _number(data[key], f'{where}.{key}', 0.0, hi))


@dataclasses.dataclass(frozen=True)
class FaultEvent:
    """One event of a scenario (see the module docstring)."""

    name: str
    kind: str
    trigger: Trigger
    values: Tuple[Tuple[str, Any], ...]
    sensor: Optional[str] = None
    duration_s: Optional[float] = None
    end_s: Optional[float] = None

    @property
    def group(self) -> str:
        """'sensor', 'actuator' or 'runway'."""
        return group_of(self.kind)

    def value(self, key: str) -> Any:
        """One of the kind's values."""
        return dict(self.values)[key]

    def to_dict(self) -> Dict[str, Any]:
        """The event as a scenario file writes it (normalised: every value explicit)."""
        out: Dict[str, Any] = {'name': self.name, 'kind': self.kind,
                               'trigger': self.trigger.to_dict()}
        if self.sensor is not None:
            out['sensor'] = self.sensor
        if self.duration_s is not None:
            out['duration_s'] = self.duration_s
        if self.end_s is not None:
            out['end_s'] = self.end_s
        out.update(dict(self.values))
        return out

    @classmethod
    def from_data(cls, data: Any, index: int) -> 'FaultEvent':
        """An event from its mapping (checked; ``index`` numbers it in messages)."""
        where = f'events[{index}]'
        if not isinstance(data, dict):
            raise ScenarioError(f'{where} must be a mapping, got {brief(data)}')
        kind = data.get('kind')
        if kind not in KINDS:
            raise ScenarioError(f'{where}.kind must be one of {", ".join(KINDS)}, got '
                                f'{brief(kind)}')
        fields = KINDS[kind]
        group = group_of(kind)
        allowed = ('name', 'kind', 'trigger') + tuple(fields) + (
            ('sensor',) if group == 'sensor' else ()) + (
            ('duration_s', 'end_s') if group != 'runway' else ())
        _mapping(data, where, allowed)
        name = data.get('name', f'{kind} {index}')
        if not isinstance(name, str) or not 0 < len(name) <= 100:
            raise ScenarioError(f'{where}.name must be a text of 1-100 characters, got '
                                f'{brief(name)}')
        if 'trigger' not in data:
            raise ScenarioError(f'{where} has no trigger')
        trigger = Trigger.from_data(data['trigger'], f'{where}.trigger')
        sensor = None
        if group == 'sensor':
            sensor = data.get('sensor')
            if sensor not in SENSORS:
                raise ScenarioError(f'{where}.sensor must be one of {", ".join(SENSORS)}, got '
                                    f'{brief(sensor)}')
        values = []
        for key, spec in fields.items():
            if key not in data:
                if key in OPTIONAL:
                    values.append((key, OPTIONAL[key]))
                    continue
                raise ScenarioError(f'{where} ({kind}) needs {key}')
            value = data[key]
            if isinstance(spec[0], str):
                if value not in spec:
                    raise ScenarioError(f'{where}.{key} must be one of {", ".join(spec)}, got '
                                        f'{brief(value)}')
            else:
                value = _number(value, f'{where}.{key}', spec[0], spec[1],
                                integer=key == 'seed')
            values.append((key, value))
        duration = end = None
        if 'duration_s' in data and 'end_s' in data:
            raise ScenarioError(f'{where}: give duration_s or end_s, not both')
        if 'duration_s' in data:
            duration = _number(data['duration_s'], f'{where}.duration_s', 0.0, MAX_TIME_S)
            if duration <= 0.0:
                raise ScenarioError(f'{where}.duration_s must be positive, got {duration!r}')
        if 'end_s' in data:
            end = _number(data['end_s'], f'{where}.end_s', 0.0, MAX_TIME_S)
            if trigger.kind == 'time_s' and end <= trigger.value:
                raise ScenarioError(f'{where}.end_s = {end!r} is not after its trigger time '
                                    f'{trigger.value!r} s')
        return cls(name, kind, trigger, tuple(values), sensor, duration, end)


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A checked scenario: a seed and its events."""

    seed: int
    events: Tuple[FaultEvent, ...]
    description: str = ''

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready, normalised (what a run's metadata records, and reads back)."""
        return {'seed': self.seed, 'description': self.description,
                'events': [e.to_dict() for e in self.events]}

    @classmethod
    def from_data(cls, data: Any, source: str = 'scenario') -> 'Scenario':
        """A scenario from its parsed data; a bad value raises ScenarioError naming it."""
        try:
            if not isinstance(data, dict):
                raise ScenarioError(f'must be a mapping with events, got {brief(data)}')
            _mapping(data, 'the scenario', ('seed', 'description', 'events'))
            seed = _number(data.get('seed', 0), 'seed', 0, 2 ** 31 - 1, integer=True)
            description = data.get('description', '')
            if not isinstance(description, str) or len(description) > 2000:
                raise ScenarioError(f'description must be a text of at most 2000 characters, '
                                    f'got {brief(description)}')
            events = data.get('events')
            if not isinstance(events, list) or not events:
                raise ScenarioError(f'events must be a non-empty list, got {brief(events)}')
            if len(events) > MAX_EVENTS:
                raise ScenarioError(f'events has {len(events)} entries, more than the limit '
                                    f'of {MAX_EVENTS}')
            parsed = tuple(FaultEvent.from_data(e, i) for i, e in enumerate(events))
            names = [e.name for e in parsed]
            for i, name in enumerate(names):
                if name in names[:i]:
                    raise ScenarioError(f'events[{i}].name {brief(name)} is used twice')
        except ScenarioError as exc:
            raise ScenarioError(f'{brief(source, 200)}: {exc}') from None
        return cls(seed, parsed, description)


def load_scenario(path) -> Scenario:
    """Read and check a scenario file (a regular UTF-8 file of at most MAX_SCENARIO_BYTES)."""
    from shimmy_ros.core.formats.text import read_text
    from shimmy_ros.core.formats.yaml_strict import load_strict_yaml
    text = read_text(path, MAX_SCENARIO_BYTES, 'scenario file', ScenarioError)
    source = str(path)
    return Scenario.from_data(load_strict_yaml(text, source, ScenarioError, max_depth=6),
                              source)


# the runway under a scenario ---------------------------------------------------------------


def bump_shape(x: np.ndarray, height_m: float, length_m: float) -> np.ndarray:
    """The 1-cosine bump h/2 (1 - cos(2 pi x / L)) at x in [0, L] (0 outside)."""
    inside = (x >= 0.0) & (x <= length_m)
    return np.where(inside, 0.5 * height_m * (1.0 - np.cos(2.0 * math.pi * x / length_m)), 0.0)


def patch_shape(event: FaultEvent) -> runway.RunwayProfile:
    """The detrended ISO 8608 patch of a runway_patch event (from 0 to its length)."""
    patch = runway.iso8608(event.value('iso_class'), event.value('seed'),
                           event.value('length_m'), PATCH_SPACING_M)
    s, z = patch.distance_m, patch.elevation_m
    length = s[-1]
    z = z - (z[0] + (z[-1] - z[0]) * s / length)
    return runway.RunwayProfile(s, z, patch.source)


def points_of(event: FaultEvent) -> int:
    """Profile points a runway event adds (a bump 201, a patch one per 5 cm)."""
    if event.kind == 'runway_bump':
        return BUMP_POINTS
    return int(round(event.value('length_m') / PATCH_SPACING_M)) + 1


def compose(base: runway.RunwayProfile, placed: List[Tuple[FaultEvent, float]],
            patches: Optional[Dict[int, runway.RunwayProfile]] = None
            ) -> runway.RunwayProfile:
    """The runway ``base`` with the runway events placed at their start distances, m.

    Later events are laid over earlier ones; the result keeps the base's ``source``.
    ``patches`` caches the patch shapes (by id of the event). Raises ProfileError (kind
    ``profile_oversized``) beyond MAX_PROFILE_POINTS.
    """
    total = base.distance_m.size + sum(points_of(e) for e, _ in placed)
    if total > runway.MAX_PROFILE_POINTS:
        raise ProfileError(f'the runway with the runway events of the scenario would have '
                           f'{total} points, more than the limit of '
                           f'{runway.MAX_PROFILE_POINTS}',
                           'profile_oversized')
    s = base.distance_m
    z = base.elevation_m
    for event, start in placed:
        length = event.value('length_m')
        if event.kind == 'runway_bump':
            grid = np.union1d(s, start + np.linspace(0.0, length, BUMP_POINTS))
            z = np.interp(grid, s, z) + bump_shape(grid - start, event.value('height_m'),
                                                   length)
            s = grid
        else:
            if patches is None:
                patch = patch_shape(event)
            else:
                patch = patches.get(id(event))
                if patch is None:
                    patch = patches[id(event)] = patch_shape(event)
            outside = (s < start) | (s > start + length)
            ends = np.interp([start, start + length], s, z)
            grid = np.union1d(s[outside], start + patch.distance_m)
            line = ends[0] + (ends[1] - ends[0]) * (grid - start) / length
            inside = (grid >= start) & (grid <= start + length)
            z = np.where(inside, line + np.interp(grid - start, patch.distance_m,
                                                  patch.elevation_m),
                         np.interp(grid, s, z))
            s = grid
    return runway.RunwayProfile(s, z, base.source)


# a scenario applied to a run ---------------------------------------------------------------


class ScenarioRun:
    """A scenario's state in one run: which events fired, when, and what they hold.

    The session calls :meth:`begin_period` before each period (it returns the starts and
    ends to publish), :meth:`moments` on the actuator's moments, :meth:`command_fate` on
    each command; the sensors call :meth:`sensor_value`, :meth:`dropped` and
    :meth:`resolution`.
    """

    def __init__(self, scenario: Scenario, dt_s: float, period_s: float):
        self.scenario = scenario
        self.dt_s = float(dt_s)
        self.period_s = float(period_s)
        n = len(scenario.events)
        self.status = ['waiting'] * n            # 'waiting' | 'active' | 'ended'
        self.start_step: List[Optional[int]] = [None] * n
        self.start_distance: List[Optional[float]] = [None] * n
        self.held: Dict[str, float] = {}         # freeze: the value held, by event index
        self.commands_lost = 0
        self.base_profile: Optional[runway.RunwayProfile] = None
        self._patches: Dict[int, runway.RunwayProfile] = {}
        self._noise = [NoiseStream(scenario.seed, NOISE_STREAM_BASE + i) for i in range(n)]
        self._active: List[FaultEvent] = []
        self._active_index: List[int] = []

    def check(self, rig, base: runway.RunwayProfile) -> None:
        """Refuse events for parts the run lacks (an actuator, a sensor), or too much runway."""
        total = base.distance_m.size + sum(points_of(e) for e in self.scenario.events
                                           if e.group == 'runway')
        if total > runway.MAX_PROFILE_POINTS:
            raise ScenarioError(f'the runway events would make a runway of {total} points, '
                                f'more than the limit of {runway.MAX_PROFILE_POINTS}')
        for i, event in enumerate(self.scenario.events):
            where = f'scenario events[{i}] ({event.name})'
            if event.group == 'actuator' and (rig is None or rig.actuator is None):
                raise ScenarioError(f'{where}: {event.kind} needs the actuator '
                                    f'(actuator.enabled)')
            if event.group == 'sensor':
                key = SENSOR_MESSAGE[event.sensor]
                if rig is None or rig.sensors is None or key not in rig.sensors.keys():
                    flag = 'sensors.imu.enabled' if key == 'imu' else 'sensors.encoder.enabled'
                    raise ScenarioError(f'{where}: sensor {event.sensor} is not on ({flag})')

    # the period's events -------------------------------------------------------------------

    def _steps(self, seconds: float) -> int:
        """Model steps in ``seconds`` (rounded; an exact multiple stays exact)."""
        return int(round(seconds / self.dt_s))

    def _fires(self, event: FaultEvent, step: int, speed: float, state: np.ndarray) -> bool:
        t = event.trigger
        if t.kind == 'time_s':
            return step >= self._steps(t.value)
        if t.kind == 'speed_above_m_s':
            return speed > t.value
        if t.kind == 'speed_below_m_s':
            return speed < t.value
        return abs(float(state[State[t.state.upper()]])) > t.value

    def _ends(self, i: int, event: FaultEvent, step: int, distance: float) -> bool:
        if event.group == 'runway':
            return distance >= self.start_distance[i] + event.value('length_m')
        if event.duration_s is not None:
            return step >= self.start_step[i] + self._steps(event.duration_s)
        if event.end_s is not None:
            return step >= self._steps(event.end_s)
        return False

    def begin_period(self, step: int, speed: float, state: np.ndarray, distance: float
                     ) -> Tuple[List[Dict[str, Any]], bool]:
        """Start and end events before the period from ``step``; (transitions, runway changed).

        A transition is the fields of a ``fault_start`` / ``fault_end`` event message.
        """
        out: List[Dict[str, Any]] = []
        changed = False
        time_s = step * self.dt_s
        for i, event in enumerate(self.scenario.events):
            if self.status[i] == 'active' and self._ends(i, event, step, distance):
                self.status[i] = 'ended'
                self.held.pop(str(i), None)
                out.append(self._transition('fault_end', i, event, time_s))
            if self.status[i] == 'waiting' and self._fires(event, step, speed, state):
                self.status[i] = 'active'
                self.start_step[i] = step
                self.start_distance[i] = distance + (event.value('offset_m')
                                                     if event.group == 'runway' else 0.0)
                out.append(self._transition('fault_start', i, event, time_s))
                changed = changed or event.group == 'runway'
        if out:
            self._index()
        return out, changed

    def _transition(self, what: str, i: int, event: FaultEvent, time_s: float
                    ) -> Dict[str, Any]:
        fields = {'event': what, 'fault': event.name, 'fault_kind': event.kind, 'index': i,
                  't_s': time_s}
        if event.sensor is not None:
            fields['sensor'] = event.sensor
        if what == 'fault_start' and event.group == 'runway':
            fields['start_m'] = self.start_distance[i]
        return fields

    def _index(self) -> None:
        self._active_index = [i for i, s in enumerate(self.status) if s == 'active']
        self._active = [self.scenario.events[i] for i in self._active_index]

    def profile(self, base: runway.RunwayProfile) -> runway.RunwayProfile:
        """``base`` with the runway events fired so far (their shapes stay when they end)."""
        self.base_profile = base
        placed = [(e, self.start_distance[i]) for i, e in enumerate(self.scenario.events)
                  if e.group == 'runway' and self.status[i] != 'waiting']
        return compose(base, placed, self._patches) if placed else base

    def report(self) -> Dict[str, Any]:
        """Diagnostics values: the active faults, how many ended, commands lost."""
        return {'scenario.active': ', '.join(e.name for e in self._active) or 'none',
                'scenario.ended': self.status.count('ended'),
                'scenario.commands_lost': self.commands_lost}

    def active(self, kind: str) -> List[Tuple[int, FaultEvent]]:
        """(index, event) of the active events of one kind."""
        return [(i, e) for i, e in zip(self._active_index, self._active) if e.kind == kind]

    # the actuator ------------------------------------------------------------------------------

    def moments(self, moments: np.ndarray, last_applied_nm: float) -> None:
        """Apply the active actuator faults to the moments of the period, in place."""
        for i, event in zip(self._active_index, self._active):
            kind = event.kind
            if kind == 'actuator_stuck':
                held = self.held.setdefault(str(i), float(last_applied_nm))
                moments.fill(held)
            elif kind == 'actuator_saturation':
                limit = event.value('max_torque_nm')
                np.clip(moments, -limit, limit, out=moments)
            elif kind == 'actuator_sign_flip':
                np.negative(moments, out=moments)

    def command_fate(self) -> Optional[int]:
        """None when a command received now is lost, else the extra delay in steps."""
        extra = 0
        for event in self._active:
            if event.kind == 'actuator_command_loss':
                self.commands_lost += 1
                return None
            if event.kind == 'actuator_latency':
                extra += self._steps(event.value('delay_s'))
        return extra

    # the sensors -------------------------------------------------------------------------------

    def sensor_value(self, sensor: str, value: float, period: int) -> float:
        """What sensor channel ``sensor`` outputs at the end of ``period`` instead of value."""
        for i, event in zip(self._active_index, self._active):
            if event.sensor != sensor:
                continue
            kind = event.kind
            if kind == 'sensor_freeze':
                value = self.held.setdefault(str(i), float(value))
            elif kind == 'sensor_bias':
                value = value + event.value('bias')
            elif kind == 'sensor_drift':
                since = (period * self.period_s) - self.start_step[i] * self.dt_s
                value = value + event.value('rate_per_s') * since
            elif kind == 'sensor_noise':
                value = value + event.value('sd') * self._noise[i].normal(period)
            elif kind == 'sensor_quantisation' and sensor != 'encoder':
                step = event.value('step')
                value = float(round(value / step)) * step
        return value

    def resolution(self, resolution_rad: float) -> float:
        """The encoder's resolution now (a quantisation event replaces it), rad."""
        for event in self._active:
            if event.kind == 'sensor_quantisation' and event.sensor == 'encoder':
                resolution_rad = event.value('step')
        return resolution_rad

    def dropped(self, key: str) -> bool:
        """True when the message ``key`` ('imu', 'yaw_encoder') is lost now."""
        return any(e.kind == 'sensor_dropout' and SENSOR_MESSAGE[e.sensor] == key
                   for e in self._active)

    # replay ------------------------------------------------------------------------------------

    def snapshot(self) -> Dict[str, Any]:
        """What a replay needs to continue from here (JSON-ready)."""
        return {'status': list(self.status), 'start_step': list(self.start_step),
                'start_distance': list(self.start_distance), 'held': dict(self.held),
                'commands_lost': self.commands_lost}

    def restore(self, snap: Any) -> None:
        """Continue from a :meth:`snapshot` (checked: a bad one raises InputError)."""
        n = len(self.scenario.events)
        ok = isinstance(snap, dict) and all(
            isinstance(snap.get(k), list) and len(snap[k]) == n
            for k in ('status', 'start_step', 'start_distance')) and \
            isinstance(snap.get('held'), dict) and len(snap['held']) <= n
        if ok:
            ok = all(s in ('waiting', 'active', 'ended') for s in snap['status']) and all(
                (s is None) == (st == 'waiting') and (s is None or (
                    isinstance(s, int) and not isinstance(s, bool) and s >= 0))
                for s, st in zip(snap['start_step'], snap['status'])) and all(
                (d is None) == (st == 'waiting') and (d is None or (
                    isinstance(d, float) and math.isfinite(d)))
                for d, st in zip(snap['start_distance'], snap['status'])) and all(
                isinstance(k, str) and isinstance(v, float) and math.isfinite(v)
                for k, v in snap['held'].items())
        if not ok:
            raise InputError(f'scenario snapshot is malformed: {brief(snap)}', 'snapshot')
        self.status = list(snap['status'])
        self.start_step = list(snap['start_step'])
        self.start_distance = list(snap['start_distance'])
        self.held = dict(snap['held'])
        commands_lost = snap.get('commands_lost', 0)
        self.commands_lost = commands_lost if isinstance(commands_lost, int) else 0
        self._index()
