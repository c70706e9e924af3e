"""Pacing, time base and timing figures of a run: periods due, their stamps, lateness.

No ROS, no clocks of its own: callers pass times in integer ns.

The reference clock drives the run: the steady clock in real-time mode, ``/clock`` in
lockstep mode. Period k (k = 1, 2, ...) of the reference grid is due at
``start + k period`` and is stamped ``epoch + k period`` in the clock the stamps claim
(ROS time: the system clock in real-time mode, ``/clock`` in lockstep). The grid index runs
on with the reference clock whatever the model does, so stamps always equal the claimed
clock at the period's deadline:

* **caught up** (a late tick): every due period runs, at most ``max_per_tick`` in one tick
  (the rest in the next ticks: bounded work per tick, no drift);
* **skipped**: a backlog longer than ``max_backlog`` periods (a stall of the node, or a
  forward jump of ``/clock``) is not simulated: all of it is skipped, counted and reported
  as a :class:`Shift`; the model continues from where it was at the new time, its stamps
  jump with the clock;
* **held**: while paused or diverged, due periods are consumed without running the model
  (:meth:`Pacer.hold`); nothing is published, the clock keeps its meaning;
* **re-anchored**: a reference that goes back before the last consumed period (``/clock``
  jumped backwards) re-anchors the grid at the new time (:meth:`Pacer.reanchor`), as ROS
  timers do on a backward time jump.

:class:`TimingStats` measures what a consumer sees: the lateness of each tick from its
*oldest* missed deadline, the largest gap between consecutive publications, skipped periods,
and the real-time factor over short windows and over the whole run.
"""

import dataclasses
import math
from typing import Dict, Optional

import numpy as np

NS_PER_S = 1_000_000_000
#: Length of the short real-time-factor windows, ns.
SHORT_WINDOW_NS = 100_000_000


@dataclasses.dataclass(frozen=True)
class Shift:
    """A change of the time base: grid periods skipped (forward) or a re-anchoring (back)."""

    kind: str            # 'skip' (backlog or forward jump) | 'back' (backward jump)
    periods: int         # grid periods skipped (kind 'skip'); 0 for 'back'
    jump_ns: int         # how far the reference moved beyond what was expected, ns


class Pacer:
    """Maps reference time to the periods due now (see the module docstring).

    ``index`` is the grid index of the last consumed period; the run's stamps are
    ``epoch_ns + index * period_ns``.
    """

    def __init__(self, period_ns: int, max_per_tick: int = 100, max_backlog: int = 1000):
        if not (isinstance(period_ns, int) and period_ns > 0):
            raise ValueError(f'period must be a positive integer of ns, got {period_ns!r}')
        if max_per_tick < 1 or max_backlog < 1:
            raise ValueError(f'max_per_tick and max_backlog must be at least 1, got '
                             f'{max_per_tick!r} and {max_backlog!r}')
        self.period_ns = period_ns
        self.max_per_tick = int(max_per_tick)
        self.max_backlog = int(max_backlog)
        self.start_ns: Optional[int] = None      # reference time of grid period 0
        self.index = 0            # last consumed grid period
        self.target = 0           # last due grid period at the latest observation
        self.skipped = 0          # grid periods skipped (backlog beyond max_backlog)
        self.held = 0             # grid periods consumed without running (pause, divergence)
        self.ticks = 0
        self.late_ticks = 0       # ticks that found more than one period due

    @property
    def started(self) -> bool:
        """True once the grid is anchored (the first reference time is known)."""
        return self.start_ns is not None

    def start(self, reference_ns: int) -> None:
        """Anchor grid period 0 at ``reference_ns``."""
        self.start_ns = int(reference_ns)
        self.index = self.target = 0

    def deadline_ns(self, k: int) -> int:
        """Reference time at which grid period k is due."""
        return self.start_ns + k * self.period_ns

    def observe(self, reference_ns: int) -> Optional[Shift]:
        """Take in the reference time; returns a Shift when the backlog had to be skipped.

        A reference earlier than the last consumed period's deadline is a backward jump:
        reported as ``Shift('back', ...)``, and the caller decides (see :meth:`reanchor`).
        """
        if self.start_ns is None:
            self.start(reference_ns)
            return None
        ref = int(reference_ns)
        if ref < self.deadline_ns(self.index):
            return Shift('back', 0, ref - self.deadline_ns(self.index))
        self.target = max(self.target, (ref - self.start_ns) // self.period_ns)
        backlog = self.target - self.index
        if backlog > self.max_backlog:
            jump = ref - self.deadline_ns(self.index + 1)
            self.index = self.target
            self.skipped += backlog
            return Shift('skip', backlog, jump)
        return None

    def reanchor(self, reference_ns: int) -> None:
        """Make the last consumed period due at ``reference_ns`` (after a backward jump)."""
        self.start_ns = int(reference_ns) - self.index * self.period_ns
        self.target = self.index

    def oldest_due_ns(self) -> int:
        """Deadline of the oldest period due and not yet run (reference time)."""
        return self.deadline_ns(self.index + 1)

    @property
    def backlog(self) -> int:
        """Periods due and not yet consumed."""
        return max(0, self.target - self.index)

    def due(self) -> int:
        """Periods to run in this tick (at most ``max_per_tick``)."""
        self.ticks += 1
        n = self.backlog
        if n > 1:
            self.late_ticks += 1
        return min(n, self.max_per_tick)

    def consume(self) -> int:
        """Consume the next period (it is being run); returns its grid index."""
        self.index += 1
        return self.index

    def hold(self) -> int:
        """Consume every due period without running it (paused, diverged); returns how many."""
        n = self.backlog
        self.index += n
        self.held += n
        return n


class _Ring:
    """The latest samples of a quantity, in a ring preallocated once (no growth)."""

    def __init__(self, size: int):
        self._values = np.zeros(size)
        self.count = 0

    def add(self, value: float) -> None:
        self._values[self.count % self._values.size] = value
        self.count += 1

    def percentiles(self, since: int = 0) -> Dict[str, float]:
        """p50, p99 and max of the samples added since sample number ``since`` (kept ones)."""
        n = min(self.count - since, self._values.size)
        if n <= 0:
            return {'p50': 0.0, 'p99': 0.0, 'max': 0.0}
        index = np.arange(self.count - n, self.count) % self._values.size
        a = self._values[index]
        return {'p50': float(np.percentile(a, 50)), 'p99': float(np.percentile(a, 99)),
                'max': float(a.max())}


#: The ring, for other modules' timing figures (loop latency, a controller's compute time).
SampleRing = _Ring


@dataclasses.dataclass
class WindowFigures:
    """Timing figures of one report window (and of the whole run where named so)."""

    span_s: float                  # wall time the window covers
    real_time_factor: float        # simulated time / reference time (held time left out)
    rtf_short_min: float           # lowest and highest real-time factor of the
    rtf_short_max: float           # SHORT_WINDOW_NS windows in this window (nan: none)
    real_time_factor_run: float    # over the whole run (held time left out)
    published: int                 # periods published in the window
    skipped: int                   # grid periods skipped in the window
    late_ticks: int                # ticks that caught up more than one period
    gap_max_s: float               # largest gap between consecutive publications
    gap_max_run_s: float
    lateness: Dict[str, float]     # p50/p99/max of the window's tick lateness (from the
    #                                oldest missed deadline), s
    lateness_run_max_s: float
    work_max_s: float              # most CPU time of the node's thread in one tick: what
    work_max_run_s: float          # the node itself spent (load from elsewhere left out)


class TimingStats:
    """What a consumer sees of a run's timing (see the module docstring). Times in ns."""

    def __init__(self, period_ns: int, history: int = 60_000):
        self.period_ns = period_ns
        self._lateness = _Ring(history)
        self.lateness_max_ns = 0
        self.published = 0
        self._last_publish_ns: Optional[int] = None
        self.gap_max_run_ns = 0
        self._gap_max_ns = 0
        self.work_max_run_ns = 0
        self._work_max_ns = 0
        # whole run: reference time elapsed outside holds, and simulated time run
        self._run_ref_ns = 0
        self._run_sim_ns = 0
        self._last_ref_ns: Optional[int] = None
        # report window
        self._win = {'wall': None, 'ref': 0, 'sim': 0, 'published': 0, 'skipped': 0,
                     'late': 0, 'samples': 0}
        # short windows
        self._short = {'wall': None, 'ref': 0, 'sim': 0}
        self._short_min = math.inf
        self._short_max = -math.inf

    # events ------------------------------------------------------------------------------

    def tick(self, lateness_ns: int) -> None:
        """A tick that found work: its lateness from the oldest missed deadline."""
        lateness = max(0, int(lateness_ns))
        self._lateness.add(lateness * 1e-9)
        if lateness > self.lateness_max_ns:
            self.lateness_max_ns = lateness

    def work(self, cpu_ns: int) -> None:
        """A tick cost ``cpu_ns`` of the node thread's CPU time."""
        if cpu_ns > self._work_max_ns:
            self._work_max_ns = cpu_ns
            if cpu_ns > self.work_max_run_ns:
                self.work_max_run_ns = cpu_ns

    def reference(self, ref_ns: int, held: bool) -> None:
        """The reference clock advanced to ``ref_ns``; ``held``: the interval was held."""
        if self._last_ref_ns is not None and not held:
            step = int(ref_ns) - self._last_ref_ns
            if step > 0:
                self._run_ref_ns += step
                self._win['ref'] += step
                self._short['ref'] += step
        self._last_ref_ns = int(ref_ns)

    def rebase_reference(self, ref_ns: int) -> None:
        """The reference clock was re-anchored (a backward jump): measure from here."""
        self._last_ref_ns = int(ref_ns)

    def publish(self, wall_ns: int) -> None:
        """A period was published at ``wall_ns``."""
        self.published += 1
        self._run_sim_ns += self.period_ns
        self._win['sim'] += self.period_ns
        self._short['sim'] += self.period_ns
        last = self._last_publish_ns
        if last is not None:
            gap = wall_ns - last
            if gap > self._gap_max_ns:
                self._gap_max_ns = gap
                if gap > self.gap_max_run_ns:
                    self.gap_max_run_ns = gap
        self._last_publish_ns = wall_ns

    def interrupt(self) -> None:
        """Publication stopped on purpose (pause, divergence): the next gap is not counted."""
        self._last_publish_ns = None

    def end_tick(self, wall_ns: int, reference_ns: Optional[int], held: bool,
                 cpu_ns: int) -> None:
        """The end of a tick: the reference reached, the thread CPU time the tick cost.

        One call for :meth:`reference` (when ``reference_ns`` is not None), :meth:`work` and
        :meth:`short_window`.
        """
        if reference_ns is not None:
            self.reference(reference_ns, held)
        if cpu_ns > self._work_max_ns:
            self.work(cpu_ns)
        if wall_ns - (self._short['wall'] or 0) >= SHORT_WINDOW_NS:
            self.short_window(wall_ns)

    def short_window(self, wall_ns: int) -> None:
        """Close a short real-time-factor window when it is SHORT_WINDOW_NS old."""
        s = self._short
        if s['wall'] is None:
            s['wall'] = wall_ns
            return
        if wall_ns - s['wall'] < SHORT_WINDOW_NS:
            return
        if s['ref'] > 0:
            rtf = s['sim'] / s['ref']
            self._short_min = min(self._short_min, rtf)
            self._short_max = max(self._short_max, rtf)
        self._short = {'wall': wall_ns, 'ref': 0, 'sim': 0}

    # reports ----------------------------------------------------------------------------

    def window(self, wall_ns: int, skipped_total: int, late_ticks_total: int) -> WindowFigures:
        """Figures since the last call (the report window), then start a new window."""
        w = self._win
        span = 0.0 if w['wall'] is None else (wall_ns - w['wall']) * 1e-9
        rtf = w['sim'] / w['ref'] if w['ref'] > 0 else math.nan
        run = self._run_sim_ns / self._run_ref_ns if self._run_ref_ns > 0 else math.nan
        figures = WindowFigures(
            span_s=span, real_time_factor=rtf,
            rtf_short_min=self._short_min if math.isfinite(self._short_min) else math.nan,
            rtf_short_max=self._short_max if math.isfinite(self._short_max) else math.nan,
            real_time_factor_run=run, published=self.published - w['published'],
            skipped=skipped_total - w['skipped'], late_ticks=late_ticks_total - w['late'],
            gap_max_s=self._gap_max_ns * 1e-9, gap_max_run_s=self.gap_max_run_ns * 1e-9,
            lateness=self._lateness.percentiles(w['samples']),
            lateness_run_max_s=self.lateness_max_ns * 1e-9,
            work_max_s=self._work_max_ns * 1e-9, work_max_run_s=self.work_max_run_ns * 1e-9)
        self._win = {'wall': wall_ns, 'ref': 0, 'sim': 0, 'published': self.published,
                     'skipped': skipped_total, 'late': late_ticks_total,
                     'samples': self._lateness.count}
        self._gap_max_ns = 0
        self._work_max_ns = 0
        self._short_min, self._short_max = math.inf, -math.inf
        return figures


def rtf_tolerance(tolerance: float, period_s: float, span_s: float) -> float:
    """The real-time-factor tolerance of a window, at least its quantisation (2 periods)."""
    if span_s <= 0.0:
        return math.inf
    return max(tolerance, 2.0 * period_s / span_s)
