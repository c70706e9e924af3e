"""Continuation generic over plants: Hopf curves, Lyapunov coefficients, codim-2 points."""

import math

import numpy as np
import pytest

from shimmy_ros.core import plants
from shimmy_ros.core.analysis import limit_cycles, stability
from shimmy_ros.core.analysis.continuation import friction, hopf
from shimmy_ros.core.physics import parameters as gear
from shimmy_ros.core.plants import towed_wheel


@pytest.fixture(scope='module')
def wheel_curves():
    plant = plants.get('towed_wheel')
    values = plant.defaults()
    return values, hopf.hopf_curves(plant, values, 'torsional_stiffness_nm_per_rad',
                                    (2e3, 3e4), (0.5, 300.0), seed_count=2)


def test_towed_wheel_hopf_curve_is_the_closed_form_routh_hurwitz_boundary(wheel_curves):
    values, curves = wheel_curves
    assert len(curves) == 2                      # the low- and the high-speed boundary
    for curve in curves:
        assert len(curve.points) > 50
        for p in curve.points:
            k = towed_wheel.boundary_stiffness(values, p.speed_m_s)
            assert p.parameter == pytest.approx(k, rel=1e-6)
            omega = towed_wheel.hopf_frequency_rad_s(dict(
                values, torsional_stiffness_nm_per_rad=p.parameter), p.speed_m_s)
            assert p.omega_rad_s == pytest.approx(omega, rel=1e-6)


def test_towed_wheel_hopf_speeds_at_fixed_stiffness_are_the_quadratic_roots():
    plant = plants.get('towed_wheel')
    values = plant.defaults()
    system = hopf.HopfSystem(plant, values, 'torsional_stiffness_nm_per_rad')
    found = sorted(u[0] * hopf.SPEED_SCALE_M_S for u in
                   hopf.seeds(system, values['torsional_stiffness_nm_per_rad'], (0.5, 400.0)))
    expected = towed_wheel.hopf_speeds(values)
    assert len(expected) == 2 and found == pytest.approx(expected, rel=1e-9)


def test_dsj2023_hopf_point_agrees_with_the_eigenvalue_search():
    plant = plants.get('dsj2023')
    values = plant.defaults()
    system = hopf.HopfSystem(plant, values, 'torsional_damping_nm_s_per_rad')
    u = hopf.seeds(system, values['torsional_damping_nm_s_per_rad'], (1.0, 60.0))[0]
    point = system.describe(u)
    vc = stability.critical_velocity(gear.load_parameters(), xtol_m_s=1e-10)
    assert point.speed_m_s == pytest.approx(vc.speed_m_s, rel=1e-8)
    assert point.frequency_hz == pytest.approx(vc.frequency_hz, rel=1e-8)
    assert 60.5 <= point.speed_m_s * 3.6 <= 61.5    # the seed paper, section 5: 61 km/h


def test_first_lyapunov_coefficient_agrees_with_the_limit_cycle_branch_estimate():
    """Kuznetsov's formula by finite differences against limit_cycles' Hopf estimate.

    limit_cycles fits v - v_c = k A^2 to two shot cycles: independent methods.
    """
    params = gear.load_parameters().replace(tire_law='paper_cubic')
    ref = limit_cycles.hopf_start(params)[0]
    plant = plants.get('dsj2023')
    system = hopf.HopfSystem(plant, params.to_dict(), 'torsional_damping_nm_s_per_rad')
    u = hopf.seeds(system, params.torsional_damping_nm_s_per_rad, (1.0, 60.0))[0]
    point = system.describe(u)
    assert point.lyapunov == pytest.approx(ref.lyapunov_coefficient, rel=2e-3)
    assert point.kind == ref.kind == 'supercritical'


def test_bautin_point_where_dry_friction_makes_the_hopf_subcritical():
    """On the dsj2023 (V, M_f) Hopf curve the Lyapunov coefficient changes sign.

    A GH point, located on the curve, where l_1 is zero and the neighbours have opposite signs.
    """
    plant = plants.get('dsj2023')
    values = plant.defaults()
    curves = hopf.hopf_curves(plant, values, 'torsional_friction_moment_nm', (0.0, 1e-3),
                              (5.0, 40.0), seed_count=1, max_points=60, ds_max=0.02)
    gh = [c for curve in curves for c in curve.codim2 if c.kind == 'GH']
    assert len(gh) == 1
    point = gh[0]
    assert 0.0 < point.parameter < 1e-3
    v0 = stability.critical_velocity(gear.load_parameters()).speed_m_s
    assert abs(point.speed_m_s - v0) < 0.5          # M_f tiny: near the frictionless onset
    assert abs(point.detail['lyapunov_coefficient']) < 1e-4
    lyap = [p.lyapunov for p in curves[0].points]
    assert min(lyap) < -0.1 and max(lyap) > 0.1


def test_hopf_hopf_points_on_the_thota_chart_have_two_critical_modes():
    plant = plants.get('thota2009')
    values = plant.defaults()
    curves = hopf.hopf_curves(plant, values, 'vertical_force_n', (1.2e5, 1.7e5), (3.0, 15.0),
                              seed_count=1, max_points=300)
    hh = [c for curve in curves for c in curve.codim2 if c.kind == 'HH']
    assert hh
    system = hopf.HopfSystem(plant, values, 'vertical_force_n')
    for point in hh:
        vals = np.linalg.eigvals(system.matrix(point.speed_m_s, point.parameter))
        near_axis = vals[(np.abs(vals.real) < 1e-6) & (vals.imag > 0)]
        assert len(near_axis) == 2
        assert sorted(near_axis.imag / (2 * math.pi)) == pytest.approx(sorted(
            [point.omega_rad_s / (2 * math.pi), point.detail['second_frequency_hz']]))


def test_an_unknown_or_non_numeric_parameter_is_refused():
    plant = plants.get('dsj2023')
    with pytest.raises(ValueError, match='tire_law'):
        hopf.HopfSystem(plant, plant.defaults(), 'tire_law')


def test_dry_friction_hopf_speed_is_a_smoothing_artefact_while_the_fold_is_not():
    """Issue 22, item 3 (M_f = 1 N m on the shipped gear).

    As the smoothing width w of M_f tanh(psi_dot / w) goes to 0 the linear critical speed
    recedes (23.7 / 35.7 / 81.9 m/s / none below 100 m/s for w = 0.3 / 0.1 / 0.03 / 0.01
    rad/s, the issue's measurement) while the fold of cycles stays at 17.749 m/s (the issue's
    figure, which AUTO-07p reproduced to 3e-7).
    """
    params = gear.load_parameters().replace(torsional_friction_moment_nm=1.0)
    hopf_speeds = [stability.critical_velocity(
        params.replace(torsional_friction_smoothing_rad_s=w), (0.5, 100.0)).speed_m_s
        for w in (0.3, 0.1, 0.03, 0.01)]
    assert hopf_speeds[:3] == pytest.approx([23.7, 35.7, 81.9], abs=0.05)
    assert hopf_speeds[3] is None
    rows = friction.fold_against_smoothing(params, (0.1, 0.03))
    folds = [r.fold_speed_m_s for r in rows]
    assert folds == pytest.approx([17.749, 17.749], abs=2e-3)
    assert abs(folds[0] - folds[1]) < 1e-4 * folds[0]
    note = friction.smoothing_note(plants.get('dsj2023'), params.to_dict())
    assert 'torsional_friction_smoothing_rad_s = 0.1' in note and 'fold' in note
    assert friction.smoothing_note(plants.get('dsj2023'), plants.get('dsj2023').defaults()) \
        is None


def test_dsj2023_hopf_curve_points_are_onsets_of_the_eigenvalue_search():
    """Each continued point (V, C_psi) is where stability.critical_velocity puts the onset."""
    plant = plants.get('dsj2023')
    values = plant.defaults()
    vc = stability.critical_velocity(gear.load_parameters()).speed_m_s
    curve = hopf.curve_through(plant, values, 'torsional_damping_nm_s_per_rad', vc,
                               ((1.0, 150.0), (0.0, 100.0)), points=25, ds_max=0.05)
    shipped = gear.load_parameters()
    for point in curve.points[::3]:
        ref = stability.critical_velocity(shipped.replace(
            torsional_damping_nm_s_per_rad=point.parameter), xtol_m_s=1e-10)
        assert point.speed_m_s == pytest.approx(ref.speed_m_s, rel=1e-7)
        assert point.frequency_hz == pytest.approx(ref.frequency_hz, rel=1e-7)
    c_psi = [p.parameter for p in curve.points]
    assert max(c_psi) > 1.5 * values['torsional_damping_nm_s_per_rad']
