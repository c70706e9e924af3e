"""The per-run report's reductions, fed chunk by chunk: memory flat in the run's length.

:func:`run_report.summarize` needs, of a whole run, only a few running figures: extremes,
the peaks of |psi| (for the envelope's minimum and the growth estimate of the final stretch
at constant speed), the mean speed over that stretch, the last 2 s (the settled limit cycle),
and the actuator's moments' peaks and rms; for the verdict's onset, every peak of |psi| and
the speed every 10 ms (and a closed loop's command times); for the verdict of each second,
the report windows (``on_window``). :class:`RunReduction` keeps those and nothing else per
sample: fed the time series of a run in order, in chunks of any size, it gives the same
numbers as the whole arrays (the same peaks, found across chunk boundaries, with the same
parabolic refinement; sums may differ in the last bits). The final stretch is the stretch
after the last sample off the *final* speed, so the final speed is given up front: a file is
read twice (:func:`run_report.summarize_file`), the first time for its last speed.
"""

import collections
import math
from typing import List, Optional, Tuple

import numpy as np

#: A nonzero plateau of |psi| longer than this (exactly equal samples) is not carried across
#: chunks as a possible peak: only its last sample is (a held state, never a shimmy peak).
LONGEST_PLATEAU = 100_000


def _peaks(y: np.ndarray) -> np.ndarray:
    """Indices of the interior peaks of y, as scipy.signal.find_peaks gives them."""
    from scipy.signal import find_peaks    # (imported when needed: it takes a while)
    idx, _ = find_peaks(y)
    return idx[(idx > 0) & (idx < y.size - 1)]


class PeakStream:
    """The peaks of a sampled signal fed in chunks, found as on the whole signal.

    A peak needs the sample after it, so the end of each chunk (from the sample before its
    last run of equal values) is carried into the next one; a peak is reported once.
    """

    def __init__(self):
        self._t = np.zeros(0)
        self._y = np.zeros(0)
        self._v = np.zeros(0)

    def feed(self, t: np.ndarray, y: np.ndarray, v: np.ndarray):
        """The new peaks: (times, values, values before, values after, v at the peaks)."""
        tt = np.concatenate((self._t, t))
        yy = np.concatenate((self._y, y))
        vv = np.concatenate((self._v, v))
        idx = _peaks(yy) if yy.size >= 3 else np.zeros(0, dtype=np.intp)
        out = (tt[idx], yy[idx], yy[idx - 1], yy[idx + 1], vv[idx])
        if yy.size:
            differ = np.flatnonzero(yy != yy[-1])
            plateau = yy.size - 1 - (int(differ[-1]) if differ.size else -1)
            if yy[-1] == 0.0 or plateau > LONGEST_PLATEAU or not differ.size:
                keep = yy.size - 1        # |y| = 0 is never a peak; a held value neither
            else:
                keep = int(differ[-1])    # the sample before the last plateau, and it
            self._t, self._y, self._v = tt[keep:], yy[keep:], vv[keep:]
        return out


class _Stretch:
    """The final stretch at constant speed, growth estimate (stability.time_domain_estimate).

    Restarted after every sample off the final speed ``ref`` (a fraction ``tolerance`` of
    it); it stops before the first |psi| above the linear limit. Keeps the refined peaks of
    |psi| after the first ``skip_s``. Without ``ref`` (the final speed not known yet) it
    guesses that each chunk's last speed is the final one; :meth:`holds_for` tells at the
    end whether the stretch so found is the final stretch of the final speed.
    """

    def __init__(self, ref: Optional[float], tolerance: float, limit: float, skip_s: float):
        self.ref, self.fraction, self.limit, self.skip_s = ref, tolerance, limit, skip_s
        self.tol = None if ref is None else self._band(ref)
        self.v_before: Optional[float] = None     # the sample before the stretch, if any
        self.restart()

    def _band(self, speed: float) -> float:
        return self.fraction * max(abs(speed), 1e-9)

    def restart(self) -> None:
        self.v_lo, self.v_hi, self.all = math.inf, -math.inf, 0
        self.t_start: Optional[float] = None
        self.t_last: Optional[float] = None
        self.v_sum, self.count = 0.0, 0
        self.stopped = False
        self.kept_t0: Optional[float] = None
        self.dt: Optional[float] = None
        self.peaks = PeakStream()
        self.t_peak, self.y_peak = [], []
        self.n_peaks = 0

    def feed(self, t: np.ndarray, psi: np.ndarray, v: np.ndarray) -> None:
        if not t.size:
            return
        # the band of the final speed, or of this chunk's last speed as a guess of it
        centre = self.ref if self.ref is not None else float(v[-1])
        tol = self.tol if self.ref is not None else self._band(centre)
        off = np.flatnonzero(np.abs(v - centre) > tol)
        if off.size:
            last = int(off[-1])
            self.restart()
            self.v_before = float(v[last])
            t, psi, v = t[last + 1:], psi[last + 1:], v[last + 1:]
        if not t.size:
            return
        self.v_lo = float(np.min((self.v_lo, v.min())))
        self.v_hi = float(np.max((self.v_hi, v.max())))
        self.all += t.size
        if self.stopped:
            return
        y = np.abs(psi)
        large = np.flatnonzero(y > self.limit)
        if large.size:
            self.stopped = True
            end = int(large[0])
            t, y, v = t[:end], y[:end], v[:end]
        if t.size:
            if self.t_start is None:
                self.t_start = float(t[0])
            self.t_last = float(t[-1])
            self.v_sum += float(np.sum(v))
            self.count += t.size
            kept = t >= self.t_start + self.skip_s
            self._feed_kept(t[kept], y[kept], v[kept])

    def holds_for(self, final_speed: float) -> bool:
        """Whether this stretch is the final stretch of a run that ends at ``final_speed``.

        True when every sample of it is within the band of the final speed and the sample
        before it (if any) is not: the final stretch then starts where this one does.
        """
        if self.ref is not None:
            return True
        tol = self._band(final_speed)
        return bool(self.all and abs(self.v_lo - final_speed) <= tol
                    and abs(self.v_hi - final_speed) <= tol
                    and (self.v_before is None or abs(self.v_before - final_speed) > tol))

    def _feed_kept(self, t, y, v) -> None:
        if self.dt is None and t.size:        # t[1] - t[0] of the kept samples
            rest = t
            if self.kept_t0 is None:
                self.kept_t0, rest = float(t[0]), t[1:]
            if rest.size:
                self.dt = float(rest[0]) - self.kept_t0
        tp, y0, ym, yp, _ = self.peaks.feed(t, y, v)
        if tp.size:
            denom = ym - 2.0 * y0 + yp
            shift = np.where(denom != 0.0, 0.5 * (ym - yp) / np.where(denom != 0.0, denom, 1.0),
                             0.0)
            self.t_peak.append(tp + shift * self.dt)
            self.y_peak.append(y0 - 0.25 * (ym - yp) * shift)
            self.n_peaks += tp.size

    def estimate(self):
        """(TimeDomainEstimate or None, mean speed, window s) of the stretch."""
        from shimmy_ros.core.analysis.stability import TimeDomainEstimate
        if self.count == 0:
            return None, None, None
        mean_v = self.v_sum / self.count
        window = self.t_last - self.t_start
        if self.n_peaks < 4:
            return None, mean_v, window
        t_peak = np.concatenate(self.t_peak)
        y_peak = np.concatenate(self.y_peak)
        growth = np.polyfit(t_peak, np.log(y_peak), 1)[0]
        spacing = (t_peak[-1] - t_peak[0]) / (t_peak.size - 1)
        est = TimeDomainEstimate(float(growth), float(1.0 / (2.0 * spacing)), int(t_peak.size))
        return est, mean_v, window


#: The resolution of the speed history a reduction keeps (speed_track), s.
TRACK_STEP_S = 0.01


def _track(t: np.ndarray, last_bucket: float) -> Tuple[np.ndarray, float]:
    """(indices of the first sample in each new TRACK_STEP_S bucket of t, the last bucket)."""
    bucket = np.floor(t / TRACK_STEP_S)
    new = np.empty(t.size, dtype=bool)
    new[0] = bucket[0] != last_bucket
    new[1:] = bucket[1:] != bucket[:-1]
    return np.flatnonzero(new), float(bucket[-1])


def _joined(parts: List[np.ndarray]) -> np.ndarray:
    return np.concatenate(parts) if parts else np.zeros(0)


class RunReduction:
    """What :func:`run_report.summarize` needs of a run, fed in order, chunk by chunk.

    ``final_speed_m_s`` is the run's last speed (its final stretch is measured against it);
    None when it is not known yet: the final stretch is then guessed, and :meth:`exact`
    tells at the end whether the guess held (always, when the run ends at a constant speed
    reached from another one or held from the start). Feed :meth:`states` with the run's
    time (from its first state), psi and speed; the lateral force, the actuator's commanded
    and applied moments with their own methods.

    ``on_window(t, psi, v)``, if given, is called with the samples of each report window as
    a whole run's arrays give them: a window ends at the last sample at or before each
    ``every_s`` from the first sample (as ``np.arange(t[0] + every_s, t[-1] + 1e-9,
    every_s)`` with ``np.searchsorted(..., 'right')``) and reaches back ``tail_s`` from it
    (``searchsorted(t, t_end - tail_s, 'left')``); call :meth:`finish` after the last chunk
    for the windows that end with the run.
    """

    def __init__(self, final_speed_m_s: Optional[float], tolerance: float,
                 linear_limit_rad: float, skip_s: float, tail_s: float = 2.0,
                 on_window=None, every_s: float = 1.0):
        self.fraction = tolerance
        ref = None if final_speed_m_s is None else float(final_speed_m_s)
        self.stretch = _Stretch(ref, tolerance, linear_limit_rad, skip_s)
        self.v_last = math.nan
        self.samples = 0
        self.t_end = 0.0
        self.v_min, self.v_max = math.inf, -math.inf
        self.psi_peak = 0.0
        self.envelope = PeakStream()
        # the envelope's smallest peak after its first (first occurrence), and its last
        self.env_count = 0
        self.env_min: Optional[Tuple[float, int, float]] = None    # (value, index, speed)
        self.env_last = 0.0
        self.tail_s = tail_s
        self.tail = collections.deque()
        self.on_window, self.every_s = on_window, every_s
        self._t0: Optional[float] = None
        self._delta = every_s
        self._next = 0                   # the next window boundary: _t0 + _next _delta
        self.force_peak, self.force_count = 0.0, 0
        self._force_ahead = np.zeros(0)
        self.commands, self.command_peak, self.command_sq = 0, 0.0, 0.0
        self.applied, self.applied_peak = 0, 0.0
        # what the verdict's onset needs (verdict.onset_from_envelope): every peak of |psi|,
        # the speed every TRACK_STEP_S, and the commands' times (a closed loop's windows)
        self._peaks_t: List[np.ndarray] = []
        self._peaks_y: List[np.ndarray] = []
        self._track_t: List[np.ndarray] = []
        self._track_v: List[np.ndarray] = []
        self._track_bucket = math.nan
        self._track_end = (0.0, 0.0)
        self._command_ns: List[np.ndarray] = []

    def states(self, t: np.ndarray, psi: np.ndarray, v: np.ndarray) -> None:
        """Take the next chunk of states: time s, psi rad, speed m/s."""
        if not t.size:
            return
        self.samples += t.size
        self.t_end = float(t[-1])
        self.v_last = float(v[-1])
        self.v_min = float(np.min((self.v_min, v.min())))       # NaN carries, as np.min
        self.v_max = float(np.max((self.v_max, v.max())))
        self.psi_peak = float(np.max((self.psi_peak, np.max(np.abs(psi)))))
        self.stretch.feed(t, psi, v)
        te, ye, _, _, ve = self.envelope.feed(t, np.abs(psi), v)
        if te.size:
            self._peaks_t.append(np.array(te, dtype=float))
            self._peaks_y.append(np.array(ye, dtype=float))
        take, self._track_bucket = _track(t, self._track_bucket)
        if take.size:
            self._track_t.append(t[take].astype(float))
            self._track_v.append(v[take].astype(float))
        self._track_end = (float(t[-1]), float(v[-1]))
        for k in range(ye.size):          # few: the peaks of this chunk
            if self.env_count >= 1 and (self.env_min is None or ye[k] < self.env_min[0]):
                self.env_min = (float(ye[k]), self.env_count, float(ve[k]))
            self.env_count += 1
        if ye.size:
            self.env_last = float(ye[-1])
        self.tail.append((t, psi, v))
        if self.on_window is not None:
            if self._t0 is None:            # as np.arange fills: first + i (second - first)
                first = float(t[0]) + self.every_s
                self._t0, self._delta = first, (first + self.every_s) - first
            self._windows(self.t_end, closed=False)
        while len(self.tail) > 1 and float(self.tail[0][0][-1]) < self.t_end - self.tail_s:
            self.tail.popleft()
        self.force(np.zeros(0))

    def force(self, values: np.ndarray) -> None:
        """Take the next lateral forces (N); only as many as there are states count."""
        pending = np.concatenate((self._force_ahead, values))
        take = max(0, min(pending.size, self.samples - self.force_count))
        if take:
            self.force_peak = float(np.max((self.force_peak, np.max(np.abs(pending[:take])))))
            self.force_count += take
        self._force_ahead = pending[take:]

    def command_stamps(self, stamps_ns: np.ndarray) -> None:
        """Take the next commands' log times, ns (a closed loop's commands)."""
        if stamps_ns.size:
            self._command_ns.append(np.array(stamps_ns, dtype=np.int64))

    def envelope_peaks(self) -> Tuple[np.ndarray, np.ndarray]:
        """Every peak of |psi| so far: (times s, values rad)."""
        return _joined(self._peaks_t), _joined(self._peaks_y)

    def speed_track(self) -> Tuple[np.ndarray, np.ndarray]:
        """The speed every TRACK_STEP_S and at the last state: (times s, speeds m/s)."""
        t, v = _joined(self._track_t), _joined(self._track_v)
        if self.samples and (t.size == 0 or t[-1] < self._track_end[0]):
            t = np.append(t, self._track_end[0])
            v = np.append(v, self._track_end[1])
        return t, v

    def commands_s(self, t0_ns: int) -> np.ndarray:
        """The commands' log times from ``t0_ns`` (the first state's stamp), s, sorted."""
        stamps = np.concatenate(self._command_ns) if self._command_ns else \
            np.zeros(0, dtype=np.int64)
        return np.sort((stamps - t0_ns) * 1e-9)

    def commanded(self, values: np.ndarray) -> None:
        """Take the next commanded strut-axis moments (N m)."""
        if values.size:
            self.commands += values.size
            self.command_peak = float(np.max((self.command_peak, np.max(np.abs(values)))))
            self.command_sq += float(np.sum(values * values))

    def applied_moments(self, values: np.ndarray) -> None:
        """Take the next applied strut-axis moments (N m)."""
        if values.size:
            self.applied += values.size
            self.applied_peak = float(np.max((self.applied_peak, np.max(np.abs(values)))))

    @property
    def tol(self) -> float:
        """The constant-speed band of the run's final speed, m/s."""
        final = self.v_last if self.stretch.ref is None else self.stretch.ref
        return self.fraction * max(abs(final), 1e-9)

    def exact(self) -> bool:
        """Whether the figures are those of the whole arrays (see the class docstring)."""
        return self.samples == 0 or self.stretch.holds_for(self.v_last)

    def onset(self) -> Optional[Tuple[float, float]]:
        """(smallest envelope peak after the first, speed there), or None.

        None unless the envelope ends clearly (2x) above that peak and it is not one of the
        last two (run_report.onset_speed on the whole run).
        """
        if self.env_count <= 4 or self.env_min is None:
            return None
        value, k, speed = self.env_min
        if k < self.env_count - 2 and self.env_last > 2.0 * value:
            return value, speed
        return None

    def _windows(self, upto: float, closed: bool) -> None:
        """Call on_window for every boundary before ``upto`` (at or before, when closed)."""
        tt = pp = vv = None
        while True:
            boundary = self._t0 + self._next * self._delta
            if not (boundary < upto or (closed and boundary < upto + 1e-9)):
                return
            if tt is None:
                tt, pp, vv = self.last()
            end = int(np.searchsorted(tt, boundary, 'right'))
            lo = int(np.searchsorted(tt, tt[end - 1] - self.tail_s, 'left'))
            self.on_window(tt[lo:end], pp[lo:end], vv[lo:end])
            self._next += 1

    def finish(self) -> None:
        """The report windows that end with the run (see the class docstring)."""
        if self.on_window is not None and self._t0 is not None:
            self._windows(self.t_end, closed=True)

    def last(self):
        """The tail (time, psi, speed) that covers the last ``tail_s``."""
        if not self.tail:
            return np.zeros(0), np.zeros(0), np.zeros(0)
        return tuple(np.concatenate([part[i] for part in self.tail]) for i in range(3))
