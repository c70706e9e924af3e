"""Stability of straight rolling: eigenvalues against speed and the critical (Hopf) velocity.

The model is linearised about straight rolling on a flat runway (x = 0) with the analytic
Jacobian of :func:`shimmy_ros.core.physics.model.jacobian`. The least stable mode is the eigenvalue
with the largest real part; the critical velocity is the lowest speed in the range at which
that real part crosses zero from below, bracketed on a grid and refined with Brent's method.
At v = 0 the slip equation (18) has a neutral mode, so sweeps start above zero.

:func:`time_domain_estimate` measures growth rate and frequency of a simulated response
independently of the eigenvalues, from the peaks of the signal.
"""

import dataclasses
import math
from typing import List, Optional, Sequence

import numpy as np

from shimmy_ros.core.physics import model
from shimmy_ros.core.physics.compiled import njit
from shimmy_ros.core.physics.parameters import GearParameters

#: Default speed range searched for the critical velocity, m/s.
DEFAULT_SPEED_RANGE_M_S = (0.5, 150.0)
#: Default bracketing grid step, m/s: an instability window narrower than this can be missed.
DEFAULT_GRID_STEP_M_S = 1.0
MS_TO_KMH = 3.6


@njit
def _eigenvalues(v, c):
    return np.linalg.eigvals(model.jacobian(v, c).astype(np.complex128))


@njit
def _abscissa_curve(speeds, c):
    out = np.empty(speeds.shape[0])
    for i in range(speeds.shape[0]):
        out[i] = _eigenvalues(speeds[i], c).real.max()
    return out


def eigenvalues(params: GearParameters, speed_m_s: float) -> np.ndarray:
    """All 9 eigenvalues of the linearised model at a speed, 1/s, least stable first."""
    ev = _eigenvalues(float(speed_m_s), model.pack(params))
    return ev[np.argsort(-ev.real, kind='stable')]


def least_stable(params: GearParameters, speed_m_s: float) -> complex:
    """The eigenvalue with the largest real part (positive imaginary part when complex)."""
    ev = eigenvalues(params, speed_m_s)[0]
    return complex(ev.real, abs(ev.imag))


def spectral_abscissa(params: GearParameters, speeds_m_s: Sequence[float]) -> np.ndarray:
    """Largest eigenvalue real part at each speed, 1/s."""
    return _abscissa_curve(np.asarray(speeds_m_s, dtype=float), model.pack(params))


def mode_shape(params: GearParameters, speed_m_s: float) -> np.ndarray:
    """Eigenvector of the least stable mode, scaled so that the largest coordinate is 1."""
    vals, vecs = np.linalg.eig(model.jacobian(float(speed_m_s), model.pack(params)))
    vec = vecs[:, int(np.argmax(vals.real))]
    coords = [idx for _, idx, _ in model.COORDINATES]
    return vec / vec[coords][np.argmax(np.abs(vec[coords]))]


@dataclasses.dataclass(frozen=True)
class Eigen:
    """One eigenvalue described as a mode."""

    real: float

    imag: float

    @property
    def growth_rate_per_s(self) -> float:
        """Real part: positive grows, negative decays, 1/s."""
        return self.real

    @property
    def frequency_hz(self) -> float:
        """Damped frequency, Hz."""
        return abs(self.imag) / (2.0 * math.pi)

    @property
    def damping_ratio(self) -> float:
        """-Re / |lambda| (negative for a growing mode)."""
        mag = math.hypot(self.real, self.imag)
        return -self.real / mag if mag > 0 else 0.0


@dataclasses.dataclass(frozen=True)
class Sweep:
    """Least stable eigenvalue at each speed."""

    speed_m_s: np.ndarray
    eigen: List[Eigen]

    def rows(self):
        """(speed m/s, speed km/h, real 1/s, frequency Hz, damping ratio) per speed."""
        return [(float(v), float(v) * MS_TO_KMH, e.real, e.frequency_hz, e.damping_ratio)
                for v, e in zip(self.speed_m_s, self.eigen)]


def sweep(params: GearParameters, speeds_m_s: Sequence[float]) -> Sweep:
    """Least stable eigenvalue against speed."""
    speeds = np.asarray(speeds_m_s, dtype=float)
    c = model.pack(params)
    eig = []
    for v in speeds:
        ev = _eigenvalues(float(v), c)
        e = ev[int(np.argmax(ev.real))]
        eig.append(Eigen(float(e.real), abs(float(e.imag))))
    return Sweep(speeds, eig)


@dataclasses.dataclass(frozen=True)
class CriticalVelocity:
    """The result of a critical-velocity search.

    ``speed_m_s`` is None when straight rolling is stable over the whole range; when it is
    already unstable at the lowest speed, ``unstable_from_start`` is True and
    ``speed_m_s`` is the range start.
    """

    speed_m_s: Optional[float]
    frequency_hz: Optional[float]
    speed_range_m_s: tuple
    unstable_from_start: bool = False

    @property
    def found(self) -> bool:
        """True when an onset was found inside the range."""
        return self.speed_m_s is not None and not self.unstable_from_start

    @property
    def speed_km_h(self) -> Optional[float]:
        """Critical velocity in km/h (None when there is none)."""
        return None if self.speed_m_s is None else self.speed_m_s * MS_TO_KMH

    @property
    def kind(self) -> str:
        """'hopf' (oscillatory onset), 'divergence' (real eigenvalue) or 'none'."""
        if self.speed_m_s is None:
            return 'none'
        return 'hopf' if (self.frequency_hz or 0.0) > 0.0 else 'divergence'

    def describe(self) -> str:
        """One line for humans."""
        lo, hi = self.speed_range_m_s
        if self.speed_m_s is None:
            return f'none in the range {lo:g}-{hi:g} m/s ({lo * 3.6:g}-{hi * 3.6:g} km/h)'
        if self.unstable_from_start:
            return f'unstable already at {lo:g} m/s (the range start)'
        return (f'{self.speed_m_s:.3f} m/s = {self.speed_km_h:.2f} km/h, '
                f'onset frequency {self.frequency_hz:.2f} Hz ({self.kind})')

    def to_dict(self) -> dict:
        """Machine-readable form (SI and km/h)."""
        return {'speed_m_s': self.speed_m_s, 'speed_km_h': self.speed_km_h,
                'frequency_hz': self.frequency_hz, 'kind': self.kind,
                'unstable_from_start': self.unstable_from_start,
                'speed_range_m_s': list(self.speed_range_m_s)}


def critical_velocity(params: GearParameters,
                      speed_range_m_s: tuple = DEFAULT_SPEED_RANGE_M_S,
                      grid_step_m_s: float = DEFAULT_GRID_STEP_M_S,
                      xtol_m_s: float = 1e-6) -> CriticalVelocity:
    """Find the lowest speed at which the least stable mode's real part crosses zero."""
    lo, hi = (float(v) for v in speed_range_m_s)
    if not (0.0 < lo < hi and math.isfinite(hi)):
        raise ValueError(f'speed range must satisfy 0 < lo < hi, got {speed_range_m_s!r}')
    c = model.pack(params)
    n = max(int(math.ceil((hi - lo) / grid_step_m_s)) + 1, 2)
    grid = np.linspace(lo, hi, n)
    curve = _abscissa_curve(grid, c)
    above = np.flatnonzero(curve > 0.0)
    rng = (lo, hi)
    if above.size == 0:
        return CriticalVelocity(None, None, rng)
    i = int(above[0])
    if i == 0:
        ev = _eigenvalues(lo, c)
        return CriticalVelocity(lo, abs(ev[int(np.argmax(ev.real))].imag) / (2 * math.pi),
                                rng, unstable_from_start=True)

    def abscissa(v):
        return _eigenvalues(v, c).real.max()

    from scipy.optimize import brentq      # (imported when needed: it takes a while)
    v_c = brentq(abscissa, grid[i - 1], grid[i], xtol=xtol_m_s)
    ev = _eigenvalues(v_c, c)
    return CriticalVelocity(float(v_c), abs(float(ev[int(np.argmax(ev.real))].imag))
                            / (2.0 * math.pi), rng)


@dataclasses.dataclass(frozen=True)
class TimeDomainEstimate:
    """Growth rate and frequency measured on a response signal."""

    growth_rate_per_s: float
    frequency_hz: float
    peaks: int


def time_domain_estimate(time_s: np.ndarray, signal: np.ndarray,
                         skip_s: float = 0.0) -> Optional[TimeDomainEstimate]:
    """Estimate growth rate and frequency of the dominant oscillation from its peaks.

    Peaks of |signal| after ``skip_s`` are located with parabolic interpolation; the growth
    rate is the slope of log(peak) against time (least squares), and the frequency is half
    the inverse of the mean spacing of the |signal| peaks. Returns None with fewer than
    four peaks (an empty signal has none).
    """
    t = np.asarray(time_s, dtype=float)
    y = np.abs(np.asarray(signal, dtype=float))
    if t.size == 0:
        return None
    keep = t >= t[0] + skip_s
    t, y = t[keep], y[keep]
    from scipy.signal import find_peaks    # (imported when needed: it takes a while)
    idx, _ = find_peaks(y)
    idx = idx[(idx > 0) & (idx < y.size - 1)]
    if idx.size < 4:
        return None
    ym, y0, yp = y[idx - 1], y[idx], y[idx + 1]
    denom = ym - 2.0 * y0 + yp
    shift = np.where(denom != 0.0, 0.5 * (ym - yp) / np.where(denom != 0.0, denom, 1.0), 0.0)
    dt = t[1] - t[0]
    t_peak = t[idx] + shift * dt
    y_peak = y0 - 0.25 * (ym - yp) * shift
    growth = np.polyfit(t_peak, np.log(y_peak), 1)[0]
    spacing = (t_peak[-1] - t_peak[0]) / (t_peak.size - 1)
    return TimeDomainEstimate(float(growth), float(1.0 / (2.0 * spacing)), int(idx.size))
