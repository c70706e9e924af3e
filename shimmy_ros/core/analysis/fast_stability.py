"""Critical velocities of many parameter sets at once: a Routh-Hurwitz screen, a few eigen solves.

:func:`shimmy_ros.core.analysis.stability.critical_velocity` evaluates the least stable
eigenvalue on a 1 m/s grid (150 eigen solves over 0.5-150 m/s) and refines the first
bracket with Brent's method: about 5 ms per parameter set. A design study needs 10^5 and
more, so this module finds *the same* crossing (the lowest in the range, bracketed on the
same grid) with about a dozen eigen solves:

1. The Jacobian of straight rolling is linear in the speed, J(v) = J_0 + v J_1
   (``model.jacobian``: v/R and v/sigma terms; checked per set). So every coefficient of
   the characteristic polynomial det(sI - J(v)) = s^9 + a_8(v) s^8 + ... + a_0(v) is a
   polynomial in v of degree at most rank(J_1) <= 4 (bounded by the non-zero rows and
   columns of J_1). It is interpolated exactly from the eigenvalues at d + 1 Chebyshev
   speeds of the range (a further speed checks the interpolation).
2. On the bracketing grid, straight rolling is classified stable or not by the Routh
   array of the interpolated polynomial: a hundred flops per speed instead of an eigen
   solve. The first grid speed flagged unstable gives the bracket.
3. The bracket ends are confirmed with eigenvalues (abscissa <= 0 at the lower end, > 0
   at the upper), the crossing is refined with Brent's method on the largest eigenvalue
   real part (as the reference does), and one eigen solve with eigenvectors at the
   crossing gives the onset frequency and the participation of torsion and lateral
   bending in the onset mode.

Whenever a check fails (J not linear in v, interpolation mismatch, an unconfirmed
bracket), that set falls back to the reference function; the fallbacks are counted.
A window of instability narrower than the grid step can be missed, exactly as by the
reference: pass a finer ``grid_step_m_s`` to look closer (the screen costs little).
"""

import dataclasses
import enum
import math
from typing import Optional, Sequence

import numpy as np

from shimmy_ros.core import interrupt
from shimmy_ros.core.analysis import stability
from shimmy_ros.core.physics import model
from shimmy_ros.core.physics.compiled import njit
from shimmy_ros.core.physics.model import State
from shimmy_ros.core.physics.parameters import GearParameters

#: Relative tolerance of the checks that J is linear in v and that the interpolated
#: characteristic polynomial matches an extra eigen solve.
LINEARITY_RTOL = 1e-9
INTERPOLATION_RTOL = 1e-6
#: Default refinement tolerance of the crossing, m/s (the reference uses 1e-6).
DEFAULT_XTOL_M_S = 1e-10

_N = model.N_STATES
_EPS = np.finfo(np.float64).eps
_TORSION = np.array([int(State.PSI), int(State.PSI_DOT)], dtype=np.int64)
_LATERAL = np.array([int(State.DELTA), int(State.DELTA_DOT)], dtype=np.int64)


class Onset(enum.IntEnum):
    """Outcome of a critical-velocity search, per parameter set."""

    NONE = 0                  #: stable over the whole range
    FOUND = 1                 #: a crossing inside the range
    UNSTABLE_FROM_START = 2   #: already unstable at the lowest speed
    FALLBACK = 3              #: a check failed: the reference function is used (internal)


#: Sets per compiled call of the batched searches (a fraction of a second of work: the
#: interpreter sees a Ctrl-C between calls, never inside one).
BATCH = 256


@njit
def _abscissa(v, c):
    return np.linalg.eigvals(model.jacobian(v, c).astype(np.complex128)).real.max()


#: Bounds of the balancing iteration (LAPACK's gebal converges in a few sweeps; a matrix
#: with entries near the ends of the float range could otherwise loop for ever).
_BALANCE_SWEEPS = 64
_BALANCE_SCALINGS = 256


@njit
def _balance(a):
    """Scale rows and columns of ``a`` in place by powers of 2 (a diagonal similarity).

    Bounded: at most _BALANCE_SWEEPS sweeps, each scaling factor within 2^(+-256), rows
    or columns with non-finite or zero norms left alone; the result is a similarity
    whether or not the iteration converged.
    """
    n = a.shape[0]
    for _ in range(_BALANCE_SWEEPS):
        done = True
        for i in range(n):
            col = 0.0
            row = 0.0
            for k in range(n):
                if k != i:
                    col += abs(a[k, i])
                    row += abs(a[i, k])
            if not (col > 0.0 and row > 0.0 and col < math.inf and row < math.inf):
                continue
            total = col + row
            f = 1.0
            for _ in range(_BALANCE_SCALINGS):
                if not col < row / 2.0:
                    break
                f *= 2.0
                col *= 4.0
            for _ in range(_BALANCE_SCALINGS):
                if not col > row * 2.0:
                    break
                f /= 2.0
                col /= 4.0
            if (col + row) / f < 0.95 * total:
                done = False
                for k in range(n):
                    a[i, k] /= f
                    a[k, i] *= f
        if done:
            break


@njit
def _hessenberg(a):
    """Reduce ``a`` in place to upper Hessenberg form by stabilised elementary similarities."""
    n = a.shape[0]
    for m in range(1, n - 1):
        pivot = 0.0
        row = m
        for i in range(m, n):
            if abs(a[i, m - 1]) > abs(pivot):
                pivot = a[i, m - 1]
                row = i
        if row != m:
            for k in range(n):
                t = a[row, k]
                a[row, k] = a[m, k]
                a[m, k] = t
            for k in range(n):
                t = a[k, row]
                a[k, row] = a[k, m]
                a[k, m] = t
        if pivot == 0.0:
            continue
        for i in range(m + 1, n):
            y = a[i, m - 1] / pivot
            if y == 0.0:
                continue
            a[i, m - 1] = 0.0
            for k in range(m, n):
                a[i, k] -= y * a[m, k]
            for k in range(n):
                a[k, m] += y * a[k, i]


@njit
def _characteristic_polynomial(v, c, out):
    """Coefficients of det(sI - J(v)), lowest power first (monic, degree 9).

    Balancing, reduction to Hessenberg form H and the recurrence for the leading
    principal minors of sI - H: p_k = (s - h_kk) p_(k-1)
    - sum_(i<k) h_ik (h_(i+1,i) ... h_(k,k-1)) p_(i-1). About 2 us against 50 us for
    the eigenvalues.
    """
    a = model.jacobian(v, c)
    _balance(a)
    _hessenberg(a)
    n = a.shape[0]
    p = np.zeros((n + 1, n + 1))
    p[0, 0] = 1.0
    for k in range(1, n + 1):
        h = a[k - 1, k - 1]
        for d in range(k):
            p[k, d + 1] += p[k - 1, d]
            p[k, d] -= h * p[k - 1, d]
        prod = 1.0
        for i in range(k - 1, 0, -1):
            prod *= a[i, i - 1]
            coef = a[i - 1, k - 1] * prod
            for d in range(i):
                p[k, d] -= coef * p[i - 1, d]
    for d in range(n + 1):
        out[d] = p[n, d]


@njit
def _routh_stable(a):
    """True when every root of the monic polynomial sum a[k] s^k has a negative real part.

    The Routh array of a degree-9 polynomial; a first-column entry <= 0 means a root on
    or right of the imaginary axis.
    """
    n = a.shape[0] - 1
    width = n // 2 + 1
    prev = np.zeros(width + 1)
    cur = np.zeros(width + 1)
    for j in range(width):
        k = n - 2 * j
        prev[j] = a[k] if k >= 0 else 0.0
        k = n - 1 - 2 * j
        cur[j] = a[k] if k >= 0 else 0.0
    if prev[0] <= 0.0:
        return False
    for _ in range(n):
        if not cur[0] > 0.0:
            return False
        nxt = np.zeros(width + 1)
        for j in range(width):
            nxt[j] = (cur[0] * prev[j + 1] - prev[0] * cur[j + 1]) / cur[0]
        prev = cur
        cur = nxt
    return True


@njit
def _brent(c, a, b, fa, fb, xtol):
    """Brent's method for the zero of the abscissa in [a, b], fa <= 0 < fb."""
    if fa == 0.0:
        return a
    cc, fc = a, fa
    d = b - a
    e = d
    for _ in range(200):
        if (fb > 0.0) == (fc > 0.0):
            cc, fc = a, fa
            d = b - a
            e = d
        if abs(fc) < abs(fb):
            a, b, cc = b, cc, b
            fa, fb, fc = fb, fc, fb
        tol = 2.0 * _EPS * abs(b) + 0.5 * xtol
        m = 0.5 * (cc - b)
        if abs(m) <= tol or fb == 0.0:
            return b
        if abs(e) >= tol and abs(fa) > abs(fb):
            s = fb / fa
            if a == cc:
                p = 2.0 * m * s
                q = 1.0 - s
            else:
                q = fa / fc
                r = fb / fc
                p = s * (2.0 * m * q * (q - r) - (b - a) * (r - 1.0))
                q = (q - 1.0) * (r - 1.0) * (s - 1.0)
            if p > 0.0:
                q = -q
            else:
                p = -p
            if 2.0 * p < min(3.0 * m * q - abs(tol * q), abs(e * q)):
                e = d
                d = p / q
            else:
                d = m
                e = m
        else:
            d = m
            e = m
        a, fa = b, fb
        b = b + (d if abs(d) > tol else (tol if m > 0.0 else -tol))
        fb = _abscissa(b, c)
    return b


@njit
def _onset_mode(v, c, torsion, lateral):
    """(frequency Hz, torsional share, real part 1/s) of the least stable mode at speed v.

    The share is the participation of psi, psi_dot against delta, delta_dot: participation
    factors |u_k w_k| of the right and left eigenvectors (w from the inverse of the right
    eigenvector matrix), dimensionless and independent of state scaling.
    """
    vals, vecs = np.linalg.eig(model.jacobian(v, c).astype(np.complex128))
    i = int(np.argmax(vals.real))
    left = np.linalg.inv(vecs)
    t = 0.0
    for k in torsion:
        t += abs(vecs[k, i] * left[i, k])
    lat = 0.0
    for k in lateral:
        lat += abs(vecs[k, i] * left[i, k])
    share = t / (t + lat) if t + lat > 0.0 else 0.5
    return abs(vals[i].imag) / (2.0 * math.pi), share, vals[i].real


@njit
def _stable_at(nodes, weights, coefs, v, poly):
    _interpolate(nodes, weights, coefs, v, poly)
    return _routh_stable(poly)


@njit
def _critical_one(c, grid, xtol, torsion, lateral, out):
    """One set: out = (speed m/s, frequency Hz, Onset, torsional share, eigen solves)."""
    lo = grid[0]
    hi = grid[grid.shape[0] - 1]
    out[:] = np.nan
    out[2] = 3.0                 # FALLBACK unless a result is confirmed below
    j0 = model.jacobian(0.0, c)
    j1 = model.jacobian(1.0, c) - j0
    # 1. J(v) = J0 + v J1 over the range (checked at an inner speed)
    vm = lo + 0.618 * (hi - lo)
    jm = model.jacobian(vm, c)
    if np.abs(jm - (j0 + vm * j1)).max() > LINEARITY_RTOL * (np.abs(jm).max() + 1.0):
        out[4] = 0.0
        return
    rows = 0
    cols = 0
    for i in range(_N):
        if np.abs(j1[i, :]).max() > 0.0:
            rows += 1
        if np.abs(j1[:, i]).max() > 0.0:
            cols += 1
    m = min(rows, cols) + 1      # the coefficients are polynomials of degree rank(J1) in v
    nodes = np.empty(m)
    weights = np.empty(m)
    for j in range(m):           # Chebyshev nodes of the first kind, barycentric weights
        theta = (2.0 * j + 1.0) * math.pi / (2.0 * m)
        nodes[j] = 0.5 * (lo + hi) + 0.5 * (hi - lo) * math.cos(theta)
        weights[j] = (-1.0) ** j * math.sin(theta)
    coefs = np.empty((m, _N + 1))
    for j in range(m):
        _characteristic_polynomial(nodes[j], c, coefs[j])
    poly = np.empty(_N + 1)
    check = np.empty(_N + 1)
    _characteristic_polynomial(vm, c, check)
    _interpolate(nodes, weights, coefs, vm, poly)
    for k in range(_N + 1):
        size = np.abs(coefs[:, k]).max() + abs(check[k])
        if abs(poly[k] - check[k]) > INTERPOLATION_RTOL * size + 1e-300:
            out[4] = 0.0
            return
    # 2. Routh screen on the grid
    first = -1
    for g in range(grid.shape[0]):
        if not _stable_at(nodes, weights, coefs, grid[g], poly):
            first = g
            break
    # 3. confirm with eigenvalues, refine, describe the onset mode
    evals = 1
    if first < 0:
        if not _abscissa(hi, c) > 0.0:
            out[2] = 0.0
        out[4] = evals
        return
    if first == 0:
        if _abscissa(lo, c) > 0.0:
            out[0] = lo
            out[1], out[3], _ = _onset_mode(lo, c, torsion, lateral)
            out[2] = 2.0
            evals += 1
        out[4] = evals
        return
    # the crossing of the polynomial model, by bisection of the Routh verdict
    a = grid[first - 1]
    b = grid[first]
    for _ in range(60):
        mid = 0.5 * (a + b)
        if mid <= a or mid >= b:
            break
        if _stable_at(nodes, weights, coefs, mid, poly):
            a = mid
        else:
            b = mid
    # confirm a tight bracket about it with eigenvalues; else Brent on the grid bracket
    v = 0.5 * (a + b)
    delta = 1e-6 * max(1.0, v)
    a = max(grid[first - 1], v - delta)
    b = min(grid[first], v + delta)
    fa = _abscissa(a, c)
    fb = _abscissa(b, c)
    evals = 2
    if fa <= 0.0 < fb:
        # secant; accepted when the next secant step would move it by less than xtol
        v = a - fa * (b - a) / (fb - fa)
        freq, share, fv = _onset_mode(v, c, torsion, lateral)
        evals += 1
        if abs(fv) * (b - a) / (fb - fa) <= xtol or fa == 0.0:
            out[0] = v
            out[1] = freq
            out[3] = share
            out[2] = 1.0
            out[4] = evals
            return
        if fv > 0.0:
            v = _brent(c, a, v, fa, fv, xtol)
        else:
            v = _brent(c, v, b, fv, fb, xtol)
        evals += 4
    else:
        a = grid[first - 1]
        b = grid[first]
        fa = _abscissa(a, c)
        fb = _abscissa(b, c)
        evals += 2
        if not (fa <= 0.0 < fb):
            out[4] = evals
            return
        v = _brent(c, a, b, fa, fb, xtol)
        evals += 8
    out[0] = v
    out[1], out[3], _ = _onset_mode(v, c, torsion, lateral)
    out[2] = 1.0
    out[4] = evals + 1


@njit
def _interpolate(nodes, weights, coefs, v, out):
    """Barycentric interpolation of every coefficient polynomial at speed v."""
    m = nodes.shape[0]
    for j in range(m):
        if v == nodes[j]:
            out[:] = coefs[j]
            return
    total = 0.0
    out[:] = 0.0
    for j in range(m):
        w = weights[j] / (v - nodes[j])
        total += w
        for k in range(out.shape[0]):
            out[k] += w * coefs[j, k]
    for k in range(out.shape[0]):
        out[k] /= total


@njit
def _critical_batch(coefficients, grid, xtol, torsion, lateral):
    out = np.empty((coefficients.shape[0], 5))
    for i in range(coefficients.shape[0]):
        _critical_one(coefficients[i], grid, xtol, torsion, lateral, out[i])
    return out


@njit
def _abscissa_batch(coefficients, speeds):
    out = np.empty((coefficients.shape[0], speeds.shape[0]))
    for i in range(coefficients.shape[0]):
        for j in range(speeds.shape[0]):
            out[i, j] = _abscissa(speeds[j], coefficients[i])
    return out


@njit
def _mode_batch(coefficients, speeds, torsion, lateral):
    out = np.empty((coefficients.shape[0], 2))
    for i in range(coefficients.shape[0]):
        out[i, 0], out[i, 1], _ = _onset_mode(speeds[i], coefficients[i], torsion, lateral)
    return out


@dataclasses.dataclass(frozen=True)
class CriticalBatch:
    """Critical velocities of many parameter sets (arrays, one entry per set).

    ``speed_m_s`` is NaN where straight rolling is stable over the whole range and the
    range start where it is unstable from the start (as ``onset`` says);
    ``torsional_share`` is the participation of torsion (psi) against lateral bending
    (delta) in the onset mode, 0-1; ``fallbacks`` counts the sets handed to the reference.
    """

    speed_m_s: np.ndarray
    frequency_hz: np.ndarray
    onset: np.ndarray
    torsional_share: np.ndarray
    eigen_solves: np.ndarray
    fallbacks: int
    speed_range_m_s: tuple

    def result(self, i: int) -> stability.CriticalVelocity:
        """Set ``i`` as the reference function's result type."""
        onset = Onset(int(self.onset[i]))
        if onset == Onset.NONE:
            return stability.CriticalVelocity(None, None, self.speed_range_m_s)
        return stability.CriticalVelocity(float(self.speed_m_s[i]), float(self.frequency_hz[i]),
                                          self.speed_range_m_s,
                                          unstable_from_start=onset == Onset.UNSTABLE_FROM_START)


def search_grid(speed_range_m_s: tuple = stability.DEFAULT_SPEED_RANGE_M_S,
                grid_step_m_s: float = stability.DEFAULT_GRID_STEP_M_S) -> np.ndarray:
    """The bracketing grid of the reference function (same speeds, same arithmetic)."""
    lo, hi = (float(v) for v in speed_range_m_s)
    if not (0.0 < lo < hi and math.isfinite(hi)):
        raise ValueError(f'speed range must satisfy 0 < lo < hi, got {speed_range_m_s!r}')
    if not (math.isfinite(grid_step_m_s) and grid_step_m_s > 0.0):
        raise ValueError(f'grid step must be positive, got {grid_step_m_s!r} m/s')
    n = max(int(math.ceil((hi - lo) / grid_step_m_s)) + 1, 2)
    return np.linspace(lo, hi, n)


def critical_velocities(coefficients: np.ndarray,
                        speed_range_m_s: tuple = stability.DEFAULT_SPEED_RANGE_M_S,
                        grid_step_m_s: float = stability.DEFAULT_GRID_STEP_M_S,
                        xtol_m_s: float = DEFAULT_XTOL_M_S,
                        params: Optional[Sequence[GearParameters]] = None) -> CriticalBatch:
    """Critical velocities of the packed sets ``coefficients`` (n, model.N_COEFS).

    Same semantics as :func:`stability.critical_velocity` (lowest crossing, bracketed on
    the same grid). ``params`` (the sets themselves) is needed only for fallbacks; without
    it a fallback raises.
    """
    coefs = np.ascontiguousarray(coefficients, dtype=float).reshape(-1, model.N_COEFS)
    grid = search_grid(speed_range_m_s, grid_step_m_s)
    rng = (float(grid[0]), float(grid[-1]))
    out = np.empty((coefs.shape[0], 5))
    for a in range(0, coefs.shape[0], BATCH):       # Ctrl-C is seen between batches
        interrupt.check()
        out[a:a + BATCH] = _critical_batch(coefs[a:a + BATCH], grid, float(xtol_m_s),
                                           _TORSION, _LATERAL)
    onset = out[:, 2].astype(np.int64)
    fallback = np.flatnonzero(onset == Onset.FALLBACK)
    for i in fallback:
        if params is None:
            raise ValueError(f'parameter set {i} needs the reference search: pass params')
        ref = stability.critical_velocity(params[i], rng, grid_step_m_s,
                                          xtol_m_s=max(xtol_m_s, 1e-12))
        if ref.speed_m_s is None:
            onset[i] = Onset.NONE
            out[i, :2] = np.nan
            out[i, 3] = np.nan
        else:
            onset[i] = Onset.UNSTABLE_FROM_START if ref.unstable_from_start else Onset.FOUND
            out[i, 0] = ref.speed_m_s
            out[i, 1], out[i, 3] = _mode_batch(coefs[i:i + 1], np.array([ref.speed_m_s]),
                                               _TORSION, _LATERAL)[0]
    return CriticalBatch(out[:, 0].copy(), out[:, 1].copy(), onset, out[:, 3].copy(),
                         out[:, 4].astype(np.int64), int(fallback.size), rng)


def critical_velocity_fast(params: GearParameters,
                           speed_range_m_s: tuple = stability.DEFAULT_SPEED_RANGE_M_S,
                           grid_step_m_s: float = stability.DEFAULT_GRID_STEP_M_S,
                           xtol_m_s: float = DEFAULT_XTOL_M_S) -> stability.CriticalVelocity:
    """:func:`stability.critical_velocity` for one set, by the fast method of this module."""
    batch = critical_velocities(model.pack(params)[None, :], speed_range_m_s, grid_step_m_s,
                                xtol_m_s, params=[params])
    return batch.result(0)


def spectral_abscissae(coefficients: np.ndarray, speeds_m_s: Sequence[float]) -> np.ndarray:
    """Largest eigenvalue real part of each packed set at each speed, (n_sets, n_speeds), 1/s."""
    coefs = np.ascontiguousarray(coefficients, dtype=float).reshape(-1, model.N_COEFS)
    speeds = np.ascontiguousarray(speeds_m_s, dtype=float)
    out = np.empty((coefs.shape[0], speeds.shape[0]))
    for a in range(0, coefs.shape[0], BATCH):
        interrupt.check()
        out[a:a + BATCH] = _abscissa_batch(coefs[a:a + BATCH], speeds)
    return out


def onset_modes(coefficients: np.ndarray, speeds_m_s: np.ndarray) -> np.ndarray:
    """(frequency Hz, torsional share) of the least stable mode of each set at its speed."""
    coefs = np.ascontiguousarray(coefficients, dtype=float).reshape(-1, model.N_COEFS)
    return _mode_batch(coefs, np.ascontiguousarray(speeds_m_s, dtype=float), _TORSION, _LATERAL)
