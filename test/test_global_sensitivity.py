"""Global sensitivity (study ``sensitivity:``): Sobol' indices against closed forms, Morris.

* Ishigami function (Ishigami & Homma 1990, with a = 7, b = 0.1 on [-pi, pi]^3): its
  variance and partial variances in closed form (Sobol' & Levitan 1999, Comput. Phys.
  Commun. 117, 52-61; Saltelli et al. 2008, Global Sensitivity Analysis: The Primer,
  sec. 4.9): V = a^2/8 + b pi^4/5 + b^2 pi^8/18 + 1/2, V_1 = (1 + b pi^4/5)^2 / 2,
  V_2 = a^2/8, V_3 = 0, V_T3 = 8 b^2 pi^8 / 225, V_T1 = V_1 + V_T3, V_T2 = V_2.
* Morris on a linear function: every elementary effect is exact, mu* = |c_j| / 2 for a
  parameter uniform on [0, 1] (a step moves a quantile by 1/2), sigma = 0.
* The gear at 2 % tolerances (near-linear there): first-order indices sum to at most 1
  within their intervals, and their ranking and size follow the elasticities e_j
  (linear model: S_j = e_j^2 / sum e^2 for equal relative tolerances).
"""

import json
import math

import numpy as np
import pytest

from shimmy_ros.core.study import execution, global_sensitivity as gs, report, results
from shimmy_ros.core.study import sampling, spec as study_spec
from shimmy_ros.core.study.options import SpecError
from shimmy_ros.tools import study_cli

A, B = 7.0, 0.1
PI = math.pi
V = A ** 2 / 8 + B * PI ** 4 / 5 + B ** 2 * PI ** 8 / 18 + 0.5
V1 = 0.5 * (1 + B * PI ** 4 / 5) ** 2
V2 = A ** 2 / 8
VT3 = 8 * B ** 2 * PI ** 8 / 225
ISHIGAMI_S1 = {'x1': V1 / V, 'x2': V2 / V, 'x3': 0.0}
ISHIGAMI_ST = {'x1': (V1 + VT3) / V, 'x2': V2 / V, 'x3': VT3 / V}


def _uniform(name, lo, hi):
    return sampling.Distribution(name, 'uniform', 0.5 * (lo + hi), 0.5 * (hi - lo),
                                 -math.inf, math.inf, True, True)


def _design(method, samples, dists, bootstrap=200, seed=11, levels=4):
    return gs.Design(method, samples, seed, tuple(dists), 'y', bootstrap, 0.95, levels)


def _ishigami(x):
    return np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])


def test_closed_form_of_the_ishigami_indices_matches_the_literature_values():
    # Tabulated to 4 digits in the Primer (Table 4.5 area): S1 0.3139, S2 0.4424, ST3 0.2437
    assert ISHIGAMI_S1['x1'] == pytest.approx(0.3139, abs=1e-4)
    assert ISHIGAMI_S1['x2'] == pytest.approx(0.4424, abs=1e-4)
    assert ISHIGAMI_ST['x1'] == pytest.approx(0.5576, abs=1e-4)
    assert ISHIGAMI_ST['x3'] == pytest.approx(0.2437, abs=1e-4)


def test_sobol_indices_of_the_ishigami_function_within_0p02_of_exact():
    design = _design('sobol', 2048, [_uniform(f'x{i}', -PI, PI) for i in (1, 2, 3)])
    x = design.values(0, design.evaluations)
    assert x.shape == (2048 * 5, 3) and np.all(np.abs(x) <= PI)
    out = gs.analyze(design, _ishigami(x))
    by_name = {r['name']: r for r in out['parameters']}
    for name in ('x1', 'x2', 'x3'):
        assert by_name[name]['first_order'] == pytest.approx(ISHIGAMI_S1[name], abs=0.02)
        assert by_name[name]['total'] == pytest.approx(ISHIGAMI_ST[name], abs=0.02)
        # the bootstrap interval is a real interval that covers the exact value
        assert 0.0 < by_name[name]['total_conf'] < 0.1
        assert abs(by_name[name]['total'] - ISHIGAMI_ST[name]) <= by_name[name]['total_conf']
    assert gs.ranking(out) == ['x1', 'x2', 'x3']


def test_design_is_the_same_whatever_the_chunks():
    for method in ('sobol', 'morris'):
        design = _design(method, 37, [_uniform(f'x{i}', 0.0, 1.0) for i in range(4)])
        whole = design.values(0, design.evaluations)
        cut = np.vstack([design.values(a, min(a + 13, design.evaluations))
                         for a in range(0, design.evaluations, 13)])
        assert np.array_equal(whole, cut), method
        other = _design(method, 37, [_uniform(f'x{i}', 0.0, 1.0) for i in range(4)], seed=12)
        assert not np.array_equal(whole, other.values(0, other.evaluations))


def test_sobol_layout_is_salibs_a_ab_b():
    design = _design('sobol', 8, [_uniform(f'x{i}', 0.0, 1.0) for i in range(3)])
    x = design.values(0, design.evaluations).reshape(8, 5, 3)
    a, b = x[:, 0], x[:, 4]
    for j in range(3):
        expect = a.copy()
        expect[:, j] = b[:, j]
        assert np.array_equal(x[:, j + 1], expect)


def test_morris_elementary_effects_of_a_linear_function_are_exact():
    c = np.array([4.0, -2.0, 0.5, 0.0])
    design = _design('morris', 30, [_uniform(f'x{i}', 0.0, 1.0) for i in range(4)])
    x = design.values(0, design.evaluations)
    # every trajectory moves each factor once by a quantile step of 1/2
    steps = np.diff(x.reshape(30, 5, 4), axis=1)
    assert np.all(np.sum(steps != 0.0, axis=2) == 1)
    assert np.allclose(np.abs(steps[steps != 0.0]), 0.5)
    out = gs.analyze(design, x @ c)
    by_name = {r['name']: r for r in out['parameters']}
    for j, value in enumerate(c):
        assert by_name[f'x{j}']['mu_star'] == pytest.approx(abs(value) / 2, abs=1e-12)
        assert by_name[f'x{j}']['mu'] == pytest.approx(value / 2, abs=1e-12)
        assert by_name[f'x{j}']['sigma'] == pytest.approx(0.0, abs=1e-12)
    assert gs.ranking(out) == ['x0', 'x1', 'x2', 'x3']


def test_a_missing_output_value_gives_no_indices_and_says_why():
    design = _design('sobol', 4, [_uniform('x0', 0.0, 1.0), _uniform('x1', 0.0, 1.0)])
    y = np.ones(design.evaluations)
    y[3] = np.nan
    out = gs.analyze(design, y)
    assert out['parameters'] == [] and '1 of 16 samples' in out['note']
    out = gs.analyze(design, np.ones(design.evaluations))         # no variance at all
    assert out['parameters'] == [] and 'same for every sample' in out['note']


GEAR = {'torsional_stiffness_nm_per_rad': 2.6, 'bending_inertia_kg_m2': 2.0,
        'torsional_damping_nm_s_per_rad': 0.7, 'wheel_polar_inertia_kg_m2': 0.35,
        'aircraft_mass_kg': 0.23}         # |elasticity| of the default gear (docs/studies.md)


def _gear_spec(method='sobol', samples=256, **extra):
    section = {'method': method, 'samples': samples, 'seed': 5, 'bootstrap': 300,
               'parameters': {n: {'distribution': 'normal', 'tolerance_rel': 0.02}
                              for n in GEAR}}
    section.update(extra)
    return {'name': 'gear_sobol', 'sensitivity': section, 'quantities': ['critical_velocity']}


def test_gear_sobol_indices_sum_to_at_most_one_and_follow_the_elasticities(tmp_path):
    spec = study_spec.from_mapping(_gear_spec())
    assert spec.samples == 256 * 7 and spec.kind == 'sensitivity'
    run = execution.run_study(spec, tmp_path / 'a', execution.SerialExecutor, progress=False)
    summary = report.finish(spec, run, 0.0, figures=True)
    out = summary['global_sensitivity']
    rows = {r['name']: r for r in out['parameters']}
    conf = math.sqrt(sum(r['first_order_conf'] ** 2 for r in rows.values()))
    assert out['first_order_sum'] <= 1.0 + conf
    assert out['first_order_sum'] > 0.8              # near-linear: hardly any interaction
    elastic = {e['name']: e['elasticity'] for e in summary['elasticities']['elasticities']}
    e2 = {n: elastic[n] ** 2 for n in GEAR}
    assert sorted(GEAR, key=lambda n: -e2[n]) == list(GEAR)          # the pinned ranking
    assert gs.ranking(out, 'first_order') == list(GEAR)
    assert gs.ranking(out, 'total') == list(GEAR)
    for name in GEAR:         # the linear model's share of the variance, within the interval
        linear = e2[name] / sum(e2.values())
        assert abs(rows[name]['first_order'] - linear) <= rows[name]['first_order_conf'] + 0.01
        assert abs(rows[name]['total'] - linear) <= rows[name]['total_conf'] + 0.01
    assert any(p.endswith('global_sensitivity.png') for p in summary['figures'])
    assert any(p.endswith('tornado.png') for p in summary['figures'])
    assert json.loads((tmp_path / 'a' / results.SUMMARY).read_text())['global_sensitivity'] \
        == out


def test_gear_morris_screening_ranks_like_the_elasticities(tmp_path):
    spec = study_spec.from_mapping(_gear_spec('morris', 20))
    run = execution.run_study(spec, tmp_path / 'a', execution.SerialExecutor, progress=False)
    out = report.finish(spec, run, 0.0, figures=False)['global_sensitivity']
    assert out['evaluations'] == 20 * 6
    assert gs.ranking(out) == list(GEAR)
    # the same study in other chunks: the same samples, the same indices
    again = execution.run_study(spec, tmp_path / 'b', execution.SerialExecutor,
                                chunk_size=7, progress=False)
    first = results.read_results(tmp_path / 'a')
    second = results.read_results(again.directory)
    assert first.equals(second)
    assert gs.analyze(spec.design, second.column('critical_velocity_m_s').to_numpy()) == out


@pytest.mark.parametrize('change, key, fragment', [
    ({'method': 'fast'}, 'sensitivity.method', 'sobol'),
    ({'levels': 3}, 'sensitivity.levels', 'morris only'),
    ({'samples': 1}, 'sensitivity.samples', 'at least 2'),
    ({'output': 'onset_status'}, 'sensitivity.output', 'critical_velocity_m_s'),
    ({'confidence': 1.0}, 'sensitivity.confidence', 'below 1'),
    ({'extra': 1}, 'sensitivity.extra', 'unknown'),
])
def test_bad_sensitivity_section_is_refused_naming_the_key(change, key, fragment):
    data = _gear_spec(**change)
    with pytest.raises(SpecError) as info:
        study_spec.from_mapping(data)
    assert info.value.key == key and fragment in str(info.value)


def test_odd_morris_levels_and_two_kinds_are_refused():
    with pytest.raises(SpecError, match='even number'):
        study_spec.from_mapping(_gear_spec('morris', 4, levels=5))
    data = _gear_spec()
    data['monte_carlo'] = {'samples': 10, 'seed': 1, 'parameters': {
        'aircraft_mass_kg': {'distribution': 'uniform', 'tolerance': 10.0}}}
    with pytest.raises(SpecError, match='exactly one of grid, monte_carlo and sensitivity'):
        study_spec.from_mapping(data)


def test_the_tool_checks_and_describes_a_sensitivity_study(tmp_path, capsys):
    import yaml
    path = tmp_path / 'sobol.yaml'
    path.write_text(yaml.safe_dump(_gear_spec()))
    assert study_cli.main([str(path), '--check']) == 0
    out = capsys.readouterr().out
    assert 'sensitivity, 1792 samples' in out and 'sobol: 256 base points x 7' in out
    bad = _gear_spec(levels=4)
    path.write_text(yaml.safe_dump(bad))
    assert study_cli.main([str(path), '--check']) == 2
    assert 'sensitivity.levels' in capsys.readouterr().err
