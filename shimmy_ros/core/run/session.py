"""A gear run as a sequence of publish periods, with its inputs: no ROS, no clocks.

:class:`GearSession` owns the :class:`Simulator` and everything a running node needs that is
not about ROS: the node's own velocity source (a constant, or a take-off-roll ramp, both
functions of simulated time), the external velocity with its hold rule, the runway profile,
pause, reset and disturbances, the counts of rejected inputs, the shimmy amplitude and the
stability verdict. A node, an offline run and a replay drive the same session, period by
period, so their trajectories are the same for the same inputs.
"""

import collections
import dataclasses
import math
from typing import Any, Deque, Dict, List, Optional, Tuple

import numpy as np

from shimmy_ros.core.analysis import oscillation, stability, verdict as verdicts
from shimmy_ros.core.control.actuator import check_command
from shimmy_ros.core.errors import InputError, ShimmyError
from shimmy_ros.core.formats.fixed_layout import joint_columns, wrench_columns
from shimmy_ros.core.formats.messages import JOINT_NAMES, sample_messages
from shimmy_ros.core.physics import model
from shimmy_ros.core.physics.compiled import njit
from shimmy_ros.core.physics.integrate import (
    _LIMIT_INDEX, _LIMIT_VALUE, check_speed, sample_profile, Simulator, Status)
from shimmy_ros.core.physics.model import State
from shimmy_ros.core.physics.parameters import (
    convert_value, from_mapping, GearParameters, MODEL_NAME)
from shimmy_ros.core.physics.runway import flat, RunwayProfile
from shimmy_ros.core.run import stepper
from shimmy_ros.core.run.rig import Rig
from shimmy_ros.core.run.scenario import Scenario, ScenarioRun
from shimmy_ros.core.run.settings import choices_of


#: Window of psi the measured verdict and shimmy amplitude/frequency look at, s (it also
#: reaches back only while the speed stays near the current one: :mod:`verdict`).
VERDICT_WINDOW_S = verdicts.WINDOW_S
#: Below this publish rate a 10-30 Hz shimmy is not sampled well enough to be measured, Hz.
MIN_MEASURE_RATE_HZ = 50.0


@dataclasses.dataclass(frozen=True)
class SpeedSchedule:
    """The node's own velocity source: ``constant`` or a take-off ``ramp``, m/s."""

    kind: str                 # 'constant' | 'ramp'
    constant_m_s: float
    ramp_start_m_s: float
    ramp_rate_m_s2: float
    ramp_end_m_s: float

    def __post_init__(self):
        if self.kind not in ('constant', 'ramp'):
            raise InputError(f"velocity source must be 'constant' or 'ramp', got {self.kind!r}")
        for name in ('constant_m_s', 'ramp_start_m_s', 'ramp_end_m_s'):
            check_speed(getattr(self, name))
        if not (math.isfinite(self.ramp_rate_m_s2) and self.ramp_rate_m_s2 >= 0.0):
            raise InputError(f'ramp rate must be finite and non-negative, got '
                             f'{self.ramp_rate_m_s2!r} m/s^2')

    @classmethod
    def from_settings(cls, settings: Dict[str, Any]) -> 'SpeedSchedule':
        """The schedule named by run settings (the node's ``velocity*`` parameters)."""
        return cls(settings['velocity_source'], settings['velocity.constant_m_s'],
                   settings['velocity.ramp_start_m_s'], settings['velocity.ramp_rate_m_s2'],
                   settings['velocity.ramp_end_m_s'])

    def speeds(self, t0_s: float, dt_s: float, n: int) -> np.ndarray:
        """Speed held over each of n steps starting at t0 (sampled at each step start)."""
        if self.kind == 'constant':
            return np.full(n, self.constant_m_s)
        return self.speeds_at(t0_s + dt_s * np.arange(n))

    def speeds_at(self, t: np.ndarray) -> np.ndarray:
        """Speed at each of the simulated times ``t``, s (one formula for every caller)."""
        if self.kind == 'constant':
            return np.full(np.shape(t), self.constant_m_s)
        lo, hi = sorted((self.ramp_start_m_s, self.ramp_end_m_s))
        sign = 1.0 if self.ramp_end_m_s >= self.ramp_start_m_s else -1.0
        return np.clip(self.ramp_start_m_s + sign * self.ramp_rate_m_s2 * t, lo, hi)

    def describe(self) -> str:
        """One line for humans."""
        if self.kind == 'constant':
            return f'constant {self.constant_m_s:g} m/s'
        return (f'ramp {self.ramp_start_m_s:g} -> {self.ramp_end_m_s:g} m/s at '
                f'{self.ramp_rate_m_s2:g} m/s^2')


#: The run settings the closed-loop analysis depends on (besides those read only at start).
LOOP_SETTINGS = ('actuator.controller_gain_nm_s_per_rad',)
#: The run settings that make up the node's own velocity source.
VELOCITY_SETTINGS = ('velocity_source', 'velocity.constant_m_s', 'velocity.ramp_start_m_s',
                     'velocity.ramp_rate_m_s2', 'velocity.ramp_end_m_s')


def changed_settings(params: GearParameters, settings: Dict[str, Any],
                     changes: Dict[str, Any]) -> Tuple[GearParameters, Dict[str, Any]]:
    """Gear parameters and run settings after ``changes`` ({parameter name: value}).

    ``gear.<name>`` entries change the gear, the others the run settings. Everything is
    validated together (a ShimmyError names the bad value) before anything is used.
    """
    gear = params.to_dict()
    new = dict(settings)
    for name, value in changes.items():
        if name.startswith('gear.'):
            gear[name[len('gear.'):]] = convert_value(name[len('gear.'):], value)
            continue
        choices = choices_of(name)
        if choices and value not in choices:
            raise InputError(f'{name} must be one of {", ".join(choices)}, got {value!r}',
                             'parameter')
        new[name] = value
    result = from_mapping(gear, source='gear.* parameters')
    SpeedSchedule.from_settings(new)
    return result, new


@njit
def period_rates(states, speeds, moments, distances, c, prof_s, prof_z, accel):
    """dx/dt at each recorded state with its period's last speed and moment.

    The axle's lateral acceleration goes into ``accel`` (as the period step computes it).
    """
    out = np.empty_like(states)
    for i in range(states.shape[0]):
        q, slope = sample_profile(prof_s, prof_z, distances[i])
        model.rhs_moment_into(out[i], states[i], speeds[i], q, speeds[i] * slope,
                              moments[i], c)
        accel[i] = model.axle_lateral_acceleration(out[i], c)
    return out


@dataclasses.dataclass(frozen=True)
class Sample:
    """The state at the end of one publish period."""

    time_s: float
    state: np.ndarray
    rates: np.ndarray
    outputs: np.ndarray
    speed_m_s: float
    distance_m: float


class GearSession:
    """Simulation, inputs and bookkeeping of one gear run (see the module docstring).

    This is the session of the default plant (dsj2023, compiled period step); other plants
    run in :class:`~shimmy_ros.core.run.plant_session.PlantSession`, which overrides what
    is per plant. Both say what their messages carry: ``joint_names`` of gear_states and
    the ``message_slices`` (position, velocity, force, torque) of the period values.
    """

    #: gear_states joint names, and the slices of :meth:`step_period`'s values.
    joint_names = JOINT_NAMES
    message_slices = (stepper.POSITION, stepper.VELOCITY, stepper.FORCE, stepper.TORQUE)
    #: The state index of the shimmy angle (amplitude, verdict).
    amplitude_index = int(State.PSI)

    def __init__(self, params: GearParameters, schedule: SpeedSchedule,
                 profile: Optional[RunwayProfile] = None, dt_s: float = 1e-3,
                 steps_per_period: int = 1, initial_disturbance_rad: float = 1e-3):
        if steps_per_period < 1:
            raise InputError(f'steps per period must be at least 1, got {steps_per_period!r}')
        self.sim = Simulator(params, profile if profile is not None else flat(), dt_s)
        self.schedule = schedule
        self.steps_per_period = int(steps_per_period)
        self.external_speed_m_s: Optional[float] = None
        self.paused = False
        self.rejections: Dict[str, int] = collections.Counter()
        self.diverged_at_s: Optional[float] = None
        self._peaks: Deque[float] = collections.deque(maxlen=self.periods_per_second)
        # (time, psi, speed) over the last VERDICT_WINDOW_S, for the measured verdict
        self._psi: Deque[Tuple[float, float, float]] = collections.deque(
            maxlen=max(2, int(round(VERDICT_WINDOW_S / self.period_s))))
        self._oscillation_cache: Tuple[Optional[float], Optional[oscillation.Oscillation]] = \
            (None, None)
        self.linear = verdicts.LinearAnalysis(params)
        self.rig: Optional[Rig] = None
        #: The fault scenario of the run (:meth:`set_scenario`), and the starts and ends
        #: of its events not yet taken by the caller (:meth:`take_fault_events`).
        self.faults: Optional[ScenarioRun] = None
        self.fault_events: List[Dict[str, Any]] = []
        self._allocate()
        if initial_disturbance_rad:
            self.sim.disturb(initial_disturbance_rad)
        self._warm_up()

    def _warm_up(self) -> None:
        """Compile (or load from the cache) the period step now, not at the first period."""
        sim = self.sim
        stepper.advance_period(
            self._x.copy(), sim.distance_m, np.zeros(0), np.zeros(0), sim.dt_s,
            sim._coefficients,
            sim.profile.distance_m, sim.profile.elevation_m, _LIMIT_INDEX, _LIMIT_VALUE,
            self._radius_m, self._sigma_m, self._work, self._x_next, np.zeros_like(self._rates),
            np.zeros_like(self._outputs), np.zeros_like(self._values))

    def _allocate(self) -> None:
        """Working arrays of :meth:`step_period`, made once."""
        n = self.sim.state.shape[0]
        self._x = np.array(self.sim.state, dtype=float)
        self._x_next = np.empty(n)
        self._work = np.empty((5, n))
        self._rates = np.zeros(n)
        self._outputs = np.array(self.sim.last_outputs, dtype=float)
        self._values = np.zeros(stepper.N_VALUES)
        self._speeds = np.zeros(self.steps_per_period)
        self._moments = np.zeros(self.steps_per_period)
        self._radius_m = float(self.sim.params.wheel_radius_m)
        self._sigma_m = float(self.sim.params.relaxation_length_m)

    # configuration ---------------------------------------------------------------------

    @property
    def period_s(self) -> float:
        """Length of a publish period, s."""
        return self.sim.dt_s * self.steps_per_period

    @property
    def periods_per_second(self) -> int:
        """Publish periods in one second (at least one)."""
        return max(1, int(round(1.0 / (self.sim.dt_s * self.steps_per_period))))

    @property
    def params(self) -> GearParameters:
        """The gear parameters in use."""
        return self.sim.params

    @property
    def plant(self):
        """The plant of the run (:mod:`shimmy_ros.core.plants`)."""
        from shimmy_ros.core import plants
        return plants.get(MODEL_NAME)

    def changed_settings(self, settings: Dict[str, Any], changes: Dict[str, Any]):
        """:func:`changed_settings` of this session's gear (a ShimmyError names a bad value)."""
        return changed_settings(self.params, settings, changes)

    def sample_messages(self, time_ns: int, sample: Sample) -> List[Tuple[str, dict]]:
        """The messages of one published period (:func:`messages.sample_messages`)."""
        return sample_messages(time_ns, sample, self.params)

    def period_columns(self, seg, last_speeds: np.ndarray, last_moments: np.ndarray):
        """(position, velocity, force, torque, axle acceleration) of a segment's periods.

        ``seg`` holds one recorded state per period (its last step's speed and moment in
        ``last_speeds``, ``last_moments``): the columns the replay encodes in blocks.
        """
        sim = self.sim
        k = seg.states.shape[0]
        accel = np.empty(k)
        rates = period_rates(seg.states, last_speeds, last_moments, seg.distance_m,
                             sim._coefficients, sim.profile.distance_m,
                             sim.profile.elevation_m, accel)
        params = self.params
        position, velocity = joint_columns(seg.states, rates, last_speeds, seg.distance_m,
                                           params.wheel_radius_m, params.relaxation_length_m)
        force, torque = wrench_columns(seg.outputs)
        return position, velocity, force, torque, accel

    @property
    def analysis(self) -> verdicts.LinearAnalysis:
        """The stability analysis in effect now.

        :attr:`linear` (closed loop when the run settings name a controller) while a
        command is in effect; the gear's own (open loop) before the first command and after
        the commands timed out: then nothing closes the loop.
        """
        linear = self.linear
        if linear.closed and (self.actuator is None or self.actuator.stale(self.sim.steps)):
            return linear.open
        return linear

    @property
    def critical(self) -> stability.CriticalVelocity:
        """Critical velocity of the analysis in effect (:attr:`analysis`).

        Computed when first asked for, and again after the gear parameters or the loop
        change (:attr:`linear`, a :class:`verdict.LinearAnalysis`).
        """
        return self.analysis.critical_velocity()

    def set_loop(self, loop) -> None:
        """Analyse the run with this damper loop (a :class:`closed_loop.DamperLoop`) or None."""
        self.linear = verdicts.LinearAnalysis(self.sim.params, loop)

    def set_parameters(self, params: GearParameters) -> None:
        """Swap the gear parameters between periods; the state is kept."""
        self.sim.set_parameters(params)
        self._radius_m = float(params.wheel_radius_m)
        self._sigma_m = float(params.relaxation_length_m)
        self.linear = verdicts.LinearAnalysis(params, self.linear.loop)

    def apply_changes(self, settings: Dict[str, Any], changes: Dict[str, Any]
                      ) -> Dict[str, Any]:
        """Apply validated parameter changes between periods; returns the new run settings."""
        params, new = self.changed_settings(settings, changes)
        if any(name.startswith('gear.') for name in changes):
            self.set_parameters(params)
        if any(name in VELOCITY_SETTINGS for name in changes):
            self.set_schedule(SpeedSchedule.from_settings(new))
        if any(name in LOOP_SETTINGS for name in changes):
            self.set_loop(verdicts.loop_from_settings(new))
        return new

    def set_schedule(self, schedule: SpeedSchedule) -> None:
        """Switch to the node's own velocity source (forgetting any external velocity)."""
        self.schedule = schedule
        self.external_speed_m_s = None

    def set_profile(self, profile: RunwayProfile) -> None:
        """Replace the runway profile; the distance travelled is kept.

        Under a scenario this is the base runway: the runway events fired so far are laid
        over it.
        """
        if self.faults is not None:
            profile = self.faults.profile(profile)
        self.sim.set_profile(profile)

    @property
    def base_profile(self) -> RunwayProfile:
        """The runway without the scenario's runway events (what a replay starts from)."""
        if self.faults is not None and self.faults.base_profile is not None:
            return self.faults.base_profile
        return self.sim.profile

    def set_scenario(self, scenario: Optional[Scenario]) -> Optional[ScenarioRun]:
        """Apply a fault scenario from the next period (after :meth:`configure_rig`).

        Raises ScenarioError when an event needs a part the run lacks (the actuator, a
        sensor).
        """
        if scenario is None:
            return None
        faults = ScenarioRun(scenario, self.sim.dt_s, self.period_s)
        faults.check(self.rig, self.sim.profile)
        faults.base_profile = self.sim.profile
        self.faults = faults
        if self.rig is not None and self.rig.sensors is not None:
            self.rig.sensors.faults = faults
        return faults

    def take_fault_events(self) -> List[Dict[str, Any]]:
        """The scenario's starts and ends since the last call (event message fields)."""
        events, self.fault_events = self.fault_events, []
        return events

    def configure_rig(self, settings: Dict[str, Any]) -> Optional[Rig]:
        """Set up the actuator and sensors the run settings enable (before the first period)."""
        self.rig = Rig.from_settings(settings, self.sim.dt_s, self.period_s)
        self.set_loop(verdicts.loop_from_settings(settings))
        return self.rig

    @property
    def actuator(self):
        """The rig's actuator, or None."""
        return None if self.rig is None else self.rig.actuator

    # inputs ------------------------------------------------------------------------------

    def reject(self, error: ShimmyError) -> None:
        """Count a rejected input by its kind."""
        self.rejections[error.kind or type(error).__name__] += 1

    def command(self, torque_nm: float) -> float:
        """Take an actuator command, N m, in effect from the next period; returns it.

        Raises InputError with a kind (counted by the caller) for a bad value, or when the
        run has no actuator.
        """
        if self.actuator is None:
            raise InputError('actuator command while actuator.enabled is false',
                             'command_no_actuator')
        if self.faults is not None:
            extra = self.faults.command_fate()
            if extra is None:                    # a command-loss fault: it never arrives
                return check_command(torque_nm, self.actuator.limits.max_command_nm)
            return self.actuator.command(torque_nm, self.sim.steps + extra)
        return self.actuator.command(torque_nm, self.sim.steps)

    def set_external_speed(self, speed_m_s: float) -> None:
        """Use an external forward speed from now on (held until the next one)."""
        self.external_speed_m_s = check_speed(speed_m_s)

    @property
    def velocity_source(self) -> str:
        """'external' once a velocity message arrived, else the schedule's kind."""
        return 'external' if self.external_speed_m_s is not None else self.schedule.kind

    def speed_now(self) -> float:
        """The forward speed the next step uses, m/s."""
        if self.external_speed_m_s is not None:
            return self.external_speed_m_s
        return float(self.schedule.speeds(self.sim.time_s, self.sim.dt_s, 1)[0])

    # control -----------------------------------------------------------------------------

    def reset(self) -> None:
        """Back to straight rolling; time and distance keep running."""
        self.sim.reset(keep_time=True)
        self.diverged_at_s = None
        self._peaks.clear()
        self._psi.clear()

    def disturb(self, psi_rad: float) -> None:
        """Add a shimmy-angle disturbance."""
        if self.sim.status != Status.OK:
            raise InputError('the simulation diverged: reset it before disturbing it',
                             'disturb_while_diverged')
        self.sim.disturb(psi_rad)

    def snapshot(self) -> dict:
        """What a replay needs to continue from here (JSON-ready)."""
        snap = {'steps': self.sim.steps, 'sim_time_s': self.sim.time_s,
                'distance_m': self.sim.distance_m, 'state': [float(x) for x in self.sim.state],
                'status': self.sim.status.name, 'external_speed_m_s': self.external_speed_m_s,
                'schedule': dataclasses.asdict(self.schedule)}
        if self.rig is not None:
            snap['rig'] = self.rig.snapshot()
        if self.faults is not None:
            snap['scenario'] = self.faults.snapshot()
        return snap

    def restore(self, snapshot: dict) -> None:
        """Continue from a :meth:`snapshot` (the initial disturbance is in its state)."""
        self.sim.reset(np.array(snapshot['state'], dtype=float), snapshot['distance_m'])
        self.sim.steps = int(snapshot['steps'])
        self.sim.status = Status[snapshot['status']]
        self.external_speed_m_s = snapshot['external_speed_m_s']
        self.schedule = SpeedSchedule(**snapshot['schedule'])
        if self.rig is not None and 'rig' in snapshot:
            self.rig.restore(snapshot['rig'])
        if self.faults is not None and 'scenario' in snapshot:
            self.faults.restore(snapshot['scenario'])
            self.sim.set_profile(self.faults.profile(self.base_profile))

    # stepping ----------------------------------------------------------------------------

    @property
    def diverged(self) -> bool:
        """True once the state left the model's range (until reset)."""
        return self.sim.status != Status.OK

    def run_period(self) -> Optional[Sample]:
        """Advance one publish period; None while paused or diverged (nothing to publish)."""
        values = self.step_period()
        if values is None:
            return None
        sim = self.sim
        return Sample(sim.time_s, sim.state.copy(), self._rates.copy(), self._outputs.copy(),
                      float(self._speeds[-1]), sim.distance_m)

    def step_period(self) -> Optional[np.ndarray]:
        """Advance one publish period in one compiled call; the message values, or None.

        The values (see :mod:`~shimmy_ros.core.run.stepper`) live in an array reused every
        period: read them before the next call. None while paused or diverged.
        """
        if self.paused or self.diverged:
            return None
        sim = self.sim
        self._fill_speeds()
        faults = self.faults
        if faults is not None:
            events, runway_changed = faults.begin_period(sim.steps, float(self._speeds[0]),
                                                         sim.state, sim.distance_m)
            self.fault_events.extend(events)
            if runway_changed:
                try:
                    sim.set_profile(faults.profile(self.base_profile))
                except ShimmyError as exc:     # (a runway_profile message made it too big)
                    self.reject(exc)
        if self.rig is not None and self.rig.actuator is not None:
            last_applied = float(self._moments[-1])
            self.rig.actuator.fill(sim.steps, self._moments)
            if faults is not None:
                faults.moments(self._moments, last_applied)
        x = self._x
        if sim.state is not x:                  # reset, disturbed or restored: take it over
            x[:] = sim.state
            sim.state = x
        status, done, distance = stepper.advance_period(
            x, sim.distance_m, self._speeds, self._moments, sim.dt_s, sim._coefficients,
            sim.profile.distance_m, sim.profile.elevation_m, _LIMIT_INDEX, _LIMIT_VALUE,
            self._radius_m, self._sigma_m, self._work, self._x_next, self._rates,
            self._outputs, self._values)
        sim.steps += done
        if status != 0:
            sim.distance_m = distance
            sim.status = Status(status)
            sim.last_outputs = sim.outputs()
            self.diverged_at_s = sim.time_s
            return None
        sim.distance_m = distance
        sim.last_outputs = self._outputs
        self._peaks.append(abs(float(x[State.PSI])))
        self._psi.append((sim.time_s, float(x[State.PSI]), float(self._speeds[-1])))
        return self._values

    def _fill_speeds(self) -> None:
        """The speeds of the next period's steps into the reused array."""
        sim = self.sim
        if self.external_speed_m_s is not None:
            self._speeds.fill(self.external_speed_m_s)
        elif self.schedule.kind == 'constant':
            self._speeds.fill(self.schedule.constant_m_s)
        else:
            self._speeds[:] = self.schedule.speeds(sim.time_s, sim.dt_s, self.steps_per_period)

    def rig_messages(self, stamp_ns: int) -> List[Tuple[str, bytes]]:
        """The rig's messages due at the end of the period just run (stamped ``stamp_ns``).

        (topic key, encoded bytes): ``actuator_applied``, then the sensor messages due.
        Call it once after each :meth:`step_period` that returned values.
        """
        if self.rig is None:
            return []
        v = self._values
        return self.rig.period_messages(self.sim.steps // self.steps_per_period, stamp_ns,
                                        float(v[stepper.POSITION.start]),   # psi
                                        float(v[stepper.VELOCITY.start]),   # psi_dot
                                        float(v[stepper.AXLE_ACCELERATION]),
                                        float(v[stepper.APPLIED_MOMENT]))

    # monitoring --------------------------------------------------------------------------

    @property
    def shimmy_amplitude_rad(self) -> float:
        """Peak |psi| over the last second of simulated time, rad."""
        return max(self._peaks) if self._peaks else abs(float(self.sim.state[State.PSI]))

    def oscillation(self) -> Optional[oscillation.Oscillation]:
        """The shimmy measured over the verdict window (:func:`verdict.window`), or None.

        None until the window holds enough complete cycles, and when the publish rate is
        below MIN_MEASURE_RATE_HZ (too few samples a cycle to measure a shimmy).
        """
        if self.period_s > 1.0 / MIN_MEASURE_RATE_HZ or len(self._psi) < 8:
            return None
        now = self._psi[-1][0]
        if self._oscillation_cache[0] != now:
            t, psi, v = np.array(self._psi).T
            self._oscillation_cache = (now, verdicts.measure(t, psi, v))
        return self._oscillation_cache[1]

    @property
    def forced(self) -> bool:
        """True when the runway has roughness (it forces a response)."""
        return verdicts.forcing(self.sim.profile.elevation_m)

    def verdict(self) -> str:
        """Return the verdict on the run's shimmy (:func:`verdict.judge`), or 'diverged'.

        Self-excited growth is told apart from forced response and transients by the
        linear growth rate at the current speed (closed loop when a controller closes
        it) against the measured oscillation of the verdict window.
        """
        if self.diverged:
            return 'diverged'
        return verdicts.judge(self.growth_rate_per_s(), self.shimmy_amplitude_rad,
                              self.oscillation(), self.forced)

    def growth_rate_per_s(self) -> float:
        """Real part of the least stable (closed-loop) eigenvalue at the current speed, 1/s."""
        return self.analysis.growth_rate_per_s(self.speed_now())
