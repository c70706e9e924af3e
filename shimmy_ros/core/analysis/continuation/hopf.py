"""Hopf curves in the plane (V, p) of speed and any numeric plant parameter.

The Hopf condition is continued by pseudo-arclength: unknowns u = (V, p, omega, Re q, Im q),
equations

    A Re q + omega Im q = 0,   A Im q - omega Re q = 0,   Re(w^H q) = 1,   Im(w^H q) = 0,

with A = J(x*(V, p), V, p) the plant's Jacobian at its equilibrium x*, which is solved along
(Newton on f(x, V, p) = 0 from the previous one; straight rolling is x* = 0 for the plants
shipped) and w the previous point's q (the phase and scale condition). That is 2n + 2
equations in 2n + 3 unknowns: a curve. Its Jacobian is exact in omega and q; the columns
for V and p are central differences of A (equilibrium re-solved). V and p are scaled
(V / 10 m/s, p / |p_0|) and the arclength is measured in (V, p) with a small weight on omega
and q. Along the curve, each point carries the first Lyapunov coefficient
(:mod:`.normal_form`) and the mode family of its eigenvector; codimension-two points are
located on the curve by root finding along the arclength (:mod:`.codim2`).
"""

import dataclasses
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from shimmy_ros.core.analysis.continuation import normal_form
from shimmy_ros.core.errors import ConvergenceError, ParameterError
from shimmy_ros.core.plants.base import Plant

#: Speed scale of the continuation, m/s.
SPEED_SCALE_M_S = 10.0
#: Weight of omega and q in the arclength (V and p have weight 1).
SMALL_WEIGHT = 1e-2
NEWTON_TOL = 1e-11
NEWTON_MAX_ITER = 8
CHORD_MAX_ITER = 12
#: Default largest arclength step (scaled units).
DS_MAX = 0.05
DS_MIN = 1e-7
#: Below this frequency (rad/s) the Hopf point has become a double zero (Bogdanov-Takens).
OMEGA_MIN_RAD_S = 1e-3


@dataclasses.dataclass(frozen=True)
class HopfPoint:
    """One point of a Hopf curve."""

    speed_m_s: float
    parameter: float
    omega_rad_s: float
    lyapunov: float                 #: Re c_1, 1/(s unit^2) (negative: supercritical)
    mode: str                       #: mode family of the critical eigenvector

    @property
    def frequency_hz(self) -> float:
        """Hopf frequency, Hz."""
        return self.omega_rad_s / (2.0 * math.pi)

    @property
    def kind(self) -> str:
        """'supercritical' or 'subcritical'."""
        return 'supercritical' if self.lyapunov < 0.0 else 'subcritical'

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready."""
        return {'speed_m_s': self.speed_m_s, 'parameter': self.parameter,
                'frequency_hz': self.frequency_hz, 'lyapunov_coefficient': self.lyapunov,
                'kind': self.kind, 'mode': self.mode}


class HopfSystem:
    """The Hopf condition of one plant, varied in speed and one numeric parameter."""

    def __init__(self, plant: Plant, values: Mapping[str, Any], parameter: str,
                 parameter_scale: Optional[float] = None):
        if parameter not in plant.numeric_parameters():
            raise ParameterError(f'{parameter!r} is not a numeric parameter of model '
                                 f'{plant.name!r} (numeric: '
                                 f'{", ".join(plant.numeric_parameters())})')
        self.plant = plant
        self.values = plant.validate(values)
        self.parameter = parameter
        p0 = float(self.values[parameter])
        self.p_scale = float(parameter_scale or (abs(p0) if p0 != 0.0 else 1.0))
        self.n = plant.n_states
        self.weights = plant.mode_weights(self.values)
        self._cache: Dict[float, np.ndarray] = {}
        self._x = plant.equilibrium_guess(1.0, plant.pack(self.values))
        w = np.full(2 * self.n + 3, SMALL_WEIGHT)
        w[:2] = 1.0
        self.arc_weights = w

    # ------------------------------------------------------------------ model access

    def coefficients(self, p: float) -> np.ndarray:
        """Packed coefficients at parameter value p (cached: the last few)."""
        c = self._cache.get(p)
        if c is None:
            if len(self._cache) > 16:
                self._cache.clear()
            c = self.plant.pack_checked(self.plant.with_value(self.values, self.parameter, p))
            self._cache[p] = c
        return c

    def equilibrium(self, v: float, p: float) -> np.ndarray:
        """x* at (v, p), Newton from the last one."""
        c = self.coefficients(p)
        x = self._x
        for _ in range(20):
            f = self.plant.rhs(x, v, c)
            if float(np.max(np.abs(f))) < 1e-13:
                self._x = x
                return x
            x = x - np.linalg.solve(self.plant.jacobian(x, v, c), f)
        raise ConvergenceError(f'no equilibrium of {self.plant.name} at V = {v:g} m/s, '
                               f'{self.parameter} = {p:g}')

    def matrix(self, v: float, p: float) -> np.ndarray:
        """A = J(x*(v, p), v, p)."""
        x = self.equilibrium(v, p)
        return self.plant.jacobian(x, v, self.coefficients(p))

    # ------------------------------------------------------------------ the system

    def valid(self, u: np.ndarray) -> bool:
        """True when the parameter value of u is one the plant accepts."""
        try:
            self.coefficients(float(u[1] * self.p_scale))
        except ParameterError:
            return False
        return True

    def unpack(self, u: np.ndarray) -> Tuple[float, float, float, np.ndarray]:
        """(V m/s, p, omega rad/s, complex q) of a scaled unknown vector."""
        n = self.n
        return (u[0] * SPEED_SCALE_M_S, u[1] * self.p_scale, u[2],
                u[3:3 + n] + 1j * u[3 + n:3 + 2 * n])

    def residual(self, u: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """F(u) alone (one Jacobian of the plant)."""
        n = self.n
        v, p, omega, q = self.unpack(u)
        a = self.matrix(v, p)
        inner = np.conj(ref) @ q
        return np.concatenate([a @ q.real + omega * q.imag, a @ q.imag - omega * q.real,
                               [inner.real - 1.0, inner.imag]])[:2 * n + 2]

    def residual_and_jacobian(self, u: np.ndarray, ref: np.ndarray):
        """F(u) (2n + 2) and dF/du ((2n + 2) x (2n + 3)); ``ref`` is w (complex)."""
        n = self.n
        v, p, omega, q = self.unpack(u)
        a = self.matrix(v, p)
        qr, qi = q.real, q.imag
        f = np.empty(2 * n + 2)
        f[:n] = a @ qr + omega * qi
        f[n:2 * n] = a @ qi - omega * qr
        inner = np.conj(ref) @ q
        f[2 * n] = inner.real - 1.0
        f[2 * n + 1] = inner.imag
        jac = np.zeros((2 * n + 2, 2 * n + 3))
        hv = 1e-6 * SPEED_SCALE_M_S
        da = (self.matrix(v + hv, p) - self.matrix(v - hv, p)) / (2.0 * hv / SPEED_SCALE_M_S)
        jac[:n, 0], jac[n:2 * n, 0] = da @ qr, da @ qi
        hp = 1e-6 * self.p_scale
        try:
            da = (self.matrix(v, p + hp) - self.matrix(v, p - hp)) / (2.0 * hp / self.p_scale)
        except ParameterError:          # at the edge of the valid range: one-sided
            da = (self.matrix(v, p + hp) - a) / (hp / self.p_scale)
        self.equilibrium(v, p)
        jac[:n, 1], jac[n:2 * n, 1] = da @ qr, da @ qi
        jac[:n, 2], jac[n:2 * n, 2] = qi, -qr
        eye = np.eye(n)
        jac[:n, 3:3 + n] = a
        jac[:n, 3 + n:] = omega * eye
        jac[n:2 * n, 3:3 + n] = -omega * eye
        jac[n:2 * n, 3 + n:] = a
        jac[2 * n, 3:3 + n], jac[2 * n, 3 + n:] = ref.real, ref.imag
        jac[2 * n + 1, 3:3 + n], jac[2 * n + 1, 3 + n:] = -ref.imag, ref.real
        return f, jac

    def pack_unknowns(self, v, p, omega, q) -> np.ndarray:
        """The scaled unknown vector."""
        return np.concatenate([[v / SPEED_SCALE_M_S, p / self.p_scale, omega],
                               q.real, q.imag])

    def describe(self, u: np.ndarray) -> HopfPoint:
        """The HopfPoint of a solution: first Lyapunov coefficient and mode family."""
        v, p, omega, q = self.unpack(u)
        c = self.coefficients(p)
        x = self.equilibrium(v, p)
        a = self.plant.jacobian(x, v, c)
        plant = self.plant
        l1 = normal_form.first_lyapunov(lambda y: plant.rhs(y, v, c), x, a, omega, q,
                                        plant.amplitude_state)
        return HopfPoint(float(v), float(p), float(omega), float(l1), self.mode_of(q))

    def mode_of(self, q: np.ndarray) -> str:
        """The mode family whose weighted component of q is largest."""
        return max(self.weights, key=lambda k: self.weights[k][1] * abs(q[self.weights[k][0]]))


def _newton(system: HopfSystem, u: np.ndarray, ref: np.ndarray, extra=None, chord=None):
    """Newton on the Hopf system; ``extra`` = (row, target) closes it (arclength or p fixed).

    With ``chord`` (a Jacobian of the system near u, computed with the same ``ref``) the
    chord method runs first: that Jacobian, only residuals evaluated; full Newton when it
    does not converge. Returns the solution or None.
    """
    try:
        if chord is not None:
            found = _chord(system, u, ref, extra, chord)
            if found is not None:
                return found
        return _newton_in_range(system, u, ref, extra)
    except (ParameterError, ConvergenceError):      # left the valid parameter range
        return None


def _chord(system, u, ref, extra, jac):
    row, target = extra
    full = np.vstack([jac, row])
    last = np.inf
    for _ in range(CHORD_MAX_ITER):
        rhs = np.concatenate([system.residual(u, ref), [row @ u - target]])
        try:
            step = np.linalg.solve(full, -rhs)
        except np.linalg.LinAlgError:
            return None
        size = float(np.max(np.abs(step)))
        if not size < 0.5 * last and last < np.inf:
            return None                                   # not contracting fast enough
        u = u + step
        last = size
        if size < NEWTON_TOL * max(1.0, float(np.max(np.abs(u)))):
            return u
    return None


def _newton_in_range(system, u, ref, extra):
    row, target = extra
    for _ in range(NEWTON_MAX_ITER):
        f, jac = system.residual_and_jacobian(u, ref)
        full = np.vstack([jac, row])
        rhs = np.concatenate([f, [row @ u - target]])
        try:
            step = np.linalg.solve(full, -rhs)
        except np.linalg.LinAlgError:
            return None
        u = u + step
        if not np.all(np.isfinite(u)):
            return None
        if float(np.max(np.abs(step))) < NEWTON_TOL * max(1.0, float(np.max(np.abs(u)))):
            return u
    f, _ = system.residual_and_jacobian(u, ref)
    return u if float(np.max(np.abs(f))) < 1e-8 else None


def _tangent(system: HopfSystem, u: np.ndarray, ref: np.ndarray,
             previous: Optional[np.ndarray], with_jacobian: bool = False):
    """Unit tangent (weighted norm) of the curve at u, oriented along ``previous``.

    With ``with_jacobian``, (tangent, the system's Jacobian at u).
    """
    _, jac = system.residual_and_jacobian(u, ref)
    if previous is None:
        t = np.linalg.svd(jac)[2][-1]
    else:
        full = np.vstack([jac, previous * system.arc_weights])
        t = np.linalg.solve(full, np.concatenate([np.zeros(jac.shape[0]), [1.0]]))
    t = t / math.sqrt(float(np.sum(system.arc_weights * t * t)))
    if previous is not None and float(np.sum(system.arc_weights * t * previous)) < 0.0:
        t = -t
    return (t, jac) if with_jacobian else t


def hopf_point_at(system: HopfSystem, p: float, v_guess: float, omega_guess: float,
                  q_guess: np.ndarray) -> Optional[np.ndarray]:
    """The Hopf point near (v_guess, omega_guess) at fixed p (scaled unknowns) or None."""
    q = np.asarray(q_guess, dtype=complex)
    q = q / np.linalg.norm(q)
    u = system.pack_unknowns(v_guess, p, omega_guess, q)
    row = np.zeros(u.size)
    row[1] = 1.0
    return _newton(system, u, q.copy(), (row, p / system.p_scale))


@dataclasses.dataclass
class HopfCurve:
    """A continued Hopf curve: its points (in arclength order) and how it ended."""

    parameter: str
    points: List[HopfPoint]
    unknowns: List[np.ndarray]
    end: str
    codim2: list = dataclasses.field(default_factory=list)

    def arrays(self):
        """(speed m/s, parameter, frequency Hz, Re c_1) as arrays."""
        return (np.array([p.speed_m_s for p in self.points]),
                np.array([p.parameter for p in self.points]),
                np.array([p.frequency_hz for p in self.points]),
                np.array([p.lyapunov for p in self.points]))

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready."""
        return {'parameter': self.parameter, 'end': self.end,
                'points': [p.to_dict() for p in self.points],
                'codim2': [c.to_dict() for c in self.codim2]}


def _inside(system, u, box) -> bool:
    (vlo, vhi), (plo, phi) = box
    v, p = u[0] * SPEED_SCALE_M_S, u[1] * system.p_scale
    return vlo <= v <= vhi and plo <= p <= phi


def continue_curve(system: HopfSystem, u0: np.ndarray, box, direction: float = 1.0,
                   max_points: int = 400, ds_max: float = DS_MAX,
                   describe: bool = True) -> HopfCurve:
    """Continue the Hopf curve from u0 in one direction.

    +1: the initial tangent's p grows. Until it leaves ``box`` = ((V_min, V_max),
    (p_min, p_max)) ('box'), omega reaches 0 ('omega_zero'), the curve closes ('closed'), the
    parameter leaves the plant's valid range ('range'), the step falls below DS_MIN ('step')
    or ``max_points`` are computed ('max_points').
    """
    ref = _q(system, u0)
    t, jac = _tangent(system, u0, ref, None, with_jacobian=True)
    if t[1] * direction < 0.0 or (t[1] == 0.0 and t[0] * direction < 0.0):
        t = -t
    us = [u0]
    ds = 0.2 * ds_max
    end = 'max_points'
    u = u0
    while len(us) < max_points:
        pred = u + ds * t
        row = t * system.arc_weights
        new = _newton(system, pred, ref, (row, row @ pred), chord=jac)
        if new is None or new[2] <= 0.0:
            ds *= 0.5
            if ds < DS_MIN:
                end = 'range' if not system.valid(pred) else 'step'
                break
            continue
        if not _inside(system, new, box):
            us.append(new)
            end = 'box'
            break
        if new[2] < OMEGA_MIN_RAD_S:
            us.append(new)
            end = 'omega_zero'
            break
        if len(us) > 8 and _closes(system, new, u0, ds):
            us.append(u0.copy())
            end = 'closed'
            break
        ref = _q(system, new)
        t, jac = _tangent(system, new, ref, t, with_jacobian=True)
        us.append(new)
        u = new
        ds = min(ds * 1.5, ds_max)
    points = [system.describe(x) for x in us] if describe else []
    return HopfCurve(system.parameter, points, us, end)


def _closes(system: HopfSystem, u: np.ndarray, u0: np.ndarray, ds: float) -> bool:
    """True when u is back within one step of the start (a closed curve)."""
    w = system.arc_weights
    return float(np.sqrt(np.sum(w[:3] * (u[:3] - u0[:3]) ** 2))) < 1.5 * ds


def _q(system: HopfSystem, u: np.ndarray) -> np.ndarray:
    n = system.n
    q = u[3:3 + n] + 1j * u[3 + n:3 + 2 * n]
    return q / np.vdot(q, q).real


def seeds(system: HopfSystem, p: float, speed_range: Tuple[float, float],
          n_grid: int = 120) -> List[np.ndarray]:
    """Hopf points at fixed p in the speed range.

    Where the count of unstable complex eigenvalues changes on a grid, refined by Newton.
    """
    speeds = np.linspace(speed_range[0], speed_range[1], n_grid)
    out = []
    prev = None
    for v in speeds:
        vals, vecs = np.linalg.eig(system.matrix(float(v), p))
        count = int(np.sum((vals.real > 0.0) & (np.abs(vals.imag) > OMEGA_MIN_RAD_S)))
        if prev is not None and count != prev[0]:
            pv, pvals, pvecs = prev[1], prev[2], prev[3]
            cand = np.flatnonzero(pvals.imag > OMEGA_MIN_RAD_S)
            # the eigenvalue that crossed: the complex one whose real part changed sign
            best = None
            for i in cand:
                j = int(np.argmin(np.abs(vals - pvals[i])))
                if np.sign(vals[j].real) != np.sign(pvals[i].real):
                    frac = pvals[i].real / (pvals[i].real - vals[j].real)
                    best = (pv + frac * (v - pv), pvals[i].imag, pvecs[:, i])
                    u = hopf_point_at(system, p, *best)
                    if u is not None and all(np.max(np.abs(u[:3] - o[:3])) > 1e-6 for o in out):
                        out.append(u)
        prev = (count, float(v), vals, vecs)
    return out


def hopf_curves(plant: Plant, values: Mapping[str, Any], parameter: str,
                parameter_range: Tuple[float, float], speed_range: Tuple[float, float],
                seed_count: int = 3, max_points: int = 400, ds_max: float = DS_MAX,
                n_grid: int = 120) -> List[HopfCurve]:
    """Every Hopf curve found in the box.

    Seeded at ``seed_count`` parameter values, each continued both ways (the two halves joined,
    in arclength order). A seed already on a computed curve is skipped.
    """
    lo, hi = (float(x) for x in parameter_range)
    if not lo < hi:
        raise ParameterError(f'parameter range must have min < max, got {parameter_range!r}')
    mid = 0.5 * (lo + hi)
    system = HopfSystem(plant, values, parameter, parameter_scale=max(abs(lo), abs(hi), abs(mid)))
    box = ((float(speed_range[0]), float(speed_range[1])), (lo, hi))
    curves: List[HopfCurve] = []
    levels = [lo + (k + 0.5) * (hi - lo) / seed_count for k in range(seed_count)]
    for p in levels:
        for u0 in seeds(system, p, box[0], n_grid):
            if any(_near(system, u0, c) for c in curves):
                continue
            fwd = continue_curve(system, u0, box, 1.0, max_points, ds_max, describe=False)
            if fwd.end == 'closed':
                us, end = fwd.unknowns, 'closed'
            else:
                bwd = continue_curve(system, u0, box, -1.0, max_points, ds_max,
                                     describe=False)
                us, end = bwd.unknowns[::-1] + fwd.unknowns[1:], f'{bwd.end}/{fwd.end}'
            curve = HopfCurve(parameter, [system.describe(x) for x in us], us, end)
            from shimmy_ros.core.analysis.continuation import codim2
            curve.codim2 = codim2.locate(system, curve)
            curves.append(curve)
    return curves


def _near(system: HopfSystem, u0: np.ndarray, curve: HopfCurve) -> bool:
    pts = np.array([x[:2] for x in curve.unknowns])
    d = np.min(np.max(np.abs(pts - u0[:2]), axis=1))
    same_omega = min(abs(x[2] - u0[2]) for x in curve.unknowns) < 0.05 * abs(u0[2])
    return bool(d < 2.0 * DS_MAX and same_omega)


def curve_through(plant: Plant, values: Mapping[str, Any], parameter: str,
                  speed_m_s: float, box, points: int = 200,
                  ds_max: float = DS_MAX) -> HopfCurve:
    """One Hopf curve from the Hopf point near ``speed_m_s`` at the plant's value of p.

    Continued one way for ``points`` points (the benchmark's curve).
    """
    system = HopfSystem(plant, values, parameter)
    p = float(system.values[parameter])
    found = seeds(system, p, (max(0.5 * speed_m_s, 1e-3), 1.5 * speed_m_s))
    if not found:
        raise ConvergenceError(f'no Hopf point near {speed_m_s:g} m/s')
    u0 = min(found, key=lambda u: abs(u[0] * SPEED_SCALE_M_S - speed_m_s))
    return continue_curve(system, u0, box, 1.0, points, ds_max)


def sample(curves: Sequence[HopfCurve]):
    """All points of all curves, (curve index, HopfPoint) pairs."""
    return [(i, p) for i, c in enumerate(curves) for p in c.points]
