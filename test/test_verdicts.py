"""The shimmy verdict (analysis/verdict.py) in the session, the diagnostics and shimmy_report.

On the shipped take-off roll and on speed ramps over flat and ISO 8608 class C runways,
open and closed loop: no warning below the (closed-loop) critical velocity, and the onset
of self-excited growth within 1 m/s of the analysed one. The analysed values come from
stability.critical_velocity and closed_loop.critical_velocity, called here directly.
Runs are short and seeded (the shipped seed 7 of config/take_off_roll.yaml).
"""

import json
import sys

import numpy as np
import pytest
import yaml

from conftest import REPO
from rosutil import node_env, NodeProcess, values
from shimmy_ros.core.analysis import closed_loop, stability
from shimmy_ros.core.analysis import verdict as verdicts
from shimmy_ros.core.control.damper import YawRateDamper
from shimmy_ros.core.physics import runway
from shimmy_ros.core.physics.parameters import load_parameters
from shimmy_ros.core.run import monitor
from shimmy_ros.core.run.closed_loop import LockstepLoop
from shimmy_ros.core.run.pacing import Pacer, TimingStats
from shimmy_ros.core.run.session import GearSession, SpeedSchedule
from shimmy_ros.core.run.settings import defaults
from shimmy_ros.tools import report_cli, simulate_cli

MS = 1_000_000


@pytest.fixture(scope='module')
def gear():
    return load_parameters()


def _report():
    return monitor.RunReport(
        mode='realtime', timing=TimingStats(MS).window(0, 0, 0), pacer=Pacer(MS),
        cpu_share=0.1, rtf_tolerance=0.05, velocity_age_s=None, velocity_timeout_s=0.5,
        profile_source='test', recording='off')


def _settings(ramp, rough, gain, rate_hz=1000.0):
    node = defaults()
    node.update({'velocity_source': 'ramp', 'velocity.ramp_start_m_s': ramp[0],
                 'velocity.ramp_rate_m_s2': ramp[1], 'velocity.ramp_end_m_s': ramp[2],
                 'publish_rate_hz': rate_hz})
    if rough:
        node.update({'runway.kind': 'iso8608', 'runway.iso_class': 'C', 'runway.seed': 7})
    if gain is not None:
        node.update({'actuator.enabled': True, 'sensors.imu.enabled': True,
                     'sensors.imu.rate_hz': rate_hz,
                     'actuator.controller_gain_nm_s_per_rad': gain})
    return node


def _run(gear, node, seconds, gain=None):
    """Run a session (closed loop with the damper if ``gain``); the node's 1 Hz statuses.

    Returns (time, psi, speed arrays, [(speed, level, verdict, values)] once a second).
    """
    steps = int(round(1.0 / (node['publish_rate_hz'] * node['model_step_s'])))
    s = GearSession(gear, SpeedSchedule.from_settings(node), runway.from_settings(node),
                    node['model_step_s'], steps, node['initial_disturbance_rad'])
    s.configure_rig(node)
    loop = None
    if gain is not None:
        loop = LockstepLoop(s, YawRateDamper(gain, 50.0), 'imu')
    per_second = s.periods_per_second
    t, psi, v, statuses = [], [], [], []
    for _ in range(int(round(seconds))):
        if loop is None:
            for _ in range(per_second):
                sample = s.run_period()
                t.append(sample.time_s)
                psi.append(sample.state[0])
                v.append(sample.speed_m_s)
        else:
            loop.run(per_second)
        level, _, values = monitor.run_status(s, _report())
        statuses.append((values['speed_m_s'], level, values['verdict'], values))
    if loop is not None:
        t, v, psi, _ = loop.history.arrays()
    assert not s.diverged
    return np.array(t), np.array(psi), np.array(v), statuses, s


def _analysed(gear, node, gain):
    """The critical velocity of the stability analysis (closed loop with the damper)."""
    if gain is None:
        return stability.critical_velocity(gear).speed_m_s
    delay = closed_loop.settings_delay_s(node, 'imu')
    return closed_loop.critical_velocity(gear, closed_loop.DamperLoop(gain, delay)).speed_m_s


def _check(gear, node, t, psi, v, statuses, s, analysed, rough):
    below = [x for x in statuses if x[0] < analysed]
    assert below and all(level == 'OK' for _, level, _, _ in below), below
    assert any(verdict == 'growing' for speed, _, verdict, _ in statuses if speed > analysed)
    linear = s.linear
    assert linear.critical_velocity().speed_m_s == pytest.approx(analysed, abs=1e-4)
    windows = verdicts.run_verdicts(t, psi, v, linear, rough)       # what shimmy_report says
    assert not [w for w in windows if w.speed_m_s < analysed and w.verdict in verdicts.WARNINGS]
    onset = verdicts.onset(t, psi, v, linear)
    assert onset is not None and abs(onset.speed_m_s - analysed) <= 1.0, (onset, analysed)
    return onset


def test_the_shipped_take_off_roll_warns_only_past_the_critical_velocity(gear):
    node = defaults()
    node.update(yaml.safe_load((REPO / 'config' / 'take_off_roll.yaml').read_text())
                ['/**']['ros__parameters'])
    t, psi, v, statuses, s = _run(gear, node, 22.0)
    analysed = _analysed(gear, node, None)
    assert analysed == pytest.approx(16.94, abs=0.01)       # the default gear (61 km/h)
    _check(gear, node, t, psi, v, statuses, s, analysed, True)
    # below the critical velocity the rough runway's response is called what it is
    assert any(verdict == 'forced_response' for speed, _, verdict, _ in statuses
               if speed < analysed)
    # no 'limit cycle' in the linear range just past the onset (the 0.30 deg)
    assert all(x[2] != 'limit_cycle' or x[3]['shimmy_oscillation_amplitude_rad'] >
               verdicts.LINEAR_RANGE_RAD for x in statuses)
    assert statuses[-1][2] == 'limit_cycle'                 # at 30 m/s: 15-17 deg


@pytest.mark.parametrize('ramp,rough,gain,seconds', [
    ((10.0, 1.0, 25.0), False, None, 15.0),
    ((10.0, 1.0, 25.0), True, None, 15.0),
    ((15.0, 1.0, 30.0), False, 2.0, 15.0),
    ((15.0, 1.0, 35.0), True, 2.0, 20.0),
    ((20.0, 1.0, 40.0), True, 5.0, 20.0),
])
def test_speed_ramps_open_and_closed_loop(gear, ramp, rough, gain, seconds):
    node = _settings(ramp, rough, gain)
    t, psi, v, statuses, s = _run(gear, node, seconds, gain)
    analysed = _analysed(gear, node, gain)
    if gain is not None:                                    # the 21.2 and 26.9 m/s
        assert analysed == pytest.approx({2.0: 21.22, 5.0: 26.94}[gain], abs=0.01)
        assert all(values['critical_velocity_loop'].startswith('closed')
                   and values['critical_velocity_m_s'] == pytest.approx(analysed, abs=1e-4)
                   for _, _, _, values in statuses)
    _check(gear, node, t, psi, v, statuses, s, analysed, rough)
    if gain is not None:             # without commands in effect nothing closes the loop
        open_loop = stability.critical_velocity(gear).speed_m_s
        windows = verdicts.run_verdicts(t, psi, v, s.linear, rough, command_time_s=np.zeros(0),
                                        command_timeout_s=0.05)
        between = [w.verdict for w in windows if open_loop < w.speed_m_s < analysed]
        assert between and set(between) == {'growing'}


@pytest.mark.parametrize('before,after,rough', [(5.0, 16.0, True), (28.0, 14.0, False)])
def test_the_transient_after_a_speed_step_below_the_critical_velocity_is_no_warning(
        gear, before, after, rough):
    """A step onto a rough runway's resonance, and down from a limit cycle at 28 m/s."""
    assert after < stability.critical_velocity(gear).speed_m_s < 28.0
    profile = runway.iso8608('C', 7) if rough else runway.flat()
    s = GearSession(gear, SpeedSchedule('constant', before, 0, 0, 0), profile, 1e-3, 1, 1e-3)
    for _ in range(4000):
        s.run_period()
    s.set_external_speed(after)
    statuses = []
    for _ in range(12):                                   # every 0.25 s for 3 s
        for _ in range(250):
            s.run_period()
        level, text, values = monitor.run_status(s, _report())
        statuses.append((level, values['verdict'], text))
    assert all(level == 'OK' for level, _, _ in statuses), statuses
    assert {v for _, v, _ in statuses} <= {'decaying', 'forced_response'}


@pytest.mark.parametrize('offset,verdict,level', [(+0.05, 'unstable_at_rest', 'WARN'),
                                                  (-0.05, 'decaying', 'OK')])
def test_at_rest_the_verdict_turns_at_the_critical_velocity(gear, offset, verdict, level):
    speed = stability.critical_velocity(gear).speed_m_s + offset
    s = GearSession(gear, SpeedSchedule('constant', speed, 0, 0, 0), steps_per_period=5,
                    initial_disturbance_rad=0.0)
    for _ in range(400):
        s.run_period()
    got_level, text, values = monitor.run_status(s, _report())
    assert (values['verdict'], got_level) == (verdict, level), text


def test_a_damper_holding_psi_small_is_not_a_shimmy_warning(gear):
    """Issue 21: K = 10 at 25 m/s, psi held near the gyro's noise; closed-loop critical."""
    node = defaults()
    node.update({'velocity.constant_m_s': 25.0, 'publish_rate_hz': 1000.0,
                 'initial_disturbance_rad': 1e-5, 'actuator.enabled': True,
                 'sensors.imu.enabled': True, 'sensors.imu.rate_hz': 1000.0,
                 'sensors.seed': 1, 'actuator.controller_gain_nm_s_per_rad': 10.0})
    t, psi, v, statuses, s = _run(gear, node, 5.0, 10.0)
    analysed = _analysed(gear, node, 10.0)
    assert analysed > 30.0 and np.max(np.abs(psi[t > 2.0])) < 1e-4
    assert [x[1] for x in statuses] == ['OK'] * 5
    assert all(x[3]['critical_velocity_m_s'] == pytest.approx(analysed, abs=1e-4)
               and x[3]['critical_velocity_open_loop_m_s'] < 17.0 for x in statuses)
    open_loop = GearSession(gear, SpeedSchedule('constant', 25.0, 0, 0, 0))
    assert open_loop.linear.describe_loop() == 'open' and open_loop.verdict() == 'growing'
    # the same settings without a controller answering: nothing closes the loop
    steps = int(round(1.0 / (node['publish_rate_hz'] * node['model_step_s'])))
    alone = GearSession(gear, SpeedSchedule.from_settings(node), dt_s=node['model_step_s'],
                        steps_per_period=steps, initial_disturbance_rad=1e-5)
    alone.configure_rig(node)
    for _ in range(1000):
        alone.run_period()
    level, text, values = monitor.run_status(alone, _report())
    assert values['critical_velocity_loop'].startswith('open: no controller command')
    assert values['critical_velocity_m_s'] == pytest.approx(
        stability.critical_velocity(gear).speed_m_s, abs=1e-4)
    assert (level, values['verdict']) == ('WARN', 'growing'), text


def test_shimmy_report_gives_the_closed_loop_onset_of_a_recorded_ramp(gear, tmp_path, capsys):
    path = tmp_path / 'k2.mcap'
    assert simulate_cli.main(['--ramp', '15:1:30', '--duration', '15', '--damper-gain', '2',
                              '--rate', '500', '-o', str(path), '--quiet']) == 0
    capsys.readouterr()
    assert report_cli.main([str(path), '--json', '-']) == 0
    run = json.loads(capsys.readouterr().out)['runs'][0]
    node = _settings((15.0, 1.0, 30.0), False, 2.0, rate_hz=500.0)
    analysed = _analysed(gear, node, 2.0)                  # 1 ms loop delay at 500 Hz
    assert run['loop'].startswith('closed') and run['critical_velocity_m_s'] == \
        pytest.approx(analysed, abs=1e-4)
    assert abs(run['onset_speed_m_s'] - analysed) <= 1.0, (run, analysed)
    assert set(run['verdict_windows']) <= set(verdicts.VERDICTS)
    assert run['verdict'] in ('growing', 'limit_cycle')


def test_over_dds_gear_sim_with_the_damper_reports_the_closed_loop(run, tmp_path, gear):
    """The node pair in real time (K = 10 at 25 m/s): closed-loop critical, no warning."""
    node, probe = run('actuator.enabled:=true', 'sensors.imu.enabled:=true',
                      'actuator.controller_gain_nm_s_per_rad:=10.0',
                      'velocity.constant_m_s:=25.0', 'initial_disturbance_rad:=1e-5',
                      'record:=false')
    damper = NodeProcess([sys.executable, '-m', 'shimmy_ros.ros.damper', '--ros-args', '-r',
                          f'__ns:={probe.ns}', '-p', 'gain_nm_s_per_rad:=10.0'],
                         tmp_path / 'damper.log', node_env())
    try:
        probe.subscribe('diagnostics')
        # (with a cold compile cache the analysis is 'pending' for a while: wait for it)
        probe.wait_diagnostics(lambda v: v['critical_velocity_loop'].startswith('closed')
                               and v['critical_velocity_m_s'] != 'pending',
                               'the closed loop analysed in the diagnostics', timeout=120.0)
        seen = len(probe.statuses())
        probe.spin_until(lambda: len(probe.statuses()) >= seen + 3, 30.0, '3 more statuses')
    finally:
        damper.stop()
    settings = dict(defaults(), **{'actuator.enabled': True, 'sensors.imu.enabled': True})
    analysed = _analysed(gear, settings, 10.0)               # 2.5 ms loop delay at 200 Hz
    statuses = [(s['message'], values(s)) for s in probe.statuses()]
    ready = next(i for i, (_, v) in enumerate(statuses) if v['critical_velocity_m_s'] != 'pending')
    closed = [(m, v) for m, v in statuses[ready:]
              if v['critical_velocity_loop'].startswith('closed')]
    assert len(closed) >= 3
    for message, v in closed:
        assert float(v['critical_velocity_m_s']) == pytest.approx(analysed, abs=1e-3)
        assert v['verdict'] in ('decaying', 'forced_response') and 'shimmy' not in message, \
            message
        # the loop's delay margin at this speed, beside the delay the analysis assumes
        assert float(v['loop.modelled_delay_ms']) == pytest.approx(2.5)
        assert float(v['loop.delay_margin_ms']) > 1.0
