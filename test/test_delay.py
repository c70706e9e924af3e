"""The damper loop as a delay equation: exact roots, critical velocity, delay margin, chart.

Checked against what the delay module does not compute itself: the characteristic equation
1 + K e^{-sT} G(s) = 0 evaluated with a plain linear solve, the closed loop without delay
(the damper is then added torsional damping), Pade approximants of high order
(closed_loop), and long simulations of the delayed loop through the package's actuator,
whose transport delay is the loop's delay.
"""

import json
import math

import numpy as np
import pytest

from shimmy_ros.core.analysis import closed_loop, delay, stability
from shimmy_ros.core.control.damper import YawRateDamper
from shimmy_ros.core.physics import model, runway
from shimmy_ros.core.physics.model import State
from shimmy_ros.core.physics.parameters import load_parameters
from shimmy_ros.core.run.closed_loop import LockstepLoop
from shimmy_ros.core.run.session import GearSession, SpeedSchedule
from shimmy_ros.core.run.settings import defaults
from shimmy_ros.tools import stability_cli

PARAMS = load_parameters()


def characteristic(speed_m_s, gain, delay_s, s):
    """1 + K e^{-sT} c^T (sI - A)^{-1} b, by a plain solve (independent of delay.py)."""
    c = model.pack(PARAMS)
    a = model.jacobian(speed_m_s, c)
    b = model.moment_input_vector(c)
    x = np.linalg.solve(s * np.eye(model.N_STATES) - a, b.astype(complex))
    return 1.0 + gain * np.exp(-s * delay_s) * x[State.PSI_DOT]


@pytest.mark.parametrize('speed, gain, delay_s', [(9.0, 5.0, 0.04), (25.0, 10.0, 0.011),
                                                  (20.0, 2.0, 0.1)])
def test_roots_solve_the_characteristic_equation_and_converge(speed, gain, delay_s):
    spectrum = delay.rightmost_roots(PARAMS, speed, gain, delay_s)
    assert spectrum.converged
    # the shimmy root (the others sit close to open-loop poles of G, where this scalar form
    # is ill-conditioned)
    assert abs(characteristic(speed, gain, delay_s, spectrum.roots[0])) < 1e-9
    more = delay.rightmost_roots(PARAMS, speed, gain, delay_s, nodes=40, check=False)
    for s, s40 in zip(spectrum.roots[:3], more.roots[:3]):
        assert abs(s40 - s) < 1e-9 * abs(s)


def test_without_delay_the_damper_is_added_torsional_damping():
    spectrum = delay.rightmost_roots(PARAMS, 25.0, 3.0, 0.0)
    damped = PARAMS.replace(
        torsional_damping_nm_s_per_rad=PARAMS.torsional_damping_nm_s_per_rad + 3.0)
    expected = stability.least_stable(damped, 25.0)
    assert spectrum.roots[0].real == pytest.approx(expected.real, abs=1e-9)
    assert abs(spectrum.roots[0].imag) == pytest.approx(abs(expected.imag), abs=1e-9)


def test_the_exact_critical_velocity_is_what_pade_converges_to():
    # Issue 21: at K = 5 N m s/rad and 40 ms, Pade order 3 gives 9.225 m/s, order 1
    # 21.73 m/s, the converged answer is 9.0925 m/s.
    exact = delay.critical_velocity(PARAMS, 5.0, 0.04)
    assert exact.speed_m_s == pytest.approx(9.0925, abs=5e-4)
    high = closed_loop.critical_velocity(PARAMS, closed_loop.DamperLoop(5.0, 0.04, 10))
    assert exact.speed_m_s == pytest.approx(high.speed_m_s, rel=1e-7)
    order3, error3 = delay.pade_error(PARAMS, 5.0, 0.04, 3, exact)
    assert order3.speed_m_s == pytest.approx(9.225, abs=1e-3) and error3 > 0.01
    order1, error1 = delay.pade_error(PARAMS, 5.0, 0.04, 1, exact)
    assert order1.speed_m_s == pytest.approx(21.73, abs=1e-2) and error1 > 1.0
    # the onset frequency is the crossing root's
    root = delay.rightmost_roots(PARAMS, exact.speed_m_s, 5.0, 0.04).roots[0]
    assert abs(root.real) < 1e-6
    assert exact.frequency_hz == pytest.approx(abs(root.imag) / (2 * math.pi), rel=1e-6)


def _simulated_growth(gain, delay_steps, speed_m_s):
    """Growth rate of psi in a 10 s closed loop at 500 Hz (model step 2 ms) from 1 mrad."""
    node = defaults()
    node.update({'publish_rate_hz': 500.0, 'model_step_s': 2e-3,
                 'velocity_source': 'constant', 'velocity.constant_m_s': speed_m_s,
                 'actuator.enabled': True, 'actuator.delay_steps': delay_steps,
                 'actuator.command_answers': 'gear_states'})
    session = GearSession(PARAMS, SpeedSchedule.from_settings(node),
                          runway.from_settings(node), 2e-3, 1, 1e-3)
    session.configure_rig(node)
    loop = LockstepLoop(session, YawRateDamper(gain, 50.0), 'gear_states')
    loop.run(5000)
    t, _, psi, _ = loop.history.arrays()
    return stability.time_domain_estimate(t, psi, skip_s=2.0).growth_rate_per_s, \
        closed_loop.settings_delay_s(node, 'gear_states')


@pytest.mark.parametrize('gain, delay_steps', [(5.0, 20), (10.0, 5), (2.0, 10)])
def test_critical_velocity_agrees_with_a_simulation_of_the_delayed_loop(gain, delay_steps):
    # The loop's delay: delay_steps model steps of the actuator plus half the 2 ms hold.
    loop_delay = 2e-3 * delay_steps + 1e-3
    exact = delay.critical_velocity(PARAMS, gain, loop_delay)
    assert exact.found
    below, t_below = _simulated_growth(gain, delay_steps, 0.98 * exact.speed_m_s)
    above, t_above = _simulated_growth(gain, delay_steps, 1.02 * exact.speed_m_s)
    assert t_below == t_above == pytest.approx(loop_delay)
    assert below < 0.0 < above
    simulated = exact.speed_m_s * (0.98 + 0.04 * -below / (above - below))
    assert simulated == pytest.approx(exact.speed_m_s, rel=5e-3)
    if delay_steps == 20:      # where Pade order 3 is off by more than 1 %
        _, error = delay.pade_error(PARAMS, gain, loop_delay, 3, exact)
        assert abs(error) > 0.01
        assert abs(simulated - exact.speed_m_s) < 0.25 * abs(error) * exact.speed_m_s


def test_delay_margin_is_where_a_root_reaches_the_axis():
    margin = delay.delay_margin(PARAMS, 12.0, 5.0, 0.005)
    assert margin.stable and margin.margin_s is not None
    t = margin.critical_delay_s
    on_axis = delay.rightmost_roots(PARAMS, 12.0, 5.0, t)
    assert abs(on_axis.roots[0].real) < 1e-7
    assert on_axis.roots[0].imag / (2 * math.pi) == pytest.approx(margin.crossover_hz,
                                                                  rel=1e-6)
    assert abs(characteristic(12.0, 5.0, t, on_axis.roots[0])) < 1e-9
    assert delay.rightmost_roots(PARAMS, 12.0, 5.0, 0.999 * t).abscissa < 0.0
    assert delay.rightmost_roots(PARAMS, 12.0, 5.0, 1.001 * t).abscissa > 0.0
    # every delay below the margin is stable
    for tau in np.linspace(0.005, 0.99 * t, 7):
        assert delay.rightmost_roots(PARAMS, 12.0, 5.0, float(tau), check=False).abscissa < 0


def test_an_unstable_loop_has_no_margin():
    margin = delay.delay_margin(PARAMS, 25.0, 5.0, 0.04)
    assert not margin.stable and margin.margin_s is None
    assert 'unstable' in margin.describe()


def test_chart_curves_are_where_roots_sit_on_the_axis():
    chart = delay.stability_chart(PARAMS, 25.0, np.linspace(0.0, 20.0, 5),
                                  np.linspace(0.0, 0.05, 4))
    assert chart.abscissa.shape == (4, 5)
    assert chart.abscissa[0, 0] > 0.0          # no damper at 25 m/s: shimmy
    assert chart.abscissa[0, -1] < 0.0         # K = 20 without delay: damped
    assert chart.curves
    for curve in chart.curves[:3]:
        for k, t in curve[::max(1, len(curve) // 4)]:
            roots = delay.rightmost_roots(PARAMS, 25.0, float(k), float(t), count=8).roots
            assert np.min(np.abs(roots.real)) < 1e-6


def test_cli_reports_exact_pade_error_and_margins(capsys):
    code = stability_cli.main(['--damper-gain', '5', '--loop-delay', '0.04',
                               '--no-limit-cycles', '--speeds', '5:10:5'])
    out = capsys.readouterr().out
    assert code == 0
    assert 'exact delay' in out and '9.093 m/s' in out
    assert 'WARNING: Pade order 3 is off by 1.46 %' in out
    code = stability_cli.main(['--damper-gain', '5', '--loop-delay', '0.04', '--json',
                               '--no-limit-cycles', '--speeds', '5:10:5'])
    result = json.loads(capsys.readouterr().out)['closed_loop']
    assert result['critical_velocity']['speed_m_s'] == pytest.approx(9.0925, abs=5e-4)
    assert result['pade']['relative_error'] == pytest.approx(0.0146, abs=5e-4)
    first = result['sweep'][0]
    assert first['verdict'] == 'decaying' and first['delay_margin_s'] > 0.0
    assert result['sweep'][1]['delay_margin_s'] is None     # 10 m/s: past the onset


@pytest.mark.parametrize('gain, delay_s', [(10.0, 0.0055), (5.0, 0.041), (2.0, 0.05)])
def test_the_verdicts_closed_loop_onset_is_the_delay_equations(gain, delay_s):
    # The node's verdict analyses the loop with a Pade approximant (cheap at run time): its
    # onset must be the exact one.
    from shimmy_ros.core.analysis import verdict
    linear = verdict.LinearAnalysis(PARAMS, closed_loop.DamperLoop(gain, delay_s))
    exact = delay.critical_velocity(PARAMS, gain, delay_s)
    assert linear.critical_velocity().speed_m_s == pytest.approx(exact.speed_m_s, rel=1e-7)
    rate = linear.growth_rate_per_s(1.01 * exact.speed_m_s)
    assert rate == pytest.approx(
        delay.rightmost_roots(PARAMS, 1.01 * exact.speed_m_s, gain, delay_s).abscissa,
        rel=1e-6, abs=1e-9)


def test_rig_diagnostics_show_the_delay_margin_against_the_measured_latency():
    from shimmy_ros.core.analysis import verdict
    from shimmy_ros.core.run.rig import rig_status
    node = defaults()
    node.update({'publish_rate_hz': 500.0, 'model_step_s': 2e-3,
                 'velocity_source': 'constant', 'velocity.constant_m_s': 12.0,
                 'actuator.enabled': True, 'actuator.delay_steps': 10,
                 'actuator.command_answers': 'gear_states',
                 'actuator.controller_gain_nm_s_per_rad': 5.0})
    session = GearSession(PARAMS, SpeedSchedule.from_settings(node),
                          runway.from_settings(node), 2e-3, 1, 1e-3)
    session.configure_rig(node)
    session.set_loop(verdict.loop_from_settings(node))
    loop = LockstepLoop(session, YawRateDamper(5.0, 50.0), 'gear_states')
    loop.run(50)
    loop_delay = closed_loop.settings_delay_s(node, 'gear_states')      # 21 ms
    expected = delay.delay_margin(PARAMS, 12.0, 5.0, loop_delay)
    assert expected.stable and expected.margin_s > 0.005
    values, problems = rig_status(session, {'applied_p99_ms': 1.0}, None)
    assert values['loop.modelled_delay_ms'] == pytest.approx(1e3 * loop_delay)
    assert values['loop.delay_margin_ms'] == pytest.approx(1e3 * expected.margin_s, rel=1e-9)
    assert not any('delay margin' in p for p in problems)
    too_slow = 1e3 * expected.margin_s + 0.5
    _, problems = rig_status(session, {'applied_p99_ms': too_slow}, None)
    assert any('exceeds the delay margin' in p for p in problems)
