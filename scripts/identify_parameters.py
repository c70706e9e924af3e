#!/usr/bin/env python3
"""Identify the default light-aircraft nose-gear parameter set; print the findings and trends.

The seed paper takes its parameters from a table that is not available, so the default set
is identified: parameters with a direct engineering estimate are fixed at it (``ESTIMATES``,
the wheel and tire polar inertias computed by :func:`polar_inertias` from a stated mass
breakdown of a 5.00-5 wheel and tire), and the twelve that govern the shimmy mode
(``IDENTIFIED``) are searched inside their plausible ranges (``docs/default_gear.md``) so
that the model reproduces what the paper reports, findings 4-6 as trends over a range:

1. critical velocity 61 km/h with the gyroscopic couples;
2. no critical velocity without them (up to 150 m/s, with a damping margin);
3. a disturbance decays below the critical velocity and grows above it, up to 60 m/s, in a
   torsion-led mode (psi participates more than delta);
4. the critical velocity falls monotonically as the aircraft mass rises (MTOW x0.7-x1.5);
5. it rises monotonically as the wheel polar inertia falls (I_pw x0.25-x1.5);
6. the growth rate at 30 m/s falls monotonically as the gear length rises (l_g 0.4-1.0 m,
   the whole plausible range; see ``paper.GEAR_LENGTH_TREND_RANGE_M`` for why not 0.3 m).

The search has two stages. The global stage is a seeded differential evolution (repeatable,
one process); its optimum rounded to three significant figures is recorded below as
``GLOBAL_OPTIMUM``. The local stage is a deterministic compass search on the lattice of
three-significant-figure values, from that point; then the torsional damping is tuned by
Brent's method so that the critical velocity is 61.00 km/h. Run:

    python scripts/identify_parameters.py             # both stages, print (about 10 min)
    python scripts/identify_parameters.py --local     # local stage from GLOBAL_OPTIMUM
    python scripts/identify_parameters.py --write     # also write config/<default>.yaml
    python scripts/identify_parameters.py --check     # only print the findings of the file
    python scripts/identify_parameters.py --gear-trend-from 0.3 --output /tmp/g.yaml

Every field of ``GearParameters`` is written; a field this script does not own (neither an
estimate nor identified) keeps its value and provenance from the shipped file.
"""

import argparse
import dataclasses
import math
from pathlib import Path
import re
import sys
import time

import numpy as np
from scipy.optimize import brentq, differential_evolution
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from shimmy_ros.core.analysis import fast_stability, paper, stability  # noqa: E402
from shimmy_ros.core.physics import model  # noqa: E402
from shimmy_ros.core.physics.parameters import (  # noqa: E402
    DEFAULT_GEAR_FILE_NAME, field_info, is_switch, load_parameters, outside_plausible_range,
    PACKAGE_CONFIG_DIR)

TARGET_M_S = paper.PAPER_CRITICAL_VELOCITY_KM_H / stability.MS_TO_KMH
SHIPPED_FILE = PACKAGE_CONFIG_DIR / DEFAULT_GEAR_FILE_NAME

# The polar inertias of a 5.00-5 wheel and tire -------------------------------------------
#
# What each inertia includes, from the paper's use of them: eqs (5) and (6) are the couples of
# "the entire wheel assembly" tilting and swivelling, so I_pw is the polar moment of inertia of
# everything that spins on the axle: wheel halves and bearings, tire casing and tube. Eq (7) is
# the couple of the vertical deformation of the tire, so I_pt is the part of it that deforms:
# tire casing and tube. I_pt is a part of I_pw, not an addition to it; they enter different
# couples, so nothing is counted twice.
#
# Dimensions (sourced): 5.00-5 outside diameter 13.65-14.20 in (0.347-0.361 m), section width
# 4.65-4.95 in, on a 5 in rim (Goodyear Aviation Data Section 2022, as quoted at
# piperowner.org/talk/discussion/157189; the same 14.20-13.65 in in Pazmany, Landing Gear
# Design for Light Aircraft, as quoted at homebuiltairplanes.com/forums/threads/tire-sizes.4431).
# Masses (engineering estimates: no tire, tube or wheel weight was found in the sources at
# hand): 6-ply casing 3.2 kg, tube 0.5 kg, two-piece aluminium wheel with bearings 1.6 kg.
# Mass distribution of the casing (estimate): crown (tread and plies) 45 % between 0.160 m and
# the outer radius, sidewalls 35 % between 0.075 m and 0.160 m, beads 20 % at the rim seat.
OUTER_RADIUS_M = 0.5 * 0.5 * (13.65 + 14.20) * 0.0254      # mean outside radius, 0.177 m
RIM_RADIUS_M = 0.5 * 5.0 * 0.0254                           # bead seat radius, 0.0635 m
CASING_MASS_KG = 3.2
TUBE_MASS_KG = 0.5
WHEEL_MASS_KG = 1.6
WHEEL_RADIUS_OF_GYRATION_M = 0.048    # rim flanges at 0.064-0.075 m, web and hub inside


def _annulus_r2(r_in, r_out):
    """Mean r^2 of a flat annulus of uniform areal density (a band of the casing)."""
    return 0.5 * (r_in ** 2 + r_out ** 2)


def polar_inertias():
    """Return (I_pw, I_pt, breakdown) of a 5.00-5 wheel and tire, kg m^2 (see above)."""
    crown = 0.45 * _annulus_r2(0.160, OUTER_RADIUS_M)
    sidewall = 0.35 * _annulus_r2(0.075, 0.160)
    bead = 0.20 * _annulus_r2(RIM_RADIUS_M, RIM_RADIUS_M + 0.0085)
    casing = CASING_MASS_KG * (crown + sidewall + bead)
    # the tube is a thin toroidal shell filling the cavity: mean r^2 = R_c^2 + 1.5 a^2
    centre, minor = 0.5 * (RIM_RADIUS_M + 0.170), 0.5 * (0.170 - RIM_RADIUS_M)
    tube = TUBE_MASS_KG * (centre ** 2 + 1.5 * minor ** 2)
    wheel = WHEEL_MASS_KG * WHEEL_RADIUS_OF_GYRATION_M ** 2
    i_pt = casing + tube
    i_pw = i_pt + wheel
    mass = CASING_MASS_KG + TUBE_MASS_KG + WHEEL_MASS_KG
    return i_pw, i_pt, {'casing': casing, 'tube': tube, 'wheel': wheel, 'mass_kg': mass,
                        'radius_of_gyration_m': math.sqrt(i_pw / mass)}


def _round_sig(value, digits=3):
    if value == 0:
        return 0.0
    return float(f'{value:.{digits}g}')


I_PW, I_PT, _ = polar_inertias()
_INERTIA_NOTE = ('5.00-5 casing 3.2 kg, tube 0.5 kg, wheel 1.6 kg (masses estimated, '
                 'dimensions from Goodyear data; scripts/identify_parameters.py polar_inertias)')

# name: (value, provenance). Estimates for a ~1100 kg four-seat single (Cessna 172 class)
# with a 5.00-5 nose tire.
ESTIMATES = {
    'aircraft_mass_kg': (1100.0, 'estimate: MTOW of a four-seat light single (C172 class)'),
    'nose_gear_load_fraction': (0.2, 'paper, section 2: 20 % of the take-off weight'),
    'unsprung_mass_kg': (8.0, 'estimate: 5.00-5 wheel, tire and tube 5.3 kg (see I_pw) '
                              'plus fork and axle'),
    'wheel_radius_m': (0.18, 'estimate: 5.00-5 tire, outside diameter 0.347-0.361 m '
                             '(Goodyear data)'),
    'tire_vertical_stiffness_n_per_m': (1.5e5, 'estimate: 5.00-5 tire at about 2 bar'),
    'tire_vertical_damping_n_s_per_m': (150.0, 'estimate: lightly damped tire'),
    'strut_stiffness_n_per_m': (3.0e4, 'estimate: oleo-pneumatic nose strut near static'),
    'strut_damping_n_s_per_m': (1500.0, 'estimate: mid-range strut damping'),
    'attachment_vertical_arm_m': (0.5, 'estimate: mid-range'),
    'attachment_lateral_arm_m': (0.0, 'estimate: symmetric fork, wheel centre in the plane '
                                      'of the strut axis (the A tau psi terms vanish)'),
    'wheel_polar_inertia_kg_m2': (
        _round_sig(I_PW, 2), 'estimate: everything spinning on the axle (wheel, bearings, '
                             'tire, tube), radius of gyration 0.66 R; ' + _INERTIA_NOTE),
    'tire_polar_inertia_kg_m2': (
        _round_sig(I_PT, 2), 'estimate: the deforming part of I_pw (tire casing and tube), '
                             'not an addition to it; ' + _INERTIA_NOTE),
    'tire_c1_n_per_rad': (0.0, 'estimate: cornering stiffness proportional to load'),
    'gyroscopic_tilting': (True, 'paper: model with gyroscopic couples'),
    'gyroscopic_swivelling': (True, 'paper: model with gyroscopic couples'),
    'gyroscopic_vertical': (True, 'paper: model with gyroscopic couples'),
    # beyond the paper (issue 7): the saturating tire and the strut's nonlinearities
    'tire_law': ('magic_formula', "estimate: a real tire saturates at mu F_z (the paper's cubic "
                                  'eq (10) reverses beyond 15.5 deg); paper_cubic reproduces the '
                                  'paper'),
    'tire_friction_coefficient': (0.8, 'estimate: mean maximum tire friction on dry '
                                       'portland-cement concrete, about 0.8 independent of speed '
                                       'and load (NASA TR R-20, Sawyer and Kolnick 1959)'),
    'tire_shape_factor': (1.3, 'estimate: typical Magic Formula side-force shape factor '
                               '(Pacejka, Tire and Vehicle Dynamics): peak mu F_z at B alpha = '
                               'tan(pi / 2C) = 2.6, at least sin(C pi / 2) = 0.89 mu F_z at '
                               '90 deg'),
    'torsional_freeplay_rad': (0.0, 'estimate: none (a torque link without wear); Besselink 2000 '
                                    'studies freeplay of about 0.1-1 deg'),
    'torsional_freeplay_smoothing_rad': (1e-3, 'estimate: rounding width of the freeplay '
                                               'corners, small against any studied freeplay'),
    'torsional_friction_moment_nm': (0.0, 'estimate: none (dry friction off)'),
    'torsional_friction_smoothing_rad_s': (0.1, 'estimate: regularisation of dry friction, keeps '
                                                'M_f / (w_r I_z) within RK4 stability at 1 ms '
                                                'for M_f up to 90 N m'),
}

#: The cubic tire law F_R = K_1 alpha + K_3 alpha^3 (eq 10) peaks at this slip angle at the
#: nominal load: c_3 = -K_1 / (3 alpha^2), derived from the identified c_2 (linear results do
#: not depend on it).
PEAK_SLIP_RAD = 0.15
DERIVED = 'tire_c3_n_per_rad3'

# Searched parameters, in plausible range (log-uniform search space).
IDENTIFIED = ['torsional_stiffness_nm_per_rad', 'torsional_damping_nm_s_per_rad',
              'yaw_inertia_kg_m2', 'bending_stiffness_nm_per_rad',
              'bending_damping_nm_s_per_rad', 'bending_inertia_kg_m2', 'gear_length_m',
              'tire_c2_per_rad', 'relaxation_length_m', 'contact_patch_length_m',
              'caster_length_m', 'rake_angle_rad']
#: Parameter tuned last, by root finding, to put the critical velocity on 61 km/h.
TUNED = 'torsional_damping_nm_s_per_rad'
#: The global stage's optimum (seed SEED, MAXITER generations), rounded to three significant
#: figures: the start of the local stage. ``python scripts/identify_parameters.py`` prints it.
GLOBAL_OPTIMUM = {
    'torsional_stiffness_nm_per_rad': 2020.0,
    'torsional_damping_nm_s_per_rad': 5.36,
    'yaw_inertia_kg_m2': 0.548,
    'bending_stiffness_nm_per_rad': 40600.0,
    'bending_damping_nm_s_per_rad': 29.2,
    'bending_inertia_kg_m2': 9.55,
    'gear_length_m': 0.408,
    'tire_c2_per_rad': 17.3,
    'relaxation_length_m': 0.192,
    'contact_patch_length_m': 0.0361,
    'caster_length_m': 0.0237,
    'rake_angle_rad': 0.0972,
}

#: Margins demanded by the search, 1/s: damping without gyroscopic couples, decay at 10 m/s
#: and just below the critical velocity, growth at 30 m/s, just above it and up to 60 m/s.
MARGIN_NO_GYRO = 1.0
MARGIN_FIG3 = 1.0
MARGIN_NEAR_ONSET = 0.3
MARGIN_ABOVE = 0.3
#: Smallest participation of psi in the mode that goes unstable at the critical velocity
#: (against delta; fast_stability.onset_modes): the paper's shimmy is torsion-led (Fig 3).
MIN_TORSIONAL_SHARE = 0.55
#: Smallest relative fall of the critical velocity per step of the mass and inertia curves.
MARGIN_MASS = 0.005
MARGIN_WHEEL = 0.01
#: Smallest fall of the 30 m/s growth rate per GEAR_STEP_M of gear length, 1/s.
MARGIN_GEAR_LENGTH = 0.004
GEAR_STEP_M = 0.02
SEARCH_GRID_M_S = np.arange(1.0, 60.5, 1.0)
LONG_GRID_M_S = np.concatenate([np.arange(1.0, 60.0, 2.0), np.arange(60.0, 150.1, 5.0)])
NO_GYRO_GRID_M_S = np.concatenate([np.arange(0.5, 40.0, 0.5), np.arange(40.0, 150.1, 2.0)])
#: Curves demanded by the search, a little wider than the stated trend ranges.
MASS_FACTORS = np.linspace(0.65, 1.55, 7)
WHEEL_FACTORS = np.linspace(0.2, 1.6, 8)
GEAR_LENGTHS_M = np.arange(paper.GEAR_LENGTH_TREND_RANGE_M[0] - GEAR_STEP_M,
                           paper.GEAR_LENGTH_TREND_RANGE_M[1] + 1e-9, GEAR_STEP_M)
SEED = 20231103
MAXITER = 150
POPSIZE = 10
SHRINK = 0.02   # keep the global stage 2 % (of log range) away from the plausible-range edges


def _bounds(name):
    lo, hi = field_info(name)['plausible']
    if name == 'gear_length_m':   # leave room for the +0.2 m study inside the range
        hi = hi - paper.GEAR_LENGTH_INCREASE_M
    return lo, hi


def _log_bounds(name):
    lo, hi = (math.log(b) for b in _bounds(name))
    pad = SHRINK * (hi - lo)
    return lo + pad, hi - pad


def _base():
    """The shipped file with the estimates applied (keeps fields this script does not own)."""
    return load_parameters(SHIPPED_FILE).replace(
        **{n: v for n, (v, _) in ESTIMATES.items()})


BASE = _base()


def _params(values):
    return BASE.replace(**dict(zip(IDENTIFIED, (float(v) for v in values))))


def _onset(params, grid=SEARCH_GRID_M_S):
    c = model.pack(params)
    curve = stability._abscissa_curve(grid, c)
    above = np.flatnonzero(curve > 0)
    if above.size == 0:
        return None
    i = int(above[0])
    if i == 0:
        return float(grid[0])
    return brentq(lambda v: stability._eigenvalues(v, c).real.max(), grid[i - 1], grid[i],
                  xtol=1e-4)


def _hinge(value):
    return max(0.0, value) ** 2


def _falls(values, margin):
    """Penalty of a curve that does not fall by ``margin`` at every step."""
    return sum(_hinge(b - a + margin) for a, b in zip(values, values[1:]))


def _gear_growth(p, lengths):
    return [stability.spectral_abscissa(p.replace(gear_length_m=float(x)),
                                        [paper.GEAR_LENGTH_STUDY_SPEED_M_S])[0]
            for x in lengths]


def _targets(p):
    """(critical velocity, penalty of findings 1-3 with their margins); vc None: no onset."""
    vc = _onset(p)
    if vc is None:
        return None, 1e3 + stability.spectral_abscissa(p, [SEARCH_GRID_M_S[-1]])[0] ** 2
    pen = 100.0 * (vc / TARGET_M_S - 1.0) ** 2
    off = stability.spectral_abscissa(p.with_gyroscopic(False), NO_GYRO_GRID_M_S).max()
    pen += _hinge(off + MARGIN_NO_GYRO)
    above = np.arange(math.ceil(1.15 * vc), 60.5, 2.0)
    g = stability.spectral_abscissa(p, [paper.STABLE_SPEED_M_S, paper.UNSTABLE_SPEED_M_S,
                                        0.9 * vc, 1.1 * vc, *above])
    pen += _hinge(g[0] + MARGIN_FIG3) + _hinge(MARGIN_FIG3 - g[1])
    pen += _hinge(g[2] + MARGIN_NEAR_ONSET) + _hinge(MARGIN_NEAR_ONSET - g[3])
    pen += sum(_hinge(MARGIN_ABOVE - x) for x in g[4:])
    share = fast_stability.onset_modes(model.pack(p)[None, :], np.array([vc]))[0, 1]
    pen += 10.0 * _hinge(MIN_TORSIONAL_SHARE - share)
    return vc, pen


def cost(values):
    """Penalty of a candidate (values of IDENTIFIED): zero when every target holds."""
    p = _params(values)
    vc, pen = _targets(p)
    if vc is None:
        return pen
    heavy = [_onset(p.replace(aircraft_mass_kg=p.aircraft_mass_kg * f), LONG_GRID_M_S)
             for f in MASS_FACTORS]
    pen += 1e3 * _falls([(v or 200.0) / vc for v in heavy], MARGIN_MASS)
    light = [_onset(p.replace(wheel_polar_inertia_kg_m2=p.wheel_polar_inertia_kg_m2 * f),
                    LONG_GRID_M_S) for f in WHEEL_FACTORS]
    pen += 1e3 * _falls([(v or 200.0) / vc for v in light], MARGIN_WHEEL)
    pen += 1e3 * _falls(_gear_growth(p, GEAR_LENGTHS_M), MARGIN_GEAR_LENGTH)
    # prefer typical values: a weak pull towards the middle of each range (log scale)
    for name, v in zip(IDENTIFIED, values):
        lo, hi = (math.log(b) for b in _bounds(name))
        pen += 1e-4 * ((2.0 * math.log(v) - lo - hi) / (hi - lo)) ** 2
    return pen


def global_stage(maxiter=MAXITER, verbose=True):
    """Seeded differential evolution; return its optimum rounded to three significant figures."""
    t0 = time.perf_counter()
    result = differential_evolution(
        lambda x: cost(np.exp(x)), [_log_bounds(n) for n in IDENTIFIED], seed=SEED,
        maxiter=maxiter, popsize=POPSIZE, tol=1e-10, polish=False, init='sobol', workers=1)
    if verbose:
        print(f'global stage: cost {result.fun:.4e} after {result.nit} generations, '
              f'{result.nfev} evaluations, {time.perf_counter() - t0:.1f} s')
    return {n: _round_sig(math.exp(x)) for n, x in zip(IDENTIFIED, result.x)}


def _lattice_step(value, direction):
    """The next three-significant-figure value up (+1) or down (-1) from ``value``."""
    exponent = math.floor(math.log10(abs(value))) - 2
    unit = 10.0 ** exponent
    if direction < 0 and math.isclose(value, 100.0 * unit):   # 1.00e.. -> 9.99e..-1
        unit /= 10.0
    return _round_sig(value + direction * unit)


def local_stage(start, verbose=True, max_sweeps=100):
    """Deterministic compass search on the three-significant-figure lattice from ``start``.

    Each sweep visits the identified parameters in order; for each it tries one lattice step
    down and up (inside the plausible range), and in an improving direction keeps doubling
    the step while the cost falls. It stops after a sweep in which no step improved: then no
    single lattice step of any parameter lowers the cost.
    """
    t0 = time.perf_counter()
    current = {n: _round_sig(start[n]) for n in IDENTIFIED}
    best = cost([current[n] for n in IDENTIFIED])
    evaluations = moves = sweeps = 0

    def evaluate(name, value):
        nonlocal evaluations
        lo, hi = _bounds(name)
        if not lo <= value <= hi:
            return math.inf
        evaluations += 1
        return cost([value if n == name else current[n] for n in IDENTIFIED])

    while sweeps < max_sweeps:
        sweeps += 1
        improved = False
        for name in IDENTIFIED:
            for direction in (-1, 1):
                steps, value = 1, _lattice_step(current[name], direction)
                c = evaluate(name, value)
                if c >= best:
                    continue
                while c < best:
                    current[name], best, moves = value, c, moves + 1
                    steps *= 2
                    value = current[name]
                    for _ in range(steps):
                        value = _lattice_step(value, direction)
                    c = evaluate(name, value)
                improved = True
                break
        if not improved:
            break
    if verbose:
        print(f'local stage: cost {best:.4e} after {moves} moves in {sweeps} sweeps, '
              f'{evaluations} evaluations, {time.perf_counter() - t0:.1f} s')
    return current


class TuningError(ValueError):
    """The critical velocity cannot be tuned onto 61 km/h inside TUNED's plausible range."""


def tune(values):
    """Tune TUNED by Brent's method to the critical velocity of 61 km/h (five figures)."""
    def miss(x):
        vc = stability.critical_velocity(_params([values[n] if n != TUNED else x
                                                  for n in IDENTIFIED]))
        return (vc.speed_m_s if vc.found else 1e3) - TARGET_M_S

    lo, hi = _bounds(TUNED)
    ends = miss(lo), miss(hi)
    if ends[0] * ends[1] > 0.0:
        raise TuningError(f'{TUNED} cannot put the critical velocity on 61 km/h inside '
                          f'[{lo:g}, {hi:g}]: it misses by {ends[0]:+.3f} and {ends[1]:+.3f} '
                          'm/s at the ends')
    return dict(values, **{TUNED: _round_sig(brentq(miss, lo, hi, xtol=1e-7), 5)})


def identify(start=None, maxiter=MAXITER, verbose=True, must_tune=True):
    """Both stages (or the local stage only, from ``start``) and the tuning.

    Returns (params, provenance by name for the fields this script owns). With
    ``must_tune`` False a failed tuning is printed and the searched value kept.
    """
    if start is None:
        start = global_stage(maxiter, verbose)
        if verbose:
            print('GLOBAL_OPTIMUM = {')
            for n in IDENTIFIED:
                print(f"    '{n}': {start[n]!r},")
            print('}')
    values = local_stage(start, verbose)
    try:
        values = tune(values)
    except TuningError as exc:
        if must_tune:
            raise
        print(f'tuning failed: {exc}')
    params = _params([values[n] for n in IDENTIFIED])
    k1 = params.cornering_stiffness_n_per_rad
    params = params.replace(**{DERIVED: -_round_sig(k1 / (3.0 * PEAK_SLIP_RAD ** 2))})
    provenance = {n: p for n, (_, p) in ESTIMATES.items()}
    peak = 2.0 * k1 * PEAK_SLIP_RAD / 3.0 / params.nominal_tire_load_n
    provenance[DERIVED] = (f'estimate: lateral force peaks at {PEAK_SLIP_RAD:g} rad '
                           f'({math.degrees(PEAK_SLIP_RAD):.1f} deg) at the nominal load, '
                           f'c_3 = -K_1/(3 x {PEAK_SLIP_RAD:g}^2): {peak:.2f} F_z0')
    for n in IDENTIFIED:
        provenance[n] = ('identified: against findings 1-3 and the trends of 4-6 over their '
                         'ranges (scripts/identify_parameters.py)')
    provenance[TUNED] = ('identified: then tuned by root finding to the critical velocity '
                         'of 61 km/h (finding 1)')
    return params, provenance


# How far down the gear-length trend can reach (docs/default_gear.md) -------------------------

def peak_gear_length(params, lengths=np.arange(0.2, 1.0 + 1e-9, 0.005)):
    """The gear length at which the 30 m/s growth rate of ``params`` peaks, m."""
    return float(lengths[int(np.argmax(_gear_growth(params, lengths)))])


def demand_gear_trend_from(length_m):
    """Make the search demand the 30 m/s growth rate falling from ``length_m`` (not 0.4 m)."""
    global GEAR_LENGTHS_M
    GEAR_LENGTHS_M = np.arange(length_m - GEAR_STEP_M,
                               paper.GEAR_LENGTH_TREND_RANGE_M[1] + 1e-9, GEAR_STEP_M)


# The parameter file -------------------------------------------------------------------

_LINE = re.compile(r'^(?P<name>[a-z0-9_]+):\s*(?P<value>[^#]*?)\s*#\s*(?P<comment>.*?)\s*$')
_UNIT_SYMBOL = re.compile(r'^\[[^\]]*\][^;]*;\s*')


def read_provenance(path=SHIPPED_FILE):
    """Return {name: provenance} from the line comments of a parameter file.

    A comment in this script's form, ``[unit] symbol; provenance``, gives its provenance;
    any other comment is taken whole.
    """
    out = {}
    for line in Path(path).read_text(encoding='utf-8').splitlines():
        match = _LINE.match(line)
        if match:
            out[match['name']] = _UNIT_SYMBOL.sub('', match['comment'], count=1)
    return out


def read_value_texts(path=SHIPPED_FILE):
    """Return {name: value as written} of a parameter file."""
    out = {}
    for line in Path(path).read_text(encoding='utf-8').splitlines():
        match = _LINE.match(line)
        if match:
            out[match['name']] = match['value']
    return out


def read_section_comments(path=SHIPPED_FILE):
    """Return {name: comment lines} of whole-line comments just above a field (not the header)."""
    out, pending, seen_field = {}, [], False
    for line in Path(path).read_text(encoding='utf-8').splitlines():
        match = _LINE.match(line)
        if line.startswith('#'):
            pending.append(line)
        elif match:
            if pending and seen_field:
                out[match['name']] = pending
            pending, seen_field = [], True
        else:
            pending = []
    return out


def _yaml_value(name, value):
    if is_switch(name) or isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return value
    text = repr(float(value))
    if 'e' in text and '.' not in text.split('e')[0]:
        mantissa, exponent = text.split('e')
        text = f'{mantissa}.0e{exponent}'
    return text


def write_yaml(params, provenance, path):
    """Write every field of ``params``, each with its unit, symbol and provenance.

    A field without an entry in ``provenance`` keeps the provenance of the shipped file; the
    shipped file's whole-line comments above a field (after the header) are kept, and so is
    the written form of every unchanged value.
    """
    kept = read_provenance()
    lines = ['# Light-aircraft single-wheel nose gear for the 5-DOF shimmy model of',
             '# "Effect of Gyroscopic Couple on Aircraft Landing Gear Shimmy" (DSJ 2023).',
             '# Written by scripts/identify_parameters.py --write; SI units, radians.',
             '# Each value: unit, symbol, and provenance (estimate, or identified and against',
             "# which target). Replace the values with the paper's Table 1 if you have it.",
             '# Findings 4-6 hold as trends over a range: MTOW x0.7-x1.5, I_pw x0.25-x1.5,',
             '# l_g 0.4-1.0 m (not from 0.3 m: see shimmy_ros/core/analysis/paper.py).',
             '']
    sections, texts = read_section_comments(), read_value_texts()
    for f in dataclasses.fields(params):
        lines.extend(sections.get(f.name, []))
        info = field_info(f.name)
        note = provenance.get(f.name, kept.get(f.name, 'default of GearParameters'))
        value = getattr(params, f.name)
        text = texts.get(f.name)
        if text is None or yaml.safe_load(text) != value:    # unchanged values keep their form
            text = _yaml_value(f.name, value)
        lines.append(f'{f.name}: {text}  # [{info["unit"]}] {info["symbol"]}; {note}')
    Path(path).write_text('\n'.join(lines) + '\n', encoding='utf-8')


def print_findings(params):
    """Print the six findings, the three trends and key figures; return all passed."""
    findings = paper.check_findings(params)
    trends = paper.check_trends(params)
    vc = stability.critical_velocity(params.with_gyroscopic(True))
    print(f'critical velocity with gyroscopic couples: {vc.describe()}')
    off = params.with_gyroscopic(False)
    for switch in ('gyroscopic_tilting', 'gyroscopic_swivelling', 'gyroscopic_vertical'):
        alone = stability.critical_velocity(off.replace(**{switch: True}),
                                            (0.5, paper.SPEED_LIMIT_M_S))
        print(f'  {switch.split("_")[1]} couple alone: {alone.describe()}')
    print(f'cornering stiffness K1 = {params.cornering_stiffness_n_per_rad:.0f} N/rad, '
          f'nominal load F_z0 = {params.nominal_tire_load_n:.0f} N')
    for f in findings:
        print(f'  [{"PASS" if f.passed else "FAIL"}] {f.number}. {f.claim}\n         {f.detail}')
    for t in trends:
        print(f'  [{"PASS" if t.monotonic else "FAIL"}] trend {t.number}: {t.claim}')
        for line in t.lines():
            print(f'         {line}')
    outside = outside_plausible_range(params)
    print('every value inside its plausible range' if not outside
          else f'OUTSIDE the plausible range: {", ".join(outside)}')
    return all(f.passed for f in findings) and all(t.monotonic for t in trends) \
        and not outside


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--write', action='store_true',
                        help=f'write config/{DEFAULT_GEAR_FILE_NAME} with provenance')
    parser.add_argument('--output', type=Path, metavar='PATH',
                        help='write the parameter file to PATH instead')
    parser.add_argument('--check', action='store_true',
                        help='do not search: print the findings of the shipped file')
    parser.add_argument('--local', action='store_true',
                        help='skip the global stage: local stage from GLOBAL_OPTIMUM')
    parser.add_argument('--gear-trend-from', type=float, metavar='M',
                        help='search demanding the gear-length trend from M (default 0.4 m); '
                        'prints where the curve of the result peaks (use with --output)')
    parser.add_argument('--maxiter', type=int, default=MAXITER,
                        help=f'generations of the global stage (default {MAXITER})')
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    if args.gear_trend_from is not None:
        if args.local or args.check or args.write:
            parser.error('--gear-trend-from runs both stages and writes only to --output')
        demand_gear_trend_from(args.gear_trend_from)
    if args.check:
        params = load_parameters(SHIPPED_FILE)
    else:
        if args.local and not GLOBAL_OPTIMUM:
            parser.error('GLOBAL_OPTIMUM is empty: run the global stage first')
        params, provenance = identify(GLOBAL_OPTIMUM if args.local else None, args.maxiter,
                                      must_tune=args.gear_trend_from is None)
        path = args.output or (SHIPPED_FILE if args.write else None)
        if path is not None:
            write_yaml(params, provenance, path)
            print(f'wrote {path}')
        for name in IDENTIFIED:
            print(f'  {name} = {getattr(params, name):g}')
    ok = print_findings(params)
    print(f'the 30 m/s growth rate peaks at l_g = {peak_gear_length(params):.3f} m')
    print(f'done in {time.perf_counter() - t0:.1f} s')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
