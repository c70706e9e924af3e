"""Targets of a benchmark, checked against a peer measured beside them in the same run.

Each bench script collects its checks in one :class:`Targets` and ends with
``sys.exit(targets.report())``: every check is printed with its measured value, its bound and
what it is a ratio to, and the script exits 1 when one was missed (or could not be measured:
a NaN misses), printing which. A target is a ratio to a peer run side by side (the bare rclpy
node, the C floor, serial against parallel, solve_ivp), to the period, or to real time, so
that it means the same on a fast and on a slow machine; figures measured on a loaded machine
may miss them, and say so by the exit status.
"""

import math
import operator
from typing import Any, List, Tuple

_OPS = {'<=': operator.le, '>=': operator.ge, '==': operator.eq}


class Targets:
    """The checks of one benchmark run."""

    def __init__(self, bench: str):
        self.bench = bench
        self.checks: List[Tuple[str, float, str, Any, str, bool]] = []

    def check(self, name: str, value: float, op: str, bound: float, of: str = '') -> bool:
        """Record ``value op bound`` (``of``: what the value is a ratio to); True when met."""
        value = float(value)
        met = math.isfinite(value) and _OPS[op](value, bound)
        self.checks.append((name, value, op, float(bound), of, met))
        return met

    def within(self, name: str, value: float, low: float, high: float, of: str = '') -> bool:
        """Record ``low <= value <= high``; True when met."""
        value = float(value)
        met = math.isfinite(value) and low <= value <= high
        self.checks.append((name, value, 'in', (low, high), of, met))
        return met

    def report(self) -> int:
        """Print every check and the missed ones; the exit status (0 all met, 1 not)."""
        print(f'\n{self.bench}: targets (ratios to what is named, measured in this run)')
        for name, value, op, bound, of, met in self.checks:
            shown = f'[{bound[0]:g}, {bound[1]:g}]' if op == 'in' else f'{bound:g}'
            print(f'  {"ok  " if met else "MISS"} {name}: {value:.4g} {op} {shown}'
                  + (f'  (x {of})' if of else ''))
        missed = [c[0] for c in self.checks if not c[5]]
        if missed:
            print(f'{self.bench}: {len(missed)} of {len(self.checks)} targets missed: '
                  + '; '.join(missed))
            return 1
        print(f'{self.bench}: all {len(self.checks)} targets met')
        return 0
