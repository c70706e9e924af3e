"""Limit cycles of any plant: shooting, pseudo-arclength continuation in speed, folds located.

The generic counterpart of :mod:`shimmy_ros.core.analysis.limit_cycles` (which is the
dsj2023 gear's): unknowns y = (x0, T, V), equations

    phi_T(x0; V) - x0 = 0,   f(x0; V)[k] = 0,   <t, y - y_pred> = 0,

phi the flow of the plant over T in N fixed RK4 steps, k the plant's amplitude state (so x0
is an extremum of it: the phase condition) and the last row the pseudo-arclength condition
along the previous tangent t (weighted norm). The **monodromy matrix** d phi_T / d x0 is the
exact derivative of the RK4 map, carried with the flow (each stage's Jacobian by central
differences of the compiled right-hand side); d phi_T / dV is a central difference of the
flow. The Floquet multipliers are its eigenvalues; the orbit is stable when all but the
trivial one (nearest 1) lie inside the unit circle.

The branch starts at a Hopf point of straight rolling (from :mod:`.hopf`: its frequency and
eigenvector give the first small orbit) and is continued until the speed leaves the range,
the amplitude returns to zero (another Hopf point) or the point budget is spent. Folds
(where V turns) are located on the branch: the zero of the speed component of the branch's
tangent, by Brent's method along the arclength, each trial point corrected onto the branch.
The amplitude of a cycle is half the peak-to-peak of the amplitude state over the RK4
samples (N >= 256 a period: low by at most (pi / N)^2 / 2 = 7.5e-5).
"""

import dataclasses
import importlib
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from shimmy_ros.core.analysis.continuation import hopf
from shimmy_ros.core.errors import ConvergenceError
from shimmy_ros.core.physics.compiled import njit
from shimmy_ros.core.plants.base import Plant

#: Fewest RK4 steps a period; the count is rounded up to a multiple of STEP_QUANTUM.
MIN_STEPS = 256
STEP_QUANTUM = 32
#: Largest h |lambda|_max (the stiffest eigenvalue of straight rolling at that speed).
MAX_STEP_RATE = 0.25
NEWTON_TOL = 1e-10
NEWTON_MAX_ITER = 10
#: The first orbit's amplitude (of the amplitude state) and the largest step.
START_AMPLITUDE = 1e-3
DS_MAX = 0.5
DS_MIN = 1e-6
SPEED_SCALE_M_S = 10.0


@njit
def _fd_jacobian(rhs, x, v, c, out):
    n = x.size
    xp = x.copy()
    for i in range(n):
        h = 1e-7 * max(abs(x[i]), 1.0)
        xp[i] = x[i] + h
        fp = rhs(xp, v, c)
        xp[i] = x[i] - h
        fm = rhs(xp, v, c)
        xp[i] = x[i]
        for r in range(n):
            out[r, i] = (fp[r] - fm[r]) / (2.0 * h)


@njit
def _stage(rhs, s, v, c, j, base, prev, a, out):
    """out = J(s) (base + a prev), J by central differences."""
    n = s.size
    _fd_jacobian(rhs, s, v, c, j)
    for r in range(n):
        for k in range(n):
            acc = 0.0
            for m in range(n):
                acc += j[r, m] * (base[m, k] + a * prev[m, k])
            out[r, k] = acc


@njit
def _flow(rhs, x0, v, period, steps, c, amp, tangent):
    """(x(T), monodromy (identity when not ``tangent``), max, min of x[amp])."""
    n = x0.size
    h = period / steps
    x = x0.copy()
    phi = np.zeros((n, n))
    for i in range(n):
        phi[i, i] = 1.0
    j = np.empty((n, n))
    d1 = np.zeros((n, n))
    d2 = np.zeros((n, n))
    d3 = np.zeros((n, n))
    d4 = np.zeros((n, n))
    s = np.empty(n)
    hi = x[amp]
    lo = x[amp]
    for _ in range(steps):
        k1 = rhs(x, v, c)
        for i in range(n):
            s[i] = x[i] + 0.5 * h * k1[i]
        if tangent:
            _stage(rhs, x, v, c, j, phi, d1, 0.0, d1)
            _stage(rhs, s, v, c, j, phi, d1, 0.5 * h, d2)
        k2 = rhs(s, v, c)
        for i in range(n):
            s[i] = x[i] + 0.5 * h * k2[i]
        if tangent:
            _stage(rhs, s, v, c, j, phi, d2, 0.5 * h, d3)
        k3 = rhs(s, v, c)
        for i in range(n):
            s[i] = x[i] + h * k3[i]
        if tangent:
            _stage(rhs, s, v, c, j, phi, d3, h, d4)
            for r in range(n):
                for k in range(n):
                    phi[r, k] += (h / 6.0) * (d1[r, k] + 2.0 * d2[r, k] + 2.0 * d3[r, k]
                                              + d4[r, k])
        k4 = rhs(s, v, c)
        for i in range(n):
            x[i] += (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        hi = max(hi, x[amp])
        lo = min(lo, x[amp])
    return x, phi, hi, lo


def compiled_rhs(plant: Plant):
    """The plant's compiled right-hand side ``f(x, v, c)`` (its module's ``_rhs``)."""
    found = getattr(plant, 'compiled_rhs', None)
    if found is None:
        found = getattr(importlib.import_module(type(plant).__module__), '_rhs', None)
    if found is None:
        raise ConvergenceError(f'plant {plant.name!r} has no compiled right-hand side')
    return found


@dataclasses.dataclass(frozen=True)
class Cycle:
    """One periodic orbit of the branch."""

    speed_m_s: float
    period_s: float
    amplitude: float                 #: half peak-to-peak of the amplitude state
    multipliers: Tuple[complex, ...]
    stable: bool
    x0: Tuple[float, ...]

    @property
    def frequency_hz(self) -> float:
        """1 / period."""
        return 1.0 / self.period_s

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready."""
        return {'speed_m_s': self.speed_m_s, 'amplitude': self.amplitude,
                'frequency_hz': self.frequency_hz, 'stable': self.stable}


@dataclasses.dataclass
class CycleBranch:
    """A continued branch of limit cycles: its points, located folds and how it ended."""

    plant: str
    hopf_speed_m_s: float
    hopf_frequency_hz: float
    cycles: List[Cycle]
    folds: List[Cycle]
    end: str
    unknowns: List[np.ndarray] = dataclasses.field(repr=False, default_factory=list)
    #: Torus (Neimark-Sacker) points: a complex pair of multipliers crosses the unit circle.
    torus: List[Cycle] = dataclasses.field(default_factory=list)
    #: Period-doubling points: a multiplier crosses -1.
    period_doubling: List[Cycle] = dataclasses.field(default_factory=list)

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready."""
        return {'plant': self.plant, 'hopf_speed_m_s': self.hopf_speed_m_s,
                'hopf_frequency_hz': self.hopf_frequency_hz, 'end': self.end,
                'cycles': [c.to_dict() for c in self.cycles],
                'folds': [c.to_dict() for c in self.folds],
                'torus': [c.to_dict() for c in self.torus],
                'period_doubling': [c.to_dict() for c in self.period_doubling]}


class CycleProblem:
    """The shooting equations of one plant's limit cycles at its values."""

    def __init__(self, plant: Plant, values: Mapping[str, Any]):
        self.plant = plant
        self.values = plant.validate(values)
        self.c = plant.pack(self.values)
        self.rhs = compiled_rhs(plant)
        self.n = plant.n_states
        self.amp = plant.amplitude_state
        self.scale = np.ones(self.n)

    def steps(self, period: float, v: float) -> int:
        """RK4 steps per period at speed v."""
        x = np.zeros(self.n)
        rate = float(np.max(np.abs(np.linalg.eigvals(self.plant.jacobian(x, v, self.c)))))
        n = max(MIN_STEPS, int(math.ceil(period * rate / MAX_STEP_RATE)))
        return int(math.ceil(n / STEP_QUANTUM) * STEP_QUANTUM)

    def flow(self, y, tangent=True, steps=None):
        """(x(T), monodromy, max, min) at unknowns y = (x0, T, V)."""
        x0, period, v = y[:self.n], float(y[self.n]), float(y[self.n + 1])
        steps = self.steps(period, v) if steps is None else steps
        return _flow(self.rhs, np.ascontiguousarray(x0), v, period, steps, self.c, self.amp,
                     tangent)

    def residual_and_jacobian(self, y, steps):
        """The n + 1 shooting and phase equations and their n + 1 by n + 2 Jacobian."""
        n = self.n
        x0, v = y[:n], float(y[n + 1])
        xt, mono, _, _ = self.flow(y, True, steps)
        f0 = self.plant.rhs(x0, v, self.c)
        res = np.concatenate([xt - x0, [f0[self.amp]]])
        jac = np.zeros((n + 1, n + 2))
        jac[:n, :n] = mono - np.eye(n)
        jac[:n, n] = self.plant.rhs(xt, v, self.c)
        dv = 1e-6 * max(1.0, abs(v))
        yp, ym = y.copy(), y.copy()
        yp[n + 1] += dv
        ym[n + 1] -= dv
        jac[:n, n + 1] = (self.flow(yp, False, steps)[0] - self.flow(ym, False, steps)[0]) \
            / (2 * dv)
        jx = self.plant.jacobian(x0, v, self.c)
        jac[n, :n] = jx[self.amp]
        jac[n, n + 1] = (self.plant.rhs(x0, v + dv, self.c)[self.amp]
                         - self.plant.rhs(x0, v - dv, self.c)[self.amp]) / (2 * dv)
        return res, jac

    def weights(self) -> np.ndarray:
        """Arclength weights of (x0, T, V)."""
        return np.concatenate([1.0 / self.scale ** 2, [0.0], [1.0 / SPEED_SCALE_M_S ** 2]])

    def solve(self, y, row, target):
        """Newton on the shooting equations closed by ``row @ y = target``; (y, its) or None."""
        steps = self.steps(float(y[self.n]), float(y[self.n + 1]))
        for it in range(NEWTON_MAX_ITER):
            res, jac = self.residual_and_jacobian(y, steps)
            full = np.vstack([jac, row])
            rhs = np.concatenate([res, [row @ y - target]])
            try:
                step = np.linalg.solve(full, -rhs)
            except np.linalg.LinAlgError:
                return None
            y = y + step
            if not np.all(np.isfinite(y)) or y[self.n] <= 0.0:
                return None
            size = np.max(np.abs(step[:self.n]) / self.scale)
            if size < NEWTON_TOL and abs(step[self.n + 1]) < NEWTON_TOL * max(1.0, abs(y[-1])):
                return y, it + 1
        return None

    def tangent(self, y, previous):
        """Return the branch's unit tangent at y (weighted norm), along ``previous``."""
        steps = self.steps(float(y[self.n]), float(y[self.n + 1]))
        _, jac = self.residual_and_jacobian(y, steps)
        w = self.weights()
        full = np.vstack([jac, previous * w])
        t = np.linalg.solve(full, np.concatenate([np.zeros(self.n + 1), [1.0]]))
        t = t / math.sqrt(float(np.sum(w * t * t)))
        return t if float(np.sum(w * t * previous)) >= 0.0 else -t

    def cycle(self, y) -> Cycle:
        """The cycle at a solution y, with its multipliers and amplitude."""
        _, mono, hi, lo = self.flow(y, True)
        mu = np.linalg.eigvals(mono)
        trivial = int(np.argmin(np.abs(mu - 1.0)))
        others = np.delete(mu, trivial)
        stable = bool(np.all(np.abs(others) < 1.0))
        return Cycle(float(y[self.n + 1]), float(y[self.n]), 0.5 * float(hi - lo),
                     tuple(complex(m) for m in mu), stable, tuple(float(v) for v in y[:self.n]))


def _start(problem: CycleProblem, hopf_point: np.ndarray, system: hopf.HopfSystem):
    """The first two orbits near the Hopf point, at two small fixed amplitudes."""
    v, _, omega, q = system.unpack(hopf_point)
    q = np.asarray(q, dtype=complex)
    q = q / q[problem.amp]
    problem.scale = np.maximum(np.abs(q) * 0.1, 1e-9 * max(1.0, float(np.max(np.abs(q)))))
    out = []
    row = np.zeros(problem.n + 2)
    row[problem.amp] = 1.0
    for a in (START_AMPLITUDE, 2.0 * START_AMPLITUDE):
        y = np.concatenate([a * q.real, [2.0 * math.pi / omega], [v]])
        if out:
            y = out[-1] + (out[-1] - y) * 0.0
            y[:problem.n] = out[-1][:problem.n] * (a / START_AMPLITUDE)
        found = problem.solve(y, row, a)
        if found is None:
            raise ConvergenceError(f'no small orbit near the Hopf point at {v:.6g} m/s')
        out.append(found[0])
    return out, float(v), float(omega)


def continue_branch(plant: Plant, values: Mapping[str, Any], hopf_speed_m_s: float,
                    speed_range: Tuple[float, float], max_points: int = 300,
                    ds_max: float = DS_MAX) -> CycleBranch:
    """The branch of limit cycles from the Hopf point nearest ``hopf_speed_m_s``."""
    parameter = plant.numeric_parameters()[0]
    system = hopf.HopfSystem(plant, values, parameter)
    p = float(system.values[parameter])
    lo, hi = (float(s) for s in speed_range)
    found = hopf.seeds(system, p, (max(lo, 1e-3), hi), 400)
    if not found:
        raise ConvergenceError(f'no Hopf point of {plant.name} in {lo:g}-{hi:g} m/s')
    u0 = min(found, key=lambda u: abs(u[0] * hopf.SPEED_SCALE_M_S - hopf_speed_m_s))
    problem = CycleProblem(plant, values)
    (y0, y1), v_h, omega = _start(problem, u0, system)
    w = problem.weights()
    t = (y1 - y0) / math.sqrt(float(np.sum(w * (y1 - y0) ** 2)))
    ys = [y0, y1]
    t = problem.tangent(y1, t)
    tangents = [t, t]
    ds = 0.2 * ds_max
    end = 'max_points'
    while len(ys) < max_points:
        y = ys[-1]
        pred = y + ds * t
        row = t * w
        new = problem.solve(pred, row, float(row @ pred))
        if new is None:
            ds *= 0.5
            if ds < DS_MIN:
                end = 'step'
                break
            continue
        y_new, its = new
        t_new = problem.tangent(y_new, t)
        v_new = float(y_new[-1])
        ys.append(y_new)
        tangents.append(t_new)
        if not lo <= v_new <= hi:
            end = 'speed_range'
            break
        if abs(y_new[problem.amp]) < 0.5 * START_AMPLITUDE or \
                y_new[problem.amp] * y0[problem.amp] < 0.0:        # through another Hopf point
            end = 'hopf'
            break
        t = t_new
        ds = min(ds * (1.5 if its <= 4 else 1.0), ds_max)
    cycles = [problem.cycle(y) for y in ys]
    folds = []
    for i in range(len(ys) - 1):
        if np.sign(tangents[i][-1]) != np.sign(tangents[i + 1][-1]) and tangents[i][-1] != 0.0:
            fold = _locate_fold(problem, ys[i], ys[i + 1], tangents[i])
            if fold is not None:
                folds.append(problem.cycle(fold))
    torus, doubling = [], []
    for i in range(len(ys) - 1):
        a, b = _outside(cycles[i]), _outside(cycles[i + 1])
        if a == b:
            continue
        found = _locate_crossing(problem, ys[i], ys[i + 1], min(a, b))
        if found is None:
            continue
        cyc, mu = found
        if abs(mu.imag) > 1e-6 * abs(mu):
            torus.append(cyc)
        elif mu.real < 0.0:
            doubling.append(cyc)
    return CycleBranch(plant.name, v_h, omega / (2 * math.pi), cycles, folds, end, ys,
                       torus, doubling)


def _ranked(cyc: Cycle) -> np.ndarray:
    """The nontrivial multipliers (the one nearest 1 removed), by modulus, largest first."""
    mu = np.array(cyc.multipliers)
    mu = np.delete(mu, int(np.argmin(np.abs(mu - 1.0))))
    return mu[np.argsort(-np.abs(mu))]


def _outside(cyc: Cycle) -> int:
    return int(np.sum(np.abs(_ranked(cyc)) > 1.0))


def _root_on_chord(problem: CycleProblem, y0, y1, measure) -> Optional[np.ndarray]:
    """The solution between y0 and y1 where ``measure(y)`` changes sign (Brent on the chord).

    Each trial point is a fraction s of the chord, solved with the chord as the arclength
    row; None when ``measure`` does not change sign there or the last solve fails.
    """
    from scipy.optimize import brentq
    w = problem.weights()
    chord = y1 - y0
    row = chord * w

    def on_chord(s):
        pred = y0 + s * chord
        found = problem.solve(pred, row, float(row @ pred))
        return None if found is None else found[0]

    def g(s):
        y = on_chord(s)
        return np.nan if y is None else measure(y)

    try:
        s = brentq(g, 0.0, 1.0, xtol=1e-10)
    except ValueError:
        return None
    return on_chord(s)


def _locate_crossing(problem: CycleProblem, y0, y1, index: int):
    """(cycle, multiplier) where the multiplier ranked ``index`` crosses |mu| = 1."""
    def log_modulus(y):
        return float(np.log(np.abs(_ranked(problem.cycle(y))[index])))

    y = _root_on_chord(problem, y0, y1, log_modulus)
    if y is None:
        return None
    cyc = problem.cycle(y)
    return cyc, complex(_ranked(cyc)[index])


def _locate_fold(problem: CycleProblem, y0, y1, t0) -> Optional[np.ndarray]:
    """The point between y0 and y1 where the tangent's speed component vanishes."""
    return _root_on_chord(problem, y0, y1, lambda y: float(problem.tangent(y, t0)[-1]))


def cycles_at(plant: Plant, values: Mapping[str, Any], branch: CycleBranch,
              speeds: Sequence[float]) -> List[Cycle]:
    """The branch's cycles at these speeds (every crossing of each speed), solved there."""
    problem = CycleProblem(plant, values)
    ys = branch.unknowns
    first = ys[0]
    problem.scale = np.maximum(np.abs(first[:problem.n]) / max(abs(first[problem.amp]), 1e-30)
                               * 0.1, 1e-12)
    row = np.zeros(problem.n + 2)
    row[-1] = 1.0
    out = []
    for v in speeds:
        for a, b in zip(ys[:-1], ys[1:]):
            va, vb = float(a[-1]), float(b[-1])
            if (va - v) * (vb - v) > 0.0 or va == vb:
                continue
            frac = (v - va) / (vb - va)
            found = problem.solve(a + frac * (b - a), row, float(v))
            if found is None:
                continue
            cyc = problem.cycle(found[0])
            if not any(abs(o.speed_m_s - cyc.speed_m_s) < 1e-9 and abs(
                    o.amplitude - cyc.amplitude) < 1e-6 * max(cyc.amplitude, 1e-12)
                    for o in out):
                out.append(cyc)
    return out


@dataclasses.dataclass(frozen=True)
class FoldPoint:
    """A point of a fold-of-cycles curve in (V, p)."""

    parameter: float
    hopf_speed_m_s: float
    speed_m_s: Optional[float]         #: None: no fold on the branch at this p
    amplitude: Optional[float]

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready."""
        return dataclasses.asdict(self)


def fold_curve(plant: Plant, values: Mapping[str, Any], parameter: str,
               parameter_values: Sequence[float], speed_range: Tuple[float, float],
               max_points: int = 60, hopf_speed_m_s: Optional[float] = None
               ) -> List[FoldPoint]:
    """The fold-of-cycles curve in (V, p), point by point.

    At each p of ``parameter_values``: the branch of cycles from a Hopf point of straight
    rolling in ``speed_range`` and the fold located on it nearest that Hopf point (a
    subcritical Hopf point's cycles turn there). The Hopf point is the lowest one, or with
    ``hopf_speed_m_s`` the one nearest it, then nearest the previous p's (the curve is
    followed from a Bautin point, where it is born).
    """
    system = hopf.HopfSystem(plant, values, parameter)
    out = []
    for p in parameter_values:
        vals = plant.with_value(system.values, parameter, float(p))
        sub = hopf.HopfSystem(plant, vals, parameter)
        found = hopf.seeds(sub, float(p), (max(speed_range[0], 1e-3), speed_range[1]), 400)
        if not found:
            out.append(FoldPoint(float(p), math.nan, None, None))
            continue
        speeds = [u[0] * hopf.SPEED_SCALE_M_S for u in found]
        v_h = min(speeds) if hopf_speed_m_s is None else min(
            speeds, key=lambda v: abs(v - hopf_speed_m_s))
        try:
            branch = continue_branch(plant, vals, v_h, speed_range, max_points=max_points)
        except ConvergenceError:
            out.append(FoldPoint(float(p), v_h, None, None))
            continue
        fold = min(branch.folds, key=lambda f: abs(f.speed_m_s - v_h), default=None)
        if hopf_speed_m_s is not None:
            hopf_speed_m_s = v_h
        out.append(FoldPoint(float(p), branch.hopf_speed_m_s,
                             None if fold is None else fold.speed_m_s,
                             None if fold is None else fold.amplitude))
    return out
