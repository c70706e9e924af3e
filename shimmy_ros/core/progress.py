"""A progress bar for long work (offline runs, re-simulations, design studies), on stderr.

On a terminal it is redrawn in place at most 5 times a second; otherwise (a log file, CI) a
line is written every 5 s. It shows the fraction done, the amount done of the total, the
rate, the elapsed time and the time left (ETA).
"""

import math
import sys
import time
from typing import Callable, Optional

#: Seconds between redraws on a terminal, and between lines otherwise.
TTY_INTERVAL_S = 0.2
LOG_INTERVAL_S = 5.0
BAR_WIDTH = 30


def duration_text(seconds: float) -> str:
    """A duration for humans: '42 s', '3 min 05 s', '2 h 07 min'."""
    seconds = int(round(seconds))
    if seconds < 60:
        return f'{seconds} s'
    if seconds < 3600:
        return f'{seconds // 60} min {seconds % 60:02d} s'
    return f'{seconds // 3600} h {seconds % 3600 // 60:02d} min'


class Progress:
    """A progress bar over ``total`` units of work.

    ``amount(value)`` formats an amount of work (in ``unit``) and ``rate(per_s)`` the rate, so
    that a run reads '12.50/60.00 s simulated, 310.2x real time' and a study
    '400/1000 samples, 85.3/s'.
    ``done`` is what was already done before this start (a resumed study): the rate and the
    ETA count only what is done from now on.
    """

    def __init__(self, total: float, label: str, unit: str, amount: Callable[[float], str],
                 rate: Callable[[float], str], enabled: bool = True, done: float = 0.0,
                 stream=None):
        self.total, self.label, self.unit, self.enabled = total, label, unit, enabled
        self._amount, self._rate = amount, rate
        self.stream = sys.stderr if stream is None else stream
        self.done = self.start_done = done
        self.t0 = time.monotonic()
        self._last = -math.inf
        self._width = 0
        self._tty = hasattr(self.stream, 'isatty') and self.stream.isatty()

    @classmethod
    def simulated(cls, total_s: float, label: str, enabled: bool = True,
                  stream=None) -> 'Progress':
        """A bar over simulated seconds, with the rate as a multiple of real time."""
        return cls(total_s, label, 's simulated', lambda v: f'{v:.2f}',
                   lambda r: f'{r:.1f}x real time', enabled, stream=stream)

    def restart_clock(self) -> None:
        """Measure rate and ETA from now on (after a slow start-up)."""
        self.t0 = time.monotonic()
        self.start_done = self.done

    def add(self, amount: float, force: bool = False) -> None:
        """Count ``amount`` more as done."""
        self.update(self.done + amount, force)

    def update(self, done: float, force: bool = False) -> None:
        """Set the amount done, and redraw when it is time to."""
        self.done = done
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last < (TTY_INTERVAL_S if self._tty else LOG_INTERVAL_S):
            return
        self._last = now
        line = self.line(now)
        if self._tty:                       # redraw in place, blanking a longer last line
            self.stream.write('\r' + line.ljust(self._width))
            self._width = len(line)
        else:
            self.stream.write(line + '\n')
        self.stream.flush()

    def line(self, now: Optional[float] = None) -> str:
        """The bar as text."""
        now = time.monotonic() if now is None else now
        frac = min(1.0, self.done / self.total) if self.total > 0 else 1.0
        elapsed = max(now - self.t0, 1e-9)
        rate = (self.done - self.start_done) / elapsed
        left = self.total - self.done
        eta = ('done' if left <= 0 else
               f'ETA {duration_text(left / rate)}' if rate > 0 else 'ETA --')
        bar = '#' * int(BAR_WIDTH * frac)
        return (f'{self.label} [{bar:{BAR_WIDTH}s}] {100 * frac:5.1f}% '
                f'{self._amount(self.done)}/{self._amount(self.total)} {self.unit}, '
                f'{self._rate(rate)}, '
                f'{duration_text(elapsed)} elapsed, {eta}')

    def close(self, done: Optional[float] = None) -> None:
        """Draw the final state (at ``done``, when given)."""
        if done is not None:
            self.done = done
        if self.enabled:
            self.update(self.done, force=True)
            if self._tty:
                self.stream.write('\n')
                self.stream.flush()
