"""A run of any plant of :mod:`shimmy_ros.core.plants`, written once against its interface.

:class:`PlantSession` is the :class:`~shimmy_ros.core.run.session.GearSession` of a plant
other than the default 5-DOF model (whose own session keeps its compiled, bit-pinned period
step): the same velocity sources, pause, reset, disturbances, rejections, snapshots and
stability verdict, so the node, ``shimmy_simulate`` and the replay drive it unchanged. What
is per plant comes from the plant: its compiled right-hand side (fixed-step RK4, as the
5-DOF model), its runaway limits, the ``gear_states`` joints it has (:attr:`Plant.gear_states`,
plus ``wheel`` when it has a wheel radius; joints it lacks are left out, never faked) and the
``tire_wrench`` components (:meth:`Plant.wrench`). Its critical velocity is the lowest speed
where the least stable eigenvalue of the plant's Jacobian at straight rolling crosses zero
(:class:`PlantLinearAnalysis`).

What such a plant has no input for is refused, not ignored: a runway with elevation (these
plants carry a constant vertical load) and the rig's actuator and sensors (their model is
the 5-DOF gear's axle and strut).
"""

import collections
import math
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from shimmy_ros.core.analysis import stability
from shimmy_ros.core.errors import DivergenceError, InputError
from shimmy_ros.core.physics.integrate import (check_speed, check_step, FixedStepSimulator,
                                               Segment, Status)
from shimmy_ros.core.physics.runway import flat, RunwayProfile
from shimmy_ros.core.plants.base import PlantGear
from shimmy_ros.core.run.session import GearSession, SpeedSchedule, VERDICT_WINDOW_S
from shimmy_ros.core.run.settings import choices_of


def _rk4(f, x, v, dt, c):
    """One classical RK4 step of x' = f(x, v, c) (speed held over the step)."""
    k1 = f(x, v, c)
    k2 = f(x + 0.5 * dt * k1, v, c)
    k3 = f(x + 0.5 * dt * k2, v, c)
    k4 = f(x + dt * k3, v, c)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


class PlantSimulator(FixedStepSimulator):
    """A plant with its own time, state and distance (the :class:`Simulator` interface)."""

    def __init__(self, gear: PlantGear, profile: Optional[RunwayProfile] = None,
                 dt_s: float = 1e-3):
        self.dt_s = check_step(dt_s)
        self.set_parameters(gear)
        self.set_profile(profile if profile is not None else flat())
        self.last_speed_m_s = 0.0
        self.reset()

    def set_parameters(self, gear: PlantGear) -> None:
        """Swap the values (same plant); the state is kept."""
        self.params = gear
        self.plant = gear.plant
        self._coefficients = gear.coefficients
        self._limits = [(i, lim) for i, lim in self.plant.runaway_limits]

    def set_profile(self, profile: RunwayProfile) -> None:
        """Swap the runway profile (only a flat one: the plant has no runway input)."""
        if np.any(np.asarray(profile.elevation_m) != 0.0):
            raise InputError(f'plant {self.plant.name!r} has no runway input (constant '
                             f'vertical load): the runway must be flat', 'profile_unused')
        self.profile = profile

    @property
    def n_states(self) -> int:
        """Length of the plant's state vector."""
        return self.plant.n_states

    def disturb(self, psi_rad: float) -> None:
        """Add a disturbance to the shimmy angle (the plant's amplitude state)."""
        if not math.isfinite(psi_rad):
            raise InputError(f'disturbance psi must be finite, got {psi_rad!r} rad')
        state = self.state.copy()
        state[self.plant.amplitude_state] += psi_rad
        self.state = state

    def outputs(self) -> np.ndarray:
        """(force.y, force.z, torque.z) of tire_wrench at the current state."""
        return self.plant.wrench(self.state, self.last_speed_m_s, self._coefficients)

    def _status(self, x: np.ndarray) -> Status:
        if not np.all(np.isfinite(x)):
            return Status.NON_FINITE
        if any(abs(x[i]) > lim for i, lim in self._limits):
            return Status.RUNAWAY
        return Status.OK

    def advance(self, n_steps: int, speed_m_s: float, record_every: int = 0) -> Segment:
        """Advance ``n_steps`` fixed steps at constant forward speed."""
        if self.status != Status.OK:
            raise DivergenceError(f'the simulation diverged ({self.status.name}) at '
                                  f't = {self.time_s:.3f} s; reset it first')
        return self.advance_schedule(np.full(int(n_steps), check_speed(speed_m_s)),
                                     record_every)

    def advance_schedule(self, speeds_m_s: np.ndarray, record_every: int = 0,
                         moments_nm: Optional[np.ndarray] = None) -> Segment:
        """One RK4 step per entry of ``speeds_m_s``; stops at the first bad state.

        ``moments_nm`` must be None or zeros (these plants take no external moment).
        """
        speeds = np.asarray(speeds_m_s, dtype=float)
        if moments_nm is not None and np.any(np.asarray(moments_nm) != 0.0):
            raise InputError(f'plant {self.plant.name!r} takes no external moment')
        every = record_every if record_every > 0 else max(speeds.size, 1)
        f, c, dt = self.plant.compiled_rhs, self._coefficients, self.dt_s
        wrench = self.plant.compiled_wrench
        x = np.array(self.state, dtype=float)
        s = self.distance_m
        states, outs, dist = [], [], []
        status = Status.OK
        done = 0
        for k in range(speeds.size):
            v = float(speeds[k])
            x_new = _rk4(f, x, v, dt, c)
            status = self._status(x_new)
            if status != Status.OK:
                break
            x = x_new
            s = s + v * dt
            done += 1
            self.last_speed_m_s = v
            if done % every == 0:
                states.append(x)
                outs.append(wrench(x, v, c))
                dist.append(s)
        n = self.plant.n_states
        seg = Segment(x, float(s), status, done,
                      np.array(states).reshape(-1, n), np.array(outs).reshape(-1, 3),
                      np.array(dist))
        self.state = x
        self.distance_m = float(s)
        self.steps += done
        self.status = status
        self.last_outputs = self.outputs()
        return seg


class PlantLinearAnalysis:
    """Growth rate and critical velocity of a plant's straight rolling (open loop only)."""

    closed = False
    loop = None

    def __init__(self, gear: PlantGear):
        self.params = gear
        self.open = self
        self._critical: Optional[stability.CriticalVelocity] = None
        self._rate = (None, 0.0)

    def _eigenvalues(self, v: float) -> np.ndarray:
        plant, c = self.params.plant, self.params.coefficients
        x = plant.equilibrium_guess(v, c)
        return np.linalg.eigvals(plant.jacobian(x, v, c).astype(np.complex128))

    def critical_velocity(self) -> stability.CriticalVelocity:
        """Lowest speed of the default range where the least stable mode's real part > 0."""
        if self._critical is None:
            lo, hi = stability.DEFAULT_SPEED_RANGE_M_S
            step = stability.DEFAULT_GRID_STEP_M_S
            grid = np.linspace(lo, hi, max(int(math.ceil((hi - lo) / step)) + 1, 2))
            rates = np.array([self._eigenvalues(v).real.max() for v in grid])
            above = np.flatnonzero(rates > 0.0)
            if above.size == 0:
                self._critical = stability.CriticalVelocity(None, None, (lo, hi))
            elif above[0] == 0:
                ev = self._eigenvalues(lo)
                self._critical = stability.CriticalVelocity(
                    lo, abs(ev[int(np.argmax(ev.real))].imag) / (2 * math.pi), (lo, hi),
                    unstable_from_start=True)
            else:
                from scipy.optimize import brentq
                i = int(above[0])
                v_c = brentq(lambda v: self._eigenvalues(v).real.max(), grid[i - 1], grid[i],
                             xtol=1e-6)
                ev = self._eigenvalues(v_c)
                self._critical = stability.CriticalVelocity(
                    float(v_c), abs(float(ev[int(np.argmax(ev.real))].imag)) / (2 * math.pi),
                    (lo, hi))
        return self._critical

    def open_loop_critical_velocity(self) -> stability.CriticalVelocity:
        """The same (no controller closes the loop of these plants)."""
        return self.critical_velocity()

    def growth_rate_per_s(self, speed_m_s: float) -> float:
        """Real part of the least stable eigenvalue at a speed, 1/s."""
        speed = max(float(speed_m_s), stability.DEFAULT_SPEED_RANGE_M_S[0])
        if self._rate[0] != speed:
            self._rate = (speed, float(self._eigenvalues(speed).real.max()))
        return self._rate[1]

    def growth_rates_per_s(self, speeds_m_s: np.ndarray) -> np.ndarray:
        """:meth:`growth_rate_per_s` at many speeds."""
        return np.array([self.growth_rate_per_s(v) for v in np.asarray(speeds_m_s, float)])

    def describe_loop(self) -> str:
        """'open'."""
        return 'open'


class PlantSession(GearSession):
    """A :class:`GearSession` of any plant (see the module docstring)."""

    def __init__(self, gear: PlantGear, schedule: SpeedSchedule,
                 profile: Optional[RunwayProfile] = None, dt_s: float = 1e-3,
                 steps_per_period: int = 1, initial_disturbance_rad: float = 1e-3):
        if steps_per_period < 1:
            raise InputError(f'steps per period must be at least 1, got {steps_per_period!r}')
        plant = gear.plant
        self.sim = PlantSimulator(gear, profile, dt_s)
        self.schedule = schedule
        self.steps_per_period = int(steps_per_period)
        self.external_speed_m_s: Optional[float] = None
        self.paused = False
        self.rejections: Dict[str, int] = collections.Counter()
        self.diverged_at_s: Optional[float] = None
        self._peaks = collections.deque(maxlen=self.periods_per_second)
        self._psi = collections.deque(
            maxlen=max(2, int(round(VERDICT_WINDOW_S / self.period_s))))
        self._oscillation_cache = (None, None)
        self.linear = PlantLinearAnalysis(gear)
        self.rig = None
        self.faults = None
        self.fault_events: List[Dict[str, Any]] = []
        self.joint_names = plant.joint_names()
        nj = len(self.joint_names)
        self.message_slices = (slice(0, nj), slice(nj, 2 * nj), slice(2 * nj, 2 * nj + 3),
                               slice(2 * nj + 3, 2 * nj + 6))
        self.amplitude_index = plant.amplitude_state
        self._values = np.zeros(2 * nj + 6)
        self._speeds = np.zeros(self.steps_per_period)
        self._rates = np.zeros(plant.n_states)
        self._outputs = np.zeros(3)
        if initial_disturbance_rad:
            self.sim.disturb(initial_disturbance_rad)

    # configuration ---------------------------------------------------------------------

    @property
    def plant(self):
        """The plant of the run."""
        return self.sim.plant

    def set_scenario(self, scenario) -> None:
        """None only: a fault scenario acts on the dsj2023 rig and runway these plants lack."""
        if scenario is not None:
            raise InputError(f'plant {self.plant.name!r} takes no fault scenario (its events '
                             f'act on the dsj2023 actuator, sensors and runway elevation)')

    def set_loop(self, loop) -> None:
        """Only an open loop: these plants have no actuator."""
        if loop is not None:
            raise InputError(f'plant {self.plant.name!r} has no actuator to close a loop with')

    def set_parameters(self, gear: PlantGear) -> None:
        """Swap the values between periods; the state is kept."""
        self.sim.set_parameters(gear)
        self.linear = PlantLinearAnalysis(gear)

    def changed_settings(self, settings: Dict[str, Any], changes: Dict[str, Any]
                         ) -> Tuple[PlantGear, Dict[str, Any]]:
        """Values and run settings after ``changes`` (validated together)."""
        values = dict(self.params.values)
        new = dict(settings)
        for name, value in changes.items():
            if name.startswith('gear.'):
                key = name[len('gear.'):]
                values[key] = float(value) if isinstance(value, int) and not isinstance(
                    value, bool) else value
                continue
            choices = choices_of(name)
            if choices and value not in choices:
                raise InputError(f'{name} must be one of {", ".join(choices)}, got '
                                 f'{value!r}', 'parameter')
            new[name] = value
        gear = self.plant.gear(values)
        SpeedSchedule.from_settings(new)
        return gear, new

    def configure_rig(self, settings: Dict[str, Any]):
        """No rig: refused when the run settings enable the actuator or a sensor."""
        enabled = [k for k, v in settings.items() if k.endswith('.enabled') and v is True
                   and k.split('.')[0] in ('actuator', 'sensors')]
        if enabled:
            raise InputError(f'{enabled[0]}: plant {self.plant.name!r} has no rig (the '
                             f'actuator and sensors model the dsj2023 axle and strut)')
        self.rig = None
        return None

    def sample_messages(self, time_ns: int, sample) -> List[Tuple[str, dict]]:
        """The messages of one published period, (topic key, message)."""
        from shimmy_ros.core.formats import messages as msgs
        position, velocity, force, torque = self._columns(
            sample.state[None, :], sample.rates[None, :], np.array([sample.speed_m_s]),
            np.array([sample.distance_m]), sample.outputs[None, :])
        return [('gear_states', {'header': {'stamp': msgs.stamp(time_ns),
                                            'frame_id': msgs.GEAR_FRAME},
                                 'name': list(self.joint_names),
                                 'position': position[0].tolist(),
                                 'velocity': velocity[0].tolist(), 'effort': []}),
                ('tire_wrench', {'header': {'stamp': msgs.stamp(time_ns),
                                            'frame_id': msgs.CONTACT_FRAME},
                                 'wrench': {'force': dict(zip('xyz', force[0].tolist())),
                                            'torque': dict(zip('xyz', torque[0].tolist()))}})]

    # messages ----------------------------------------------------------------------------

    def _columns(self, states, rates, speeds, distances, outputs):
        """(position, velocity, force, torque) of N periods, from the plant's declarations."""
        plant, values = self.plant, self.params.values
        n = states.shape[0]
        joints = plant.gear_states
        nj = len(self.joint_names)
        position = np.empty((n, nj))
        velocity = np.empty((n, nj))
        for j, joint in enumerate(joints):
            scale = 1.0 if joint.scale is None else values[joint.scale]
            position[:, j] = scale * states[:, joint.state]
            velocity[:, j] = scale * (states[:, joint.rate] if joint.rate is not None
                                      else rates[:, joint.state])
        if plant.wheel_radius is not None:
            r = values[plant.wheel_radius]
            position[:, nj - 1] = np.asarray(distances, dtype=float) / r
            velocity[:, nj - 1] = np.asarray(speeds, dtype=float) / r
        force = np.zeros((n, 3))
        torque = np.zeros((n, 3))
        force[:, 1:] = outputs[:, :2]
        torque[:, 2] = outputs[:, 2]
        return position, velocity, force, torque

    def period_columns(self, seg: Segment, last_speeds, last_moments):
        """The columns of a segment's periods, and the axle acceleration (none: zeros)."""
        plant, c = self.plant, self.sim._coefficients
        rates = np.array([plant.rhs(x, v, c) for x, v in zip(seg.states, last_speeds)]
                         ).reshape(seg.states.shape)
        position, velocity, force, torque = self._columns(seg.states, rates, last_speeds,
                                                          seg.distance_m, seg.outputs)
        return position, velocity, force, torque, np.zeros(seg.states.shape[0])

    # stepping ----------------------------------------------------------------------------

    def _warm_up(self) -> None:
        """Nothing to compile ahead beyond the plant's functions (compiled at import)."""

    def step_period(self) -> Optional[np.ndarray]:
        """Advance one publish period; the message values (reused array), or None."""
        if self.paused or self.diverged:
            return None
        sim = self.sim
        self._fill_speeds()
        seg = sim.advance_schedule(self._speeds, self.steps_per_period)
        if seg.status != Status.OK:
            self.diverged_at_s = sim.time_s
            return None
        v = float(self._speeds[-1])
        x = sim.state
        self._rates[:] = self.plant.rhs(x, v, sim._coefficients)
        self._outputs[:] = sim.last_outputs
        position, velocity, force, torque = self._columns(
            x[None, :], self._rates[None, :], np.array([v]), np.array([sim.distance_m]),
            self._outputs[None, :])
        p, q, f, t = self.message_slices
        self._values[p] = position[0]
        self._values[q] = velocity[0]
        self._values[f] = force[0]
        self._values[t] = torque[0]
        amp = float(x[self.amplitude_index])
        self._peaks.append(abs(amp))
        self._psi.append((sim.time_s, amp, v))
        return self._values

    def rig_messages(self, stamp_ns: int) -> List[Tuple[str, bytes]]:
        """None (no rig)."""
        return []

    @property
    def shimmy_amplitude_rad(self) -> float:
        """Peak |psi| over the last second of simulated time, rad."""
        return max(self._peaks) if self._peaks else abs(
            float(self.sim.state[self.amplitude_index]))
