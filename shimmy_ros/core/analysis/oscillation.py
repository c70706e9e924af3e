"""A measured shimmy oscillation: its cycles, amplitude, frequency, trend and shape.

Pure functions of sampled arrays (time, psi, optionally speed), shared by the run's health
report (the node's diagnostics), the run-file report and the bifurcation sweeps, so that
all three measure a shimmy the same way.

The ``verdict`` of a measurement says only what the signal's shape is, knowing nothing of
the gear: at a constant speed on a flat runway (the bifurcation sweeps) that is the whole
story. What the node and shimmy_report call a run's shimmy also needs the linear growth
rate at the current speed, to tell self-excited growth from a forced response or a
transient: :func:`shimmy_ros.core.analysis.verdict.judge`, which reads these measurements.

A *cycle* runs from one upward crossing of the window's mean to the next (so harmonics of
a large, non-sinusoidal shimmy do not count as cycles); its amplitude is half its
peak-to-peak (the peaks refined by a parabola through three samples), its period the
crossing spacing. The *trend* is the least-squares slope of log(cycle amplitude) against
time, 1/s, with its standard error. The shape (``Oscillation.verdict``):

* ``growing`` / ``decaying``: the trend is above / below +/- :data:`SUSTAINED_RATE_PER_S`
  by more than :data:`SIGNIFICANCE` standard errors;
* ``limit_cycle``: no such trend, an amplitude of at least :data:`AMPLITUDE_FLOOR_RAD`, and
  regular cycles: amplitudes within :data:`REGULARITY` of their mean, or periods within
  :data:`PERIOD_REGULARITY` (a self-sustained shimmy);
* otherwise ``decaying``: a steady but tiny or irregular response -- typically a runway's
  roughness forcing a damped shimmy mode, whose cycle amplitudes scatter like a Rayleigh
  variable (relative spread about 0.5; measured here 0.29-0.63 on ISO 8608 class C and E
  runways below the critical velocity, 0.03-0.15 for the limit cycle on class C). On a very
  rough runway (class E and worse) a sustained shimmy can be as irregular as that.

``diverged`` is not decided here: only the simulator knows that the state left the model.
"""

import dataclasses
import math
from typing import Optional

import numpy as np

#: A trend within +/- this counts as a steady amplitude, 1/s (10 % over a 2 s window).
SUSTAINED_RATE_PER_S = 0.05
#: The smallest steady oscillation called a limit cycle, rad (0.0057 deg; a tenth of the
#: paper's 0.001 rad disturbance).
AMPLITUDE_FLOOR_RAD = 1e-4
#: A trend counts when it clears the band by this many standard errors.
SIGNIFICANCE = 2.0
#: Largest relative spread (standard deviation / mean) of the cycle amplitudes, or of the
#: cycle periods, of a limit cycle; a response to runway roughness is less regular.
REGULARITY = 0.25
PERIOD_REGULARITY = 0.03
#: Fewest complete cycles a measurement needs.
MIN_CYCLES = 3

VERDICTS = ('decaying', 'growing', 'limit_cycle', 'diverged')


@dataclasses.dataclass(frozen=True)
class Oscillation:
    """A measured oscillation of the shimmy angle."""

    amplitude_rad: float        #: mean half peak-to-peak of the cycles measured
    last_amplitude_rad: float   #: half peak-to-peak of the last complete cycle
    frequency_hz: float         #: inverse of the mean cycle period
    growth_rate_per_s: float    #: trend of log(cycle amplitude), 1/s
    growth_rate_error: float    #: its standard error, 1/s
    spread: float               #: standard deviation / mean of the cycle amplitudes
    period_spread: float        #: standard deviation / mean of the cycle periods
    cycles: int                 #: complete cycles measured
    mean_rad: float             #: mean of psi over the cycles (the orbit is not symmetric)
    verdict: str                #: 'decaying', 'growing' or 'limit_cycle'

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return dataclasses.asdict(self)


def _refined_extreme(t: np.ndarray, y: np.ndarray, i: int):
    """(time, value) of the extreme at sample i, refined by a parabola through i-1, i, i+1."""
    if i <= 0 or i >= y.size - 1:
        return float(t[i]), float(y[i])
    ym, y0, yp = y[i - 1], y[i], y[i + 1]
    denom = ym - 2.0 * y0 + yp
    if denom == 0.0:
        return float(t[i]), float(y0)
    shift = 0.5 * (ym - yp) / denom
    return (float(t[i] + shift * (t[i + 1] - t[i])),
            float(y0 - 0.25 * (ym - yp) * shift))


def cycles(time_s: np.ndarray, psi_rad: np.ndarray):
    """The complete cycles of psi: (start times s, periods s, amplitudes rad, mean rad).

    Cycles are bounded by upward crossings of the mean of psi (linearly interpolated).
    """
    t = np.asarray(time_s, dtype=float)
    y = np.asarray(psi_rad, dtype=float)
    empty = np.zeros(0)
    if t.size < 8 or not np.all(np.isfinite(y)):
        return empty, empty, empty, 0.0
    mean = float(np.mean(y))
    d = y - mean
    up = np.flatnonzero((d[:-1] < 0.0) & (d[1:] >= 0.0))
    if up.size < 2:
        return empty, empty, empty, mean
    frac = -d[up] / (d[up + 1] - d[up])
    t_up = t[up] + frac * (t[up + 1] - t[up])
    amps = np.empty(up.size - 1)
    for k in range(up.size - 1):
        lo, hi = up[k], up[k + 1] + 1
        seg = y[lo:hi + 1] if hi + 1 <= y.size else y[lo:hi]
        i_max = lo + int(np.argmax(seg))
        i_min = lo + int(np.argmin(seg))
        amps[k] = 0.5 * (_refined_extreme(t, y, i_max)[1] - _refined_extreme(t, y, i_min)[1])
    return t_up[:-1], np.diff(t_up), amps, mean


def measure(time_s: np.ndarray, psi_rad: np.ndarray) -> Optional[Oscillation]:
    """Measure the oscillation of psi over the whole window; None with too few cycles."""
    starts, periods, amps, mean = cycles(time_s, psi_rad)
    if amps.size < MIN_CYCLES or np.any(amps <= 0.0):
        return None
    mid = starts + 0.5 * periods
    log_amp = np.log(amps)
    growth, intercept = np.polyfit(mid, log_amp, 1)
    sxx = float(np.sum((mid - mid.mean()) ** 2))
    resid = log_amp - (growth * mid + intercept)
    error = (math.sqrt(float(np.sum(resid ** 2)) / (amps.size - 2) / sxx)
             if amps.size > 2 and sxx > 0.0 else math.inf)
    spread = float(np.std(amps) / np.mean(amps))
    period_spread = float(np.std(periods) / np.mean(periods))
    amplitude = float(np.mean(amps))
    margin = SIGNIFICANCE * error
    if growth - margin > SUSTAINED_RATE_PER_S:
        verdict = 'growing'
    elif growth + margin < -SUSTAINED_RATE_PER_S:
        verdict = 'decaying'
    elif amplitude >= AMPLITUDE_FLOOR_RAD and (spread <= REGULARITY
                                               or period_spread <= PERIOD_REGULARITY):
        verdict = 'limit_cycle'
    else:
        verdict = 'decaying'
    return Oscillation(amplitude, float(amps[-1]), float(1.0 / np.mean(periods)),
                       float(growth), float(error), spread, period_spread, int(amps.size),
                       mean, verdict)


def settled_limit_cycle(time_s: np.ndarray, psi_rad: np.ndarray,
                        speed_m_s: Optional[np.ndarray] = None, window_s: float = 2.0,
                        speed_tolerance: float = 0.01) -> Optional[Oscillation]:
    """The settled limit cycle at the end of a run, or None when the run does not end in one.

    Measured over the last ``window_s`` of the run, which must be at constant speed (within
    ``speed_tolerance``, relative) when ``speed_m_s`` is given.
    """
    t = np.asarray(time_s, dtype=float)
    if t.size < 8 or not math.isfinite(window_s) or window_s <= 0.0:
        return None
    keep = t >= t[-1] - window_s
    if speed_m_s is not None:
        v = np.asarray(speed_m_s, dtype=float)[keep]
        ref = float(v[-1])
        if np.any(np.abs(v - ref) > speed_tolerance * max(abs(ref), 1e-9)):
            return None
    osc = measure(t[keep], np.asarray(psi_rad, dtype=float)[keep])
    return osc if osc is not None and osc.verdict == 'limit_cycle' else None
