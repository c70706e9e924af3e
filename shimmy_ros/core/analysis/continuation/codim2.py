"""Codimension-two points on a Hopf curve, located on the curve (not between its points).

* Generalised Hopf (Bautin), 'GH': the first Lyapunov coefficient changes sign; beyond it
  the Hopf bifurcation is subcritical and a fold of cycles is born from the point.
* Hopf-Hopf, 'HH': a second complex pair crosses the imaginary axis, so two modes (for a
  gear typically a torsional and a lateral one) are critical together.
* Zero-Hopf, 'ZH': a real eigenvalue crosses zero on the Hopf curve.

Between two curve points whose test function changes sign, the point is solved on the
curve for a fraction s of the chord (Newton with the arclength condition along the chord)
and s is found by Brent's method, so the reported point satisfies the Hopf condition and
its test function is zero to the root finder's tolerance.
"""

import dataclasses
from typing import Any, Dict, List

import numpy as np

from shimmy_ros.core.analysis.continuation import hopf

#: Relative tolerance of the arclength fraction.
XTOL = 1e-10


@dataclasses.dataclass(frozen=True)
class Codim2Point:
    """A codimension-two point on a Hopf curve."""

    kind: str                       #: 'GH', 'HH' or 'ZH'
    speed_m_s: float
    parameter: float
    omega_rad_s: float
    mode: str
    detail: Dict[str, float]

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready."""
        return dict({'kind': self.kind, 'speed_m_s': self.speed_m_s,
                     'parameter': self.parameter, 'frequency_hz':
                     self.omega_rad_s / (2 * np.pi), 'mode': self.mode}, **self.detail)

    def label(self) -> str:
        """Short label for a chart."""
        return self.kind


def _others(system, u):
    """Eigenvalues of A at u other than the continued pair +/- i omega."""
    v, p, omega, _ = system.unpack(u)
    vals = np.linalg.eigvals(system.matrix(v, p))
    keep = np.ones(vals.size, dtype=bool)
    for target in (1j * omega, -1j * omega):
        keep[int(np.argmin(np.where(keep, np.abs(vals - target), np.inf)))] = False
    return vals[keep]


def _hh_test(system, u):
    others = _others(system, u)
    cplx = others[others.imag > hopf.OMEGA_MIN_RAD_S]
    if cplx.size == 0:
        return np.nan
    return float(cplx[int(np.argmin(np.abs(cplx.real)))].real)


def _zh_test(system, u):
    others = _others(system, u)
    real = others[np.abs(others.imag) <= hopf.OMEGA_MIN_RAD_S]
    if real.size == 0:
        return np.nan
    return float(real[int(np.argmin(np.abs(real.real)))].real)


def _gh_test(system, u):
    return system.describe(u).lyapunov


def _on_chord(system, u0, u1, s):
    d = u1 - u0
    row = d * system.arc_weights
    pred = u0 + s * d
    ref = hopf._q(system, u0)
    return hopf._newton(system, pred, ref, (row, row @ pred))


def _locate(system, u0, u1, test):
    from scipy.optimize import brentq

    def g(s):
        u = _on_chord(system, u0, u1, s)
        return np.nan if u is None else test(system, u)

    g0, g1 = g(0.0), g(1.0)
    if not (np.isfinite(g0) and np.isfinite(g1)) or np.sign(g0) == np.sign(g1):
        return None
    try:
        s = brentq(g, 0.0, 1.0, xtol=XTOL)
    except ValueError:
        return None
    return _on_chord(system, u0, u1, s)


def locate(system, curve) -> List[Codim2Point]:
    """All GH, HH and ZH points of a curve, in arclength order."""
    us = curve.unknowns
    out = []
    tests = {'GH': _gh_test, 'HH': _hh_test, 'ZH': _zh_test}
    values = {k: [f(system, u) for u in us] if k != 'GH' else [p.lyapunov for p in curve.points]
              for k, f in tests.items()}
    for i in range(len(us) - 1):
        for kind, test in tests.items():
            a, b = values[kind][i], values[kind][i + 1]
            if not (np.isfinite(a) and np.isfinite(b)) or np.sign(a) == np.sign(b):
                continue
            u = _locate(system, us[i], us[i + 1], test)
            if u is None:
                continue
            v, p, omega, q = system.unpack(u)
            point = system.describe(u)
            detail = {'lyapunov_coefficient': point.lyapunov}
            if kind == 'HH':
                others = _others(system, u)
                cplx = others[others.imag > hopf.OMEGA_MIN_RAD_S]
                w2 = cplx[int(np.argmin(np.abs(cplx.real)))]
                detail['second_frequency_hz'] = float(w2.imag / (2 * np.pi))
            out.append(Codim2Point(kind, float(v), float(p), float(omega), point.mode, detail))
    return out
