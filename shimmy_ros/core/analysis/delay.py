"""The damper loop as the delay equation it is: exact spectrum, critical velocity, delay margin.

The gear linearised about straight rolling with the damper M_a = -K psi_dot(t - T) is the
retarded delay differential equation

    x'(t) = A(v) x(t) + A_1 x(t - T),      A_1 = -K b c^T

(b: :func:`model.moment_input_vector`, c^T x = psi_dot). Its characteristic roots solve
det M(s) = 0 with M(s) = s I - A - A_1 e^{-s T}; for the rank-one A_1 this is
1 + K e^{-s T} G(s) = 0 with the open-loop transfer function G(s) = c^T (s I - A)^{-1} b.
:mod:`closed_loop` replaces e^{-sT} by a Pade approximant; here the delay is kept:

- :func:`rightmost_roots`: spectral collocation of the infinitesimal generator on N + 1
  Chebyshev nodes of [-T, 0] (Breda, Maset & Vermiglio, SIAM J. Sci. Comput. 27(2), 2005;
  the method of DDE-BIFTOOL's ``eigs`` and of TRACE-DDE) gives approximate roots, each
  then polished by Newton's method on the nonlinear eigenvalue problem M(s) v = 0. A root is
  kept when its residual is at round-off level; the rightmost one is checked by repeating
  with 2N nodes (:attr:`Spectrum.converged`).
- :func:`critical_velocity`: the lowest speed where the rightmost root crosses the
  imaginary axis, bracketed on the speed grid and refined with Brent's method.
- :func:`delay_margin`: at a speed and gain, the delays at which a root sits on the
  imaginary axis come in closed form from the gain crossovers |K G(i w)| = 1:
  T = ((arg K G(i w) - pi) mod 2 pi + 2 pi k) / w. The margin is the distance from the
  loop's present delay to the next of them (the loop is stable up to it).
- :func:`stability_chart`: the (K, T) plane at a speed: the same crossing curves
  (D-subdivision) and the stability of a grid of points.
"""

import dataclasses
import functools
import math
from typing import List, Optional, Sequence, Tuple

import numpy as np

from shimmy_ros.core.analysis import closed_loop
from shimmy_ros.core.analysis.stability import (
    CriticalVelocity, DEFAULT_GRID_STEP_M_S, DEFAULT_SPEED_RANGE_M_S)
from shimmy_ros.core.errors import InputError
from shimmy_ros.core.physics import model
from shimmy_ros.core.physics.model import State
from shimmy_ros.core.physics.parameters import GearParameters

#: Chebyshev intervals of the collocation (N; the grid has N + 1 nodes). The collocation only
#: has to land each rightmost root in Newton's basin: for the gear's loop (|s T| < 10 for
#: T <= 0.1 s) N = 10 does, and the polished roots equal those of N = 32 to 1e-12.
DEFAULT_NODES = 10
#: Newton iterations of the polishing (quadratic: 3-5 suffice from a collocation root).
NEWTON_ITERATIONS = 30
#: Relative residual |M(s) v| / (|s| + |A| + |A_1|) at which a root is taken as exact.
RESIDUAL_TOLERANCE = 1e-10
#: Frequency band of the crossover search, rad/s (the gear's modes lie within 1-1000 rad/s).
CROSSOVER_BAND_RAD_S = (1e-2, 2e4)
#: Points per decade of the crossover scan (refined by Brent's method).
CROSSOVER_POINTS_PER_DECADE = 400


@dataclasses.dataclass(frozen=True)
class Spectrum:
    """The rightmost characteristic roots of the delayed loop at one speed."""

    roots: np.ndarray          # complex, 1/s, rightmost first (polished)
    nodes: int                 # Chebyshev intervals used
    converged: bool            # rightmost root equal with 2N nodes and residual at round-off
    residual: float            # relative residual of the rightmost root

    @property
    def abscissa(self) -> float:
        """Largest real part, 1/s."""
        return float(self.roots[0].real)


def loop_matrices(coefficients: np.ndarray, speed_m_s: float,
                  gain_nm_s_per_rad: float) -> Tuple[np.ndarray, np.ndarray]:
    """(A, A_1) of the delay equation x' = A x + A_1 x(t - T) (module docstring)."""
    a = model.jacobian(float(speed_m_s), coefficients)
    b = model.moment_input_vector(coefficients)
    a1 = np.zeros_like(a)
    a1[:, State.PSI_DOT] = -float(gain_nm_s_per_rad) * b
    return a, a1


def chebyshev(n: int) -> Tuple[np.ndarray, np.ndarray]:
    """Chebyshev points x_j = cos(j pi / n), j = 0..n, and their differentiation matrix.

    The matrix of Trefethen's *Spectral Methods in MATLAB* (2000), ch. 6: D p(x_j) =
    p'(x_j) for every polynomial p of degree <= n.
    """
    j = np.arange(n + 1)
    x = np.cos(np.pi * j / n)
    weight = np.where((j == 0) | (j == n), 2.0, 1.0) * (-1.0) ** j
    dx = x[:, None] - x[None, :]
    d = np.outer(weight, 1.0 / weight) / (dx + np.eye(n + 1))
    d -= np.diag(d.sum(axis=1))             # rows of a differentiation matrix sum to 0
    return x, d


def generator_matrix(a: np.ndarray, a1: np.ndarray, delay_s: float,
                     nodes: int = DEFAULT_NODES) -> np.ndarray:
    """The collocated infinitesimal generator of x' = A x + A_1 x(t - T), n (N+1) square.

    The state is the history on [-T, 0] sampled at theta_j = T (x_j - 1) / 2; block row 0
    is the equation at theta = 0 (A u_0 + A_1 u_N), rows 1..N differentiate the
    interpolating polynomial (d/dtheta = 2/T d/dx).
    """
    n = a.shape[0]
    _, d = chebyshev(nodes)
    g = np.kron((2.0 / delay_s) * d, np.eye(n))
    g[:n, :] = 0.0
    g[:n, :n] = a
    g[:n, n * nodes:] += a1
    return g


def polish(a: np.ndarray, a1: np.ndarray, delay_s: float,
           s0: complex) -> Tuple[complex, float]:
    """Newton's method on M(s) v = 0, w^H v = 1 from s0: (root, relative residual).

    Iterates until the step in s is at round-off (quadratic convergence: 3-5 steps from a
    collocation root). The residual is |M(s) v| relative to |v| (1 + |A| + |A_1|). The
    starting vector is the right singular vector of M(s0)'s smallest singular value.
    """
    n = a.shape[0]
    eye = np.eye(n)
    scale = 1.0 + np.linalg.norm(a, 1) + np.linalg.norm(a1, 1)
    s = complex(s0)
    v = np.linalg.svd(s * eye - a - a1 * np.exp(-s * delay_s))[2][-1].conj()
    w = v.conj()
    for _ in range(NEWTON_ITERATIONS):
        e = np.exp(-s * delay_s)
        m = s * eye - a - a1 * e
        dm = eye + delay_s * a1 * e
        jac = np.zeros((n + 1, n + 1), dtype=complex)
        jac[:n, :n] = m
        jac[:n, n] = dm @ v
        jac[n, :n] = w
        rhs = -np.concatenate([m @ v, [w @ v - 1.0]])
        try:
            step = np.linalg.solve(jac, rhs)
        except np.linalg.LinAlgError:
            break
        v = v + step[:n]
        s = s + step[n]
        if not (math.isfinite(s.real) and math.isfinite(s.imag)):
            return s, math.inf
        if abs(step[n]) <= 1e-15 * max(1.0, abs(s)):
            break
    e = np.exp(-s * delay_s)
    m = s * eye - a - a1 * e
    residual = float(np.linalg.norm(m @ v)) / (scale * float(np.linalg.norm(v)))
    return s, residual


def _polished_roots(a, a1, delay_s, nodes, count) -> Tuple[np.ndarray, np.ndarray]:
    """The ``count`` rightmost collocation roots, polished; (roots, residuals)."""
    if delay_s == 0.0:
        ev = np.linalg.eigvals(a + a1)
        ev = ev[np.argsort(-ev.real, kind='stable')][:count]
        return ev, np.zeros(len(ev))
    values = np.linalg.eigvals(generator_matrix(a, a1, delay_s, nodes))
    order = np.argsort(-values.real, kind='stable')
    roots, residuals = [], []
    for i in order[:count]:
        if values[i].imag < -1e-9 * max(1.0, abs(values[i])):
            continue                                # the conjugate of a root kept
        s, r = polish(a, a1, delay_s, values[i])
        roots.append(s)
        residuals.append(r)
    roots = np.array(roots, dtype=complex)
    residuals = np.array(residuals)
    keep = np.argsort(-roots.real, kind='stable')
    return roots[keep], residuals[keep]


def rightmost_roots(params_or_coefficients, speed_m_s: float, gain_nm_s_per_rad: float,
                    delay_s: float, nodes: int = DEFAULT_NODES, count: int = 6,
                    check: bool = True) -> Spectrum:
    """The rightmost characteristic roots of the damper loop at one speed (module docstring).

    Roots with negative imaginary part are left out (they are the conjugates). With
    ``check`` the rightmost root is recomputed with twice the nodes; :attr:`Spectrum.converged`
    says whether both agree to 1e-8 (relative) with a residual at round-off.
    """
    if not (math.isfinite(delay_s) and 0.0 <= delay_s <= 1.0):
        raise InputError(f'loop delay must be in [0, 1] s, got {delay_s!r} s')
    c = _coefficients(params_or_coefficients)
    a, a1 = loop_matrices(c, speed_m_s, gain_nm_s_per_rad)
    roots, residuals = _polished_roots(a, a1, delay_s, nodes, 2 * count)
    good = residuals < RESIDUAL_TOLERANCE
    roots, residuals = roots[good], residuals[good]
    converged = len(roots) > 0
    if check and delay_s > 0.0 and converged:
        again, res2 = _polished_roots(a, a1, delay_s, 2 * nodes, 2 * count)
        again = again[res2 < RESIDUAL_TOLERANCE]
        converged = len(again) > 0 and \
            abs(again[0] - roots[0]) <= 1e-8 * max(1.0, abs(roots[0]))
    if len(roots) == 0:
        return Spectrum(np.array([complex(math.inf, 0.0)]), nodes, False, math.inf)
    return Spectrum(roots[:count], nodes, converged, float(residuals[0]))


def _coefficients(params_or_coefficients) -> np.ndarray:
    if isinstance(params_or_coefficients, GearParameters):
        return model.pack(params_or_coefficients)
    return np.asarray(params_or_coefficients, dtype=float)


def critical_velocity(params: GearParameters, gain_nm_s_per_rad: float, delay_s: float,
                      speed_range_m_s: tuple = DEFAULT_SPEED_RANGE_M_S,
                      grid_step_m_s: float = DEFAULT_GRID_STEP_M_S,
                      nodes: int = DEFAULT_NODES,
                      xtol_m_s: float = 1e-6) -> CriticalVelocity:
    """The closed-loop critical velocity of the delay equation itself (no Pade).

    The speed grid is scanned with the collocated spectrum; in the bracket where the rightmost
    root crosses, that root is followed by Newton's method alone (no collocation) and the
    crossing refined by Brent's method. The spectrum at the answer is checked with twice the
    nodes: the root on the axis must be the rightmost one (a :class:`ValueError` if not).
    """
    from scipy.optimize import brentq      # (imported when needed: it takes a while)
    lo, hi = (float(v) for v in speed_range_m_s)
    if not (0.0 < lo < hi and math.isfinite(hi)):
        raise ValueError(f'speed range must satisfy 0 < lo < hi, got {speed_range_m_s!r}')
    c = model.pack(params)
    grid = np.linspace(lo, hi, max(int(math.ceil((hi - lo) / grid_step_m_s)) + 1, 2))
    previous = None
    for i, v in enumerate(grid):
        spectrum = rightmost_roots(c, float(v), gain_nm_s_per_rad, delay_s, nodes, count=3,
                                   check=False)
        if spectrum.abscissa > 0.0:
            break
        previous = spectrum
    else:
        return CriticalVelocity(None, None, (lo, hi))
    if previous is None:
        return CriticalVelocity(lo, abs(spectrum.roots[0].imag) / (2.0 * math.pi), (lo, hi),
                                unstable_from_start=True)
    start = {'s': spectrum.roots[0]}

    def followed(speed):
        a, a1 = loop_matrices(c, speed, gain_nm_s_per_rad)
        root, residual = polish(a, a1, delay_s, start['s'])
        if residual >= RESIDUAL_TOLERANCE:
            raise ValueError(f'the crossing root of the delay loop was lost at {speed:.4f} m/s')
        start['s'] = root
        return root.real
    v_c = brentq(followed, float(grid[i - 1]), float(grid[i]), xtol=xtol_m_s)
    check = rightmost_roots(c, v_c, gain_nm_s_per_rad, delay_s, 2 * nodes, count=3,
                            check=False)
    if abs(check.roots[0] - start['s']) > 1e-6 * max(1.0, abs(start['s'])):
        raise ValueError(f'at {v_c:.4f} m/s the delay loop has a root right of the crossing '
                         f'one ({check.roots[0]:.6g} 1/s): the speed grid is too coarse')
    return CriticalVelocity(float(v_c), abs(start['s'].imag) / (2.0 * math.pi), (lo, hi))


@dataclasses.dataclass(frozen=True)
class DelayMargin:
    """How much more loop delay the damper loop takes at one speed and gain."""

    speed_m_s: float
    gain_nm_s_per_rad: float
    delay_s: float                     # the loop's present delay
    stable: bool                       # at the present delay
    critical_delay_s: Optional[float]  # the next delay with a root on the axis (None: none)
    crossover_hz: Optional[float]      # the frequency of that root, Hz

    @property
    def margin_s(self) -> Optional[float]:
        """critical delay - present delay, s (None: unbounded or unstable now)."""
        if not self.stable or self.critical_delay_s is None:
            return None
        return self.critical_delay_s - self.delay_s

    def describe(self) -> str:
        """One line for humans."""
        head = (f'at {self.speed_m_s:.2f} m/s, K = {self.gain_nm_s_per_rad:g} N m s/rad, '
                f'loop delay {self.delay_s * 1e3:.2f} ms: ')
        if not self.stable:
            return head + 'the loop is unstable at this delay (no margin)'
        if self.critical_delay_s is None:
            return head + 'stable for every delay (no gain crossover)'
        return head + (f'delay margin {self.margin_s * 1e3:.2f} ms (unstable from '
                       f'{self.critical_delay_s * 1e3:.2f} ms, {self.crossover_hz:.2f} Hz)')


class Transfer:
    """G(i w) = c^T (i w I - A)^{-1} b with c^T x = psi_dot, at any frequencies (rad/s).

    Through one eigen-decomposition of A, kept for every frequency asked: G is the sum of
    the modal residues over (i w - lambda_k). A of the gear is diagonalisable (distinct
    eigenvalues) at every speed of interest.
    """

    def __init__(self, a: np.ndarray, b: np.ndarray):
        lam, vec = np.linalg.eig(a)
        self._poles = lam
        self._residues = vec[State.PSI_DOT, :] * np.linalg.solve(vec, b.astype(complex))

    def __call__(self, omegas) -> np.ndarray:
        w = np.atleast_1d(np.asarray(omegas, dtype=float))
        return (self._residues[None, :] / (1j * w[:, None] - self._poles[None, :])).sum(axis=1)


def crossings(a: np.ndarray, b: np.ndarray, gain: float,
              band_rad_s: Tuple[float, float] = CROSSOVER_BAND_RAD_S) -> List[Tuple[float, float]]:
    """The gain crossovers |K G(i w)| = 1 in the band: [(w, phase of K G(i w))]."""
    from scipy.optimize import brentq      # (imported when needed: it takes a while)
    g = Transfer(a, b)
    lo, hi = band_rad_s
    count = int(CROSSOVER_POINTS_PER_DECADE * math.log10(hi / lo)) + 1
    w = np.geomspace(lo, hi, count)
    level = np.log(gain * np.abs(g(w)))

    def f(x):
        return math.log(gain * abs(g(x)[0]))
    out = []
    for i in np.nonzero(np.sign(level[:-1]) != np.sign(level[1:]))[0]:
        x = brentq(f, float(w[i]), float(w[i + 1]), xtol=1e-13, rtol=1e-13)
        out.append((x, float(np.angle(gain * g(x)[0]))))
    return out


def crossing_delays(omega: float, phase: float, max_delay_s: float) -> List[float]:
    """Delays T <= max at which e^{-i w T} K G(i w) = -1 for a crossover (w, arg K G)."""
    first = ((phase - math.pi) % (2.0 * math.pi)) / omega
    step = 2.0 * math.pi / omega
    count = int(max(0.0, max_delay_s - first) // step) + 1 if first <= max_delay_s else 0
    return [first + k * step for k in range(count)]


def delay_margin(params: GearParameters, speed_m_s: float, gain_nm_s_per_rad: float,
                 delay_s: float = 0.0, max_delay_s: float = 1.0,
                 stable: Optional[bool] = None) -> DelayMargin:
    """The delay margin of the damper loop at one speed and gain (module docstring).

    ``stable``: whether the loop is stable at ``delay_s``, when the caller knows it (else
    the collocated spectrum says).
    """
    c = model.pack(params)
    a, _ = loop_matrices(c, speed_m_s, gain_nm_s_per_rad)
    b = model.moment_input_vector(c)
    if stable is None:
        stable = rightmost_roots(c, speed_m_s, gain_nm_s_per_rad, delay_s, count=3,
                                 check=False).abscissa < 0.0
    best = None
    if gain_nm_s_per_rad > 0.0:
        for omega, phase in crossings(a, b, gain_nm_s_per_rad):
            for t in crossing_delays(omega, phase, max_delay_s):
                if t > delay_s and (best is None or t < best[0]):
                    best = (t, omega)
                    break
    return DelayMargin(float(speed_m_s), float(gain_nm_s_per_rad), float(delay_s), stable,
                       None if best is None else best[0],
                       None if best is None else best[1] / (2.0 * math.pi))


#: Speed resolution of :func:`cached_margin`, m/s.
MARGIN_SPEED_STEP_M_S = 0.1


@functools.lru_cache(maxsize=256)
def _cached_margin(params, speed_key, gain, delay_s, stable) -> DelayMargin:
    return delay_margin(params, speed_key * MARGIN_SPEED_STEP_M_S, gain, delay_s,
                        stable=stable)


def cached_margin(params: GearParameters, speed_m_s: float, gain_nm_s_per_rad: float,
                  delay_s: float, stable: bool) -> DelayMargin:
    """:func:`delay_margin` at the speed rounded to MARGIN_SPEED_STEP_M_S, remembered.

    For a node's diagnostics: a few ms the first time at a speed, nothing after.
    """
    return _cached_margin(params, int(round(speed_m_s / MARGIN_SPEED_STEP_M_S)),
                          float(gain_nm_s_per_rad), float(delay_s), bool(stable))


@dataclasses.dataclass(frozen=True)
class Chart:
    """The (K, T) plane of the damper loop at one speed."""

    speed_m_s: float
    gains: np.ndarray            # N m s/rad, the grid's columns
    delays_s: np.ndarray         # s, the grid's rows
    abscissa: np.ndarray         # rightmost real part on the grid, 1/s (rows: delays)
    curves: List[np.ndarray]     # crossing curves: arrays of (K, T) rows


def crossing_curves(params: GearParameters, speed_m_s: float, gain_range: Tuple[float, float],
                    max_delay_s: float, points: int = 4000) -> List[np.ndarray]:
    """D-subdivision curves in (K, T): where a root of the loop sits at +-i w.

    For each w, K = 1 / |G(i w)| and T = ((arg G(i w) - pi) mod 2 pi + 2 pi k) / w;
    the curves are cut where they leave the gain range or the delay range.
    """
    c = model.pack(params)
    a, _ = loop_matrices(c, speed_m_s, 0.0)
    b = model.moment_input_vector(c)
    w = np.geomspace(*CROSSOVER_BAND_RAD_S, points)
    g = Transfer(a, b)(w)
    k = 1.0 / np.abs(g)
    base = np.mod(np.angle(g) - math.pi, 2.0 * math.pi) / w
    inside_k = (k >= gain_range[0]) & (k <= gain_range[1])
    curves = []
    for branch in range(8):
        t = base + branch * 2.0 * math.pi / w
        ok = inside_k & (t <= max_delay_s)
        if not ok.any():
            continue
        # split where the phase wraps (a jump in T) or the curve leaves the window
        jumps = np.abs(np.diff(t)) > 0.25 * max_delay_s
        breaks = np.nonzero(~ok[:-1] | ~ok[1:] | jumps)[0] + 1
        for piece in np.split(np.arange(len(w)), breaks):
            piece = piece[ok[piece]]
            if len(piece) > 1:
                curves.append(np.column_stack([k[piece], t[piece]]))
    return curves


def stability_chart(params: GearParameters, speed_m_s: float,
                    gains: Sequence[float], delays_s: Sequence[float],
                    nodes: int = DEFAULT_NODES) -> Chart:
    """The rightmost root's real part on a (K, T) grid at one speed, with the crossing curves."""
    c = model.pack(params)
    gains = np.asarray(gains, dtype=float)
    delays = np.asarray(delays_s, dtype=float)
    grid = np.empty((len(delays), len(gains)))
    for i, t in enumerate(delays):
        for j, k in enumerate(gains):
            grid[i, j] = rightmost_roots(c, speed_m_s, k, float(t), nodes, count=3,
                                         check=False).abscissa
    curves = crossing_curves(params, speed_m_s, (float(gains.min()), float(gains.max())),
                             float(delays.max()))
    return Chart(float(speed_m_s), gains, delays, grid, curves)


PadeComparison = Tuple[CriticalVelocity, Optional[float]]


def pade_error(params: GearParameters, gain_nm_s_per_rad: float, delay_s: float,
               order: int, exact: CriticalVelocity,
               speed_range_m_s: tuple = DEFAULT_SPEED_RANGE_M_S,
               grid_step_m_s: float = DEFAULT_GRID_STEP_M_S) -> PadeComparison:
    """(Pade critical velocity of that order, its relative error against ``exact``)."""
    loop = closed_loop.DamperLoop(gain_nm_s_per_rad, delay_s, order)
    approx = closed_loop.critical_velocity(params, loop, speed_range_m_s, grid_step_m_s)
    if not (approx.found and exact.found):
        return approx, None if approx.found == exact.found else math.inf
    return approx, (approx.speed_m_s - exact.speed_m_s) / exact.speed_m_s
