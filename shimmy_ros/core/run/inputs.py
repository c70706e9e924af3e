"""Accounting of a run's inputs: what arrived, what was taken, what was rejected, and why.

The node takes each input topic in its own loop, at most a fixed number of messages per
tick (bounded work whatever the input rate); the transport keeps only the newest few. An
:class:`InputCounter` per topic counts the messages taken, estimates the messages offered
from the publishers' sequence numbers (per publisher where the middleware names it), and so
tells a flood (more than the queue can hold per tick) from a healthy stream that lost a
message. :class:`RejectionLog` turns rejections into log lines: the first of each
kind at once, then at most one summary line per interval, so a flood of bad messages is
counted exactly and logged without costing a log call per message.
"""

import collections
from typing import Any, Dict, List, Optional

from shimmy_ros.core.errors import capped


#: Most publishers of one topic whose sequence numbers are followed (the oldest is forgotten).
MAX_PUBLISHERS = 64


class InputCounter:
    """Counts of one input topic (totals since the start, and the open report window).

    ``offered`` is estimated from the publication sequence numbers, followed per publisher
    where the middleware names the publisher (its GID): a gap in one publisher's numbers is
    messages it sent that were not taken (dropped by the transport's keep-last queue). A
    window's rates are over the real interval since the previous window (the first one: since
    ``start_ns``, when the counter was made). A *flood* is more messages offered in a window
    than the input's depth can hold per tick (``budget`` per nominal tick, or per poll on
    average over the window's polls): a lost message or a late tick is only counted as
    ``dropped``.
    """

    def __init__(self, name: str, budget: int, start_ns: Optional[int] = None):
        self.name = name
        self.budget = int(budget)        # most messages taken in one tick (the QoS depth)
        self.taken = 0
        self.offered = 0
        self.full_ticks = 0              # polls that took ``budget`` messages
        self.polls = 0
        self._last: 'collections.OrderedDict[Optional[bytes], int]' = collections.OrderedDict()
        self._publishers_window: set = set()
        self._window = (0, 0, 0, 0)
        self._window_ns = start_ns

    def took(self, sequence: Optional[int], publisher: Optional[bytes] = None) -> None:
        """One message was taken: its publication sequence number and publisher, if known."""
        self.taken += 1
        last = self._last.get(publisher)
        if sequence is not None and last is not None and 0 < sequence - last < 1 << 31:
            self.offered += sequence - last
        else:
            self.offered += 1            # the first message, a new publisher or no number
        if sequence is not None:
            self._last[publisher] = sequence
            self._last.move_to_end(publisher)
            if len(self._last) > MAX_PUBLISHERS:
                self._last.popitem(last=False)
        if len(self._publishers_window) < MAX_PUBLISHERS:
            self._publishers_window.add(publisher)

    def tick(self, taken_now: int) -> None:
        """The end of one poll (``taken_now`` messages taken, zero included)."""
        self.polls += 1
        if taken_now >= self.budget:
            self.full_ticks += 1

    def window(self, now_ns: int, tick_hz: Optional[float] = None) -> Dict[str, Any]:
        """Rates and counts since the last call (or ``start_ns``), over that real interval.

        ``tick_hz``: the node's nominal tick rate (real time: one poll per period). A flood
        is then an offered rate above ``budget`` per nominal tick, so that ticks lost to a
        stall of the machine (messages dropped, rightly counted) do not make one. Without
        it, the window's own polls are the ticks.
        """
        taken0, offered0, full0, polls0 = self._window
        self._window = (self.taken, self.offered, self.full_ticks, self.polls)
        span = None if self._window_ns is None else (now_ns - self._window_ns) * 1e-9
        self._window_ns = now_ns
        taken, offered = self.taken - taken0, self.offered - offered0
        polls = self.polls - polls0
        publishers = len(self._publishers_window)
        self._publishers_window = set()
        rate = (lambda n: n / span) if span is not None and span > 0.0 else (lambda n: 0.0)
        return {'taken_hz': rate(taken), 'offered_hz': rate(offered),
                'dropped': max(0, offered - taken), 'full_ticks': self.full_ticks - full0,
                'polls': polls, 'publishers': publishers,
                'flood': self._flood(offered, polls, span, tick_hz)}

    def _flood(self, offered: int, polls: int, span: Optional[float],
               tick_hz: Optional[float]) -> bool:
        if tick_hz is not None and span is not None and span > 0.0:
            return offered / span > self.budget * tick_hz
        return polls > 0 and offered > self.budget * polls


class RejectionLog:
    """Log lines for rejected inputs and parameters (see the module docstring).

    ``warn`` is called with one line: at once for the first rejection of each kind, then
    by :meth:`flush` (the node calls it with each report, about once a second) with one
    summary line per kind of what came since.
    """

    def __init__(self, warn):
        self.warn = warn
        self._seen = set()
        self._pending: Dict[str, int] = collections.Counter()
        self._latest: Dict[str, str] = {}

    def rejected(self, what: str, kind: str, reason: str) -> None:
        """One rejection of ``what`` ('velocity message', 'parameter change') of ``kind``."""
        reason = capped(' '.join(str(reason).split()))      # one line, at most the limit
        if kind not in self._seen:
            self._seen.add(kind)
            self.warn(f'rejected {what}: {reason}')
            return
        self._pending[(what, kind)] += 1
        self._latest[(what, kind)] = reason

    def flush(self) -> List[str]:
        """Log (and return) the summary lines of the rejections since the last flush."""
        lines = []
        for (what, kind), count in sorted(self._pending.items()):
            line = (f'rejected {count} more {what}{"s" if count > 1 else ""} ({kind}) '
                    f'since the last report; latest: {self._latest[(what, kind)]}')
            self.warn(line)
            lines.append(line)
        self._pending.clear()
        self._latest.clear()
        return lines
