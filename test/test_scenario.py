"""Fault scenarios (core/run/scenario.py): each kind acts as specified, runs re-simulate alike.

Runs are short (1-3 s at 200 Hz) sessions without ROS; one offline run of a shipped scenario
goes through shimmy_simulate and shimmy_resimulate and is compared byte for byte.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO
from runfiles import rewrite
from shimmy_ros.core.analysis.run_report import load_series
from shimmy_ros.core.control.damper import YawRateDamper
from shimmy_ros.core.formats import mcap_io
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.formats.inputs import yaw_rate_from_imu_cdr
from shimmy_ros.core.formats.mcap_io import read_run
from shimmy_ros.core.physics.model import State
from shimmy_ros.core.physics.parameters import load_parameters
from shimmy_ros.core.physics.runway import ISO8608_CLASS_GD_N0_M3
from shimmy_ros.core.run import stepper
from shimmy_ros.core.run.closed_loop import LockstepLoop
from shimmy_ros.core.run.scenario import load_scenario, Scenario, ScenarioError
from shimmy_ros.core.run.session import GearSession, SpeedSchedule
from shimmy_ros.core.run.settings import defaults
from shimmy_ros.tools import resimulate_cli, simulate_cli

RATE_HZ = 200.0
DT = 0.001
STEPS = 5                       # 200 Hz at 1 ms steps
PARAMS = load_parameters()
CODEC = MessageLibrary().codec('sensor_msgs/msg/JointState')


def settings(**changes):
    node = defaults()
    node.update({'publish_rate_hz': RATE_HZ, 'sensors.imu.enabled': True,
                 'sensors.imu.rate_hz': RATE_HZ, 'sensors.encoder.enabled': True,
                 'sensors.encoder.rate_hz': RATE_HZ})
    node.update(changes)
    return node


def session(events, speed=12.0, actuator=False, seed=5, **changes):
    node = settings(**{'velocity.constant_m_s': speed, 'actuator.enabled': actuator,
                       **changes})
    s = GearSession(PARAMS, SpeedSchedule.from_settings(node), None, DT, STEPS, 1e-3)
    s.configure_rig(node)
    if events is not None:
        s.set_scenario(Scenario.from_data({'seed': seed, 'events': events}))
    return s


def run_open(s, periods):
    """Run open loop; per period: (time, psi, z_t, gyro, accel?, encoder or None), events."""
    rows, events = [], []
    for _ in range(periods):
        assert s.step_period() is not None
        t = s.sim.time_s
        out = dict(s.rig_messages(int(round(t * 1e9))))
        gyro = yaw_rate_from_imu_cdr(out['imu'])[1] if 'imu' in out else None
        enc = CODEC.decode(out['yaw_encoder'])['position'][0] if 'yaw_encoder' in out else None
        rows.append((t, float(s.sim.state[State.PSI]), float(s.sim.state[State.Z_T]),
                     gyro, enc))
        events.extend(s.take_fault_events())
    return rows, events


def window(rows, lo, hi):
    """The rows of the periods ending in (lo, hi], s (counted in whole periods)."""
    a, b = round(lo * RATE_HZ), round(hi * RATE_HZ)
    return [r for r in rows if a < round(r[0] * RATE_HZ) <= b]


GYRO = {'sensor': 'gyro', 'trigger': {'time_s': 0.4}, 'duration_s': 0.3}


def test_sensor_freeze_holds_the_output_constant_over_its_interval_only():
    rows, events = run_open(session([dict(GYRO, kind='sensor_freeze')]), 200)
    inside = [r[3] for r in window(rows, 0.4, 0.7)]
    assert len(inside) == 60 and len(set(inside)) == 1          # 0.3 s at 200 Hz
    assert len({r[3] for r in window(rows, 0.7, 1.0)}) == 60    # live again afterwards
    periods = [(e['event'], round(e['t_s'] * RATE_HZ)) for e in events]
    assert periods == [('fault_start', 80), ('fault_end', 140)]


@pytest.mark.parametrize('kind, values, check', [
    ('sensor_bias', {'bias': 0.25}, lambda d, t: np.allclose(d, 0.25, atol=1e-12)),
    ('sensor_drift', {'rate_per_s': 2.0},
     lambda d, t: np.allclose(d, 2.0 * (t - 0.4), atol=1e-12)),
    ('sensor_noise', {'sd': 0.5}, lambda d, t: 0.3 < np.std(d) < 0.7 and abs(np.mean(d)) < 0.2),
    ('sensor_quantisation', {'step': 0.125}, None),
])
def test_sensor_faults_change_the_gyro_by_what_they_say_inside_the_interval(
        kind, values, check):
    base, _ = run_open(session(None), 200)
    rows, _ = run_open(session([dict(GYRO, kind=kind, **values)]), 200)
    for a, b in zip(base, rows):
        assert a[1] == b[1]                      # open loop: the gear does not notice
    t = np.array([r[0] for r in window(rows, 0.4, 0.7)])
    out = np.array([r[3] for r in window(rows, 0.4, 0.7)])
    true = np.array([r[3] for r in window(base, 0.4, 0.7)])
    if check is None:                            # quantised: multiples of the step
        assert np.all(np.round(out / 0.125) * 0.125 == out) and np.any(out != true)
        assert np.all(np.abs(out - true) <= 0.0625 + 1e-12)
    else:
        assert check(out - true, t)
    assert [r[3] for r in window(rows, 0.7, 1.0)] == [r[3] for r in window(base, 0.7, 1.0)]


def test_dropout_loses_the_messages_and_encoder_quantisation_coarsens_counts():
    events = [dict(GYRO, kind='sensor_dropout'),
              {'kind': 'sensor_quantisation', 'sensor': 'encoder', 'step': 0.01,
               'trigger': {'time_s': 0.2}, 'end_s': 0.5},
              {'kind': 'sensor_freeze', 'sensor': 'encoder', 'trigger': {'time_s': 0.6},
               'duration_s': 0.1}]
    rows, _ = run_open(session(events), 200)
    assert all(r[3] is None for r in window(rows, 0.4, 0.7))
    assert all(r[3] is not None for r in window(rows, 0.7, 1.0) + window(rows, 0.0, 0.4))
    coarse = [r[4] for r in window(rows, 0.2, 0.5)]
    assert all(abs(round(v / 0.01) * 0.01 - v) < 1e-15 for v in coarse)
    assert {round(v, 12) for v in coarse} <= {0.0, 0.01, -0.01}     # |psi| < 1 mrad + ...
    assert len({r[4] for r in window(rows, 0.6, 0.7)}) == 1


def test_triggers_by_speed_and_by_state_fire_at_the_first_period_that_meets_them():
    node = settings(velocity_source='ramp', **{'velocity.ramp_start_m_s': 5.0,
                                               'velocity.ramp_rate_m_s2': 10.0})
    s = GearSession(PARAMS, SpeedSchedule.from_settings(node), None, DT, STEPS, 1e-3)
    s.configure_rig(node)
    s.set_scenario(Scenario.from_data({'events': [
        {'kind': 'sensor_bias', 'sensor': 'gyro', 'bias': 1.0,
         'trigger': {'speed_above_m_s': 8.0}},
        {'kind': 'sensor_bias', 'sensor': 'accel', 'bias': 1.0,
         'trigger': {'state': 'psi', 'abs_above': 0.0009}}]}))
    _, events = run_open(s, 100)
    starts = {e['fault']: e['t_s'] for e in events}
    # speed 5 + 10 t passes 8 m/s at 0.3 s; the first period starting after it: 0.305 s
    assert starts['sensor_bias 0'] == pytest.approx(0.305)
    # psi starts at the 1 mrad disturbance: above 0.9 mrad at once
    assert starts['sensor_bias 1'] == 0.0


def actuator_run(events, periods=120, delay_s=None):
    """Commands 0.01 k N m at period k, by hand: the applied moment at each period's end."""
    s = session(events, actuator=True)
    applied = []
    for k in range(periods):
        values = s.step_period()
        applied.append(float(values[stepper.APPLIED_MOMENT]))
        s.command(0.01 * k)
    return np.array(applied), s


def test_actuator_latency_loss_stuck_and_saturation_act_on_the_applied_moment():
    window_ = {'trigger': {'time_s': 0.2}, 'duration_s': 0.2}      # periods 40-79
    base, _ = actuator_run(None)
    assert np.allclose(base[1:], 0.01 * np.arange(119))            # next period, no slew
    late, _ = actuator_run([dict(window_, kind='actuator_latency', delay_s=0.02)])
    # commands received in the interval act 20 steps = 4 periods later
    assert np.allclose(late[45:80], 0.01 * (np.arange(45, 80) - 5))
    assert np.allclose(late[:41], base[:41])
    lost, s = actuator_run([dict(window_, kind='actuator_command_loss')])
    # the last command before the interval holds for the 50 ms timeout, then zero moment
    assert np.allclose(lost[40:50], 0.39) and np.all(lost[50:80] == 0.0)
    assert s.faults.commands_lost == 40 and np.allclose(lost[81:], base[81:])
    stuck, _ = actuator_run([dict(window_, kind='actuator_stuck')])
    assert np.all(stuck[40:80] == base[39]) and np.allclose(stuck[80:], base[80:])
    sat, _ = actuator_run([dict(window_, kind='actuator_saturation', max_torque_nm=0.5)])
    assert np.all(sat[40:80] == np.clip(base[40:80], -0.5, 0.5)) and base[79] > 0.5


def damped_psi(events, seconds=3.0):
    s = session(events, speed=25.0, actuator=True)
    loop = LockstepLoop(s, YawRateDamper(10.0, 50.0), 'imu')
    loop.run(int(seconds * RATE_HZ))
    t, _, psi, _ = loop.history.arrays()
    return t, psi


def test_a_sign_flip_makes_the_damped_loop_grow_where_it_decayed():
    t, base = damped_psi(None)
    _, flipped = damped_psi([{'kind': 'actuator_sign_flip', 'trigger': {'time_s': 1.0}}])
    late = t > 2.5
    assert np.max(np.abs(base[late])) < 0.1 * np.max(np.abs(base[t < 0.5]))   # it decays
    assert np.max(np.abs(flipped[late])) > 5.0 * np.max(np.abs(flipped[t < 1.0]))
    assert np.array_equal(base[t <= 1.0], flipped[t <= 1.0])


def test_a_bump_shows_in_the_runway_input_and_a_patch_has_its_class_roughness():
    s = session([{'kind': 'runway_bump', 'height_m': 0.03, 'length_m': 1.0,
                  'offset_m': 0.5, 'trigger': {'time_s': 0.5}}])
    rows, events = run_open(s, 200)
    start = events[0]['start_m']
    assert start == pytest.approx(12.0 * 0.5 + 0.5)
    assert s.sim.profile.elevation(start + 0.5) == pytest.approx(0.03)   # h at L/2
    assert s.sim.profile.elevation(start - 0.1) == 0.0
    z_t = np.array([r[2] for r in rows])
    base, _ = run_open(session(None), 200)
    quiet = max(abs(r[2]) for r in base)            # (psi moves z_t a little: A tau psi)
    assert np.max(np.abs(z_t)) > 1e-2 > 1000 * quiet
    assert events[1]['event'] == 'fault_end'
    assert events[1]['t_s'] == pytest.approx(0.5 + 1.5 / 12.0, abs=0.006)  # wheel crossed
    rms = {}
    for cls in 'AE':
        s = session([{'kind': 'runway_patch', 'iso_class': cls, 'length_m': 400.0,
                      'seed': 3, 'trigger': {'time_s': 0.0}}])
        run_open(s, 1)
        x = np.linspace(1.0, 399.0, 4000)
        z = s.sim.profile.elevation(x)
        assert s.sim.profile.elevation(0.0) == 0.0 and s.sim.profile.elevation(400.0) == 0.0
        rms[cls] = np.std(z)
    # ISO 8608: G_d(n0) of class E is 256 times class A's: amplitudes 16 times
    ratio = np.sqrt(ISO8608_CLASS_GD_N0_M3['E'] / ISO8608_CLASS_GD_N0_M3['A'])
    assert rms['E'] / rms['A'] == pytest.approx(ratio, rel=1e-6)


def test_a_shipped_scenario_resimulates_byte_for_byte_and_its_report_shades_it(
        tmp_path, capsys):
    scenario = REPO / 'config' / 'scenario_actuator_stuck.yaml'
    first, again = tmp_path / 'a.mcap', tmp_path / 'b.mcap'
    assert simulate_cli.main(['--speed', '25', '--damper-gain', '10', '--duration', '3',
                              '--rate', '200', '--scenario', str(scenario), '-o', str(first),
                              '--quiet']) == 0
    assert resimulate_cli.main([str(first), '-o', str(again), '--quiet']) == 0
    a, b = read_run(first), read_run(again)
    for topic in ('/gear_states', '/tire_wrench', '/sensors/imu', '/actuator/applied',
                  '/gear_sim/events'):
        assert a.channels[topic].messages == b.channels[topic].messages, topic
    codec = MessageLibrary().codec('std_msgs/msg/String')
    events = [json.loads(codec.decode(d)['data']) for _, d in
              a.channels['/gear_sim/events'].messages]
    assert [(e['event'], e['fault']) for e in events] == [
        ('fault_start', 'bump'), ('fault_start', 'actuator stuck'), ('fault_end', 'bump'),
        ('fault_end', 'actuator stuck')]
    assert a.run_metadata['scenario'] == load_scenario(scenario).to_dict()
    # the recording is data: a forged scenario in it is refused with one line
    for n, forged in enumerate(({'events': [{'kind': 'actuator_stuck',
                                             'trigger': {'time_s': -1.0}}]}, 'x', None)):
        def craft(name, values, forged=forged):
            if name != 'shimmy_ros':
                return values
            return mcap_io.encode_metadata(dict(a.run_metadata, scenario=forged))
        bad = rewrite(first, tmp_path / f'forged{n}.mcap', metadata=craft)
        assert resimulate_cli.main([str(bad), '-o', str(tmp_path / f'o{n}.mcap'),
                                    '--quiet']) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and 'scenario' in err[0], err
    series = load_series(first)
    spans = series.fault_spans
    assert [name for name, _, _ in spans] == ['bump', 'actuator stuck']
    stuck = spans[1]
    assert stuck[2] - stuck[1] == pytest.approx(1.5, abs=1e-9)
    # shimmy_report's time histories: one shaded span per fault on every axis, labelled
    from shimmy_ros.core.analysis import plots
    fig, axes = plots._plt().subplots(2, 1)
    plots._fault_spans(axes, [series])
    assert [len(ax.patches) for ax in axes] == [2, 2]
    assert [t.get_text() for t in axes[0].texts] == ['bump', 'actuator stuck']
    assert axes[1].patches[1].get_x() == pytest.approx(stuck[1])
    plots._plt().close(fig)


def test_too_much_runway_is_refused_and_diagnostics_name_the_active_faults():
    patches = [{'kind': 'runway_patch', 'name': f'p{i}', 'iso_class': 'C', 'length_m': 2000.0,
                'seed': i, 'trigger': {'time_s': 0.0}} for i in range(6)]
    with pytest.raises(ScenarioError, match='more than the limit of 200000'):
        session(patches)
    s = session([{'kind': 'actuator_command_loss', 'name': 'loss',
                  'trigger': {'time_s': 0.0}}], actuator=True)
    s.step_period()
    s.command(1.0)
    assert s.faults.report() == {'scenario.active': 'loss', 'scenario.ended': 0,
                                 'scenario.commands_lost': 1}


def test_every_shipped_scenario_loads():
    files = sorted((REPO / 'config').glob('scenario_*.yaml'))
    assert len(files) >= 4
    for path in files:
        assert load_scenario(path).events


@pytest.mark.parametrize('text, named', [
    ('events: [{kind: sensor_melt, sensor: gyro, trigger: {time_s: 1}}]', "'sensor_melt'"),
    ('events: [{kind: sensor_bias, sensor: gyro, bias: 1, trigger: {time_s: .nan}}]',
     'nan'),
    ('events: [{kind: actuator_stuck, trigger: {time_s: 1}, duration_s: -2}]', '-2'),
    ('events: [{kind: actuator_stuck, trigger: {time_s: 1}, duration_s: 0}]', 'positive'),
    ('events: [{kind: sensor_bias, sensor: gyro, trigger: {time_s: 1}}]', 'needs bias'),
    ('events: [{kind: sensor_bias, sensor: gps, bias: 1, trigger: {time_s: 1}}]', "'gps'"),
    ('events: [{kind: actuator_stuck, trigger: {time_s: 1, speed_above_m_s: 3}}]',
     'exactly one'),
    ('events: [{kind: actuator_stuck, trigger: {state: psi}}]', 'abs_above'),
    ('events: [{kind: actuator_stuck, trigger: {time_s: 1}, colour: red}]', "'colour'"),
    ('events: []', 'non-empty'),
    ('seed: -1\nevents: [{kind: actuator_stuck, trigger: {time_s: 1}}]', '-1'),
    ('events: [{kind: runway_patch, iso_class: Z, length_m: 10, seed: 1, '
     'trigger: {time_s: 1}}]', "'Z'"),
])
def test_hostile_scenarios_are_refused_with_one_line_naming_the_value(tmp_path, text, named):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    message = str(caught.value)
    assert named in message and '\n' not in message and str(path) in message


def test_huge_files_actuator_events_without_an_actuator_and_the_tool_exit_status(
        tmp_path, capsys):
    huge = tmp_path / 'huge.yaml'
    huge.write_text('events:\n' + '  - {kind: actuator_stuck, trigger: {time_s: 1}}\n' * 9000)
    with pytest.raises(ScenarioError, match='more than the limit'):
        load_scenario(huge)
    many = tmp_path / 'many.yaml'
    many.write_text('events:\n' + ''.join(f'  - {{kind: actuator_stuck, name: e{i}, '
                                          f'trigger: {{time_s: 1}}}}\n' for i in range(101)))
    with pytest.raises(ScenarioError, match='101 entries'):
        load_scenario(many)
    stuck = REPO / 'config' / 'scenario_actuator_stuck.yaml'
    with pytest.raises(ScenarioError, match='actuator.enabled'):
        session(load_scenario(stuck).to_dict()['events'])
    code = simulate_cli.main(['--duration', '1', '--scenario', str(stuck), '-o',
                              str(tmp_path / 'x.mcap'), '--quiet'])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and 'actuator stuck' in err[0]
    code = simulate_cli.main(['--duration', '1', '--scenario', str(huge), '-o',
                              str(tmp_path / 'y.mcap'), '--quiet'])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and 'huge.yaml' in err[0]
    assert not (tmp_path / 'x.mcap').exists() and not Path(tmp_path / 'y.mcap').exists()
