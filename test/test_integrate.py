"""Fixed-step integration: RK4 order, linear agreement, determinism, divergence handling."""

import math

import numba
import numpy as np
import pytest
from scipy.linalg import expm

from shimmy_ros.core.errors import DivergenceError, InputError
from shimmy_ros.core.physics import integrate as integrate_module, model, runway
from shimmy_ros.core.physics.integrate import (
    gear_derivative, gear_rk4_step, integrate, rk4_step, simulate_response, Simulator, Status)
from shimmy_ros.core.physics.model import Output, State
from shimmy_ros.core.physics.parameters import load_parameters


@numba.njit
def _forced_oscillator(t, x, p, out):
    # x'' + w^2 x = cos(t), x(0) = 1, x'(0) = 0
    w = p[0]
    out[0] = x[1]
    out[1] = -w * w * x[0] + math.cos(t)


@numba.njit
def _run_rk4(h, n, w):
    x = np.array([1.0, 0.0])
    x_next = np.empty(2)
    work = np.empty((5, 2))
    t = 0.0
    for _ in range(n):
        rk4_step(_forced_oscillator, t, x, h, (w,), work, x_next)
        x, x_next = x_next, x
        t += h
    return x


def _exact(t, w):
    # homogeneous + particular solution of x'' + w^2 x = cos t
    a = 1.0 / (w * w - 1.0)
    return (1.0 - a) * math.cos(w * t) + a * math.cos(t)


def test_rk4_converges_at_order_4_on_a_closed_form_ode():
    w, t_end = 3.0, 2.0
    errors = []
    for n in (50, 100, 200, 400):
        errors.append(abs(_run_rk4(t_end / n, n, w)[0] - _exact(t_end, w)))
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(3)]
    assert all(3.8 < k < 4.2 for k in orders), orders


@pytest.fixture(scope='module')
def params():
    return load_parameters()


@numba.njit
def _generic_gear_steps(x, v, s0, h, c, prof_s, prof_z, n):
    work = np.empty((5, x.shape[0]))
    out = np.empty_like(x)
    s = s0
    for _ in range(n):
        rk4_step(gear_derivative, 0.0, x, h, (c, v, s, prof_s, prof_z, 0.0), work, out)
        x, out = out, x
        s = s + v * h
    return x


def test_gear_step_is_the_generic_rk4_step_bit_for_bit(params):
    profile = runway.iso8608('D', seed=9, length_m=50.0)
    c = model.pack(params)
    x0 = np.zeros(9)
    x0[State.PSI] = 1e-3
    seg = integrate(x0, 0.3, np.full(500, 17.0), 1e-3, c, profile, record_every=500)
    generic = _generic_gear_steps(x0.copy(), 17.0, 0.3, 1e-3, c, profile.distance_m,
                                  profile.elevation_m, 500)
    assert np.array_equal(seg.state, generic)
    work, out = np.empty((5, 9)), np.empty(9)
    gear_rk4_step(x0, 17.0, 0.0, 0.3, 1e-3, c, profile.distance_m, profile.elevation_m, work, out)
    assert np.array_equal(out, _generic_gear_steps(x0.copy(), 17.0, 0.3, 1e-3, c,
                                                   profile.distance_m, profile.elevation_m, 1))


@numba.njit
def _generic_gear_history(x, v, h, c, prof_s, prof_z, n):
    """Every state of n generic RK4 steps from x (no flush of tiny values)."""
    work = np.empty((5, x.shape[0]))
    out = np.empty((n, x.shape[0]))
    s = 0.0
    for k in range(n):
        rk4_step(gear_derivative, 0.0, x, h, (c, v, s, prof_s, prof_z, 0.0), work, out[k])
        x = out[k]
        s = s + v * h
    return out


#: A decaying state with every component nonzero (rad, rad/s, m, m/s), scaled down below.
_MIXED = np.array([1e-3, 0.02, 1e-4, 3e-3, 1e-5, 2e-3, 1e-5, 1e-3, 5e-4])


def test_flushing_tiny_states_keeps_every_trajectory_above_1e_200(params):
    # at 10 m/s (stable) from an amplitude of about 2e-189, the motion decays through 1e-200
    c, flat = model.pack(params), runway.flat()
    x0, n = _MIXED * 1e-187, 60_000
    plain = _generic_gear_history(x0.copy(), 10.0, 1e-3, c, flat.distance_m,
                                  flat.elevation_m, n)
    amplitude = np.abs(plain).max(axis=1)
    above = int(np.argmax(amplitude < 1e-200))    # steps while the trajectory is above 1e-200
    assert above > 5000 and amplitude[above - 1] < 1e-199
    assert np.abs(plain[:above]).min() < 1e-205   # with components passing close to zero
    seg = integrate(x0, 0.0, np.full(above, 10.0), 1e-3, c, flat, record_every=1)
    assert np.array_equal(seg.states, plain[:above])


def test_tiny_states_end_at_zero_not_subnormal(params):
    c, flat = model.pack(params), runway.flat()
    x0 = _MIXED * 1e-300                 # products with the step would turn subnormal
    plain = _generic_gear_history(x0.copy(), 15.0, 1e-3, c, flat.distance_m,
                                  flat.elevation_m, 2000)
    assert np.any((plain != 0.0) & (np.abs(plain) < np.finfo(float).tiny))   # subnormal
    seg = integrate(x0, 0.0, np.full(2000, 15.0), 1e-3, c, flat, record_every=1)
    nonzero = np.abs(seg.states[seg.states != 0.0])
    assert nonzero.size == 0 or nonzero.min() >= integrate_module.FLUSH_BELOW
    assert seg.status == Status.OK and np.all(seg.states[-1] == 0.0)


@pytest.mark.parametrize('speed', [10.0, 25.0])
def test_nonlinear_model_agrees_with_linear_model_at_small_amplitude(params, speed):
    psi0, duration = 1e-7, 1.0
    r = simulate_response(params, speed, duration, psi0_rad=psi0, dt_s=2.5e-4)
    x0 = np.zeros(9)
    x0[State.PSI] = psi0
    jac = model.jacobian(speed, model.pack(params))
    for k in (400, 2000, 4000):
        linear = expm(jac * r.time_s[k]) @ x0
        scale = np.abs(r.states[: k + 1]).max(axis=0) + 1e-300
        err = np.abs(r.states[k] - linear) / scale
        assert err.max() < 1e-4, (k, err)


def test_chunked_stepping_is_bit_identical(params):
    profile = runway.iso8608('C', seed=2, length_m=300.0)
    speeds = np.linspace(5.0, 25.0, 1000)
    one = Simulator(params, profile)
    one.disturb()
    one.advance_schedule(speeds)
    many = Simulator(params, profile)
    many.disturb()
    for chunk in np.split(speeds, [1, 7, 100, 101, 640]):
        many.advance_schedule(chunk)
    assert np.array_equal(one.state, many.state)
    assert one.distance_m == many.distance_m and one.time_s == many.time_s


def test_recorded_rows_are_the_states_of_the_steps(params):
    sim = Simulator(params)
    sim.disturb()
    seg = sim.advance(10, 20.0, record_every=1)
    again = Simulator(params)
    again.disturb()
    for k in range(10):
        again.advance(1, 20.0)
        assert np.array_equal(seg.states[k], again.state)
    assert seg.distance_m[-1] == pytest.approx(10 * 1e-3 * 20.0)


def test_slow_long_bump_is_followed_quasi_statically(params):
    # a 40 m, 5 cm bump at 5 m/s takes 8 s: the tire and strut ride over it
    bump = runway.cosine_bump(0.05, 40.0, start_m=1.0)
    sim = Simulator(params, bump)
    seg = sim.advance(int(4.2 / sim.dt_s), 5.0, record_every=10)
    q = bump.elevation(seg.distance_m)
    assert np.max(np.abs(seg.states[:, State.Z_T] - q)) < 1e-3
    assert np.max(np.abs(seg.states[:, State.Z_S] - q)) < 2e-3
    assert np.max(q) == pytest.approx(0.05, rel=1e-3)


def test_short_bump_loads_the_tire_and_the_load_decays_after(params):
    bump = runway.cosine_bump(0.02, 0.5, start_m=1.0)
    sim = Simulator(params, bump)
    seg = sim.advance(2000, 10.0, record_every=1)
    f_v = seg.outputs[:, Output.VERTICAL_FORCE]
    on = (seg.distance_m > 1.0) & (seg.distance_m < 1.5)
    assert np.max(np.abs(f_v[on])) > 500.0          # K_t x (a good part of 2 cm)
    assert abs(f_v[-1]) < 0.05 * np.max(np.abs(f_v))


def test_runaway_state_is_reported_never_returned(params):
    sim = Simulator(params.replace(tire_law='paper_cubic'))   # its force reverses: no bound
    sim.disturb(0.01)
    seg = sim.advance(20000, 60.0)          # far above the critical velocity: grows
    assert seg.status == Status.RUNAWAY and sim.status == Status.RUNAWAY
    assert np.all(np.isfinite(sim.state))
    assert abs(sim.state[State.PSI]) <= model.RUNAWAY_LIMITS[State.PSI]
    assert seg.steps_done < 20000
    with pytest.raises(DivergenceError, match='diverged'):
        sim.advance(1, 60.0)
    sim.reset()
    assert sim.status == Status.OK and sim.time_s == 0.0
    sim.advance(10, 10.0)
    assert sim.status == Status.OK


def test_non_finite_state_is_reported(params):
    sim = Simulator(params)
    x = np.zeros(9)
    x[State.PSI_DOT] = 1e308                # overflows to inf within the first step
    sim.reset(x)
    seg = sim.advance(5, 10.0)
    assert seg.status == Status.NON_FINITE and seg.steps_done == 0
    assert np.all(np.isfinite(sim.state))
    assert np.all(np.isfinite(sim.outputs()))


@pytest.mark.parametrize('speed', [float('nan'), float('inf'), -1.0, 'fast'])
def test_bad_speed_is_rejected(params, speed):
    sim = Simulator(params)
    with pytest.raises(InputError, match='forward speed'):
        sim.advance(1, speed)
    assert sim.status == Status.OK and sim.steps == 0


def test_bad_initial_state_and_step_are_rejected(params):
    with pytest.raises(InputError, match='model step'):
        Simulator(params, dt_s=0.0)
    sim = Simulator(params)
    with pytest.raises(InputError, match='finite'):
        sim.reset(np.full(9, np.nan))
    with pytest.raises(InputError, match='finite'):
        sim.disturb(float('nan'))


def test_time_is_steps_times_step(params):
    sim = Simulator(params, dt_s=1e-3)
    for _ in range(1000):
        sim.advance(1, 10.0)
    assert sim.time_s == 1.0 and sim.steps == 1000


def test_integrate_rejects_bad_arguments(params):
    c = model.pack(params)
    with pytest.raises(InputError, match='record_every'):
        integrate(np.zeros(9), 0.0, np.ones(3), 1e-3, c, runway.flat(), record_every=0)
