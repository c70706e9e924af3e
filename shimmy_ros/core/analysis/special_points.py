"""Special points of a continued branch, located on the branch by root finding.

A special point (a fold, a torus or period-doubling point, a loss of stability) lies
between two branch points when a test function changes sign between them. Interpolating
the test function between the two points (a branch point every metre a second, say) puts
the point where it is not: it is *located*, here, by solving the branch's equations at
intermediate arclengths and bracketing the zero of the test function there, as AUTO-07p and
MatCont do.

:func:`bracketed_root` is the root finder (regula falsi, Illinois variant: superlinear,
and it never leaves the bracket); :func:`crossing_test_function` is the test function of a
change in the number of Floquet multipliers outside the unit circle.
"""

import math
from typing import Any, Callable, Optional, Sequence, Tuple

import numpy as np

#: Stop when the test function is this small, or the bracket this narrow (relative to it).
TEST_TOL = 1e-9
BRACKET_TOL = 1e-7
MAX_ITER = 40


def bracketed_root(func: Callable[[float], Optional[Tuple[float, Any]]], lo: float, hi: float,
                   f_lo: float, f_hi: float, payload_hi: Any = None,
                   test_tol: float = TEST_TOL, bracket_tol: float = BRACKET_TOL,
                   max_iter: int = MAX_ITER) -> Tuple[float, float, Any]:
    """A zero of ``func`` in [lo, hi] where f_lo and f_hi differ in sign (Illinois method).

    ``func(s)`` returns (value, payload), or None where it cannot be evaluated (the search
    then stops). Returns (s, value, payload) of the
    evaluated point with the smallest |value| (``hi`` with ``payload_hi`` when nothing better
    was found).
    """
    if (f_lo < 0.0) == (f_hi < 0.0):
        raise ValueError(f'no sign change in the bracket: f({lo!r}) = {f_lo!r}, '
                         f'f({hi!r}) = {f_hi!r}')
    best = (hi, f_hi, payload_hi)
    width0 = abs(hi - lo)
    side = 0
    for _ in range(max_iter):
        if abs(best[1]) < test_tol or abs(hi - lo) <= bracket_tol * width0:
            break
        s = hi - f_hi * (hi - lo) / (f_hi - f_lo) if f_hi != f_lo else 0.5 * (lo + hi)
        margin = 1e-3 * (hi - lo)
        if not (min(lo, hi) + margin < s < max(lo, hi) - margin) or not math.isfinite(s):
            s = 0.5 * (lo + hi)
        got = func(s)
        if got is None:                       # not solvable there: the best so far
            break
        f_s, payload = got
        if abs(f_s) < abs(best[1]):
            best = (s, f_s, payload)
        if (f_s < 0.0) == (f_hi < 0.0):       # s replaces hi; lo stays: halve f_lo
            hi, f_hi = s, f_s
            if side == -1:
                f_lo *= 0.5
            side = -1
        else:
            lo, f_lo = s, f_s
            if side == 1:
                f_hi *= 0.5
            side = 1
    return best


def crossing_test_function(multipliers: Sequence[complex], index: int) -> float:
    """log |mu| of the multiplier ranked ``index`` by modulus (0: largest).

    Between two branch points with k and k + m multipliers outside the unit circle, the
    multiplier ranked k crosses it: its log-modulus changes sign there.
    """
    mags = np.sort(np.abs(np.asarray(multipliers, dtype=complex)))[::-1]
    if index >= mags.size:
        return -math.inf
    return float(math.log(max(mags[index], 1e-300)))
