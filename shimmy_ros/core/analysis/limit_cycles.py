"""Shimmy limit cycles: periodic orbits by shooting, Floquet multipliers, the branch in speed.

Straight rolling loses its stability at the critical velocity in a Hopf bifurcation
(:mod:`stability`); a branch of periodic orbits -- the shimmy limit cycles -- is born there.
This module finds them for a gear rolling at constant speed on a flat runway.

* **Shooting** (:func:`find_limit_cycle`, in :mod:`shooting`): one orbit at a speed by
  Newton on the return map, its monodromy matrix and **Floquet multipliers** (one of them
  the trivial 1; the orbit is stable when all the others lie inside the unit circle).
* **Continuation** (:func:`continue_branch`): the branch is started at the Hopf point from
  the critical eigenvector (two small cycles at fixed amplitude, which also classify the Hopf
  point: v - v_c = k A^2 near it, supercritical when the cycles exist on the unstable side)
  and followed by pseudo-arclength continuation in (x0, T, v), with step control, up to the
  top of the speed range. Special points are located *on* the branch, not interpolated
  between its points (:mod:`special_points`): folds (turning points in speed, where a
  multiplier crosses +1) as the zero of the speed component of the tangent, other changes
  of stability (a multiplier leaving through -1: period doubling; a complex pair: torus) as
  the zero of the crossing multiplier's log-modulus, each trial point corrected onto the
  branch. The located points become points of the branch. AUTO-07p, an independent code,
  is the oracle of all of these (``auto/dsj2023/``, ``docs/auto_oracle.md``).
* **Brute force** (:func:`sweep`, in :mod:`sweeps`): time simulation with the fixed-step
  simulator, speed by speed, each speed starting from the previous end state.

The public names of :mod:`shooting` and :mod:`sweeps` are importable from here as before.

Amplitudes are half the peak-to-peak of psi (the orbit is not symmetric: the A tau psi term
of eqs (10), (11) breaks left/right symmetry) and of F_R.
"""

import dataclasses
import math
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from shimmy_ros.core.analysis import special_points, stability
# the shooting and the sweeps are their own modules; their public names stay importable here
from shimmy_ros.core.analysis.shooting import (  # noqa: F401
    _amplitude_of, _Problem, _solve, FD_RELATIVE, find_limit_cycle, guess_from_simulation,
    LimitCycle, MAX_STEP_S, MAX_TIRE_POLE_STEP, MIN_STEPS, NEWTON_MAX_ITER, NEWTON_TOL,
    state_scale, STEP_QUANTUM, steps_per_period)
from shimmy_ros.core.analysis.sweeps import sweep, SweepResult, up_down_sweeps  # noqa: F401
from shimmy_ros.core.errors import ConvergenceError
from shimmy_ros.core.physics import model
from shimmy_ros.core.physics.model import N_STATES, State
from shimmy_ros.core.physics.parameters import GearParameters

#: Amplitudes (psi, rad) of the two small cycles that start the branch at the Hopf point.
HOPF_START_AMPLITUDE_RAD = 2e-3
#: Scales of the continuation's arclength: psi amplitude, rad, and speed, m/s.
ARC_AMPLITUDE_RAD = 0.1
ARC_SPEED_M_S = 5.0
#: Continuation step (scaled arclength): first, largest, smallest.
DS_FIRST = 0.05
DS_MAX = 1.0
DS_MIN = 1e-4
#: Chord iterations (old Jacobian, flow only) before a continuation step recomputes it.
CHORD_ITER = 6
#: Most points on a branch.
MAX_POINTS = 400
#: A multiplier within this of the unit circle's +1 / -1 names the kind of a stability change.
MULTIPLIER_ANGLE_TOL = 0.2


# results --------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Hopf:
    """The Hopf point of straight rolling and how the branch of cycles leaves it."""

    speed_m_s: float
    frequency_hz: float
    #: d Re(lambda) / dv of the critical eigenvalue at the Hopf point, 1/m
    crossing_slope_per_m: float
    #: k in v - v_c = k A^2 (A: psi amplitude) near the Hopf point, m/s per rad^2
    branch_coefficient: float
    #: first Lyapunov coefficient in the amplitude equation A' = s (v - v_c) A + l1 A^3 with
    #: A the psi amplitude: l1 = -k s, 1/(s rad^2); negative: supercritical
    lyapunov_coefficient: float

    @property
    def kind(self) -> str:
        """'supercritical' (cycles on the unstable side, born stable) or 'subcritical'."""
        return 'supercritical' if self.lyapunov_coefficient < 0.0 else 'subcritical'

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready form."""
        return {'speed_m_s': self.speed_m_s,
                'speed_km_h': self.speed_m_s * stability.MS_TO_KMH,
                'frequency_hz': self.frequency_hz, 'kind': self.kind,
                'crossing_slope_per_m': self.crossing_slope_per_m,
                'branch_coefficient_m_s_per_rad2': self.branch_coefficient,
                'lyapunov_coefficient_per_s_rad2': self.lyapunov_coefficient}


@dataclasses.dataclass(frozen=True)
class Fold:
    """A fold (turning point in speed) of the branch of cycles."""

    speed_m_s: float
    psi_amplitude_rad: float
    frequency_hz: float

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready form."""
        return {'speed_m_s': self.speed_m_s,
                'speed_km_h': self.speed_m_s * stability.MS_TO_KMH,
                'psi_amplitude_rad': self.psi_amplitude_rad,
                'psi_amplitude_deg': math.degrees(self.psi_amplitude_rad),
                'frequency_hz': self.frequency_hz}


@dataclasses.dataclass(frozen=True)
class StabilityChange:
    """Where the cycles gain or lose stability along the branch, located on it.

    A fold is the located fold (:func:`_locate_fold`); any other change is the zero of the
    crossing multiplier's log-modulus, solved on the branch between the two branch points
    that bracket it (:mod:`special_points`).
    """

    speed_m_s: float
    psi_amplitude_rad: float
    kind: str           #: 'fold' (+1), 'period_doubling' (-1) or 'torus' (complex pair)
    multiplier: complex
    #: True when the cycles on one side of the point are stable (it bounds a stable part)
    bounds_stable: bool = False
    #: True when located on the branch (test function solved to zero); False: interpolated
    located: bool = False

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready form."""
        return {'speed_m_s': self.speed_m_s, 'psi_amplitude_rad': self.psi_amplitude_rad,
                'kind': self.kind,
                'multiplier': [float(self.multiplier.real), float(self.multiplier.imag)],
                'multiplier_abs': abs(self.multiplier),
                'bounds_stable': self.bounds_stable, 'located': self.located}


@dataclasses.dataclass(frozen=True)
class Branch:
    """The branch of limit cycles from the Hopf point, in continuation order."""

    hopf: Optional[Hopf]
    cycles: List[LimitCycle]
    folds: List[Fold]
    changes: List[StabilityChange]
    speed_limit_m_s: float
    end: str            #: why the continuation stopped

    @property
    def speeds_m_s(self) -> np.ndarray:
        """Speed of each cycle, m/s."""
        return np.array([c.speed_m_s for c in self.cycles])

    @property
    def amplitudes_rad(self) -> np.ndarray:
        """psi amplitude of each cycle, rad."""
        return np.array([c.psi_amplitude_rad for c in self.cycles])

    @property
    def stable(self) -> np.ndarray:
        """Stability of each cycle."""
        return np.array([c.stable for c in self.cycles], dtype=bool)

    @property
    def lowest_speed_m_s(self) -> Optional[float]:
        """Lowest speed at which a cycle of the branch exists (a fold or the Hopf point)."""
        speeds = [c.speed_m_s for c in self.cycles] + [f.speed_m_s for f in self.folds]
        if self.hopf is not None:
            speeds.append(self.hopf.speed_m_s)
        return min(speeds) if speeds else None

    @property
    def lowest_stable_speed_m_s(self) -> Optional[float]:
        """Lowest speed of the stable part of the branch (sustained shimmy), m/s.

        The lowest stable cycle, or the located special point (a fold, a torus point) where
        a stable part of the branch begins, when that is lower.
        """
        stable = [c.speed_m_s for c in self.cycles if c.stable]
        stable += [c.speed_m_s for c in self.changes if c.bounds_stable]
        return min(stable) if stable else None

    def cycle_at(self, speed_m_s: float, stable_only: bool = True) -> Optional[LimitCycle]:
        """The branch point nearest to ``speed_m_s`` (among the stable ones by default)."""
        pool = [c for c in self.cycles if c.stable or not stable_only]
        if not pool:
            return None
        return min(pool, key=lambda c: abs(c.speed_m_s - speed_m_s))

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready form."""
        return {'hopf': self.hopf.to_dict() if self.hopf else None,
                'folds': [f.to_dict() for f in self.folds],
                'stability_changes': [s.to_dict() for s in self.changes],
                'lowest_speed_m_s': self.lowest_speed_m_s,
                'lowest_stable_speed_m_s': self.lowest_stable_speed_m_s,
                'speed_limit_m_s': self.speed_limit_m_s, 'end': self.end,
                'cycles': [c.to_dict() for c in self.cycles]}


# continuation ---------------------------------------------------------------------------------

class _Continuation:
    """Pseudo-arclength continuation of cycles in u = (x0, T, v), scaled by S."""

    def __init__(self, prob: _Problem, hopf_period: float):
        self.prob = prob
        self.s = np.concatenate([prob.scale * ARC_AMPLITUDE_RAD, [hopf_period, ARC_SPEED_M_S]])

    def jacobian(self, u, n):
        x0, period, v = u[:N_STATES], u[N_STATES], u[N_STATES + 1]
        x_t, mono, d_t, d_v = self.prob.tangent(x0, v, period, n, _amplitude_of(x0))
        g = np.concatenate([x_t - x0, [x0[State.PSI_DOT]]])
        dg = np.zeros((N_STATES + 1, N_STATES + 2))
        dg[:N_STATES, :N_STATES] = mono - np.eye(N_STATES)
        dg[:N_STATES, N_STATES] = d_t
        dg[:N_STATES, N_STATES + 1] = d_v
        dg[N_STATES, State.PSI_DOT] = 1.0
        return g, dg, mono

    def tangent(self, dg, previous):
        """Return the unit tangent of the branch (scaled), oriented along ``previous``."""
        dgs = dg * self.s
        t = _solve(np.vstack([dgs, previous]), np.eye(N_STATES + 2)[-1])
        if t is None:
            return None
        t = t / np.linalg.norm(t)
        return t if np.dot(t, previous) >= 0.0 else -t

    def residual(self, u, n):
        """G(u): the return-map residual and the phase condition."""
        x0, period, v = u[:N_STATES], u[N_STATES], u[N_STATES + 1]
        x_t, _, _, _, _, finite = self.prob.flow(x0, v, period, n)
        return np.concatenate([x_t - x0, [x0[State.PSI_DOT]]]) if finite else None

    def correct(self, u_pred, t, n, dg_old=None):
        """Newton on [G(u); t . (u - u_pred) / S] = 0; returns (u, dg, mono, iterations).

        With ``dg_old`` (the Jacobian at the previous point) the first iterations are chord
        steps that need only the flow; after CHORD_ITER of them, or when they stall, the
        Jacobian is recomputed (full Newton). The Jacobian and monodromy matrix at the
        solution are always computed afresh (for the multipliers and the next tangent).
        """
        u = u_pred.copy()
        dg = dg_old
        chord = dg_old is not None
        last = math.inf
        for it in range(1, NEWTON_MAX_ITER + 1):
            if chord:
                g = self.residual(u, n)
                if g is None:
                    return None
            else:
                g, dg, _ = self.jacobian(u, n)
            arc = float(np.dot(t, (u - u_pred) / self.s))
            step = _solve(np.vstack([dg, t / self.s]), -np.concatenate([g, [arc]]))
            if step is None:
                return None
            u = u + step
            if not np.all(np.isfinite(u)) or u[N_STATES] <= 0.0:
                return None
            size = float(np.max(np.abs(step / self.s)))
            if size < NEWTON_TOL:
                g, dg, mono = self.jacobian(u, n)
                if not (np.all(np.isfinite(dg)) and np.all(np.isfinite(g))):
                    return None
                return u, dg, mono, it
            if chord and (it >= CHORD_ITER or size > 0.5 * last):
                chord = False
            last = size
        return None


def _fixed_amplitude(prob: _Problem, amplitude: float, x0: np.ndarray, period: float,
                     v: float, n: int):
    """The cycle with psi = amplitude on the section psi_dot = 0, speed free (Newton)."""
    free = [i for i in range(N_STATES) if i not in (State.PSI, State.PSI_DOT)]
    x0 = np.array(x0, dtype=float)
    x0[State.PSI] = amplitude
    x0[State.PSI_DOT] = 0.0
    for it in range(1, NEWTON_MAX_ITER + 1):
        x_t, mono, d_t, d_v = prob.tangent(x0, v, period, n, amplitude)
        jac = np.column_stack([(mono - np.eye(N_STATES))[:, free], d_t, d_v])
        step = _solve(jac, -(x_t - x0))
        if step is None:
            break
        x0[free] += step[:len(free)]
        period += step[len(free)]
        v += step[len(free) + 1]
        size = max(np.max(np.abs(step[:len(free)]) / (prob.scale[free] * amplitude)),
                   abs(step[len(free)]) / period, abs(step[len(free) + 1]) / max(v, 1.0))
        if not (np.all(np.isfinite(x0)) and period > 0.0 and v > 0.0):
            break
        if size < NEWTON_TOL:
            return x0, period, v, mono, it
    raise ConvergenceError(f'no cycle of psi amplitude {amplitude:g} rad near the Hopf point '
                           f'(Newton did not converge)')


def start_amplitude(params: GearParameters, omega_rad_s: float) -> float:
    """Return the psi amplitude of the first cycle at the Hopf point, rad.

    Small against every nonlinear scale of the gear, so that v - v_c = k A^2 holds there:
    HOPF_START_AMPLITUDE_RAD, or less with a freeplay (a twentieth of its smoothing width)
    or dry friction (shimmy rate amplitude omega A a twentieth of its regularisation rate).
    """
    amp = HOPF_START_AMPLITUDE_RAD
    if params.torsional_freeplay_rad > 0.0:
        amp = min(amp, 0.05 * params.torsional_freeplay_smoothing_rad)
    if params.torsional_friction_moment_nm > 0.0:
        amp = min(amp, 0.05 * params.torsional_friction_smoothing_rad_s / omega_rad_s)
    return amp


def hopf_start(params: GearParameters, speed_limit_m_s: float = 150.0,
               amplitude_rad: Optional[float] = None):
    """The Hopf point, its classification and the two small cycles that start the branch.

    Returns (hopf, prob, [(x0, T, v, mono, iterations, n) for amplitudes A and 2A]) or None
    when straight rolling is stable over the range. ``amplitude_rad`` (A) defaults to
    :func:`start_amplitude`.
    """
    vc = stability.critical_velocity(params, (stability.DEFAULT_SPEED_RANGE_M_S[0],
                                              speed_limit_m_s))
    if not vc.found or vc.kind != 'hopf':
        return None
    v_c = float(vc.speed_m_s)
    c = model.pack(params)
    vals, vecs = np.linalg.eig(model.jacobian(v_c, c))
    i = int(np.argmax(np.where(vals.imag > 0, vals.real, -np.inf)))
    omega = float(vals[i].imag)
    w = vecs[:, i] / vecs[State.PSI, i]             # psi component 1: x = A Re(w e^(i w t))
    scale = np.maximum(np.abs(w), 1e-6 * np.abs(w).max())
    prob = _Problem(params, scale)
    delta = 1e-4 * v_c
    slope = (stability.least_stable(params, v_c + delta).real
             - stability.least_stable(params, v_c - delta).real) / (2.0 * delta)
    period = 2.0 * math.pi / omega
    n = steps_per_period(period, v_c, params)
    if amplitude_rad is None:
        amplitude_rad = start_amplitude(params, omega)
    points = []
    x0 = amplitude_rad * w.real
    v = v_c
    for amp in (amplitude_rad, 2.0 * amplitude_rad):
        x0 = x0 * (amp / max(abs(x0[State.PSI]), 1e-300))
        x0, period, v, mono, it = _fixed_amplitude(prob, amp, x0, period, v, n)
        points.append((x0.copy(), period, v, mono, it, n))
    (x1, _, v1, *_), (x2, _, v2, *_) = points
    a1, a2 = x1[State.PSI], x2[State.PSI]
    k = (v2 - v1) / (a2 ** 2 - a1 ** 2)
    hopf = Hopf(v_c, omega / (2.0 * math.pi), float(slope), float(k), float(-k * slope))
    return hopf, prob, points


def _kind_of(mu: complex) -> str:
    angle = abs(math.atan2(mu.imag, mu.real))
    if angle < MULTIPLIER_ANGLE_TOL:
        return 'fold'
    if abs(angle - math.pi) < MULTIPLIER_ANGLE_TOL:
        return 'period_doubling'
    return 'torus'


def _unstable_count(cyc: LimitCycle) -> int:
    return int(np.sum(np.abs(cyc.multipliers) > 1.0))


def continue_branch(params: GearParameters, speed_limit_m_s: float = 150.0,
                    ds_max: float = DS_MAX, max_points: int = MAX_POINTS,
                    start_amplitude_rad: Optional[float] = None) -> Branch:
    """The branch of limit cycles from the Hopf point up to ``speed_limit_m_s``.

    Pseudo-arclength continuation with step control (see the module docstring). The branch
    ends at the speed limit (the last point solved exactly there), when it returns to
    straight rolling, leaves the model's range, or the step falls below DS_MIN.
    """
    start = hopf_start(params, speed_limit_m_s, start_amplitude_rad)
    if start is None:
        return Branch(None, [], [], [], float(speed_limit_m_s), 'no Hopf point in the range')
    hopf, prob, points = start
    cont = _Continuation(prob, points[0][1])
    cycles = [prob.cycle(x0, v, period, n, mono, it) for x0, period, v, mono, it, n in points]
    us = [np.concatenate([x0, [period, v]]) for x0, period, v, _, _, _ in points]
    _, dg, _ = cont.jacobian(us[-1], points[-1][5])
    t = cont.tangent(dg, (us[1] - us[0]) / cont.s)
    if t is None:
        raise ConvergenceError('no tangent to the branch at its start (singular Jacobian)')
    tangents = [t, t]
    folds: List[Fold] = []
    changes: List[StabilityChange] = []
    # the first step: a few times the start amplitude (it grows with easy steps)
    ds = max(10.0 * DS_MIN, min(DS_FIRST, 2.0 * abs(us[0][State.PSI]) / ARC_AMPLITUDE_RAD))
    end = 'most points reached'
    n = points[-1][5]
    while len(cycles) < max_points:
        u, t = us[-1], tangents[-1]
        result = cont.correct(u + ds * cont.s * t, t, n, dg)
        if result is None:
            ds *= 0.5
            if ds < DS_MIN:
                end = 'continuation step too small'
                break
            continue
        u_new, dg_new, mono, it = result
        t_new = cont.tangent(dg_new, t)
        if t_new is None or (np.dot(t_new, t) < 0.5 and ds > 4.0 * DS_MIN):
            ds *= 0.5                     # singular, or too sharp a turn: a smaller step
            if ds < DS_MIN:
                end = 'continuation step too small'
                break
            continue
        x0, period, v = u_new[:N_STATES], u_new[N_STATES], u_new[N_STATES + 1]
        if v > speed_limit_m_s:                 # the last point, exactly at the limit
            frac = (speed_limit_m_s - u[N_STATES + 1]) / (v - u[N_STATES + 1])
            guess = u + frac * (u_new - u)
            guess[N_STATES + 1] = speed_limit_m_s
            beyond = prob.cycle(x0, v, period, n, mono, it)
            cycles.extend(c for c in _locate_changes(cont, u, t, ds, n, dg, cycles[-1],
                                                     beyond, None, changes)
                          if c.speed_m_s <= speed_limit_m_s)
            try:
                cycles.append(find_limit_cycle(params, speed_limit_m_s, guess[:N_STATES],
                                               guess[N_STATES], n, prob.scale))
            except ConvergenceError:
                pass
            end = 'speed limit'
            break
        cyc = prob.cycle(x0, v, period, n, mono, it)
        fold_cycle = None
        if (t_new[-1] > 0.0) != (t[-1] > 0.0):
            located = _locate_fold(cont, u, t, t_new[-1], ds, n, dg, prob)
            if located is None:
                folds.append(Fold(float(v), cyc.psi_amplitude_rad, cyc.frequency_hz))
            else:
                fold_cycle = located
                folds.append(Fold(located.speed_m_s, located.psi_amplitude_rad,
                                  located.frequency_hz))
        # the special points between the last point and this one, located on the branch: a
        # located fold is a point of the branch even when the multipliers' count changes
        # only at the next step
        specials = _locate_changes(cont, u, t, ds, n, dg, cycles[-1], cyc, fold_cycle, changes)
        if fold_cycle is not None and not specials:
            specials = [fold_cycle]
        cycles.extend(specials)
        dg = dg_new
        cycles.append(cyc)
        us.append(u_new)
        tangents.append(t_new)
        if cyc.psi_max_rad > model.RUNAWAY_LIMITS[State.PSI]:
            end = "left the model's range (|psi| > pi/2)"
            break
        if cyc.psi_amplitude_rad < 0.5 * abs(points[0][0][State.PSI]):
            end = 'returned to straight rolling (a second Hopf point)'
            break
        if v < stability.DEFAULT_SPEED_RANGE_M_S[0]:
            end = 'reached the lowest speed'
            break
        n_new = steps_per_period(period, v, params)
        if n_new > n or n_new < 0.8 * n:     # a new discretisation: its own Jacobian
            n = n_new
            _, dg, _ = cont.jacobian(u_new, n)
        ds = min(ds * 1.5, ds_max) if it <= 7 else (ds * 0.7 if it >= 10 else ds)
    return Branch(hopf, cycles, folds, changes, float(speed_limit_m_s), end)


def _crossing_index(a: LimitCycle, b: LimitCycle) -> Optional[int]:
    """Rank (by modulus) of the multiplier that crosses the unit circle from a to b."""
    ca, cb = _unstable_count(a), _unstable_count(b)
    return None if ca == cb else min(ca, cb)


def _ranked(cyc: LimitCycle, index: int) -> complex:
    order = np.argsort(-np.abs(cyc.multipliers), kind='stable')
    return complex(cyc.multipliers[order[index]])


def _locate_changes(cont: '_Continuation', u, t, ds, n, dg, a: LimitCycle, b: LimitCycle,
                    fold_cycle: Optional[LimitCycle],
                    changes: List[StabilityChange]) -> List[LimitCycle]:
    """Locate a change of stability between branch points a (at u, tangent t) and b.

    b is the point ``ds`` of scaled arclength further along t. When the number of
    multipliers outside the unit circle differs between them, the crossing multiplier's
    log-modulus is solved to zero on the branch (:func:`special_points.bracketed_root`
    over the arclength, each trial point corrected onto the branch); at a fold located in the
    same step the change is the fold. Appends the StabilityChange and returns the located
    cycle (to insert into the branch between a and b), or nothing.
    """
    index = _crossing_index(a, b)
    if index is None:
        return []
    if fold_cycle is not None:
        mu = _ranked(fold_cycle, index) if index < fold_cycle.multipliers.size else 1.0 + 0j
        changes.append(StabilityChange(fold_cycle.speed_m_s, fold_cycle.psi_amplitude_rad,
                                       'fold', mu, index == 0, True))
        return [fold_cycle]

    def test(step):
        res = cont.correct(u + step * cont.s * t, t, n, dg)
        if res is None:
            return None
        u_s, _, mono, it = res
        cyc = cont.prob.cycle(u_s[:N_STATES], u_s[N_STATES + 1], u_s[N_STATES], n, mono, it)
        return special_points.crossing_test_function(cyc.multipliers, index), cyc

    f_a = special_points.crossing_test_function(a.multipliers, index)
    f_b = special_points.crossing_test_function(b.multipliers, index)
    step, _, cyc = special_points.bracketed_root(test, 0.0, ds, f_a, f_b, b)
    located = cyc is not b
    if not located:            # nothing solved between: the change at the nearer point
        cyc = a if abs(f_a) < abs(f_b) else b
    mu = _ranked(cyc, index)
    changes.append(StabilityChange(cyc.speed_m_s, cyc.psi_amplitude_rad, _kind_of(mu), mu,
                                   index == 0, located))
    return [cyc] if located else []


def _locate_fold(cont: _Continuation, u, t, dv_end, ds, n, dg, prob) -> Optional[LimitCycle]:
    """Locate a fold between u (tangent t) and the point ds further along t.

    The fold is the zero of the speed component of the tangent (``dv_end`` at the far
    point), solved on the branch. Returns the cycle at the fold, or None when no trial point
    converges (the caller then keeps the branch point as the fold).
    """

    def test(step):
        res = cont.correct(u + step * cont.s * t, t, n, dg)
        if res is None:
            return None
        tan = cont.tangent(res[1], t)
        return (float(tan[-1]), res) if tan is not None else None

    _, _, best = special_points.bracketed_root(test, 0.0, ds, float(t[-1]), float(dv_end))
    if best is None:
        return None
    u_f = best[0]
    return prob.cycle(u_f[:N_STATES], u_f[N_STATES + 1], u_f[N_STATES], n, best[2], best[3])


def cycles_at(params: GearParameters, branch: Branch,
              speeds_m_s: Sequence[float]) -> List[LimitCycle]:
    """Every cycle of the branch at each of the given speeds, solved there by shooting.

    Where the branch folds, one speed has several cycles (one per crossing). The guess is
    interpolated between the two branch points that bracket the speed; the located special
    points (folds, torus points) are branch points, so a speed just above a fold is
    bracketed by the fold and its neighbours on both sides.
    """
    out: List[LimitCycle] = []
    pts = branch.cycles
    for v in speeds_m_s:
        for index, (a, b) in enumerate(zip(pts, pts[1:])):
            if not (min(a.speed_m_s, b.speed_m_s) <= v <= max(a.speed_m_s, b.speed_m_s)):
                continue
            if index > 0 and v == a.speed_m_s:      # the previous pair ended there: once
                continue
            if a.speed_m_s == b.speed_m_s:
                frac = 0.0
            else:
                frac = (v - a.speed_m_s) / (b.speed_m_s - a.speed_m_s)
            state = a.state + frac * (b.state - a.state)
            period = a.period_s + frac * (b.period_s - a.period_s)
            try:
                out.append(find_limit_cycle(params, float(v), state, period,
                                            max(a.steps_per_period, b.steps_per_period)))
            except ConvergenceError:
                continue
    return out
