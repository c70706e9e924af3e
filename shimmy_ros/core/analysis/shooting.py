"""Shimmy limit cycles by shooting: one periodic orbit at a speed, its Floquet multipliers.

Unknowns: a point x0 on the section psi_dot = 0 and the period T. Newton's method (steps
solved with ``scipy.linalg``) drives the return-map residual phi_T(x0) - x0 and the phase
condition psi_dot(x0) = 0 to zero; phi_T is the flow over T in n fixed RK4 steps of
h = T / n of the compiled model (:func:`model.rhs_into`). Its derivative with respect to x0,
the **monodromy matrix**, is the product of the steps' tangent maps, each by central
differences of the compiled RK4 step; d phi_T / dT and d phi_T / dv are central differences
of the flow. The **Floquet multipliers** are the eigenvalues of the monodromy matrix at the
solution: one of them is 1 (the *trivial* multiplier, eigenvector along the flow); the orbit
is stable when all the others lie inside the unit circle.

The continuation of these orbits in speed is :mod:`limit_cycles` (which re-exports the
public names of this module); brute-force sweeps by time simulation are :mod:`sweeps`.
"""

import dataclasses
import math
from typing import Any, Dict, Optional, Tuple
import warnings

import numpy as np
from scipy import linalg

from shimmy_ros.core.analysis import stability
from shimmy_ros.core.errors import ConvergenceError, InputError
from shimmy_ros.core.physics import model
from shimmy_ros.core.physics.compiled import njit
from shimmy_ros.core.physics.integrate import PAPER_DISTURBANCE_RAD, Simulator, Status
from shimmy_ros.core.physics.model import N_STATES, State
from shimmy_ros.core.physics.parameters import GearParameters

#: Largest RK4 step of the shooting flow, s (a 12 Hz shimmy: about 170 steps a cycle).
MAX_STEP_S = 5e-4
#: Largest h v / sigma: the tire pole of eq (18) resolved at every speed.
MAX_TIRE_POLE_STEP = 0.5
#: Fewest RK4 steps per period, and the multiple the step count is rounded up to.
MIN_STEPS = 100
STEP_QUANTUM = 32
#: Relative size of the central-difference perturbations of the tangent maps.
FD_RELATIVE = 1e-7
#: Newton: converged when the scaled correction is below this; at most this many steps.
NEWTON_TOL = 1e-9
NEWTON_MAX_ITER = 12


# compiled kernels ----------------------------------------------------------------------------

@njit
def _step(x, v, h, c, work, out):
    """One classical RK4 step of the gear model on a flat runway (q = q_dot = 0)."""
    n = x.shape[0]
    k1, k2, k3, k4, stage = work[0], work[1], work[2], work[3], work[4]
    model.rhs_into(k1, x, v, 0.0, 0.0, c)
    for i in range(n):
        stage[i] = x[i] + 0.5 * h * k1[i]
    model.rhs_into(k2, stage, v, 0.0, 0.0, c)
    for i in range(n):
        stage[i] = x[i] + 0.5 * h * k2[i]
    model.rhs_into(k3, stage, v, 0.0, 0.0, c)
    for i in range(n):
        stage[i] = x[i] + h * k3[i]
    model.rhs_into(k4, stage, v, 0.0, 0.0, c)
    for i in range(n):
        out[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit
def _flow(x0, v, period, n, c):
    """phi_T(x0) in n steps, and the extremes of psi and F_R over the orbit.

    Returns (x_T, psi_max, psi_min, f_r_max, f_r_min, finite).
    """
    h = period / n
    x = x0.copy()
    y = np.empty_like(x)
    work = np.empty((5, x.shape[0]))
    psi_max = psi_min = x[State.PSI]
    f_r = model.lateral_force(x, 0.0, c)
    f_max = f_min = f_r
    for _ in range(n):
        _step(x, v, h, c, work, y)
        x, y = y, x
        if not math.isfinite(x[State.PSI]):
            return x, psi_max, psi_min, f_max, f_min, False
        psi_max = max(psi_max, x[State.PSI])
        psi_min = min(psi_min, x[State.PSI])
        f_r = model.lateral_force(x, 0.0, c)
        f_max = max(f_max, f_r)
        f_min = min(f_min, f_r)
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return x, psi_max, psi_min, f_max, f_min, False
    return x, psi_max, psi_min, f_max, f_min, True


@njit
def _flow_tangent(x0, v, period, n, c, eps, eps_v):
    """phi_T(x0), its monodromy matrix d phi_T / d x0 and d phi_T / dv.

    Each step's tangent map is a central difference of the RK4 step (perturbations eps per
    state, eps_v in speed); the monodromy matrix is their product along the orbit.
    """
    m = x0.shape[0]
    h = period / n
    x = x0.copy()
    x_next = np.empty(m)
    plus = np.empty(m)
    minus = np.empty(m)
    probe = np.empty(m)
    work = np.empty((5, m))
    mono = np.eye(m)
    dv = np.zeros(m)
    jac = np.empty((m, m))
    jv = np.empty(m)
    tmp = np.empty((m, m))
    tmp_v = np.empty(m)
    for _ in range(n):
        _step(x, v, h, c, work, x_next)
        for j in range(m):
            for i in range(m):
                probe[i] = x[i]
            probe[j] = x[j] + eps[j]
            _step(probe, v, h, c, work, plus)
            probe[j] = x[j] - eps[j]
            _step(probe, v, h, c, work, minus)
            for i in range(m):
                jac[i, j] = (plus[i] - minus[i]) / (2.0 * eps[j])
        _step(x, v + eps_v, h, c, work, plus)
        _step(x, v - eps_v, h, c, work, minus)
        for i in range(m):
            jv[i] = (plus[i] - minus[i]) / (2.0 * eps_v)
        for i in range(m):                       # mono <- jac @ mono, dv <- jac @ dv + jv
            acc_v = jv[i]
            for k in range(m):
                acc_v += jac[i, k] * dv[k]
            tmp_v[i] = acc_v
            for j in range(m):
                acc = 0.0
                for k in range(m):
                    acc += jac[i, k] * mono[k, j]
                tmp[i, j] = acc
        for i in range(m):
            dv[i] = tmp_v[i]
            for j in range(m):
                mono[i, j] = tmp[i, j]
        for i in range(m):
            x[i] = x_next[i]
    return x, mono, dv


# results --------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class LimitCycle:
    """A periodic orbit of the gear at a constant speed on a flat runway."""

    speed_m_s: float
    period_s: float
    state: np.ndarray             #: the orbit's point on the section psi_dot = 0 (State order)
    psi_max_rad: float
    psi_min_rad: float
    lateral_force_max_n: float
    lateral_force_min_n: float
    multipliers: np.ndarray       #: the non-trivial Floquet multipliers, largest |mu| first
    trivial_multiplier: complex   #: the multiplier along the flow (1 in exact arithmetic)
    iterations: int               #: Newton iterations of the last solve
    steps_per_period: int
    monodromy: np.ndarray         #: d phi_T / d x0 at the orbit (Floquet multipliers: eig)

    @property
    def frequency_hz(self) -> float:
        """Shimmy frequency of the orbit, Hz."""
        return 1.0 / self.period_s

    @property
    def psi_amplitude_rad(self) -> float:
        """Half the peak-to-peak shimmy angle, rad."""
        return 0.5 * (self.psi_max_rad - self.psi_min_rad)

    @property
    def lateral_force_amplitude_n(self) -> float:
        """Half the peak-to-peak lateral tire force F_R, N."""
        return 0.5 * (self.lateral_force_max_n - self.lateral_force_min_n)

    @property
    def max_multiplier(self) -> float:
        """Largest |mu| of the non-trivial multipliers (below 1: stable)."""
        return float(np.abs(self.multipliers).max()) if self.multipliers.size else 0.0

    @property
    def stable(self) -> bool:
        """True when every non-trivial Floquet multiplier lies inside the unit circle."""
        return self.max_multiplier < 1.0

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready form (SI units; multipliers as [re, im] pairs)."""
        return {
            'speed_m_s': self.speed_m_s, 'speed_km_h': self.speed_m_s * stability.MS_TO_KMH,
            'period_s': self.period_s, 'frequency_hz': self.frequency_hz,
            'psi_amplitude_rad': self.psi_amplitude_rad,
            'psi_amplitude_deg': math.degrees(self.psi_amplitude_rad),
            'psi_max_rad': self.psi_max_rad, 'psi_min_rad': self.psi_min_rad,
            'lateral_force_amplitude_n': self.lateral_force_amplitude_n,
            'stable': self.stable, 'max_multiplier': self.max_multiplier,
            'multipliers': [[float(m.real), float(m.imag)] for m in self.multipliers],
            'trivial_multiplier': [float(self.trivial_multiplier.real),
                                   float(self.trivial_multiplier.imag)],
            'state': [float(x) for x in self.state]}


# shooting ---------------------------------------------------------------------------------------

def _solve(a: np.ndarray, b: np.ndarray) -> Optional[np.ndarray]:
    """Solve a x = b; None when a or b is not finite (a flow that ran away) or a singular."""
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', linalg.LinAlgWarning)
            return linalg.solve(a, b)
    except linalg.LinAlgError:
        return None


def steps_per_period(period_s: float, speed_m_s: float, params: GearParameters) -> int:
    """RK4 steps for one period: h <= MAX_STEP_S and h v / sigma <= MAX_TIRE_POLE_STEP.

    Rounded up to a multiple of STEP_QUANTUM, so that a branch changes its discretisation
    (and recomputes its Jacobian) only now and then.
    """
    h = min(MAX_STEP_S, MAX_TIRE_POLE_STEP * params.relaxation_length_m / max(speed_m_s, 1e-9))
    n = max(MIN_STEPS, int(math.ceil(period_s / h)))
    return STEP_QUANTUM * int(math.ceil(n / STEP_QUANTUM))


def state_scale(params: GearParameters, speed_m_s: float) -> np.ndarray:
    """Typical magnitude of each state per radian of psi: the critical mode's shape.

    Taken from the least stable eigenvector at the speed (psi component 1), floored at 1e-6
    of its largest entry; used to scale Newton's tolerances and the difference steps.
    """
    vals, vecs = np.linalg.eig(model.jacobian(float(speed_m_s), model.pack(params)))
    vec = vecs[:, int(np.argmax(vals.real))]
    if abs(vec[State.PSI]) < 1e-12:
        return np.ones(N_STATES)
    mag = np.abs(vec / vec[State.PSI])
    return np.maximum(mag, 1e-6 * mag.max())


class _Problem:
    """The compiled model at one parameter set, with the scalings of its Newton solves."""

    def __init__(self, params: GearParameters, scale: np.ndarray):
        self.params = params
        self.c = model.pack(params)
        self.scale = scale

    def flow(self, x0, v, period, n):
        return _flow(np.ascontiguousarray(x0, dtype=float), float(v), float(period), int(n),
                     self.c)

    def tangent(self, x0, v, period, n, amplitude):
        """(x_T, d x_T / d x0, d x_T / dT, d x_T / dv) by central differences."""
        eps = FD_RELATIVE * self.scale * max(amplitude, 1e-3)
        eps_v = FD_RELATIVE * max(v, 1.0) * 10.0
        x_t, mono, dv = _flow_tangent(np.ascontiguousarray(x0, dtype=float), float(v),
                                      float(period), int(n), self.c, eps, eps_v)
        d_t = FD_RELATIVE * period * 10.0
        plus = self.flow(x0, v, period + d_t, n)[0]
        minus = self.flow(x0, v, period - d_t, n)[0]
        with np.errstate(invalid='ignore', over='ignore'):   # a runaway flow: caught later
            return x_t, mono, (plus - minus) / (2.0 * d_t), dv

    def cycle(self, x0, v, period, n, mono, iterations) -> LimitCycle:
        """The LimitCycle at a converged point (monodromy from the last Newton step)."""
        _, psi_max, psi_min, f_max, f_min, _ = self.flow(x0, v, period, n)
        vals, vecs = np.linalg.eig(mono)
        f0 = model.rhs(np.ascontiguousarray(x0, dtype=float), float(v), 0.0, 0.0, self.c)
        w = 1.0 / self.scale
        fn = f0 * w / max(np.linalg.norm(f0 * w), 1e-300)
        align = [abs(np.vdot(vecs[:, i] * w / max(np.linalg.norm(vecs[:, i] * w), 1e-300),
                             fn)) for i in range(vals.size)]
        i_triv = int(np.argmax(align))
        others = np.delete(vals, i_triv)
        others = others[np.argsort(-np.abs(others), kind='stable')]
        return LimitCycle(float(v), float(period), np.array(x0, dtype=float), float(psi_max),
                          float(psi_min), float(f_max), float(f_min), others,
                          complex(vals[i_triv]), int(iterations), int(n), mono)


def _amplitude_of(x0) -> float:
    return max(abs(float(x0[State.PSI])), 1e-6)


def find_limit_cycle(params: GearParameters, speed_m_s: float, state: np.ndarray,
                     period_s: float, steps: Optional[int] = None,
                     scale: Optional[np.ndarray] = None) -> LimitCycle:
    """The limit cycle at a speed by shooting, from a guess of a point on it and its period.

    ``state`` needs to be near the orbit (for instance the end of a simulation, see
    :func:`guess_from_simulation`); it is moved onto the section psi_dot = 0 by Newton's
    method. Raises :class:`ConvergenceError` when Newton does not converge, or converges
    to straight rolling.
    """
    v = float(speed_m_s)
    if not (math.isfinite(v) and v > 0.0):
        raise InputError(f'speed must be positive, got {speed_m_s!r} m/s')
    if not (math.isfinite(period_s) and period_s > 0.0):
        raise InputError(f'period guess must be positive, got {period_s!r} s')
    prob = _Problem(params, state_scale(params, v) if scale is None else scale)
    n = steps or steps_per_period(period_s, v, params)
    x0 = np.array(state, dtype=float)
    period = float(period_s)
    e_phase = np.zeros(N_STATES + 1)
    e_phase[State.PSI_DOT] = 1.0
    for it in range(1, NEWTON_MAX_ITER + 1):
        amp = _amplitude_of(x0)
        x_t, mono, d_t, _ = prob.tangent(x0, v, period, n, amp)
        residual = np.concatenate([x_t - x0, [x0[State.PSI_DOT]]])
        jac = np.zeros((N_STATES + 1, N_STATES + 1))
        jac[:N_STATES, :N_STATES] = mono - np.eye(N_STATES)
        jac[:N_STATES, N_STATES] = d_t
        jac[N_STATES] = e_phase
        step = _solve(jac, -residual)
        if step is None:
            break
        x0 = x0 + step[:N_STATES]
        period = period + step[N_STATES]
        size = max(np.max(np.abs(step[:N_STATES]) / (prob.scale * amp)),
                   abs(step[N_STATES]) / period)
        if not (np.all(np.isfinite(x0)) and period > 0.0):
            break
        if size < NEWTON_TOL:
            if _amplitude_of(x0) <= 1e-6 * 1.0001:
                raise ConvergenceError(f'shooting at {v:g} m/s converged to straight rolling, '
                                       f'not to a limit cycle')
            return prob.cycle(x0, v, period, n, mono, it)
    raise ConvergenceError(f'shooting at {v:g} m/s did not converge in {NEWTON_MAX_ITER} '
                           f'Newton iterations (last period {period!r} s)')


def guess_from_simulation(params: GearParameters, speed_m_s: float, duration_s: float = 5.0,
                          state: Optional[np.ndarray] = None,
                          disturbance_rad: float = PAPER_DISTURBANCE_RAD,
                          dt_s: float = 1e-3) -> Tuple[np.ndarray, float]:
    """(state, period) near the attracting cycle: the end of a simulation at the speed.

    The state is the sample nearest the last maximum of psi, the period from the mean
    spacing of the last maxima. Raises ConvergenceError when the run ends without
    oscillating (decayed, or diverged).
    """
    sim = Simulator(params, dt_s=dt_s)
    if state is not None:
        sim.reset(state)
    sim.disturb(disturbance_rad)
    n = int(round(duration_s / dt_s))
    seg = sim.advance(n, float(speed_m_s), record_every=1)
    if seg.status != Status.OK:
        raise ConvergenceError(f'simulation at {speed_m_s:g} m/s left the model '
                               f'({seg.status.name}); no cycle to start from')
    psi = seg.states[:, State.PSI]
    tail = psi[-int(round(1.0 / dt_s)):]
    maxima = np.flatnonzero((tail[1:-1] > tail[:-2]) & (tail[1:-1] >= tail[2:])
                            & (tail[1:-1] > np.mean(tail))) + 1
    if maxima.size < 3 or np.ptp(tail) < 1e-8:
        raise ConvergenceError(f'simulation at {speed_m_s:g} m/s does not oscillate at its end')
    idx = psi.size - tail.size + int(maxima[-1])
    period = float(np.mean(np.diff(maxima))) * dt_s
    return seg.states[idx].copy(), period
