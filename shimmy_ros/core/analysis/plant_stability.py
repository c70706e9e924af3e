"""Stability of straight rolling of any plant: onset, sweep and the limit cycles past it.

The counterpart, written once against the plant interface (:mod:`shimmy_ros.core.plants`),
of :mod:`.stability` and :mod:`.limit_cycles` (which are the dsj2023 gear's, on its compiled
kernels). Straight rolling is the plant's equilibrium at each speed (Newton from
:meth:`Plant.equilibrium_guess`; zero for the plants shipped), linearised with
:meth:`Plant.jacobian`:

* :func:`critical_velocity`: the lowest speed of the range where the least stable
  eigenvalue's real part crosses zero from below (bracketed on a grid, Brent's method), the
  same :class:`~.stability.CriticalVelocity` the dsj2023 path returns;
* :func:`crossings`: every speed of the range where straight rolling loses or regains
  stability, each with its frequency, the mode family of its eigenvector
  (:meth:`Plant.mode_weights`) and, at a Hopf point, the first Lyapunov coefficient
  (:mod:`.continuation.normal_form`: supercritical or subcritical);
* :func:`sweep`: the least stable eigenvalue against speed;
* :func:`limit_cycle_analysis`: the branch of cycles from each Hopf point
  (:mod:`.continuation.cycles`), its folds, torus and period-doubling points and a table of
  cycles at round speeds.
"""

import dataclasses
import math
import time
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from shimmy_ros.core.analysis import stability
from shimmy_ros.core.analysis.continuation import cycles, normal_form
from shimmy_ros.core.errors import ConvergenceError
from shimmy_ros.core.plants.base import Plant

#: Bracketing grid step of the crossing search, m/s (a window narrower than this is missed).
GRID_STEP_M_S = stability.DEFAULT_GRID_STEP_M_S
#: Brent's tolerance on a crossing speed, m/s.
XTOL_M_S = 1e-10


class Linearisation:
    """A plant at its values, linearised about straight rolling at any speed."""

    def __init__(self, plant: Plant, values: Mapping[str, Any]):
        self.plant = plant
        self.values = plant.validate(values)
        self.c = plant.pack(self.values)
        self.weights = plant.mode_weights(self.values)

    def equilibrium(self, v: float) -> np.ndarray:
        """Straight rolling x* at speed v (Newton from the plant's guess)."""
        x = self.plant.equilibrium_guess(v, self.c)
        for _ in range(20):
            f = self.plant.rhs(x, v, self.c)
            if not float(np.max(np.abs(f))) > 1e-13:
                return x
            x = x - np.linalg.solve(self.plant.jacobian(x, v, self.c), f)
        raise ConvergenceError(f'no equilibrium of {self.plant.name} at V = {v:g} m/s')

    def matrix(self, v: float) -> np.ndarray:
        """The Jacobian at straight rolling, speed v."""
        return self.plant.jacobian(self.equilibrium(v), v, self.c)

    def least_stable(self, v: float) -> Tuple[complex, np.ndarray]:
        """(eigenvalue with the largest real part, its eigenvector) at speed v."""
        vals, vecs = np.linalg.eig(self.matrix(v).astype(np.complex128))
        i = int(np.argmax(vals.real))
        return complex(vals[i]), vecs[:, i]

    def abscissa(self, v: float) -> float:
        """Largest eigenvalue real part at speed v, 1/s."""
        return float(np.linalg.eigvals(self.matrix(v).astype(np.complex128)).real.max())

    def mode_of(self, vector: np.ndarray) -> str:
        """The mode family whose weighted component of the eigenvector is largest."""
        return max(self.weights,
                   key=lambda k: self.weights[k][1] * abs(vector[self.weights[k][0]]))

    def grid(self, speed_range: Tuple[float, float], step: float) -> np.ndarray:
        """The bracketing grid over the range."""
        lo, hi = (float(v) for v in speed_range)
        if not (0.0 < lo < hi and math.isfinite(hi)):
            raise ValueError(f'speed range must satisfy 0 < lo < hi, got {speed_range!r}')
        return np.linspace(lo, hi, max(int(math.ceil((hi - lo) / step)) + 1, 2))


@dataclasses.dataclass(frozen=True)
class Crossing:
    """A speed where straight rolling loses or regains stability."""

    speed_m_s: float
    frequency_hz: float
    loses: bool                     #: True: unstable above (going up in speed)
    mode: str
    crossing_slope_per_m: float     #: d Re(lambda) / dV there, 1/m
    lyapunov: Optional[float]       #: Re c_1 at a Hopf point (amplitude state units), else None

    @property
    def kind(self) -> str:
        """'supercritical', 'subcritical' (Hopf points) or 'divergence' (a real eigenvalue)."""
        if self.lyapunov is None:
            return 'divergence'
        return 'supercritical' if self.lyapunov < 0.0 else 'subcritical'

    @property
    def branch_coefficient(self) -> Optional[float]:
        """v - v_c = b A^2 of the small cycles (A: amplitude-state amplitude), m/s/unit^2."""
        if self.lyapunov is None or self.crossing_slope_per_m == 0.0:
            return None
        return -self.lyapunov / self.crossing_slope_per_m

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready (SI and km/h)."""
        return {'speed_m_s': self.speed_m_s, 'speed_km_h': self.speed_m_s * stability.MS_TO_KMH,
                'frequency_hz': self.frequency_hz,
                'direction': 'loses' if self.loses else 'regains', 'mode': self.mode,
                'kind': self.kind, 'crossing_slope_per_m': self.crossing_slope_per_m,
                'lyapunov_coefficient': self.lyapunov,
                'branch_coefficient': self.branch_coefficient}


def critical_velocity(plant: Plant, values: Mapping[str, Any],
                      speed_range_m_s=stability.DEFAULT_SPEED_RANGE_M_S,
                      grid_step_m_s: float = GRID_STEP_M_S,
                      xtol_m_s: float = XTOL_M_S) -> stability.CriticalVelocity:
    """The lowest speed where the least stable mode's real part crosses zero (or none)."""
    lin = Linearisation(plant, values)
    grid = lin.grid(speed_range_m_s, grid_step_m_s)
    rng = (float(grid[0]), float(grid[-1]))
    rates = np.array([lin.abscissa(float(v)) for v in grid])
    above = np.flatnonzero(rates > 0.0)
    if above.size == 0:
        return stability.CriticalVelocity(None, None, rng)
    i = int(above[0])
    if i == 0:
        ev, _ = lin.least_stable(rng[0])
        return stability.CriticalVelocity(rng[0], abs(ev.imag) / (2 * math.pi), rng,
                                          unstable_from_start=True)
    from scipy.optimize import brentq
    v_c = float(brentq(lin.abscissa, grid[i - 1], grid[i], xtol=xtol_m_s))
    ev, _ = lin.least_stable(v_c)
    return stability.CriticalVelocity(v_c, abs(ev.imag) / (2 * math.pi), rng)


def crossings(plant: Plant, values: Mapping[str, Any],
              speed_range_m_s=stability.DEFAULT_SPEED_RANGE_M_S,
              grid_step_m_s: float = GRID_STEP_M_S) -> List[Crossing]:
    """Every zero crossing of the spectral abscissa in the range, ascending in speed."""
    from scipy.optimize import brentq
    lin = Linearisation(plant, values)
    grid = lin.grid(speed_range_m_s, grid_step_m_s)
    rates = np.array([lin.abscissa(float(v)) for v in grid])
    out = []
    for k in np.flatnonzero(np.sign(rates[1:]) != np.sign(rates[:-1])).tolist():
        if rates[k] == 0.0:
            continue
        v = float(brentq(lin.abscissa, grid[k], grid[k + 1], xtol=XTOL_M_S))
        ev, vec = lin.least_stable(v)
        dv = 1e-5 * max(1.0, v)
        slope = (lin.abscissa(v + dv) - lin.abscissa(v - dv)) / (2 * dv)
        l1 = None
        omega = abs(ev.imag)
        if omega > 1e-6:
            x, a = lin.equilibrium(v), lin.matrix(v)
            q = vec if ev.imag > 0.0 else vec.conj()
            l1 = normal_form.first_lyapunov(lambda y: plant.rhs(y, v, lin.c), x, a, omega, q,
                                            plant.amplitude_state)
        out.append(Crossing(v, omega / (2 * math.pi), bool(rates[k + 1] > 0.0),
                            lin.mode_of(vec), float(slope), l1))
    return out


def sweep(plant: Plant, values: Mapping[str, Any], speeds_m_s: Sequence[float]
          ) -> List[Dict[str, Any]]:
    """The least stable eigenvalue at each speed: the rows of the dsj2023 sweep and its mode."""
    lin = Linearisation(plant, values)
    rows = []
    for v in np.asarray(speeds_m_s, dtype=float):
        ev, vec = lin.least_stable(float(v))
        e = stability.Eigen(ev.real, abs(ev.imag))
        rows.append({'speed_m_s': float(v), 'speed_km_h': float(v) * stability.MS_TO_KMH,
                     'real_per_s': e.real, 'frequency_hz': e.frequency_hz,
                     'damping_ratio': e.damping_ratio,
                     'verdict': 'growing' if e.real > 0.0 else 'decaying',
                     'mode': lin.mode_of(vec)})
    return rows


def _max_multiplier(cyc: cycles.Cycle) -> float:
    mu = np.array(cyc.multipliers)
    return float(np.max(np.abs(np.delete(mu, int(np.argmin(np.abs(mu - 1.0)))))))


def _cycle_row(plant: Plant, cyc: cycles.Cycle) -> Dict[str, Any]:
    unit = plant.states[plant.amplitude_state].unit
    row = {'speed_m_s': cyc.speed_m_s, 'speed_km_h': cyc.speed_m_s * stability.MS_TO_KMH,
           'amplitude': cyc.amplitude, 'frequency_hz': cyc.frequency_hz,
           'max_multiplier': _max_multiplier(cyc), 'stable': cyc.stable}
    if unit == 'rad':
        row['amplitude_deg'] = math.degrees(cyc.amplitude)
    return row


def table_speeds(lowest: float, max_speed: float) -> np.ndarray:
    """Just past the lowest cycle, then round speeds to the top (the dsj2023 table's)."""
    step = 10.0 if max_speed - lowest > 60.0 else 5.0
    return np.concatenate([[round(1.02 * lowest, 2)], np.arange(
        step * math.ceil(1.1 * lowest / step), max_speed, step), [max_speed]])


def limit_cycle_analysis(plant: Plant, values: Mapping[str, Any], hopf: Sequence[Crossing],
                         max_speed: float, speeds: Optional[Sequence[float]] = None,
                         max_points: int = 300) -> Dict[str, Any]:
    """The branches of cycles from the Hopf points ``hopf`` (JSON-ready).

    A Hopf point where a previous branch ended is skipped (its branch is that one). Each
    branch: its Hopf point, folds, torus and period-doubling points, the lowest stable
    cycle in the speed range, how it ended, and a table of cycles at ``speeds`` (default
    :func:`table_speeds`).
    """
    amp = plant.states[plant.amplitude_state]
    out = {'amplitude_state': amp.name, 'amplitude_unit': amp.unit,
           'speed_limit_m_s': float(max_speed), 'branches': []}
    lo = stability.DEFAULT_SPEED_RANGE_M_S[0]
    points = [p for p in hopf if p.lyapunov is not None]
    covered: List[Crossing] = []
    for point in points:
        if point in covered:
            continue
        t0 = time.perf_counter()
        entry: Dict[str, Any] = {'hopf': point.to_dict()}
        try:
            branch = cycles.continue_branch(plant, values, point.speed_m_s, (lo, max_speed),
                                            max_points=max_points)
        except ConvergenceError as exc:
            entry.update({'error': str(exc), 'table': []})
            out['branches'].append(entry)
            continue
        others = [p for p in points if p is not point]
        if branch.end == 'hopf' and others:      # it ended at the Hopf point nearest its end
            end = float(branch.cycles[-1].speed_m_s)
            covered.append(min(others, key=lambda p: abs(p.speed_m_s - end)))
        inside = [c for c in branch.cycles if lo <= c.speed_m_s <= max_speed]
        stable = [c.speed_m_s for c in inside if c.stable]
        lowest = min(c.speed_m_s for c in inside or branch.cycles)
        wanted = table_speeds(lowest, max_speed) if speeds is None else speeds
        table = cycles.cycles_at(plant, values, branch, [float(v) for v in wanted])
        entry.update({
            'folds': [_cycle_row(plant, c) for c in branch.folds],
            'torus': [_cycle_row(plant, c) for c in branch.torus],
            'period_doubling': [_cycle_row(plant, c) for c in branch.period_doubling],
            'lowest_speed_m_s': lowest,
            'lowest_stable_speed_m_s': min(stable) if stable else None,
            'end': branch.end, 'points': len(branch.cycles),
            'cycles': [_cycle_row(plant, c) for c in branch.cycles],
            'table': [_cycle_row(plant, c) for c in table],
            'compute_time_s': time.perf_counter() - t0})
        out['branches'].append(entry)
    return out
