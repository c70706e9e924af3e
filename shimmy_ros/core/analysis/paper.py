"""What the seed paper reports, as checks on a parameter set (sections 5-6, Figs 2-4).

The paper gives its results as figures without a parameter table, so the studies' exact
variations are not known; the variations used here are stated with each check.
:func:`check_findings` evaluates all six on a parameter set; the identification script
prints them and the tests assert them one by one, each with its own computation.
"""

import dataclasses
from typing import List

import numpy as np

from shimmy_ros.core.analysis import stability
from shimmy_ros.core.physics.integrate import simulate_response, Status
from shimmy_ros.core.physics.parameters import GearParameters

#: Critical velocity with the gyroscopic couples, section 5.1 / Fig 2(a): 61 km/h.
PAPER_CRITICAL_VELOCITY_KM_H = 61.0
#: Agreement demanded of a parameter set with the paper's critical velocity, km/h. The
#: conclusion rounds it to 60 km/h, so the figure is known to about +/- 0.5 km/h.
CRITICAL_VELOCITY_TOLERANCE_KM_H = 0.5
#: The speed at which the paper studies gear length (section 5.5, Fig 4b), m/s.
GEAR_LENGTH_STUDY_SPEED_M_S = 30.0
#: A speed well inside the stable range and one well above onset (Fig 3a/3b), m/s.
STABLE_SPEED_M_S = 10.0
UNSTABLE_SPEED_M_S = 30.0
#: Upper end of the speed range searched for a critical velocity, m/s.
SPEED_LIMIT_M_S = 150.0
#: Study variations (not given in the paper): heavier aircraft, lighter wheel, longer gear.
MASS_FACTOR = 1.2
WHEEL_INERTIA_FACTOR = 0.5
GEAR_LENGTH_INCREASE_M = 0.2
#: Duration of the time-domain disturbance responses, s.
RESPONSE_DURATION_S = 2.0


@dataclasses.dataclass(frozen=True)
class Finding:
    """One of the paper's findings evaluated on a parameter set."""

    number: int
    claim: str
    passed: bool
    detail: str


def _peak(params: GearParameters, speed: float, t_from: float) -> float:
    r = simulate_response(params, speed, RESPONSE_DURATION_S)
    if r.status != Status.OK:       # ran away past the model's limits: it grew
        return float('inf')
    return float(np.max(np.abs(r.psi[r.time_s >= t_from])))


def check_findings(params: GearParameters) -> List[Finding]:
    """Evaluate the six findings of the paper (``docs/model.md``) on ``params``.

    They are the paper's findings, so they are evaluated with the paper's tire law, eq (10)
    (``tire_law`` paper_cubic), whatever the set's law; the linear ones do not depend on it.
    """
    params = params.replace(tire_law='paper_cubic')
    gyro = params.with_gyroscopic(True)
    rng = (stability.DEFAULT_SPEED_RANGE_M_S[0], SPEED_LIMIT_M_S)
    vc = stability.critical_velocity(gyro, rng)
    vc_off = stability.critical_velocity(params.with_gyroscopic(False), rng)
    out = []
    ok1 = vc.found and abs(vc.speed_km_h - PAPER_CRITICAL_VELOCITY_KM_H) \
        <= CRITICAL_VELOCITY_TOLERANCE_KM_H
    out.append(Finding(1, 'with the gyroscopic couples the critical velocity is 61 km/h',
                       ok1, f'critical velocity {vc.describe()}'))
    out.append(Finding(2, 'without the gyroscopic couples there is no critical velocity',
                       not vc_off.found and not vc_off.unstable_from_start,
                       f'critical velocity {vc_off.describe()}'))

    initial = 1e-3
    late = RESPONSE_DURATION_S - 0.5
    peaks = {(g, v): _peak(params.with_gyroscopic(g), v, late)
             for g in (True, False) for v in (STABLE_SPEED_M_S, UNSTABLE_SPEED_M_S)}
    ok3 = (peaks[True, STABLE_SPEED_M_S] < initial and peaks[False, STABLE_SPEED_M_S] < initial
           and peaks[True, UNSTABLE_SPEED_M_S] > initial
           and peaks[False, UNSTABLE_SPEED_M_S] < initial)
    out.append(Finding(
        3, 'a 0.001 rad disturbance decays below the critical velocity and grows above it',
        ok3, 'peak |psi| over the last 0.5 s of 2 s, mrad: ' + ', '.join(
            f'{v:g} m/s {"with" if g else "without"} gyro {1e3 * p:.3g}'
            for (g, v), p in peaks.items())))

    heavy = gyro.replace(aircraft_mass_kg=gyro.aircraft_mass_kg * MASS_FACTOR)
    vc_heavy = stability.critical_velocity(heavy, rng)
    ok4 = vc.found and vc_heavy.found and vc_heavy.speed_m_s < vc.speed_m_s
    out.append(Finding(4, 'a heavier aircraft has a lower critical velocity', ok4,
                       f'mass x{MASS_FACTOR:g}: {vc_heavy.describe()}'))

    light = gyro.replace(wheel_polar_inertia_kg_m2=gyro.wheel_polar_inertia_kg_m2
                         * WHEEL_INERTIA_FACTOR)
    vc_light = stability.critical_velocity(light, rng)
    g_base = stability.least_stable(gyro, UNSTABLE_SPEED_M_S).real
    g_light = stability.least_stable(light, UNSTABLE_SPEED_M_S).real
    ok5 = vc.found and (not vc_light.found or vc_light.speed_m_s > vc.speed_m_s) \
        and g_light < g_base
    out.append(Finding(5, 'a lower wheel inertia is more stable', ok5,
                       f'I_pw x{WHEEL_INERTIA_FACTOR:g}: {vc_light.describe()}; growth at '
                       f'{UNSTABLE_SPEED_M_S:g} m/s {g_base:.3f} -> {g_light:.3f} 1/s'))

    longer = gyro.replace(gear_length_m=gyro.gear_length_m + GEAR_LENGTH_INCREASE_M)
    v = GEAR_LENGTH_STUDY_SPEED_M_S
    g_long = stability.least_stable(longer, v).real
    g_ref = stability.least_stable(gyro, v).real
    p_ref, p_long = _peak(gyro, v, late), _peak(longer, v, late)
    out.append(Finding(6, 'a longer gear reduces the shimmy oscillation at 30 m/s',
                       g_long < g_ref and p_long < p_ref,
                       f'l_g {gyro.gear_length_m:g} -> {longer.gear_length_m:g} m: growth '
                       f'{g_ref:.3f} -> {g_long:.3f} 1/s, late peak |psi| {1e3 * p_ref:.3g} '
                       f'-> {1e3 * p_long:.3g} mrad'))
    return out


# The trends over a range (issue 12) ---------------------------------------------------------
#
# Findings 4-6 compare two points; a designer reads them as trends. Each is evaluated here as a
# curve over a range around the parameter set's own value, with the gyroscopic couples on, and
# holds when the curve is strictly monotonic in the paper's direction at every point.

#: Finding 4 over a range: the critical velocity falls as the aircraft mass rises, for
#: MTOW x0.7 to x1.5 of the set's value (Fig 2b).
MASS_TREND_FACTORS = (0.7, 1.5)
#: Finding 5 over a range: the critical velocity rises as the wheel polar inertia falls, for
#: I_pw x0.25 to x1.5 of the set's value (Fig 4a).
WHEEL_INERTIA_TREND_FACTORS = (0.25, 1.5)
#: Finding 6 over a range: the growth rate of the least stable mode at 30 m/s falls as the
#: gear length rises, for l_g from 0.4 m to 1.0 m (Fig 4b): the whole plausible range of a
#: light nose gear (``docs/default_gear.md``). It does not hold from 0.3 m for any set found
#: inside the plausible ranges (see docs/default_gear.md).
GEAR_LENGTH_TREND_RANGE_M = (0.4, 1.0)
#: Default number of points of each curve (the tests use more).
TREND_POINTS = {4: 9, 5: 6, 6: 11}


@dataclasses.dataclass(frozen=True)
class Trend:
    """One of findings 4-6 evaluated as a curve over a range of the varied parameter.

    ``x`` are the values of the varied parameter (SI), ``y`` the quantity the finding is
    about; ``falls`` is True when the finding says that ``y`` falls as ``x`` rises. A critical
    velocity that is not found up to :data:`SPEED_LIMIT_M_S` is ``inf`` (stable throughout).
    """

    number: int
    claim: str
    parameter: str
    x_label: str
    x: tuple
    y_label: str
    y: tuple
    falls: bool

    @property
    def monotonic(self) -> bool:
        """True when ``y`` is strictly monotonic in the finding's direction at every point."""
        with np.errstate(invalid='ignore'):     # inf - inf is nan: not monotonic
            steps = np.diff(np.asarray(self.y, dtype=float))
        return bool(np.all(steps < 0.0) if self.falls else np.all(steps > 0.0))

    def lines(self) -> List[str]:
        """The curve as two aligned rows of numbers, and the verdict."""
        verdict = 'monotonic' if self.monotonic else 'NOT monotonic'
        width = max(len(self.x_label), len(self.y_label))
        return [f'{self.x_label:<{width}} ' + ' '.join(f'{v:7.4g}' for v in self.x),
                f'{self.y_label:<{width}} ' + ' '.join(f'{v:7.4g}' for v in self.y),
                f'{verdict} over {self.x[0]:.4g}-{self.x[-1]:.4g} ({len(self.x)} points)']

    def to_dict(self) -> dict:
        """Machine-readable form (``inf`` as None)."""
        return {'number': self.number, 'claim': self.claim, 'parameter': self.parameter,
                'x_label': self.x_label, 'x': list(self.x), 'y_label': self.y_label,
                'y': [None if not np.isfinite(v) else v for v in self.y],
                'falls': self.falls, 'monotonic': self.monotonic}


def _critical_km_h(params: GearParameters) -> float:
    vc = stability.critical_velocity(params, (stability.DEFAULT_SPEED_RANGE_M_S[0],
                                              SPEED_LIMIT_M_S))
    return vc.speed_km_h if vc.found else float('inf')


def mass_trend(params: GearParameters, points: int = TREND_POINTS[4]) -> Trend:
    """Finding 4 over MTOW x0.7-x1.5: critical velocity, km/h, against aircraft mass, kg."""
    gyro = params.with_gyroscopic(True)
    masses = gyro.aircraft_mass_kg * np.linspace(*MASS_TREND_FACTORS, points)
    return Trend(4, 'the critical velocity falls as the aircraft mass rises',
                 'aircraft_mass_kg', 'MTOW kg', tuple(float(m) for m in masses),
                 'V_c km/h', tuple(_critical_km_h(gyro.replace(aircraft_mass_kg=float(m)))
                                   for m in masses), falls=True)


def wheel_inertia_trend(params: GearParameters, points: int = TREND_POINTS[5]) -> Trend:
    """Finding 5 over I_pw x0.25-x1.5: critical velocity, km/h, against wheel inertia."""
    gyro = params.with_gyroscopic(True)
    inertias = gyro.wheel_polar_inertia_kg_m2 * np.linspace(*WHEEL_INERTIA_TREND_FACTORS,
                                                            points)
    return Trend(5, 'the critical velocity rises as the wheel polar inertia falls',
                 'wheel_polar_inertia_kg_m2', 'I_pw kg m^2', tuple(float(i) for i in inertias),
                 'V_c km/h', tuple(_critical_km_h(gyro.replace(wheel_polar_inertia_kg_m2=float(i)))
                                   for i in inertias), falls=True)


def gear_length_trend(params: GearParameters, points: int = TREND_POINTS[6]) -> Trend:
    """Finding 6 over l_g 0.4-1.0 m: growth rate at 30 m/s, 1/s, against gear length, m."""
    gyro = params.with_gyroscopic(True)
    lengths = np.linspace(*GEAR_LENGTH_TREND_RANGE_M, points)
    v = GEAR_LENGTH_STUDY_SPEED_M_S
    return Trend(6, f'the growth rate at {v:g} m/s falls as the gear length rises',
                 'gear_length_m', 'l_g m', tuple(float(x) for x in lengths),
                 f'growth 1/s at {v:g} m/s',
                 tuple(stability.least_stable(gyro.replace(gear_length_m=float(x)), v).real
                       for x in lengths), falls=True)


def check_trends(params: GearParameters) -> List[Trend]:
    """Findings 4, 5 and 6 as curves over their ranges (default number of points)."""
    return [mass_trend(params), wheel_inertia_trend(params), gear_length_trend(params)]
