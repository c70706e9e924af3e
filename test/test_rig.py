"""The rig's core, without ROS: moment input, actuator, sensors, damper, closed-loop analysis."""

import math

import numpy as np
import pytest

from shimmy_ros.core.analysis import closed_loop as cl
from shimmy_ros.core.analysis import stability
from shimmy_ros.core.analysis.run_report import onset_speed
from shimmy_ros.core.control.actuator import Actuator, ActuatorLimits
from shimmy_ros.core.control.damper import YawRateDamper
from shimmy_ros.core.control.sensors import NoiseStream, SensorSuite, UNMEASURED_VARIANCE
from shimmy_ros.core.errors import InputError
from shimmy_ros.core.formats import fixed_layout as fl
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.formats.inputs import command_from_cdr, yaw_rate_from_imu_cdr
from shimmy_ros.core.physics import integrate, model, runway
from shimmy_ros.core.physics.model import State
from shimmy_ros.core.physics.parameters import load_parameters
from shimmy_ros.core.run.closed_loop import command_message, LockstepLoop
from shimmy_ros.core.run.session import GearSession, SpeedSchedule
from shimmy_ros.core.run.settings import defaults

LIBRARY = MessageLibrary()


@pytest.fixture(scope='module')
def gear():
    return load_parameters()


def _settings(**changes):
    s = defaults()
    s.update({k.replace('__', '.'): v for k, v in changes.items()})
    return s


def _limits(**changes):
    values = {'max_torque_nm': 5.0, 'max_rate_nm_s': 1000.0, 'timeout_s': 0.01,
              'delay_steps': 0, 'max_command_nm': 100.0}
    values.update(changes)
    return ActuatorLimits(**values)


# the moment input of eq (8) -----------------------------------------------------------------


def test_a_zero_moment_keeps_the_bits_and_a_moment_enters_only_eq_8(gear):
    c = model.pack(gear)
    rng = np.random.default_rng(3)
    for _ in range(200):
        x = rng.normal(scale=[0.05, 2, 0.01, 0.5, 0.01, 0.5, 0.01, 0.3, 0.05])
        v, q, q_dot = rng.uniform(1, 40), rng.normal(scale=0.01), rng.normal(scale=0.1)
        plain = model.rhs(x, v, q, q_dot, c)
        zero = model.rhs(x, v, q, q_dot, c, 0.0)
        assert plain.tobytes() == zero.tobytes()
        pushed = model.rhs(x, v, q, q_dot, c, 2.5)
        others = [i for i in range(9) if i != State.PSI_DOT]
        assert np.array_equal(pushed[others], plain[others])
        assert pushed[State.PSI_DOT] - plain[State.PSI_DOT] == pytest.approx(
            2.5 / gear.yaw_inertia_kg_m2, rel=1e-9)


def test_a_constant_moment_holds_the_static_deflection_of_the_linear_model(gear):
    speed, moment = 12.0, 0.4           # stable speed; small, so the tire stays linear
    c = model.pack(gear)
    n = 20_000
    seg = integrate.integrate(np.zeros(9), 0.0, np.full(n, speed), 1e-3, c, runway.flat(), n,
                              np.full(n, moment))
    expected = -np.linalg.solve(model.jacobian(speed, c), model.moment_input_vector(c) * moment)
    assert expected[State.PSI] > 1e-5
    assert seg.state[State.PSI] == pytest.approx(expected[State.PSI], rel=1e-3)
    assert seg.state[State.ALPHA] == pytest.approx(expected[State.ALPHA], rel=1e-3)


def test_a_non_finite_moment_never_reaches_the_model(gear):
    with pytest.raises(InputError, match='moment must be finite'):
        integrate.integrate(np.zeros(9), 0.0, np.full(3, 10.0), 1e-3, model.pack(gear),
                            runway.flat(), 1, np.array([0.0, math.nan, 0.0]))


# the actuator -------------------------------------------------------------------------------


def test_the_actuator_saturates_slews_and_delays_by_whole_steps():
    act = Actuator(_limits(delay_steps=3, timeout_s=0.006), 1e-3)
    act.command(20.0, 10)                      # above the 5 N m saturation
    out = np.empty(12)
    act.fill(10, out)
    # nothing for the 3 delay steps, then 1 N m per step (1000 N m/s x 1 ms) up to 5 N m,
    # for the 6 ms the command lasts from step 13; then zero at once
    assert out.tolist() == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 5.0, 0.0, 0.0, 0.0]
    assert act.stale(19) and not act.stale(18) and act.stale_drops == 1


def test_a_command_lasts_exactly_its_timeout_then_drops_to_zero():
    act = Actuator(_limits(max_rate_nm_s=1e9, timeout_s=0.005), 1e-3)
    act.command(-3.0, 0)
    out = np.empty(8)
    act.fill(0, out)
    assert out.tolist() == [-3.0] * 5 + [0.0] * 3
    assert act.stale(5) and not act.stale(4)
    assert act.command_age_s(4) == pytest.approx(0.004)
    act.command(1.0, 8)                        # a new command re-arms it
    act.fill(8, out[:2])
    assert out[:2].tolist() == [1.0, 1.0] and not act.stale(9)


def test_bad_commands_are_rejected_by_kind_and_change_nothing():
    act = Actuator(_limits(), 1e-3)
    act.command(2.0, 0)
    for value, kind in ((math.nan, 'command_non_finite'), (math.inf, 'command_non_finite'),
                        (1e6, 'command_absurd'), (-100.5, 'command_absurd')):
        with pytest.raises(InputError) as err:
            act.command(value, 1)
        assert err.value.kind == kind
    out = np.empty(4)
    act.fill(0, out)
    assert out.tolist() == [1.0, 2.0, 2.0, 2.0] and act.accepted == 1
    with pytest.raises(InputError, match='max_command_nm'):
        _limits(max_command_nm=1.0)                     # below the saturation


def test_the_actuator_continues_exactly_from_its_snapshot():
    act = Actuator(_limits(delay_steps=2), 1e-3)
    for step, value in ((0, 4.0), (3, -2.0), (4, 1.0)):
        act.command(value, step)
    first = np.empty(4)
    act.fill(0, first)
    again = Actuator(_limits(delay_steps=2), 1e-3)
    again.restore(act.snapshot())
    a, b = np.empty(20), np.empty(20)
    act.fill(4, a)
    again.fill(4, b)
    assert a.tolist() == b.tolist() and np.any(a != 0.0)
    with pytest.raises(InputError):
        again.restore({'applied_nm': 1e9, 'pending': [], 'current': None})


def test_a_command_is_read_from_its_bytes_and_checked():
    data = command_message(1_500_000_000, -7.25)
    assert command_from_cdr(data, 100.0) == (1_500_000_000, -7.25)
    with pytest.raises(InputError) as err:
        command_from_cdr(command_message(0, 1e5), 100.0)
    assert err.value.kind == 'command_absurd'
    with pytest.raises(InputError) as err:
        command_from_cdr(data[:-8], 100.0)
    assert err.value.kind == 'command_malformed'


# the sensors --------------------------------------------------------------------------------


def test_noise_draws_depend_only_on_seed_stream_and_index():
    a, b = NoiseStream(7, 1), NoiseStream(7, 1)
    forward = a.normals(np.arange(10_000))
    backward = np.array([b.normal(i) for i in range(9_999, -1, -1)])[::-1]
    assert forward.tobytes() == backward.tobytes()
    assert not np.array_equal(forward, NoiseStream(8, 1).normals(np.arange(10_000)))
    assert not np.array_equal(forward, NoiseStream(7, 2).normals(np.arange(10_000)))
    assert abs(forward.mean()) < 0.05 and forward.std() == pytest.approx(1.0, abs=0.03)


def _suite(**changes):
    values = {'sensors__imu__enabled': True, 'sensors__encoder__enabled': True,
              'publish_rate_hz': 1000.0, 'sensors__imu__rate_hz': 1000.0,
              'sensors__encoder__rate_hz': 1000.0}
    values.update(changes)
    settings = _settings(**values)
    return SensorSuite.from_settings(settings, 1e-3), settings


def test_sensor_rates_and_latencies_must_fit_the_publish_periods():
    with pytest.raises(InputError, match='must divide the publish rate'):
        _suite(sensors__imu__rate_hz=300.0)
    with pytest.raises(InputError, match='whole number of publish periods'):
        _suite(sensors__encoder__latency_s=0.0015)


def test_noise_statistics_match_the_parameters_over_10_s():
    density, bias = 2e-3, 0.01
    suite, _ = _suite(sensors__imu__gyro_noise_density_rad_s_sqrt_hz=density,
                      sensors__imu__gyro_bias_rad_s=bias,
                      sensors__imu__accel_noise_density_m_s2_sqrt_hz=0.05,
                      sensors__encoder__enabled=False)
    n = 10_000                                             # 10 s at 1 kHz, gear at rest
    periods = np.arange(1, n + 1)
    items = suite.after_periods(periods, periods * 1_000_000, np.zeros(n), np.zeros(n),
                                np.zeros(n))
    decoded, ok = fl.imu_layout().decode_many([data for _, _, data in items])
    assert ok.all() and len(items) == n
    gyro = decoded['angular_velocity'][:, 2]
    accel = decoded['linear_acceleration'][:, 1]
    assert gyro.std() == pytest.approx(density * math.sqrt(1000.0), rel=0.1)
    assert accel.std() == pytest.approx(0.05 * math.sqrt(1000.0), rel=0.1)
    assert gyro.mean() == pytest.approx(bias, abs=3 * density * math.sqrt(1000.0 / n) + 1e-9)
    cov = decoded['angular_velocity_covariance'][0].reshape(3, 3)
    assert cov[2, 2] == pytest.approx((density * math.sqrt(1000.0)) ** 2)
    assert cov[0, 0] == UNMEASURED_VARIANCE and cov[0, 1] == 0.0
    assert decoded['orientation_covariance'][0, 0] == -1.0
    message = LIBRARY.codec(msgs.IMU).decode(items[5][2])        # the general codec agrees
    assert message['header']['frame_id'] == msgs.IMU_FRAME
    assert message['angular_velocity']['z'] == gyro[5]


def test_the_encoder_quantises_psi_and_differences_its_counts():
    res = 2 * math.pi / 4096
    suite, _ = _suite(sensors__imu__enabled=False, sensors__encoder__resolution_rad=res)
    periods = np.arange(1, 6)
    psi = np.array([0.0, 0.4 * res, 0.6 * res, 2.49 * res, -1.51 * res])
    items = suite.after_periods(periods, periods, psi, np.zeros(5), np.zeros(5))
    positions = [LIBRARY.codec(msgs.JOINT_STATE).decode(d)['position'][0] for _, _, d in items]
    velocities = [LIBRARY.codec(msgs.JOINT_STATE).decode(d)['velocity'][0] for _, _, d in items]
    assert positions == pytest.approx(np.array([0, 0, 1, 2, -2]) * res, abs=0.0)
    assert velocities == pytest.approx(np.array([0, 0, 1, 1, -4]) * res / 1e-3)


def test_latency_and_decimation_in_periods_and_one_period_equals_a_batch():
    changes = {'publish_rate_hz': 1000.0, 'sensors__imu__rate_hz': 500.0,
               'sensors__imu__latency_s': 0.003, 'sensors__encoder__rate_hz': 250.0,
               'sensors__encoder__latency_s': 0.001, 'sensors__seed': 11}
    batch, _ = _suite(**changes)
    single, _ = _suite(**changes)
    rng = np.random.default_rng(5)
    n = 400
    periods = np.arange(1, n + 1)
    stamps = 7_000_000 + periods * 1_000_000
    psi, rate, accel = rng.normal(scale=0.01, size=(3, n))
    whole = []
    for lo in range(0, n, 37):                              # in uneven batches
        part = slice(lo, lo + 37)
        whole += [(key, int(periods[part][i]), data) for key, i, data in batch.after_periods(
            periods[part], stamps[part], psi[part], rate[part], accel[part])]
    one = [(key, int(p), data) for p, s, a, b, c in zip(periods, stamps, psi, rate, accel)
           for key, data in single.after_period(int(p), int(s), float(a), float(b), float(c))]
    assert whole == one
    imu = [(p, data) for key, p, data in one if key == 'imu']
    assert len(imu) == (n - 3) // 2                          # every 2nd period, 3 late
    out_period, data = imu[0]
    assert out_period == 5 and fl.stamps_ns(fl.imu_layout().decode_many([data])[0])[0] == \
        stamps[1]                                            # sampled at period 2, stamped so
    encoder = [p for key, p, _ in one if key == 'yaw_encoder']
    assert encoder[:3] == [5, 9, 13]


def test_a_measured_yaw_rate_is_read_back_from_its_bytes():
    suite, _ = _suite(sensors__imu__gyro_noise_density_rad_s_sqrt_hz=0.0,
                      sensors__encoder__enabled=False)
    ((_, data),) = suite.after_period(4, 123_456_789, 0.0, 0.75, 0.0)
    assert yaw_rate_from_imu_cdr(data) == (123_456_789, 0.75)


# the damper and the loop --------------------------------------------------------------------


def test_the_damper_law_is_velocity_feedback_with_a_limit():
    damper = YawRateDamper(10.0, 5.0)
    assert damper.command(0.2) == -2.0 and damper.command(-0.3) == 3.0
    assert damper.command(4.0) == -5.0 and damper.command(-200.0) == 5.0
    assert math.copysign(1.0, damper.command(0.0)) == 1.0          # never -0.0
    for rate, kind in ((math.nan, 'measurement_non_finite'), (-math.inf, 'measurement_non_finite'),
                       (-1e9, 'measurement_implausible'), (200.001, 'measurement_implausible')):
        with pytest.raises(InputError) as err:      # a sample that gets no command at all
            damper.command(rate)
        assert err.value.kind == kind
    for gain, limit in ((-1.0, 5.0), (1e5, 5.0), (10.0, 0.0), (10.0, 1e300), (math.nan, 5.0)):
        with pytest.raises(InputError, match='must be a finite number in'):
            YawRateDamper(gain, limit)


def test_without_delay_the_damper_is_added_torsional_damping(gear):
    gain = 3.0
    damped = gear.replace(torsional_damping_nm_s_per_rad=gear.torsional_damping_nm_s_per_rad
                          + gain)
    expected = stability.critical_velocity(damped)
    got = cl.critical_velocity(gear, cl.DamperLoop(gain, 0.0))
    assert got.speed_m_s == pytest.approx(expected.speed_m_s, abs=1e-5)
    assert got.speed_m_s > stability.critical_velocity(gear).speed_m_s + 3.0


def test_the_pade_approximant_follows_the_delay_at_shimmy_frequencies():
    delay = 0.005
    for order in (2, 3, 5):
        a, b, c, d = cl.pade(delay, order)
        for f in (1.0, 10.0, 30.0):
            s = 2j * math.pi * f
            h = (c @ np.linalg.solve(s * np.eye(order) - a, b))[0, 0] + d
            assert abs(h - np.exp(-s * delay)) < 1e-4 * (f * delay * 20) ** (2 * order)
            assert abs(abs(h) - 1.0) < 1e-12                  # all-pass


def _loop(gear, speed, gain, rate, schedule=None, **changes):
    settings = _settings(actuator__enabled=True, sensors__imu__enabled=True,
                         publish_rate_hz=rate, sensors__imu__rate_hz=rate,
                         sensors__imu__gyro_noise_density_rad_s_sqrt_hz=0.0,
                         sensors__imu__accel_noise_density_m_s2_sqrt_hz=0.0, **changes)
    session = GearSession(gear, schedule or SpeedSchedule('constant', speed, 0, 0, 0),
                          dt_s=1e-3, steps_per_period=round(1.0 / (rate * 1e-3)))
    session.configure_rig(settings)
    return LockstepLoop(session, YawRateDamper(gain, 50.0)), settings


def test_closed_loop_eigenvalues_match_the_simulated_loop(gear):
    gain = 2.0
    for rate, latency in ((200.0, 0.0), (100.0, 0.02)):
        loop, settings = _loop(gear, 0.0, gain, rate, sensors__imu__latency_s=latency)
        delay = cl.settings_delay_s(settings)
        critical = cl.critical_velocity(gear, cl.DamperLoop(gain, delay))
        speed = critical.speed_m_s + 1.0
        loop, _ = _loop(gear, speed, gain, rate, sensors__imu__latency_s=latency)
        loop.run(int(10 * rate))
        t, _, psi, applied = loop.history.arrays()
        measured = stability.time_domain_estimate(t, psi, skip_s=3.0)
        eigen = cl.eigenvalues(gear, speed, cl.DamperLoop(gain, delay))[0]
        assert measured.growth_rate_per_s == pytest.approx(eigen.real, rel=0.15)
        assert measured.frequency_hz == pytest.approx(abs(eigen.imag) / (2 * math.pi), rel=0.01)
        assert np.abs(applied).max() > 0.0


def test_the_onset_of_a_closed_loop_speed_ramp_is_the_closed_loop_critical_velocity(gear):
    gain, rate = 2.0, 200.0
    _, settings = _loop(gear, 0.0, gain, rate)
    critical = cl.critical_velocity(gear, cl.DamperLoop(gain, cl.settings_delay_s(settings)))
    start = critical.speed_m_s - 2.0
    ramp = SpeedSchedule('ramp', 0.0, start, 0.2, critical.speed_m_s + 2.0)
    loop, _ = _loop(gear, 0.0, gain, rate, schedule=ramp)
    loop.run(int(20.0 * rate))
    t, speed, psi, _ = loop.history.arrays()
    onset = onset_speed(t, speed, psi)
    open_loop = stability.critical_velocity(gear).speed_m_s
    assert onset == pytest.approx(critical.speed_m_s, abs=0.1)
    assert onset > open_loop + 3.0
