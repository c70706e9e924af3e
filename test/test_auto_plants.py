"""The other plants against AUTO-07p: towed wheel, Somieski type, Thota et al. 2009 (two).

Each plant has its own AUTO equation file ``auto/<plant>/<plant>.f90`` written from its
source's equations (sharing no code with ``shimmy_ros/core/plants/``); AUTO continues
straight rolling in speed (its Hopf points), the periodic orbits from one Hopf point
(collocation; the orbits at six listed speeds) and the Hopf curve through that point in
(V, p), with the codimension-two points it detects on it (GH, HH). Where AUTO is installed
this runs it live (``scripts/run_auto.py``); elsewhere it compares with the committed output
``auto/<plant>/auto_output.json`` (``python scripts/run_auto.py --plant P --write``, with its
provenance). ``SHIMMY_AUTO_ORACLE=committed`` forces the committed output.

Ours: Hopf points and curves from ``continuation.hopf``, codim-2 points from
``continuation.codim2``, limit cycles from ``continuation.cycles`` (shooting, RK4). Tolerances
(issue 22): Hopf speed and frequency 0.1 %, cycle amplitudes 1 %, codim-2 points 1 %.
"""

import hashlib
import json
import math
import os

import numpy as np
import pytest

from conftest import load_script
from shimmy_ros.core.analysis.continuation import chart, codim2, cycles, hopf
from shimmy_ros.core.plants import get

HOPF_TOL = 1e-3
AMPLITUDE_TOL = 1e-2
CODIM2_TOL = 1e-2
SPECIAL_POINT_TOL = 5e-3

RUNNER = load_script('scripts/run_auto.py')
PLANTS = sorted(RUNNER.PLANTS)
#: our cycle continuation's step for a plant (continue_branch's ds_max, max_points): on
#: thota2009_hopfdata (its 790 Hz lateral mode) the default step crawls, 300 points in 29 s
#: without reaching 27 m/s
OURS = {'thota2009_hopfdata': {'ds_max': 200.0, 'max_points': 60}}
_MODE = os.environ.get('SHIMMY_AUTO_ORACLE', 'live' if RUNNER.available() else 'committed')
_ORACLE = {}
_BRANCH = {}


def _oracle(plant):
    if plant not in _ORACLE:
        if _MODE == 'live':
            _ORACLE[plant] = RUNNER.run_plant_all(plant)
        else:
            _ORACLE[plant] = json.loads(RUNNER.plant_output(plant).read_text())
    return _ORACLE[plant]


def _rel(ours, theirs):
    return abs(ours - theirs) / abs(theirs)


def _plant(case):
    """(plant, the case's values: the shipped ones with its overrides)."""
    return get(RUNNER.case_plant(case)), RUNNER.plant_values(case)


def _system(case, parameter=None):
    p, values = _plant(case)
    return hopf.HopfSystem(p, values, parameter or p.numeric_parameters()[0])


def _branch(case):
    if case not in _BRANCH:
        p, values = _plant(case)
        auto = _oracle(case)['result']
        spec = RUNNER.PLANTS[case]
        _BRANCH[case] = cycles.continue_branch(
            p, values, auto['hopf']['speed_m_s'],
            (spec['speed_range_m_s'][0], spec['branch_limit_m_s']), **OURS.get(case, {}))
    return _BRANCH[case]


@pytest.mark.parametrize('plant', PLANTS)
def test_the_oracle_is_of_these_values_and_these_equations(plant):
    data = _oracle(plant)
    prov = data['provenance']
    values = dict({k: float(v) for k, v in get(RUNNER.case_plant(plant)).defaults().items()},
                  **RUNNER.PLANTS[plant].get('overrides', {}))
    assert prov['values'] == values and prov['values_sha256'] == RUNNER.values_sha256(values), \
        f'{plant} values changed: python scripts/run_auto.py --plant {plant} --write'
    eq = RUNNER.plant_equations(plant)
    assert prov['equations_sha256'] == hashlib.sha256(eq.read_bytes()).hexdigest()
    assert prov['auto_version'].startswith('AUTO-07p')
    committed = json.loads(RUNNER.plant_output(plant).read_text())['result']
    d = RUNNER.plant_dir(plant)
    assert (d / f'c.{plant}.eq').read_text() == committed['constants_equilibrium']
    assert (d / f'c.{plant}.po').read_text() == committed['constants_periodic']
    for i, text in enumerate(committed['constants_hopf_curve']):
        assert (d / f'c.{plant}.hb{i + 1}').read_text() == text
    if _MODE == 'live':          # the committed output is what AUTO computes today
        live = data['result']
        assert live['hopf']['speed_m_s'] == pytest.approx(committed['hopf']['speed_m_s'],
                                                          rel=1e-6)
        assert [c['psi_amplitude_rad'] for c in live['cycles']] == pytest.approx(
            [c['psi_amplitude_rad'] for c in committed['cycles']], rel=1e-5)


@pytest.mark.parametrize('plant', PLANTS)
def test_every_hopf_point_and_frequency_agrees_with_auto(plant):
    auto = _oracle(plant)['result']
    lo, hi = RUNNER.PLANTS[plant]['speed_range_m_s']
    system = _system(plant)
    p = float(system.values[system.parameter])
    ours = sorted(((h.speed_m_s, h) for h in (system.describe(u) for u in hopf.seeds(
        system, p, (lo, hi), 400))), key=lambda o: o[0])
    assert len(ours) == len(auto['hopf_points'])
    for (v, _), theirs in zip(ours, auto['hopf_points']):
        assert _rel(v, theirs['speed_m_s']) <= HOPF_TOL
    start = min(ours, key=lambda o: abs(o[0] - auto['hopf']['speed_m_s']))[1]
    assert _rel(start.frequency_hz, auto['hopf']['frequency_hz']) <= HOPF_TOL
    branch = _branch(plant)
    assert _rel(branch.hopf_speed_m_s, auto['hopf']['speed_m_s']) <= HOPF_TOL
    assert _rel(branch.hopf_frequency_hz, auto['hopf']['frequency_hz']) <= HOPF_TOL


@pytest.mark.parametrize('plant', PLANTS)
def test_cycle_amplitudes_agree_with_auto_at_six_speeds(plant):
    auto = _oracle(plant)['result']
    p, values = _plant(plant)
    branch = _branch(plant)
    listed = RUNNER.PLANTS[plant]['speeds_m_s']
    theirs = auto['cycles']
    assert sorted({round(c['speed_m_s'], 6) for c in theirs}) == sorted(listed)
    ours = cycles.cycles_at(p, values, branch, listed)
    assert len(ours) == len(theirs)
    for cyc in theirs:
        mine = min((c for c in ours if abs(c.speed_m_s - cyc['speed_m_s']) < 1e-6),
                   key=lambda c: abs(c.amplitude - cyc['psi_amplitude_rad']))
        assert _rel(mine.amplitude, cyc['psi_amplitude_rad']) <= AMPLITUDE_TOL, \
            (plant, cyc['speed_m_s'], mine.amplitude, cyc['psi_amplitude_rad'])
        assert _rel(mine.frequency_hz, cyc['frequency_hz']) <= HOPF_TOL
        assert mine.stable == cyc['stable'], (plant, cyc['speed_m_s'])
    # the same folds as AUTO, located to 0.5 %; no torus or period-doubling point on these
    assert len(branch.folds) == len(auto['folds'])
    for mine, theirs in zip(sorted(branch.folds, key=lambda c: c.speed_m_s),
                            sorted(auto['folds'], key=lambda c: c['speed_m_s'])):
        assert _rel(mine.speed_m_s, theirs['speed_m_s']) <= SPECIAL_POINT_TOL
        assert _rel(mine.amplitude, theirs['psi_amplitude_rad']) <= AMPLITUDE_TOL
    # and the same torus and period-doubling points
    for kind in ('torus', 'period_doubling'):
        mine = sorted(getattr(branch, kind), key=lambda c: c.speed_m_s)
        theirs = sorted(auto[kind], key=lambda c: c['speed_m_s'])
        assert len(mine) == len(theirs), (plant, kind, [c.speed_m_s for c in mine], theirs)
        for m, t in zip(mine, theirs):
            assert _rel(m.speed_m_s, t['speed_m_s']) <= SPECIAL_POINT_TOL
            assert _rel(m.amplitude, t['psi_amplitude_rad']) <= AMPLITUDE_TOL
    if plant == 'thota2009_fz168kn':    # subcritical Hopf: a fold, and two torus points
        assert len(auto['folds']) == 1 and len(auto['torus']) == 2


@pytest.mark.parametrize('plant', PLANTS)
def test_the_hopf_curve_agrees_with_auto_along_its_length(plant):
    # AUTO's two-parameter continuation of the Hopf point (ISW=2) in (V, p): at every tenth
    # of its points, our Hopf point at AUTO's p near AUTO's V (not where p turns)
    auto = _oracle(plant)['result']['hopf_curve']
    system = _system(plant, auto['parameter'])
    pts = [q for part in (auto['forward'], auto['backward']) for q in part]
    ps = np.array([q['parameter'] for q in pts])
    span = ps.max() - ps.min()
    compared = 0
    for q in pts[::max(1, len(pts) // 40)]:
        if min(q['parameter'] - ps.min(), ps.max() - q['parameter']) < 0.02 * span:
            continue
        v, p = q['speed_m_s'], q['parameter']
        vals, vecs = np.linalg.eig(system.matrix(v, p))
        k = int(np.argmin(np.where(vals.imag > hopf.OMEGA_MIN_RAD_S, np.abs(vals.real),
                                   np.inf)))
        u = hopf.hopf_point_at(system, p, v, float(vals[k].imag), vecs[:, k])
        assert u is not None, (plant, v, p)
        mine = system.describe(u)
        assert _rel(mine.speed_m_s, v) <= HOPF_TOL, (plant, v, p, mine.speed_m_s)
        compared += 1
    assert compared >= 10


_LOOP = []


def _thota_loop():
    """The torsional Hopf loop of thota2009 in (V, F_z) through AUTO's start point."""
    if not _LOOP:
        auto = _oracle('thota2009')['result']
        chart = RUNNER.PLANTS['thota2009']['chart']
        p, values = _plant('thota2009')
        system = hopf.HopfSystem(p, values, chart['parameter'])
        seed = min(hopf.seeds(system, values[chart['parameter']], chart['speed_range_m_s']),
                   key=lambda u: abs(u[0] * hopf.SPEED_SCALE_M_S - auto['hopf']['speed_m_s']))
        curve = hopf.continue_curve(system, seed, (chart['speed_range_m_s'], chart['range']),
                                    max_points=2000)
        curve.codim2 = codim2.locate(system, curve)
        _LOOP.append(curve)
    return _LOOP[0]


def test_thota_codim2_points_agree_with_auto():
    # Thota et al. 2009 model (5d.f values) in (V, F_z): AUTO's GH (Bautin) and HH points on
    # the torsional Hopf loop; ours located on our curves (codim2.locate)
    plant = 'thota2009'
    auto = _oracle(plant)['result']
    # the torsional loop through the Hopf point AUTO continued (HH: a second pair crosses)
    curve = _thota_loop()
    assert curve.end == 'closed'
    ours = curve.codim2
    kinds = sorted(c['kind'] for c in auto['codim2'])
    assert kinds == ['GH', 'GH', 'HH', 'HH']
    for theirs in auto['codim2']:
        mine = [c for c in ours if c.kind == theirs['kind']
                and _rel(c.speed_m_s, theirs['speed_m_s']) <= CODIM2_TOL
                and _rel(c.parameter, theirs['parameter']) <= CODIM2_TOL]
        assert mine, (theirs, [(c.kind, c.speed_m_s, c.parameter) for c in ours])
    assert math.isfinite(auto['hopf_curve_cpu_s'])


def test_thota_fold_of_cycles_curve_agrees_with_auto():
    # the fold-of-cycles curve in (V, F_z) born at the Bautin point (GH, 164.0 kN): AUTO's
    # fold on the branch from the first Hopf point at each load, ours (cycles.fold_curve)
    case = 'thota2009_fz168kn'
    auto = _oracle(case)['result']['fold_curve']
    p, values = _plant(case)
    pick = auto['points']
    ours = cycles.fold_curve(p, values, auto['parameter'], [q['parameter'] for q in pick],
                             (0.5, 20.0), max_points=40)
    assert len(pick) >= 3
    speeds = []
    for mine, theirs in zip(ours, pick):
        assert _rel(mine.hopf_speed_m_s, theirs['hopf_speed_m_s']) <= HOPF_TOL
        assert _rel(mine.speed_m_s, theirs['fold_speed_m_s']) <= SPECIAL_POINT_TOL
        assert _rel(mine.amplitude, theirs['psi_amplitude_rad']) <= AMPLITUDE_TOL
        assert mine.speed_m_s < mine.hopf_speed_m_s      # subcritical: the fold is below
        speeds.append(mine.speed_m_s)
    # the fold moves away from the Hopf point with the load (it is born at GH, 8.91 m/s)
    gaps = [m.hopf_speed_m_s - m.speed_m_s for m in ours]
    assert gaps == sorted(gaps)


def test_chart_fold_curves_start_at_the_bautin_points_on_their_subcritical_side():
    # shimmy_stability --chart-folds: from each GH point of the chart, the fold curve on the
    # side where the Hopf point is subcritical (the lower GH: higher loads, the fold below the
    # Hopf speed and moving away from it, as AUTO's fold curve above)
    p, values = _plant('thota2009')
    spec = RUNNER.PLANTS['thota2009']['chart']
    loop = _thota_loop()
    box = chart.Chart(p.name, spec['parameter'], 'N', spec['speed_range_m_s'], spec['range'],
                      [loop], np.zeros(1), np.zeros(1), np.zeros((1, 1), dtype=int), ['stable'])
    folds = chart.fold_curves(box, p, values, count=1, max_points=40)
    gh = sorted((c for c in loop.codim2 if c.kind == 'GH'), key=lambda c: c.speed_m_s)
    assert len(folds) == 2
    low = min(folds, key=lambda f: f[0].speed_m_s)
    assert low[0].speed_m_s == gh[0].speed_m_s and low[0].parameter == gh[0].parameter
    assert len(low) == 2 and low[1].parameter > gh[0].parameter
    assert gh[0].speed_m_s < low[1].speed_m_s < low[1].hopf_speed_m_s


def _vertex(x, y):
    """(x, y) at the extremum of the least-squares parabola y(x) through the points."""
    a, b, c = np.polyfit(x, y, 2)
    x0 = -b / (2.0 * a)
    return x0, float(np.polyval([a, b, c], x0))


def test_hopfdata_loop_turns_where_auto_and_hopfdata_m_say():
    # thota2009_hopfdata's torsional Hopf loop in (V, F_z), AUTO's ISW=2 continuation: its
    # slowest and fastest points (V extremes, a parabola V(F_z) through the 4 AUTO points
    # beside the extreme one) and its load range (F_z extremes, F_z(V)); ours: our Hopf speed
    # at the same 4 loads (Newton at fixed F_z), the same parabola. Both to 0.5 %, and AUTO's
    # to the Toolbox file hopfdata.m (data2 labels 40 and 23, its extreme rows)
    case = 'thota2009_hopfdata'
    auto = _oracle(case)['result']
    assert [round(h['speed_m_s'], 4) for h in auto['hopf_points'][:2]] == [26.8724, 34.6303]
    curve = auto['hopf_curve']
    system = _system(case, curve['parameter'])
    parts = [(np.array([q['speed_m_s'] for q in part]), np.array([q['parameter'] for q in part]))
             for part in (curve['forward'], curve['backward'])]
    published = {('V', min): (20.1979, 36043.4), ('V', max): (363.654, 28706.6),
                 ('F', min): (8666.51, None), ('F', max): (51200.0, None)}
    for (axis, pick), (value, at) in published.items():
        v, f, k = pick(((v, f, k) for v, f in parts
                        for k in range(2, len(v) - 2)),
                       key=lambda o: (o[0] if axis == 'V' else o[1])[o[2]])
        near = [k - 2, k - 1, k + 1, k + 2]
        mine = []
        for i in near:
            vals, vecs = np.linalg.eig(system.matrix(v[i], f[i]))
            j = int(np.argmin(np.where(vals.imag > 1.0, np.abs(vals.real), np.inf)))
            u = hopf.hopf_point_at(system, f[i], v[i], float(vals[j].imag), vecs[:, j])
            assert u is not None, (axis, v[i], f[i])
            mine.append(system.describe(u).speed_m_s)
        if axis == 'V':
            f_auto, v_auto = _vertex(f[near], v[near])
            f_mine, v_mine = _vertex(f[near], np.array(mine))
            assert _rel(v_mine, v_auto) <= SPECIAL_POINT_TOL, (pick, v_mine, v_auto)
            assert _rel(f_mine, f_auto) <= SPECIAL_POINT_TOL, (pick, f_mine, f_auto)
            assert _rel(v_auto, value) <= 1e-4 and _rel(f_auto, at) <= 1e-4
        else:
            v_auto, f_auto = _vertex(v[near], f[near])
            v_mine, f_mine = _vertex(np.array(mine), f[near])
            assert _rel(f_mine, f_auto) <= SPECIAL_POINT_TOL, (pick, f_mine, f_auto)
            assert _rel(v_mine, v_auto) <= SPECIAL_POINT_TOL, (pick, v_mine, v_auto)
            assert _rel(f_auto, value) <= 1e-4
