"""Rare events (study ``rare_event:``): importance sampling about the design point.

Known probabilities, none computed by the code under test:

* a linear limit state g(z) = beta - a.z (|a| = 1) in 6 standard normal dimensions:
  P = Phi(-beta) exactly (Hasofer & Lind 1974); beta = 4.2649 gives P = 1.0e-5;
* a curved one, failure where z_1 > b + k z_2^2 / 2: P = E[Phi(-(b + k Z^2 / 2))], a 1-D
  integral evaluated by adaptive quadrature (scipy.integrate.quad, to 1e-14);
* the gear: against plain Monte Carlo of the same distributions where it reaches (the
  study's own results at P ~ 0.02; the 10^6-sample check at P ~ 1e-3 and the P ~ 1e-5
  check are bench/bench_rare_event.py).
"""

import math

import numpy as np
import pytest
from scipy import integrate
from scipy.special import ndtr

from shimmy_ros.core.study import execution, rare_event, report, spec as study_spec
from shimmy_ros.core.study.options import SpecError

BETA = 4.2649
DIRECTION = np.array([1.0, 2.0, -1.0, 0.5, 0.0, 3.0]) / math.sqrt(15.25)


def _linear(z):
    return BETA - z @ DIRECTION


def test_linear_limit_state_at_1e_minus_5_within_its_interval_and_10_percent():
    exact = float(ndtr(-BETA))
    assert exact == pytest.approx(1.0e-5, rel=1e-3)
    out = rare_event.estimate(_linear, 6, 2000, seed=1)
    lo, hi = out['confidence_interval']
    assert lo <= exact <= hi
    assert out['relative_half_width'] <= 0.1
    assert out['evaluations'] <= 2100                       # plain MC: about 4e7 for this
    assert out['design_point_converged'] and out['beta'] == pytest.approx(BETA, rel=1e-6)
    assert np.allclose(out['design_point'], BETA * DIRECTION, atol=1e-5)
    assert out['form_probability'] == pytest.approx(exact, rel=1e-5)   # FORM is exact here


def test_curved_limit_state_against_quadrature():
    b, k = 3.5, 0.3

    def g(z):
        return b + 0.5 * k * z[:, 1] ** 2 - z[:, 0]

    exact = integrate.quad(lambda t: ndtr(-(b + 0.5 * k * t * t)) * math.exp(-0.5 * t * t)
                           / math.sqrt(2.0 * math.pi), -math.inf, math.inf, epsabs=1e-14)[0]
    out = rare_event.estimate(g, 2, 2000, seed=4)
    lo, hi = out['confidence_interval']
    assert lo <= exact <= hi and out['relative_half_width'] <= 0.12
    assert out['form_probability'] > 1.3 * exact     # FORM alone is off on a curved boundary


def test_samples_depend_on_seed_and_index_only():
    a = rare_event.estimate(_linear, 6, 300, seed=9, batch=4096)
    b = rare_event.estimate(_linear, 6, 300, seed=9, batch=7)
    assert a['probability'] == pytest.approx(b['probability'], rel=1e-12)
    assert a['failures_among_samples'] == b['failures_among_samples']
    first = rare_event.standard_normals(9, 0, 300, 6)
    assert np.array_equal(first[100:200], rare_event.standard_normals(9, 100, 200, 6))
    c = rare_event.estimate(_linear, 6, 300, seed=10)
    assert c['probability'] != a['probability']


def test_an_event_at_the_mean_is_plain_monte_carlo():
    out = rare_event.estimate(lambda z: z[:, 0] - 0.5, 2, 4000, seed=2)   # P = Phi(0.5)
    assert out['failed_at_mean'] and out['beta'] == 0.0
    lo, hi = out['confidence_interval']
    assert lo <= float(ndtr(0.5)) <= hi


SPEC = {
    'name': 'rare',
    'monte_carlo': {'samples': 4000, 'seed': 2024, 'parameters': {
        'torsional_damping_nm_s_per_rad': {'distribution': 'lognormal', 'tolerance_rel': 0.2},
        'aircraft_mass_kg': {'distribution': 'uniform', 'tolerance': 150.0},
        'yaw_inertia_kg_m2': {'distribution': 'normal', 'tolerance_rel': 0.1},
        'torsional_stiffness_nm_per_rad': {'distribution': 'normal', 'tolerance_rel': 0.05}}},
    'quantities': ['critical_velocity'],
    'reference_speed_m_s': 8.0,
    'rare_event': {'samples': 1000, 'seed': 7},
    'elasticities': False,
}


def test_gear_estimate_agrees_with_plain_monte_carlo_of_the_study(tmp_path):
    spec = study_spec.from_mapping(SPEC)
    assert spec.rare_event.speed_m_s == 8.0          # the reference speed by default
    run = execution.run_study(spec, tmp_path, execution.SerialExecutor, progress=False)
    out = report.finish(spec, run, 0.0, figures=False)['rare_event']
    plain = out['plain_monte_carlo']
    assert plain['samples'] == 4000 and 20 <= plain['shimmy_samples'] <= 400
    lo, hi = out['confidence_interval']
    plo, phi = plain['confidence_interval']
    # the two 95 % intervals overlap, and importance sampling is the narrower by far
    assert lo <= phi and plo <= hi
    assert (hi - lo) < 0.5 * (phi - plo)
    assert out['evaluations'] <= 1100
    # the design point is a gear that shimmies at the speed
    assert out['design_point_converged']
    g = rare_event.gear_limit_state(spec, 8.0)
    assert abs(g(np.array([out['design_point']]))[0]) < 1e-3
    assert set(out['design_point_parameters']) == set(SPEC['monte_carlo']['parameters'])


@pytest.mark.parametrize('change, key, fragment', [
    ({'samples': 5}, 'rare_event.samples', 'at least 10'),
    ({'confidence': 1.5}, 'rare_event.confidence', 'below 1'),
    ({'speed_m_s': -1.0}, 'rare_event.speed_m_s', 'greater than 0'),
    ({'method': 'subset'}, 'rare_event.method', 'unknown'),
])
def test_bad_rare_event_section_is_refused_naming_the_key(change, key, fragment):
    data = dict(SPEC, rare_event=dict(SPEC['rare_event'], **change))
    with pytest.raises(SpecError) as info:
        study_spec.from_mapping(data)
    assert info.value.key == key and fragment in str(info.value)


def test_rare_event_needs_a_speed_and_a_monte_carlo_section():
    data = dict(SPEC)
    del data['reference_speed_m_s']
    with pytest.raises(SpecError, match='rare_event.speed_m_s: missing'):
        study_spec.from_mapping(data)
    grid = {'name': 'g', 'grid': {'parameters': {'aircraft_mass_kg': {'values': [900.0]}}},
            'quantities': ['critical_velocity'], 'rare_event': {'speed_m_s': 5.0}}
    with pytest.raises(SpecError, match='needs a monte_carlo section'):
        study_spec.from_mapping(grid)
