"""Fixed-step integration of the gear model, and the simulator that owns time and state.

* :func:`rk4_step` is the classical 4th-order Runge-Kutta step for any compiled
  right-hand side ``f(t, x, p, out)``; its work per step is fixed (four evaluations).
  :func:`gear_rk4_step` is the same step of the gear model written out for speed.
* :func:`integrate` advances the gear model over a sequence of steps, each with its own
  forward speed and external strut-axis moment (both held over the step), sampling the
  runway table at the tire contact from the distance travelled. It stops at the first
  non-finite or runaway state and reports it; it never returns such a state.
* :class:`Simulator` owns time, state and distance, and advances with given inputs.
  Stepping in one call or in many gives bit-identical trajectories.
"""

import dataclasses
import enum
import math
from typing import Optional

import numpy as np

from shimmy_ros.core.errors import DivergenceError, InputError
from shimmy_ros.core.physics import model
from shimmy_ros.core.physics.compiled import kernel, njit
from shimmy_ros.core.physics.model import N_OUTPUTS, N_STATES, State
from shimmy_ros.core.physics.parameters import GearParameters
from shimmy_ros.core.physics.runway import flat, RunwayProfile

#: The paper's initial shimmy disturbance, rad (section 4).
PAPER_DISTURBANCE_RAD = 0.001
#: State components smaller than this are set to zero after each step of the gear model.
#: A decaying run otherwise reaches subnormal numbers (after about 900 s at 15 m/s), whose
#: arithmetic costs about 20 times more per step; 1e-250 is far below any physical value
#: and far enough above the subnormal range (2.2e-308) that no product of a state with a
#: coefficient or the step becomes subnormal. Trajectories above 1e-200 keep their bits.
FLUSH_BELOW = 1e-250
#: Default model step, s: RK4 at 1 ms resolves the 10-35 Hz gear modes and stays stable for
#: the tire pole v/sigma up to 2.78/dt (about 280 m/s at sigma = 0.1 m).
DEFAULT_STEP_S = 1e-3


class Status(enum.IntEnum):
    """Health of the simulated state."""

    OK = 0
    NON_FINITE = 1   #: a state became NaN or infinite
    RUNAWAY = 2      #: a state left model.RUNAWAY_LIMITS


_LIMIT_INDEX = np.array([int(k) for k in model.RUNAWAY_LIMITS], dtype=np.int64)
_LIMIT_VALUE = np.array(list(model.RUNAWAY_LIMITS.values()))


@njit(cache=False, inline='always')
def rk4_step(f, t, x, h, p, work, x_next):
    """One classical Runge-Kutta step of x' = f(t, x, p) from t to t + h, into ``x_next``.

    ``f(t, x, p, out)`` writes the derivative into ``out``; ``work`` is a (5, n) scratch
    array, so that a step allocates nothing. ``x_next`` must not alias ``x``. Inlined into
    its callers: a compiled function taking another as argument cannot be cached by numba,
    its inlined callers can.
    """
    n = x.shape[0]              # any system (gear_rk4_step is the gear's, unrolled)
    k1, k2, k3, k4, stage = work[0], work[1], work[2], work[3], work[4]
    f(t, x, p, k1)
    for i in range(n):
        stage[i] = x[i] + 0.5 * h * k1[i]
    f(t + 0.5 * h, stage, p, k2)
    for i in range(n):
        stage[i] = x[i] + 0.5 * h * k2[i]
    f(t + 0.5 * h, stage, p, k3)
    for i in range(n):
        stage[i] = x[i] + h * k3[i]
    f(t + h, stage, p, k4)
    for i in range(n):
        x_next[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(inline='always')
def sample_profile(prof_s, prof_z, s):
    """Return (q, dq/ds) of a strictly increasing table at distance s; held outside it."""
    n = prof_s.shape[0]
    if s < prof_s[0]:
        return prof_z[0], 0.0
    if s >= prof_s[n - 1]:
        return prof_z[n - 1], 0.0
    lo, hi = 0, n - 1          # bisection: prof_s[lo] <= s < prof_s[hi]
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if prof_s[mid] <= s:
            lo = mid
        else:
            hi = mid
    slope = (prof_z[hi] - prof_z[lo]) / (prof_s[hi] - prof_s[lo])
    return prof_z[lo] + slope * (s - prof_s[lo]), slope


@njit(cache=False, inline='always')
def gear_derivative(t, x, p, out):
    """The gear model as ``f(t, x, p, out)`` for :func:`rk4_step`, t from the step start.

    p = (coefficients, speed over the step, distance at the step start, profile distances,
    profile elevations, external strut-axis moment over the step); the tire contact is at
    s0 + v t.
    """
    c, v, s0, prof_s, prof_z, m_a = p
    q, slope = sample_profile(prof_s, prof_z, s0 + v * t)
    model.rhs_moment_into(out, x, v, q, v * slope, m_a, c)


@kernel
def gear_rk4_step(x, v, m_a, s0, h, c, prof_s, prof_z, work, x_next):
    """:func:`rk4_step` of :func:`gear_derivative`, with the arguments passed directly.

    ``m_a`` is the external moment about the strut axis over the step, N m (eq 8). The same
    arithmetic in the same order (a test checks bit equality), 30 % faster because no tuple
    of arrays is handed to each stage; components below :data:`FLUSH_BELOW` are set to zero.
    """
    n = N_STATES                # a compile-time constant: the loops unroll, as in C
    k1, k2, k3, k4, stage = work[0], work[1], work[2], work[3], work[4]
    q, slope = sample_profile(prof_s, prof_z, s0)
    model.rhs_moment_into(k1, x, v, q, v * slope, m_a, c)
    for i in range(n):
        stage[i] = x[i] + 0.5 * h * k1[i]
    q, slope = sample_profile(prof_s, prof_z, s0 + v * (0.5 * h))
    model.rhs_moment_into(k2, stage, v, q, v * slope, m_a, c)
    for i in range(n):
        stage[i] = x[i] + 0.5 * h * k2[i]
    model.rhs_moment_into(k3, stage, v, q, v * slope, m_a, c)
    for i in range(n):
        stage[i] = x[i] + h * k3[i]
    q, slope = sample_profile(prof_s, prof_z, s0 + v * h)
    model.rhs_moment_into(k4, stage, v, q, v * slope, m_a, c)
    for i in range(n):
        xi = x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        # flush what is far below any physical meaning to zero, before it turns subnormal
        x_next[i] = 0.0 if abs(xi) < FLUSH_BELOW else xi      # (NaN stays NaN)


@kernel(inline='always')
def _status(x, limit_index, limit_value):
    for i in range(N_STATES):
        if not math.isfinite(x[i]):
            return 1
    for j in range(limit_index.shape[0]):
        if abs(x[limit_index[j]]) > limit_value[j]:
            return 2
    return 0


@kernel
def _advance(x, x_new, work, s0, speeds, moments, dt, c, prof_s, prof_z, record_every,
             limit_index, limit_value, states, outs, dist):
    """The stepping loop of :func:`integrate`, allocation-free (a kernel: no refcounting).

    Advances ``x`` (in place) one RK4 step per speed (and moment), writing every
    ``record_every``-th state, outputs and distance into the given arrays; stops at the
    first non-finite or runaway state, leaving ``x`` at the last good one. Returns (status,
    steps done, distance).
    """
    n_x = N_STATES
    s = s0
    status = 0
    done = 0
    until_record = record_every
    for k in range(speeds.shape[0]):
        v = speeds[k]
        gear_rk4_step(x, v, moments[k], s, dt, c, prof_s, prof_z, work, x_new)
        status = _status(x_new, limit_index, limit_value)
        if status != 0:
            break
        for i in range(n_x):
            x[i] = x_new[i]
        s = s + v * dt
        done = k + 1
        until_record -= 1
        if until_record == 0:
            until_record = record_every
            r = done // record_every - 1
            for i in range(n_x):
                states[r, i] = x[i]
            q, _ = sample_profile(prof_s, prof_z, s)
            model.outputs_into(outs[r], x, q, c)
            dist[r] = s
    return status, done, s


@njit
def _integrate(x0, s0, speeds, moments, dt, c, prof_s, prof_z, record_every, limit_index,
               limit_value):
    n_rec = speeds.shape[0] // record_every
    states = np.empty((n_rec, x0.shape[0]))
    outs = np.empty((n_rec, N_OUTPUTS))
    dist = np.empty(n_rec)
    x = x0.copy()
    status, done, s = _advance(x, np.empty_like(x), np.empty((5, x.shape[0])), s0, speeds,
                               moments, dt, c, prof_s, prof_z, record_every, limit_index,
                               limit_value, states, outs, dist)
    n_done_rec = done // record_every
    return x, s, status, done, states[:n_done_rec], outs[:n_done_rec], dist[:n_done_rec]


@dataclasses.dataclass(frozen=True)
class Segment:
    """The result of integrating a number of steps.

    ``states``, ``outputs`` and ``distance_m`` hold every ``record_every``-th step of the
    steps completed; ``state`` and ``distance_end_m`` are the last finite, in-range state.
    """

    state: np.ndarray
    distance_end_m: float
    status: Status
    steps_done: int
    states: np.ndarray
    outputs: np.ndarray
    distance_m: np.ndarray


def integrate(x0: np.ndarray, distance_m: float, speeds_m_s: np.ndarray, dt_s: float,
              coefficients: np.ndarray, profile: RunwayProfile, record_every: int = 1,
              moments_nm: Optional[np.ndarray] = None) -> Segment:
    """Advance the gear model one RK4 step per entry of ``speeds_m_s`` (held over its step).

    ``moments_nm``: the external moment about the strut axis over each step, N m (eq 8);
    None for none. Checked finite: the model never sees a non-finite input.
    """
    speeds = np.ascontiguousarray(speeds_m_s, dtype=float)
    if speeds.ndim != 1:
        raise InputError(f'speeds must be 1-D, got shape {speeds.shape}')
    if record_every < 1:
        raise InputError(f'record_every must be at least 1, got {record_every!r}')
    if moments_nm is None:
        moments = np.zeros(speeds.shape[0])
    else:
        moments = np.ascontiguousarray(moments_nm, dtype=float)
        if moments.shape != speeds.shape:
            raise InputError(f'moments must match the speeds, shape {speeds.shape}; got '
                             f'{moments.shape}')
        if not np.all(np.isfinite(moments)):
            bad = moments[~np.isfinite(moments)][0]
            raise InputError(f'strut-axis moment must be finite, got {bad!r} N m')
    x, s, status, done, states, outs, dist = _integrate(
        np.ascontiguousarray(x0, dtype=float), float(distance_m), speeds, moments,
        float(dt_s), coefficients, profile.distance_m, profile.elevation_m,
        int(record_every), _LIMIT_INDEX, _LIMIT_VALUE)
    return Segment(x, float(s), Status(status), int(done), states, outs, dist)


def check_speed(speed_m_s: float) -> float:
    """Validate a forward speed, m/s: finite and non-negative."""
    try:
        v = float(speed_m_s)
    except (TypeError, ValueError):
        raise InputError(f'forward speed must be a number, got {speed_m_s!r}') from None
    if not math.isfinite(v) or v < 0.0:
        raise InputError(f'forward speed must be finite and non-negative, got {v!r} m/s')
    return v


def check_step(dt_s: float) -> float:
    """Validate a model step, s: finite and positive."""
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        raise InputError(f'model step dt_s must be positive, got {dt_s!r}')
    return float(dt_s)


class FixedStepSimulator:
    """What every simulator keeps: fixed step ``dt_s``, step count, distance, state, status.

    Shared by :class:`Simulator` and the plants' ``PlantSimulator``
    (:mod:`shimmy_ros.core.run.plant_session`); a subclass gives ``n_states`` and
    ``outputs()`` and sets ``dt_s`` (:func:`check_step`) before its first :meth:`reset`.
    """

    n_states: int = N_STATES

    def reset(self, state: Optional[np.ndarray] = None, distance_m: float = 0.0,
              keep_time: bool = False) -> None:
        """Return to straight rolling (or the given state), at t = 0 and ``distance_m``.

        ``keep_time`` keeps simulated time and distance running (a reset during a run).
        """
        n = self.n_states
        state = np.zeros(n) if state is None else np.array(state, dtype=float)
        if state.shape != (n,) or not np.all(np.isfinite(state)):
            raise InputError(f'initial state must be {n} finite values, got {state!r}')
        if not math.isfinite(distance_m):
            raise InputError(f'distance must be finite, got {distance_m!r} m')
        if not keep_time:
            self.steps = 0
            self.distance_m = float(distance_m)
        self.state = state
        self.status = Status.OK
        self.last_outputs = self.outputs()

    @property
    def time_s(self) -> float:
        """Simulated time, s (steps times the fixed step: no accumulated rounding)."""
        return self.steps * self.dt_s

    def outputs(self) -> np.ndarray:
        """The outputs at the current state (the subclass's)."""
        raise NotImplementedError


class Simulator(FixedStepSimulator):
    """The gear model with its own time, state and distance travelled.

    ``advance`` steps the model with a given forward speed; after a non-finite or runaway
    state the simulator holds its last good state, reports ``status`` and refuses to
    advance until :meth:`reset`.
    """

    def __init__(self, params: GearParameters, profile: Optional[RunwayProfile] = None,
                 dt_s: float = DEFAULT_STEP_S):
        self.dt_s = check_step(dt_s)
        self.set_parameters(params)
        self.profile = profile if profile is not None else flat()
        self.reset()

    def warm_up(self) -> None:
        """Compile (or load from the cache) the integrator now, not at the first step."""
        integrate(self.state, self.distance_m, np.zeros(0), self.dt_s, self._coefficients,
                  self.profile, 1)
        model.rhs(self.state, 0.0, 0.0, 0.0, self._coefficients)

    def set_parameters(self, params: GearParameters) -> None:
        """Swap the gear parameters; the state is kept."""
        self.params = params
        self._coefficients = model.pack(params)

    def set_profile(self, profile: RunwayProfile) -> None:
        """Swap the runway profile; distance travelled is kept."""
        self.profile = profile

    def disturb(self, psi_rad: float = PAPER_DISTURBANCE_RAD) -> None:
        """Add a shimmy-angle disturbance (the paper's 0.001 rad by default)."""
        if not math.isfinite(psi_rad):
            raise InputError(f'disturbance psi must be finite, got {psi_rad!r} rad')
        state = self.state.copy()
        state[State.PSI] += psi_rad
        self.state = state

    def outputs(self) -> np.ndarray:
        """Outputs (model.Output order) at the current state and contact point."""
        q = float(self.profile.elevation(self.distance_m))
        return model.outputs(self.state, q, self._coefficients)

    def advance(self, n_steps: int, speed_m_s: float, record_every: int = 0) -> Segment:
        """Advance ``n_steps`` fixed steps at constant forward speed.

        ``record_every`` > 0 returns every such step's state and outputs in the segment.
        Raises :class:`DivergenceError` when the simulator already diverged.
        """
        if self.status != Status.OK:
            raise DivergenceError(f'the simulation diverged ({self.status.name}) at '
                                  f't = {self.time_s:.3f} s; reset it first')
        if n_steps < 0:
            raise InputError(f'n_steps must be non-negative, got {n_steps!r}')
        speeds = np.full(int(n_steps), check_speed(speed_m_s))
        return self.advance_schedule(speeds, record_every)

    def advance_schedule(self, speeds_m_s: np.ndarray, record_every: int = 0,
                         moments_nm: Optional[np.ndarray] = None) -> Segment:
        """Advance one step per entry of ``speeds_m_s`` (forward speed held over each step).

        ``moments_nm``: external strut-axis moment over each step, N m (None: none).
        """
        speeds = np.asarray(speeds_m_s, dtype=float)
        if speeds.size and not (np.all(np.isfinite(speeds)) and speeds.min() >= 0.0):
            bad = speeds[~np.isfinite(speeds) | (speeds < 0.0)][0]
            raise InputError(f'forward speed must be finite and non-negative, got {bad!r} m/s')
        every = record_every if record_every > 0 else max(speeds.size, 1)
        seg = integrate(self.state, self.distance_m, speeds, self.dt_s, self._coefficients,
                        self.profile, every, moments_nm)
        self.state = seg.state
        self.distance_m = seg.distance_end_m
        self.steps += seg.steps_done
        self.status = seg.status
        recorded_last = seg.steps_done > 0 and seg.steps_done % every == 0
        self.last_outputs = seg.outputs[-1] if recorded_last else self.outputs()
        return seg


@dataclasses.dataclass(frozen=True)
class Response:
    """A simulated response at 1/dt_s resolution: time, states, outputs, speed, distance."""

    time_s: np.ndarray
    states: np.ndarray
    outputs: np.ndarray
    speed_m_s: np.ndarray
    distance_m: np.ndarray
    status: Status

    @property
    def psi(self) -> np.ndarray:
        """Shimmy angle history, rad."""
        return self.states[:, State.PSI]


def simulate_response(params: GearParameters, speed_m_s: float, duration_s: float,
                      psi0_rad: float = PAPER_DISTURBANCE_RAD,
                      profile: Optional[RunwayProfile] = None,
                      dt_s: float = DEFAULT_STEP_S, record_every: int = 1) -> Response:
    """Simulate a disturbance response at constant speed (the paper's Figs 2-4 runs)."""
    sim = Simulator(params, profile, dt_s)
    sim.disturb(psi0_rad)
    n = int(round(duration_s / dt_s))
    x0 = sim.state.copy()
    y0 = sim.outputs()
    seg = sim.advance(n, speed_m_s, record_every=record_every)
    m = seg.states.shape[0]
    time = np.arange(m + 1) * dt_s * record_every
    return Response(time, np.vstack([x0, seg.states]), np.vstack([y0, seg.outputs]),
                    np.full(m + 1, float(speed_m_s)),
                    np.concatenate([[0.0], seg.distance_m]), seg.status)


__all__ = ['N_OUTPUTS', 'Segment', 'Simulator', 'Status', 'integrate', 'rk4_step',
           'simulate_response']
