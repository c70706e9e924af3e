"""Tire laws and strut nonlinearities (physics/tire.py) and their parameters."""

import math

import numpy as np
import pytest
from test_model import HAND

from shimmy_ros.core.analysis import stability
from shimmy_ros.core.errors import ParameterError
from shimmy_ros.core.physics import model, runway, tire
from shimmy_ros.core.physics.integrate import Simulator
from shimmy_ros.core.physics.model import State
from shimmy_ros.core.physics.parameters import (
    apply_overrides, default_parameter_file, from_mapping, from_recorded, GearParameters,
    load_parameters, PRE_TIRE_LAW_MEANING)

#: Trajectories of the HAND gear with the paper's cubic law, computed by the code before the
#: tire law existed (commit f2e2f39, run from `git archive f2e2f39`): the states of 3000 RK4 steps
#: of 1 ms after a 0.001 rad disturbance, at 1, 2 and 3 s, flat runway at 12 m/s and ISO class C
#: (seed 3, 600 m) at 40 m/s. They were once pinned bit for bit (a sha256 of every step), which
#: held only on the machine that wrote them: numpy picks its SIMD kernels by CPU (the runway's
#: phases go through np.exp, which has AVX-512 kernels), and the 40 m/s digest failed on an AMD
#: EPYC, 112 ulp off in the last psi.
#: Within one machine the code of before and of now agree bit for bit (checked on the EPYC:
#: same sha256 from both trees, with and without numpy's AVX2 kernels and numba's generic target).
BEFORE = {
    12.0: (
        (-2.684494947768534e-05, 0.0004279571111425193, 3.6353323901684115e-06,
         0.0002649470531942065, 1.0978614932962664e-07, 1.0676128851618024e-05,
         1.6097249418059117e-07, -1.2018108108413618e-06, -6.889890484690654e-06),
        (8.259616787578274e-07, -2.82907654684685e-05, -1.5185483409522912e-07,
         -6.471332408749327e-06, 4.418033166764706e-10, -2.725118852496704e-07,
         1.9988196758243903e-08, 2.6221115258193965e-07, 2.7433952480860055e-07),
        (-2.3587185196165258e-08, 1.3531139684158903e-06, 5.79324487846315e-09,
         1.236573655101141e-07, -3.1366310512736483e-10, 1.7902899014419365e-08,
         -4.233727743020288e-09, 5.2259979667448313e-08, -1.0120880863901674e-08),
    ),
    40.0: (
        (-0.05801976261883367, -4.159764942937876, 0.0033331343267878543, 1.951614692615219,
         -0.012569479911912929, 0.0752038409971311, -0.014135380157446116, -0.06035963328321538,
         -0.01653176600674648),
        (-0.01627060234890306, -13.520044848058925, -0.05516619982701231, 3.7379770247617667,
         0.02544595607185102, -0.1533080530955483, 0.0304084489192369, 0.1672747268640277,
         0.05392324866117016),
        (0.09376516231915152, -7.823659000246522, -0.06733754500107483, 0.18531288958271275,
         -0.011957513297766505, -0.1749605998334106, -0.0030435295541517407, -0.04394017304173381,
         0.09117225452702964),
    ),
}


@pytest.fixture(scope='module')
def gear():
    return load_parameters()


def _state(**values):
    x = np.zeros(model.N_STATES)
    for name, value in values.items():
        x[State[name.upper()]] = value
    return x


def _load(p, x, q=0.0):
    """F_z implied by eqs (9)-(10): F_z0 + K_t (A tau psi + z_t - q), independently."""
    return (p.nominal_tire_load_n + p.tire_vertical_stiffness_n_per_m
            * (p.attachment_lateral_arm_m * p.rake_angle_rad * x[State.PSI] + x[State.Z_T] - q))


@pytest.mark.parametrize('z_t,psi', [(0.0, 0.0), (0.01, 0.1), (-0.01, -0.2), (0.005, 0.3)])
def test_saturating_force_never_exceeds_mu_fz_nor_reverses_up_to_90_deg(gear, z_t, psi):
    assert gear.tire_law == 'magic_formula'
    c = model.pack(gear)
    load = max(_load(gear, _state(z_t=z_t, psi=psi)), 0.0)
    limit = gear.tire_friction_coefficient * load
    for alpha in np.radians(np.linspace(-90.0, 90.0, 721)):
        f = model.lateral_force(_state(z_t=z_t, psi=psi, alpha=alpha), 0.0, c)
        assert abs(f) <= limit * (1 + 1e-12)
        assert f * alpha >= 0.0                      # never pushes the wrong way
    # and it does saturate: near the bound at the peak slip B alpha = tan(pi / 2C)
    b = (gear.tire_c1_n_per_rad + gear.tire_c2_per_rad * load) / (gear.tire_shape_factor
                                                                  * limit)     # B = K / (C D)
    peak = math.tan(math.pi / (2 * gear.tire_shape_factor)) / b
    f_peak = model.lateral_force(_state(z_t=z_t, psi=psi, alpha=peak), 0.0, c)
    assert f_peak == pytest.approx(limit, rel=1e-9)


@pytest.mark.parametrize('z_t,psi,q', [(0.0, 0.0, 0.0), (0.004, 0.05, 0.001),
                                       (-0.006, -0.1, 0.002)])
def test_saturating_force_has_the_cornering_stiffness_of_eq_10_at_zero_slip(gear, z_t, psi, q):
    c = model.pack(gear)
    h = 1e-7
    slope = (model.lateral_force(_state(z_t=z_t, psi=psi, alpha=h), q, c)
             - model.lateral_force(_state(z_t=z_t, psi=psi, alpha=-h), q, c)) / (2 * h)
    # eq (10): K_1 + K_2 (A tau psi + z_t - q), K_1 = c_1 + c_2 F_z0, K_2 = c_2 K_t
    p = gear
    k1 = p.tire_c1_n_per_rad + p.tire_c2_per_rad * p.nominal_tire_load_n
    k2 = p.tire_c2_per_rad * p.tire_vertical_stiffness_n_per_m
    expected = k1 + k2 * (p.attachment_lateral_arm_m * p.rake_angle_rad * psi + z_t - q)
    assert slope == pytest.approx(expected, rel=1e-6)
    cubic = model.pack(gear.replace(tire_law='paper_cubic'))
    slope_cubic = (model.lateral_force(_state(z_t=z_t, psi=psi, alpha=h), q, cubic)
                   - model.lateral_force(_state(z_t=z_t, psi=psi, alpha=-h), q, cubic)) / (2 * h)
    assert slope == pytest.approx(slope_cubic, rel=1e-6)


def test_a_tire_off_the_ground_carries_no_force(gear):
    c = model.pack(gear)
    lift = -1.01 * gear.nominal_tire_load_n / gear.tire_vertical_stiffness_n_per_m
    assert _load(gear, _state(z_t=lift)) < 0.0
    assert model.lateral_force(_state(z_t=lift, alpha=0.1), 0.0, c) == 0.0


def test_the_paper_cubic_force_reverses_and_the_saturating_one_does_not(gear):
    alpha = math.radians(25.0)
    cubic = model.pack(gear.replace(tire_law='paper_cubic'))
    assert model.lateral_force(_state(alpha=alpha), 0.0, cubic) < 0.0     # eq (10): reversed
    assert model.lateral_force(_state(alpha=alpha), 0.0, model.pack(gear)) > 0.0


def test_linear_results_do_not_depend_on_the_tire_law(gear):
    cubic = gear.replace(tire_law='paper_cubic')
    for v in (0.5, 10.0, 16.9, 40.0, 150.0):
        assert np.array_equal(model.jacobian(v, model.pack(gear)),
                              model.jacobian(v, model.pack(cubic)))
    a, b = stability.critical_velocity(gear), stability.critical_velocity(cubic)
    assert a.speed_m_s == b.speed_m_s and a.frequency_hz == b.frequency_hz


#: Tolerance on BEFORE, as a fraction of each state's largest sampled magnitude. Moving every
#: runway elevation by one ulp moves the 40 m/s trajectory by <= 2e-14 of that (the size of a
#: CPU's different rounding); changing c_3 by one part in 1e9 moves it by 1.1e-9, the magic
#: formula by 0.76: both fail this bound.
BEFORE_TOLERANCE = 1e-10


@pytest.mark.parametrize('speed', sorted(BEFORE))
def test_paper_cubic_reproduces_the_trajectory_of_before(speed):
    params = GearParameters(**HAND)
    assert params.tire_law == 'paper_cubic' and params.torsional_freeplay_rad == 0.0
    profile = runway.flat() if speed == 12.0 else runway.iso8608('C', 3, 600.0)
    sim = Simulator(params, profile, 1e-3)
    sim.disturb(1e-3)
    seg = sim.advance(3000, speed, record_every=1)
    want = np.array(BEFORE[speed])
    got = seg.states[[999, 1999, 2999]]
    scale = np.abs(want).max(axis=0)
    assert np.all(np.abs(got - want) <= BEFORE_TOLERANCE * scale), (got - want) / scale


def test_freeplay_dead_band_shape():
    f, w = math.radians(0.5), 1e-3
    for psi in np.linspace(-0.2, 0.2, 401):
        dz = tire.freeplay_deflection(psi, f, w)
        assert dz == pytest.approx(-tire.freeplay_deflection(-psi, f, w), abs=1e-15)   # odd
        assert 0.0 <= tire.freeplay_slope(psi, f, w) <= 1.0 + 1e-15
        if abs(psi) > f + 20 * w:                  # the spring acts beyond the band
            assert dz == pytest.approx(psi - math.copysign(f, psi), abs=w * w / f)
        if abs(psi) < f - 20 * w:                  # inside the band it hardly does
            assert abs(dz) < 0.01 * f
    h = 1e-7
    fd = (tire.freeplay_deflection(0.003 + h, f, w)
          - tire.freeplay_deflection(0.003 - h, f, w)) / (2 * h)
    assert tire.freeplay_slope(0.003, f, w) == pytest.approx(fd, rel=1e-6)


def test_freeplay_and_dry_friction_enter_eq_8(gear):
    f, moment = math.radians(0.5), 2.0
    base = gear.replace(torsional_freeplay_rad=0.0, torsional_friction_moment_nm=0.0)
    nonlin = gear.replace(torsional_freeplay_rad=f, torsional_friction_moment_nm=moment)
    x = _state(psi=0.02, psi_dot=0.3)
    d0 = model.rhs(x, 10.0, 0.0, 0.0, model.pack(base))
    d1 = model.rhs(x, 10.0, 0.0, 0.0, model.pack(nonlin))
    k = gear.torsional_stiffness_nm_per_rad
    spring_change = k * (tire.freeplay_deflection(0.02, f, gear.torsional_freeplay_smoothing_rad)
                         - 0.02)
    friction = moment * math.tanh(0.3 / gear.torsional_friction_smoothing_rad_s)
    assert d1[State.PSI_DOT] - d0[State.PSI_DOT] == pytest.approx(
        -(spring_change + friction) / gear.yaw_inertia_kg_m2, rel=1e-9)
    others = [i for i in range(model.N_STATES) if i != State.PSI_DOT]
    assert np.array_equal(d1[others], d0[others])
    assert abs(tire.friction_moment(50.0, moment, 0.1)) <= moment     # Coulomb bound


@pytest.mark.parametrize('speed', [5.0, 17.0, 60.0])
def test_analytic_jacobian_with_freeplay_and_friction_matches_central_differences(gear, speed):
    p = gear.replace(torsional_freeplay_rad=math.radians(0.5), torsional_friction_moment_nm=1.5)
    c = model.pack(p)
    jac = model.jacobian(speed, c)
    num = np.zeros((9, 9))
    for j in range(9):
        e = np.zeros(9)
        e[j] = 1e-8
        num[:, j] = (model.rhs(e, speed, 0.0, 0.0, c) - model.rhs(-e, speed, 0.0, 0.0, c)) / 2e-8
    np.testing.assert_allclose(jac, num, rtol=1e-5, atol=1e-5 * np.abs(jac).max())


def test_rk4_keeps_its_order_through_the_smoothed_freeplay(gear):
    p = gear.replace(torsional_freeplay_rad=math.radians(0.5))

    def psi_end(dt):
        sim = Simulator(p, dt_s=dt)
        sim.disturb(math.radians(2.0))            # swings through the dead band
        sim.advance(int(round(0.4 / dt)), 10.0)
        return sim.state[State.PSI]

    ref = psi_end(1.25e-5)
    errors = [abs(psi_end(dt) - ref) for dt in (2e-4, 1e-4, 5e-5)]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert all(3.5 < k < 4.5 for k in orders), (errors, orders)


def test_tire_law_is_a_validated_choice(gear):
    values = gear.to_dict()
    with pytest.raises(ParameterError, match="'tire_law' must be one of paper_cubic, "
                                             "magic_formula, got 'pacejka'"):
        from_mapping(dict(values, tire_law='pacejka'), 'test.yaml')
    with pytest.raises(ParameterError, match="'tire_law' must be one of"):
        from_mapping(dict(values, tire_law=1.0), 'test.yaml')
    assert apply_overrides(gear, ['tire_law=paper_cubic']).tire_law == 'paper_cubic'
    with pytest.raises(ParameterError, match="got 'cubic'"):
        apply_overrides(gear, ['tire_law=cubic'])
    with pytest.raises(ParameterError, match="'tire_shape_factor' must be in \\(0, 2\\)"):
        gear.replace(tire_shape_factor=2.0)
    with pytest.raises(ParameterError, match="'torsional_freeplay_rad' must be non-negative"):
        gear.replace(torsional_freeplay_rad=-0.01)
    assert model.pack(gear)[model.Coef.TIRE_LAW] == float(tire.TireLaw.MAGIC_FORMULA)
    assert model.pack(gear.replace(tire_law='paper_cubic'))[model.Coef.TIRE_LAW] == 0.0


def test_default_file_ships_the_saturating_law_with_its_new_parameters_off(gear):
    text = default_parameter_file().read_text()
    assert 'NASA TR R-20' in text                      # mu's provenance
    assert gear.tire_law == 'magic_formula'
    assert gear.torsional_freeplay_rad == 0.0 and gear.torsional_friction_moment_nm == 0.0


def test_recorded_parameters_of_before_the_tire_law_mean_the_paper_cubic_law(gear):
    old = {k: v for k, v in gear.to_dict().items() if k not in PRE_TIRE_LAW_MEANING}
    restored = from_recorded(old, 'old.mcap')
    assert restored.tire_law == 'paper_cubic' and restored.torsional_freeplay_rad == 0.0
    assert restored.replace(**{k: getattr(gear, k) for k in PRE_TIRE_LAW_MEANING}) == gear
    with pytest.raises(ParameterError, match='old.mcap: missing gear parameter'):
        from_recorded(dict(old, tire_law='magic_formula'), 'old.mcap')
    assert from_recorded(gear.to_dict()) == gear
