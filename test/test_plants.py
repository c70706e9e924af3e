"""The plant family: registry, interface, dsj2023 unchanged, towed wheel and Thota 2009."""

import math

import numpy as np
import pytest

from shimmy_ros.core import plants
from shimmy_ros.core.errors import ParameterError
from shimmy_ros.core.physics import model, parameters as gear
from shimmy_ros.core.plants.base import finite_difference_jacobian


def test_registry_lists_the_plants_and_refuses_an_unknown_name():
    assert {'dsj2023', 'thota2009', 'somieski1997', 'towed_wheel'} <= set(plants.names())
    assert plants.DEFAULT_PLANT == 'dsj2023'
    with pytest.raises(ParameterError, match="unknown model 'nope'"):
        plants.get('nope')


@pytest.mark.parametrize('name', ['dsj2023', 'thota2009', 'somieski1997', 'towed_wheel'])
def test_every_plant_declares_states_parameters_with_provenance_and_joints(name):
    plant = plants.get(name)
    params = plant.parameters()
    assert params and all(p.provenance.strip() and p.unit for p in params.values())
    values = plant.defaults()
    c = plant.pack(values)
    x = np.zeros(plant.n_states)
    assert plant.rhs(x, 20.0, c).shape == (plant.n_states,)
    assert np.all(plant.rhs(x, 20.0, c) == 0.0)           # straight rolling is an equilibrium
    assert all(0 <= i < plant.n_states and plant.states[i].unit == 'rad'
               for _, i in plant.joints)
    assert plant.states[plant.amplitude_state].unit == 'rad'
    for label, (i, w) in plant.mode_weights(values).items():
        assert 0 <= i < plant.n_states and w > 0.0


@pytest.mark.parametrize('name', ['dsj2023', 'thota2009', 'somieski1997', 'towed_wheel'])
def test_jacobian_matches_central_differences_off_equilibrium(name):
    plant = plants.get(name)
    c = plant.pack(plant.defaults())
    rng = np.random.default_rng(3)
    x = 1e-2 * rng.standard_normal(plant.n_states)
    jac = plant.jacobian(x, 25.0, c)
    ref = finite_difference_jacobian(plant.rhs, x, 25.0, c, relative=1e-6)
    assert np.allclose(jac, ref, rtol=1e-5, atol=1e-6 * np.abs(ref).max())


@pytest.mark.parametrize('name', ['thota2009', 'somieski1997', 'towed_wheel'])
def test_bad_values_are_refused_naming_the_parameter(name):
    plant = plants.get(name)
    values = plant.defaults()
    key = next(iter(values))
    with pytest.raises(ParameterError, match='unknown parameter'):
        plant.validate(dict(values, bogus=1.0))
    with pytest.raises(ParameterError, match='missing parameter'):
        plant.validate({k: v for k, v in values.items() if k != key})
    with pytest.raises(ParameterError, match=key):
        plant.validate(dict(values, **{key: float('nan')}))
    with pytest.raises(ParameterError, match='relaxation_length_m'):
        plant.validate(dict(values, relaxation_length_m=-1.0))


def test_dsj2023_is_the_5dof_model_bit_for_bit():
    plant = plants.get('dsj2023')
    shipped = gear.load_parameters()
    c = plant.pack(plant.defaults())
    assert np.array_equal(c, model.pack(shipped))
    x = np.linspace(-0.01, 0.01, 9)
    assert np.array_equal(plant.rhs(x, 17.0, c), model.rhs(x, 17.0, 0.0, 0.0, c))
    assert np.array_equal(plant.jacobian(np.zeros(9), 17.0, c), model.jacobian(17.0, c))
    prov = plant.parameters()['caster_length_m'].provenance
    assert prov.startswith('identified')            # the shipped file's comment


def test_a_gear_file_names_its_model(tmp_path):
    path = tmp_path / 'thota.yaml'
    path.write_text('model: thota2009\n' + ''.join(
        f'{k}: {v!r}\n' for k, v in plants.get('thota2009').defaults().items()))
    plant, values = plants.load_file(path)
    assert plant.name == 'thota2009' and values['vertical_force_n'] == 60000.0
    with pytest.raises(ParameterError, match='not the 5-DOF dsj2023'):
        gear.load_parameters(path)                  # the 5-DOF loader refuses it
    with pytest.raises(ParameterError, match="not 'towed_wheel'"):
        plants.load_file(path, 'towed_wheel')
    shipped = gear.default_parameter_file().read_text()
    named = tmp_path / 'dsj.yaml'
    named.write_text('model: dsj2023\n' + shipped)
    assert gear.load_parameters(named) == gear.load_parameters()
    plant, values = plants.load_file(named)
    assert plant.name == 'dsj2023' and values == gear.load_parameters().to_dict()


def _thota_5d_f(u, par):
    """Transcribe FUNC of 5d.f line by line.

    Dynamical Systems Toolbox V2, nlgshimmy/Shimmy-3-DoF-new/AUTO; with its constants, pi as
    the file writes it (3.1415926).
    """
    iz, ix, cma, sigma = 100.0, 600.0, 1.0, 0.3
    alphag = 10.0 * 3.1415926 / 180.0
    eeff = par[1] * math.cos(par[8]) + (0.362 + par[1] * math.sin(par[8])) * math.tan(par[8])
    hlg = 2.5
    alpha = math.atan(u[4] / sigma)
    fy = 0.01 * math.atan(7.0 * math.tan(alpha)) * math.cos(
        0.95 * math.atan(7.0 * math.tan(alpha))) * par[4]
    mz = -par[4] * cma * (alphag / 3.1415926) * math.sin(alpha * 3.1415926 / alphag) \
        if abs(alpha) <= alphag else 0.0
    th = u[0] * math.cos(par[8])
    f2 = (-par[6] * u[0] - par[3] * u[1] - eeff * fy + mz - u[1] * par[7] * math.cos(par[8])
          / par[2] + par[4] * math.sin(par[8]) * eeff * math.sin(th)) / iz
    f4 = (-par[9] * u[2] - par[10] * u[3] - fy * math.cos(th) * hlg * math.cos(par[8])
          * math.cos(u[2]) + par[4] * eeff * math.sin(th)) / ix
    f5 = (par[2] * math.sin(th) + (eeff - par[5]) * u[1] * math.cos(th) * math.cos(par[8])
          - (par[2] / sigma) * u[4] * math.cos(th) + hlg * math.cos(u[2]) * u[3])
    return np.array([u[1], f2, u[3], f4, f5])


def test_thota2009_is_the_authors_equation_file_with_its_values():
    plant = plants.get('thota2009')
    values = plant.defaults()
    # STPNT of 5d.f: PAR(1)..PAR(10) (PAR(2), the speed, is the continuation parameter)
    stpnt = {'caster_length_m': 0.16, 'torsional_damping_nm_s_per_rad': 110.0,
             'vertical_force_n': 60000.0, 'contact_half_length_m': 0.1,
             'torsional_stiffness_nm_per_rad': 3.0e5, 'tread_damping_nm2_per_rad': 570.0,
             'rake_angle_rad': 0.2571, 'bending_stiffness_nm_per_rad': 3.24e6,
             'bending_damping_nm_s_per_rad': 1.0}
    assert {k: values[k] for k in stpnt} == stpnt
    c = plant.pack(values)
    rng = np.random.default_rng(7)
    for v in (5.0, 60.0):
        par = [None, 0.16, v, 110.0, 60000.0, 0.1, 3.0e5, 570.0, 0.2571, 3.24e6, 1.0]
        for _ in range(5):
            u = rng.uniform(-1, 1, 5) * np.array([0.1, 3.0, 0.02, 0.5, 0.03])
            ours, ref = plant.rhs(u, v, c), _thota_5d_f(u, par)
            assert np.allclose(ours, ref, rtol=1e-6, atol=1e-9 * np.abs(ref).max())


def _somieski_matlab(y, v):
    """Transcribe the torsion lines of the DST Matlab odefile1.m with parameterset.m's values.

    Signed as the file writes them (c = -1e5, k = -45, kappa = -270), rake 0, the bilinear
    side force of its if-branch.
    """
    a, e, fz, c, cfa, cma, k, kappa, sigma = 0.1, 0.12, 5.49853e4, -1e5, 20.0, -2.0, -45.0, \
        -270.0, 0.3
    alphag, delta = 10 * math.pi / 180, 5 * math.pi / 180
    alpha = math.atan(y[2] / sigma)
    fy = cfa * alpha * fz if abs(alpha) <= delta else cfa * delta * fz * math.copysign(1, alpha)
    mz = (fz * cma * 10) / 180 * math.sin(180 * alpha / 10) if abs(alpha) <= alphag else 0.0
    m4 = y[1] * kappa / v
    return np.array([y[1], k * y[1] + c * y[0] + mz - e * fy + m4,
                     v * math.sin(y[0]) + (e - a) * y[1] * math.cos(y[0])
                     - (v / sigma) * y[2] * math.cos(y[0])])


def test_somieski1997_is_the_matlab_files_torsion_model():
    plant = plants.get('somieski1997')
    c = plant.pack(plant.defaults())
    rng = np.random.default_rng(11)
    for v in (10.0, 205.0):
        for scale in (0.005, 0.1):             # inside and beyond the side-force limit
            y = rng.uniform(-1, 1, 3) * np.array([0.05, 5.0, scale])
            ref = _somieski_matlab(y, v)
            assert np.allclose(plant.rhs(y, v, c), ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def test_hopfdata_packing_begins_with_thota2009s():
    # thota2009_hopfdata's wrench is thota2009's strut_wrench on its own coefficient vector:
    # right only while its first 17 parameters are thota2009's, in the same order
    thota, hopf = plants.get('thota2009'), plants.get('thota2009_hopfdata')
    names = list(thota.parameters())
    assert len(names) == 17 and list(hopf.parameters())[:17] == names
