"""The shimmy verdict of a run: self-excited growth told apart from forced response.

One module decides what the node's diagnostics and ``shimmy_report`` call a run's shimmy
(docs/verdicts.md says it for users). It puts two things side by side:

* the *linear growth rate* sigma(v) of straight rolling at the current speed: the real part
  of the least stable eigenvalue of the linearised gear (:mod:`stability`), or of the gear
  with its damper when a controller closes the loop (:mod:`closed_loop`, the controller's
  gain and the loop's delay from the run settings);
* the *measured* oscillation of psi (:func:`oscillation.measure`) over a window that
  follows speed changes: at most :data:`WINDOW_S`, and only as far back as the speed stayed
  within :data:`WINDOW_SPEED_SPAN_M_S` of the current one.

Self-excited growth needs sigma >= 0: below the (closed-loop) critical velocity a growing
envelope is a forced response to the runway or a transient after a speed change, and the
verdict says so instead of calling it shimmy. The verdicts (:func:`judge`):

* ``diverged``: the state left the model (decided by the simulator);
* ``unstable_at_rest``: sigma >= 0 and the gear exactly straight: any disturbance grows;
* ``limit_cycle``: a sustained, regular oscillation whose measured trend is flat where the
  linear rate says otherwise: above the critical velocity, larger than
  :data:`LINEAR_RANGE_RAD` and significantly below sigma (the nonlinearity bounds the
  growth); below it, above :data:`AMPLITUDE_FLOOR_RAD` and significantly above sigma on a
  runway that forces nothing (a subcritical cycle);
* ``growing``: sigma >= 0 otherwise (self-excited growth at sigma, whether or not the
  runway's response still hides it);
* ``forced_response``: sigma < 0 on a runway with roughness, the measured response not
  decaying: the runway drives a stable gear;
* ``decaying``: sigma < 0 otherwise.

``growing``, ``limit_cycle`` and ``unstable_at_rest`` are warnings (:data:`WARNINGS`).

The *onset* of a run (:func:`onset`) is the speed at which self-excited growth starts: the
log envelope of psi over the stretch where the free response dominates (from the last time
it was :data:`ONSET_RISE` below its end, to where |psi| first reaches
:data:`ONSET_LIMIT_RAD`, beyond which the tire saturates) is fitted with
c + integral of (sigma(v(t)) + delta) dt: delta is the measured departure from the
analysis, and the onset is where sigma + delta crosses zero on the run's speed history.
"""

import dataclasses
import math
from typing import Any, Dict, List, Optional

import numpy as np

from shimmy_ros.core.analysis import closed_loop, oscillation, stability
from shimmy_ros.core.physics.parameters import GearParameters

#: Below this shimmy amplitude a gear is at rest (exactly straight after a reset), rad.
AT_REST_RAD = 1e-12
#: The longest window of psi the measured oscillation looks at, s.
WINDOW_S = 2.0
#: The window reaches back only while the speed stayed within this of the current one, m/s.
WINDOW_SPEED_SPAN_M_S = 1.0
#: The smallest steady oscillation called a limit cycle, rad (as :mod:`oscillation`).
AMPLITUDE_FLOOR_RAD = oscillation.AMPLITUDE_FLOOR_RAD
#: Above the critical velocity only a shimmy larger than this is bounded by the tire's
#: nonlinearity, rad (about 1 deg; below it a shimmy grows at the linear rate: measured on
#: the shipped gear up to 0.1 rad, whose limit cycles are 9-16 deg at 18-30 m/s): a
#: smaller steady response is the runway's, with the self-excited growth still under it.
LINEAR_RANGE_RAD = 0.02
#: A measured trend differs from the linear rate when it clears it by this many standard
#: errors plus :data:`oscillation.SUSTAINED_RATE_PER_S`.
SIGNIFICANCE = oscillation.SIGNIFICANCE
#: The onset fit stops where |psi| first exceeds this, rad (about 6 deg: the growth slows
#: beyond, as the tire's side force saturates).
ONSET_LIMIT_RAD = 0.1
#: The onset fit starts where the envelope was last this factor below its end.
ONSET_RISE = 10.0

VERDICTS = ('pending', 'decaying', 'forced_response', 'growing', 'limit_cycle',
            'unstable_at_rest', 'diverged')
#: The verdicts that raise the diagnostics to WARN.
WARNINGS = ('growing', 'limit_cycle', 'unstable_at_rest')


def loop_from_settings(settings: Dict[str, Any]) -> Optional[closed_loop.DamperLoop]:
    """The damper loop of a run's settings, or None when no controller closes the loop.

    The loop is closed when the actuator is enabled and
    ``actuator.controller_gain_nm_s_per_rad`` (shimmy_damper's ``gain_nm_s_per_rad``) is
    positive; its delay is :func:`closed_loop.settings_delay_s` of the settings.
    """
    gain = settings.get('actuator.controller_gain_nm_s_per_rad', 0.0)
    if not settings.get('actuator.enabled') or not gain:
        return None
    answers = settings.get('actuator.command_answers', 'imu')
    return closed_loop.DamperLoop(float(gain), closed_loop.settings_delay_s(settings, answers))


#: The Pade order of the loop delay in the verdict's closed-loop analysis: its critical
#: velocity is within 1e-7 of the delay equation's (:mod:`delay`) for the loop delays of a
#: rig (up to 50 ms; test_delay), at the cost of an eigenvalue problem of 19 states (the
#: exact spectrum costs 100x more, too much for the node's diagnostics at run time).
VERDICT_PADE_ORDER = 10


class LinearAnalysis:
    """Growth rate and critical velocity of straight rolling, open or closed loop."""

    def __init__(self, params: GearParameters,
                 loop: Optional[closed_loop.DamperLoop] = None):
        self.params = params
        if loop is not None and loop.pade_order < VERDICT_PADE_ORDER:
            loop = dataclasses.replace(loop, pade_order=VERDICT_PADE_ORDER)
        self.loop = loop
        #: the gear's own analysis (this one when the loop is open)
        self.open = self if loop is None else LinearAnalysis(params)
        self._critical: Optional[stability.CriticalVelocity] = None
        self._rate = (None, 0.0)

    @property
    def closed(self) -> bool:
        """True when a controller closes the loop."""
        return self.loop is not None

    def critical_velocity(self) -> stability.CriticalVelocity:
        """The critical velocity the verdict uses (closed loop when the loop is closed)."""
        if self._critical is None:
            self._critical = (stability.critical_velocity(self.params) if self.loop is None
                              else closed_loop.critical_velocity(self.params, self.loop))
        return self._critical

    def open_loop_critical_velocity(self) -> stability.CriticalVelocity:
        """The gear's own critical velocity, without the controller."""
        return self.open.critical_velocity()

    def growth_rate_per_s(self, speed_m_s: float) -> float:
        """Real part of the least stable (closed-loop) eigenvalue at a speed, 1/s."""
        speed = max(float(speed_m_s), stability.DEFAULT_SPEED_RANGE_M_S[0])
        if self._rate[0] != speed:
            if self.loop is None:
                rate = stability.least_stable(self.params, speed).real
            else:
                rate = float(closed_loop.eigenvalues(self.params, speed, self.loop)[0].real)
            self._rate = (speed, rate)
        return self._rate[1]

    def growth_rates_per_s(self, speeds_m_s: np.ndarray) -> np.ndarray:
        """:meth:`growth_rate_per_s` at many speeds (interpolated on a 0.05 m/s grid)."""
        v = np.maximum(np.asarray(speeds_m_s, dtype=float), stability.DEFAULT_SPEED_RANGE_M_S[0])
        lo, hi = float(v.min()), float(v.max())
        grid = np.linspace(lo, hi, max(2, int(math.ceil((hi - lo) / 0.05)) + 1))
        if self.loop is None:
            rates = stability.spectral_abscissa(self.params, grid)
        else:
            rates = closed_loop.spectral_abscissa(self.params, grid, self.loop)
        return np.interp(v, grid, rates)

    def describe_loop(self) -> str:
        """'open' or the damper loop in one line."""
        return 'open' if self.loop is None else 'closed: ' + self.loop.describe()


def window(time_s: np.ndarray, speed_m_s: np.ndarray) -> int:
    """Index of the first sample of the verdict window that ends at the last sample.

    The window spans at most :data:`WINDOW_S` and goes back only while the speed stayed
    within :data:`WINDOW_SPEED_SPAN_M_S` of the last one (it follows speed changes).
    """
    t = np.asarray(time_s, dtype=float)
    v = np.asarray(speed_m_s, dtype=float)
    if t.size == 0:
        return 0
    away = np.flatnonzero((np.abs(v - v[-1]) > WINDOW_SPEED_SPAN_M_S)
                          | (t < t[-1] - WINDOW_S))
    return int(away[-1]) + 1 if away.size else 0


def measure(time_s: np.ndarray, psi_rad: np.ndarray, speed_m_s: np.ndarray
            ) -> Optional[oscillation.Oscillation]:
    """The oscillation of psi over the verdict window ending at the last sample."""
    start = window(time_s, speed_m_s)
    return oscillation.measure(np.asarray(time_s)[start:], np.asarray(psi_rad)[start:])


def _regular(measured: oscillation.Oscillation) -> bool:
    return measured.spread <= oscillation.REGULARITY


def judge(linear_rate_per_s: float, amplitude_rad: float,
          measured: Optional[oscillation.Oscillation], forced: bool) -> str:
    """The verdict (see the module docstring); ``diverged`` is decided by the caller.

    ``linear_rate_per_s``: sigma at the current speed; ``amplitude_rad``: the peak |psi|
    of the last second; ``measured``: the oscillation of the verdict window, or None;
    ``forced``: the runway has roughness (it forces a response).
    """
    sigma = float(linear_rate_per_s)
    band = oscillation.SUSTAINED_RATE_PER_S
    steady = measured is not None and measured.amplitude_rad >= AMPLITUDE_FLOOR_RAD and \
        abs(measured.growth_rate_per_s) - SIGNIFICANCE * measured.growth_rate_error <= band
    if sigma >= 0.0:
        if amplitude_rad < AT_REST_RAD:
            return 'unstable_at_rest'
        if steady and _regular(measured) and measured.amplitude_rad >= LINEAR_RANGE_RAD and \
                measured.growth_rate_per_s + SIGNIFICANCE * measured.growth_rate_error + band \
                < sigma:
            return 'limit_cycle'
        return 'growing'
    if steady and not forced and measured.growth_rate_per_s - SIGNIFICANCE * \
            measured.growth_rate_error - band > sigma and \
            (_regular(measured) or measured.period_spread <= oscillation.PERIOD_REGULARITY):
        return 'limit_cycle'
    if forced and measured is not None and measured.growth_rate_per_s + SIGNIFICANCE * \
            measured.growth_rate_error >= -band:
        return 'forced_response'
    return 'decaying'


def forcing(elevation_m: np.ndarray) -> bool:
    """True for a runway profile with any elevation (it forces a response)."""
    return bool(np.any(np.asarray(elevation_m) != 0.0))


@dataclasses.dataclass(frozen=True)
class Window:
    """The verdict of one report window of a recorded run."""

    time_s: float
    speed_m_s: float
    verdict: str
    growth_rate_per_s: float


@dataclasses.dataclass(frozen=True)
class Measurement:
    """What the verdict of one report window needs of its samples (see :func:`measured`)."""

    time_s: float                 #: the window's last sample
    speed_m_s: float              #: the speed there
    amplitude_rad: float          #: peak |psi| over the window's last second
    oscillation: Optional[oscillation.Oscillation]    #: :func:`measure` of the window


def measured(tw: np.ndarray, pw: np.ndarray, vw: np.ndarray) -> Measurement:
    """The :class:`Measurement` of a report window's samples (time, psi, speed)."""
    last = tw >= tw[-1] - 1.0
    return Measurement(float(tw[-1]), float(vw[-1]), float(np.max(np.abs(pw[last]))),
                       measure(tw, pw, vw))


def judge_windows(measurements: List[Measurement], linear: LinearAnalysis, forced: bool,
                  command_time_s: Optional[np.ndarray] = None,
                  command_timeout_s: float = math.inf) -> List[Window]:
    """The verdicts of measured report windows (see :func:`run_verdicts`)."""
    out = []
    for m in measurements:
        in_effect = linear
        if linear.closed and command_time_s is not None:
            k = int(np.searchsorted(command_time_s, m.time_s, 'right'))
            if k == 0 or m.time_s - float(command_time_s[k - 1]) > command_timeout_s:
                in_effect = linear.open
        sigma = in_effect.growth_rate_per_s(m.speed_m_s)
        out.append(Window(m.time_s, m.speed_m_s,
                          judge(sigma, m.amplitude_rad, m.oscillation, forced), sigma))
    return out


def run_verdicts(time_s: np.ndarray, psi_rad: np.ndarray, speed_m_s: np.ndarray,
                 linear: LinearAnalysis, forced: bool, every_s: float = 1.0,
                 command_time_s: Optional[np.ndarray] = None,
                 command_timeout_s: float = math.inf) -> List[Window]:
    """The verdict at the end of each ``every_s`` of a recorded run (as the node's 1 Hz).

    With ``command_time_s`` (the controller's commands of a closed loop), a window whose
    end is more than ``command_timeout_s`` after the last command before it is judged
    with the open loop's analysis, as the node does when no command is in effect.
    """
    t = np.asarray(time_s, dtype=float)
    psi = np.asarray(psi_rad, dtype=float)
    v = np.asarray(speed_m_s, dtype=float)
    if t.size < 2:
        return []
    ends = np.searchsorted(t, np.arange(t[0] + every_s, t[-1] + 1e-9, every_s), 'right')
    measurements = []
    for end in ends.tolist():
        lo = int(np.searchsorted(t, t[end - 1] - WINDOW_S, 'left'))
        measurements.append(measured(t[lo:end], psi[lo:end], v[lo:end]))
    return judge_windows(measurements, linear, forced, command_time_s, command_timeout_s)


@dataclasses.dataclass(frozen=True)
class Onset:
    """The speed at which a run's self-excited growth starts (see the module docstring)."""

    speed_m_s: float
    rate_offset_per_s: float      #: delta: measured growth minus sigma, 1/s
    fit_from_m_s: float           #: speed at the start of the fitted stretch
    fit_to_m_s: float             #: speed at its end

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return dataclasses.asdict(self)


def onset(time_s: np.ndarray, psi_rad: np.ndarray, speed_m_s: np.ndarray,
          linear: LinearAnalysis) -> Optional[Onset]:
    """The onset of self-excited growth in a run, or None (no growth, or no crossing).

    None unless the envelope rose by :data:`ONSET_RISE` and the run's speed history passes
    through a zero of sigma + delta before the fitted stretch ends.
    """
    from scipy.signal import find_peaks    # (imported when needed: it takes a while)
    t = np.asarray(time_s, dtype=float)
    psi = np.asarray(psi_rad, dtype=float)
    v = np.asarray(speed_m_s, dtype=float)
    if t.size < 16 or not np.all(np.isfinite(psi)):
        return None
    y = np.abs(psi)
    idx, _ = find_peaks(y)
    return onset_from_envelope(t[idx], y[idx], t, v, linear)


def onset_from_envelope(peak_time_s: np.ndarray, peak_rad: np.ndarray, time_s: np.ndarray,
                        speed_m_s: np.ndarray, linear: LinearAnalysis) -> Optional[Onset]:
    """:func:`onset` from the peaks of |psi| (times, values) and the run's speed history.

    The speed history may be coarser than the states (a streamed report keeps it every
    10 ms): it carries the integral of sigma and the crossing.
    """
    t = np.asarray(time_s, dtype=float)
    v = np.asarray(speed_m_s, dtype=float)
    keep = np.asarray(peak_rad) > 0.0
    te, y_peaks = np.asarray(peak_time_s)[keep], np.asarray(peak_rad)[keep]
    if y_peaks.size < 8 or t.size < 2:
        return None
    log_env = np.log(y_peaks)
    large = np.flatnonzero(y_peaks > ONSET_LIMIT_RAD)
    end = int(large[0]) if large.size else y_peaks.size
    if end < 4:
        return None
    below = np.flatnonzero(log_env[:end] < log_env[end - 1] - math.log(ONSET_RISE))
    if below.size == 0:
        return None
    first = int(below[-1]) + 1
    if end - first < 4:
        return None
    sigma = linear.growth_rates_per_s(v)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (sigma[1:] + sigma[:-1]) * np.diff(t))])
    fit = slice(first, end)
    design = np.column_stack([np.ones(end - first), te[fit]])
    coefficients = np.linalg.lstsq(design, log_env[fit] - np.interp(te[fit], t, integral),
                                   rcond=None)[0]
    delta = float(coefficients[1])
    upto = t <= te[end - 1]
    f = sigma[upto] + delta
    up = np.flatnonzero((f[:-1] < 0.0) & (f[1:] >= 0.0))
    if up.size == 0:
        return None
    k = int(up[-1])
    speed = float(v[k] + (v[k + 1] - v[k]) * (-f[k]) / (f[k + 1] - f[k]))
    return Onset(speed, delta, float(np.interp(te[first], t, v)),
                 float(np.interp(te[end - 1], t, v)))
