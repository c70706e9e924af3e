"""The Thota gear variant ``thota2009_hopfdata`` reproduces the Toolbox's ``hopfdata.m``.

Every expected number below is read from the Dynamical Systems Toolbox V2 (github
ecoetzee/Dynamical-Systems-Toolbox-V2, commit dfe6182b), folder
``dynasys/toolbox/dynasys/dynasysdemos/nlgshimmy/Shimmy-3-DoF-new/Shimmy-3-DoF-new`` (the
4-DoF folder holds the same files): ``AUTO/hopfdata.m`` (AUTO output of two Hopf curves in
(V, F_z); columns BR PT TY LAB PAR(2)=V L2-NORM U(1)..U(5) PAR(4)=F_z, ``data1`` branch 3 and
``data2`` branch 2, cited as data1/data2 point numbers) and ``Matlab/parameterset.m``,
``Matlab/odefile1.m``. Nothing here is computed by the code under test. The two values the
files lack (c_delta = 40, k_beta = 4e7) were deduced from hopfdata.m by a least-squares fit
outside the suite (docs/plants_and_charts.md); what is checked here is that the model with
them lands on the file's numbers, which six significant digits make a sharp test.
"""

import math

import numpy as np
import pytest

from conftest import REPO
from shimmy_ros.core import plants
from shimmy_ros.core.analysis.continuation import hopf

SPEED = hopf.SPEED_SCALE_M_S
PLANT = plants.get('thota2009_hopfdata')
#: hopfdata.m prints six significant digits.
DIGITS = 1e-5


def _rel(ours, theirs):
    return abs(ours - theirs) / abs(theirs)


def _system():
    return hopf.HopfSystem(PLANT, PLANT.defaults(), 'vertical_force_n', parameter_scale=2e4)


def _speeds(system, us):
    return np.array([u[0] * SPEED for u in us]), np.array([u[1] * system.p_scale for u in us])


def test_values_are_the_matlab_parameter_files_and_the_shipped_gear_file():
    values = PLANT.defaults()
    # parameterset.m (signs as the file adds them: c psi, k psi_dot, kappa psi_dot / V, Fz cMa)
    assert {k: values[k] for k in (
        'contact_half_length_m', 'caster_length_m', 'yaw_inertia_kg_m2',
        'torsional_stiffness_nm_per_rad', 'aligning_coefficient_m_per_rad',
        'torsional_damping_nm_s_per_rad', 'tread_damping_nm2_per_rad', 'relaxation_length_m',
        'bending_stiffness_nm_per_rad')} == {
        'contact_half_length_m': 0.1, 'caster_length_m': 0.12, 'yaw_inertia_kg_m2': 1.0,
        'torsional_stiffness_nm_per_rad': 1e5, 'aligning_coefficient_m_per_rad': 2.0,
        'torsional_damping_nm_s_per_rad': 45.0, 'tread_damping_nm2_per_rad': 270.0,
        'relaxation_length_m': 0.3, 'bending_stiffness_nm_per_rad': 3.35343e7}
    assert values['aligning_limit_rad'] == pytest.approx(10 * math.pi / 180, rel=1e-15)
    # odefile1.m: rake = 0.1571, hlg = 2.5, R = 0.362 in eeff, Fy = 3*atan(7 tan alpha)...
    assert (values['rake_angle_rad'], values['gear_length_m'], values['wheel_radius_m'],
            values['side_force_factor_per_rad']) == (0.1571, 2.5, 0.362, 3.0)
    plant, shipped = plants.load_file(REPO / 'config' / 'plant_thota2009_hopfdata.yaml')
    assert plant is PLANT and shipped == values


def _odefile1_lines(y, v, fz):
    """odefile1.m's torsion, lateral and tire lines (parameterset.m's values, its signs).

    Plus the moment F_z sin(tau) e_eff sin(theta) of 7d.f's torsion line, which odefile1.m
    lacks; at beta = 0 (rake tau, I_z = I_x = 1 as the file has it).
    """
    a, e, c, cfa, cma, k, kappa, sigma = 0.1, 0.12, -1e5, 3.0, -2.0, -45.0, -270.0, 0.3
    ksdelta, csdelta, rake, hlg = -3.35343e7, -40.0, 0.1571, 2.5
    alpha = math.atan(y[6] / sigma)
    eeff = e * math.cos(rake) + (0.362 + e * math.sin(rake)) * math.tan(rake)
    fy = cfa * math.atan(7.0 * math.tan(alpha)) * math.cos(0.95 * math.atan(
        7.0 * math.tan(alpha))) * fz
    mz = (fz * cma * 10) / 180 * math.sin(180 * alpha / 10) if abs(alpha) <= 10 * math.pi / 180 \
        else 0.0
    th = y[0] * math.cos(rake)
    return np.array([
        k * y[1] + c * y[0] + mz - eeff * fy + kappa * math.cos(rake) * y[1] / v
        + fz * math.sin(rake) * eeff * math.sin(th),
        ksdelta * y[2] + csdelta * y[3] + fy * math.cos(th) * hlg * math.cos(rake)
        + fz * eeff * math.sin(th),
        v * math.sin(th) + (eeff - a) * y[1] * math.cos(rake) * math.cos(th)
        - (v / sigma) * y[6] * math.cos(th) + hlg * math.cos(y[2]) * y[3]])


def test_the_equations_are_the_matlab_files_lines_with_the_rake_term():
    c = PLANT.pack(PLANT.defaults())
    rng = np.random.default_rng(5)
    for v in (10.0, 80.0):
        for _ in range(4):
            y = rng.uniform(-1, 1, 7) * np.array([0.1, 3.0, 0.001, 0.5, 0.0, 0.0, 0.03])
            ours = PLANT.rhs(y, v, c)[[1, 3, 6]]
            ref = _odefile1_lines(y, v, 20000.0)
            assert np.allclose(ours, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


@pytest.mark.parametrize('fz, beta', [
    (20000.0, 1.95810e-04),         # data1 point 1
    (63095.5, 6.19386e-04),         # data1 point 100 (its last)
    (8666.51, 8.47901e-05),         # data2 point 40 (label 13)
    (36043.4, 3.53233e-04),         # data2 point 293 (label 40)
])
def test_straight_rolling_bends_the_strut_as_hopfdata_does(fz, beta):
    c = PLANT.pack(dict(PLANT.defaults(), vertical_force_n=fz))
    x = PLANT.equilibrium_guess(20.0, c)
    assert _rel(x[4], beta) <= DIGITS
    assert np.max(np.abs(PLANT.rhs(x, 20.0, c))) < 1e-12
    assert np.all(x[[0, 1, 2, 3, 5, 6]] == 0.0)


def test_the_hopf_points_at_20_kn_are_hopfdata_s():
    system = _system()
    found = {}
    for u in hopf.seeds(system, 20000.0, (0.5, 400.0), 200):
        point = system.describe(u)
        found[round(point.speed_m_s, 1)] = point
    # data2 point 1 (branch 2) and data1 point 1 (branch 3)
    torsional = min(found.values(), key=lambda p: abs(p.speed_m_s - 26.8724))
    lateral = min(found.values(), key=lambda p: abs(p.speed_m_s - 34.6303))
    assert _rel(torsional.speed_m_s, 26.8724) <= DIGITS
    assert _rel(lateral.speed_m_s, 34.6303) <= DIGITS
    assert (torsional.mode, lateral.mode) == ('torsional', 'lateral')
    # the torsional loop crosses 20 kN once more, between data2 points 120 (319.494 m/s,
    # 19587.4 N) and 130 (354.739 m/s, 24587.3 N)
    upper = [p for p in found.values() if p.speed_m_s > 300.0]
    assert len(upper) == 1 and 319.494 < upper[0].speed_m_s < 354.739
    assert upper[0].mode == 'torsional'


def _on_a_hopf_curve(system, v, fz):
    """Our Hopf speed at load fz next to (v, fz): Newton at fixed F_z."""
    vals, vecs = np.linalg.eig(system.matrix(v, fz))
    i = min(np.flatnonzero(vals.imag > 1.0), key=lambda k: abs(vals[k].real))
    u = hopf.hopf_point_at(system, fz, v, vals[i].imag, vecs[:, i])
    assert u is not None
    return u[0] * SPEED


@pytest.mark.parametrize('v, fz', [
    (52.6081, 14442.4), (133.538, 6442.93), (200.579, 4444.11),      # data1 labels 13, 17, 18
    (20.0376, 29086.6), (10.6112, 41086.6), (5.29515, 53086.6),      # data1 labels 12, 14, 16
    (43.1699, 12213.4), (255.307, 14587.8), (306.047, 39206.3),      # data2 labels 12, 20, 26
    (237.265, 44205.9), (21.8664, 27543.4), (41.8102, 12543.4),      # data2 labels 27, 42, 45
])
def test_labelled_points_of_both_curves_lie_on_ours(v, fz):
    assert _rel(_on_a_hopf_curve(_system(), v, fz), v) <= 1e-4


def test_the_torsional_loop_turns_where_hopfdata_s_does():
    system = _system()
    box = ((0.5, 400.0), (5000.0, 60000.0))
    seeds = {round(u[0] * SPEED): u for u in hopf.seeds(system, 20000.0, (0.5, 400.0), 200)}
    up = hopf.continue_curve(system, seeds[27], box, 1.0, 400, 0.1, describe=False)
    down = hopf.continue_curve(system, seeds[27], box, -1.0, 250, 0.1, describe=False)
    top = hopf.continue_curve(system, seeds[323], box, 1.0, 120, 0.1, describe=False)
    v_up, fz_up = _speeds(system, up.unknowns)
    v_down, fz_down = _speeds(system, down.unknowns)
    v_top, fz_top = _speeds(system, top.unknowns)
    # data2 label 40 (TY 32): V = 20.1979 m/s at 36043.4 N, the loop's slowest point
    k = int(np.argmin(v_up))
    assert _rel(v_up[k], 20.1979) <= 1e-4 and _rel(fz_up[k], 36043.4) <= 5e-3
    # data2 label 23 (TY 32): V = 363.654 m/s at 28706.6 N, its fastest
    k = int(np.argmax(v_top))
    assert _rel(v_top[k], 363.654) <= 1e-4 and _rel(fz_top[k], 28706.6) <= 5e-3
    # its load range: data2 minimum 8666.51 N, maximum 51200.0 N (the file's extreme rows)
    assert _rel(fz_down.min(), 8666.51) <= 1e-4
    assert _rel(fz_up.max(), 51200.0) <= 1e-4
