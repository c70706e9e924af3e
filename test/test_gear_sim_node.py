"""gear_sim over DDS on localhost: a real node process and a real test node."""

import math
import signal
import warnings

import numpy as np
import pytest
from std_srvs.srv import SetBool, Trigger

from conftest import REPO
from rosutil import set_parameter as _set, values
from shimmy_ros.core.formats import mcap_io
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.mcap_io import TruncatedRunWarning
from shimmy_ros.core.physics import runway
from shimmy_ros.core.physics.parameters import load_parameters
from shimmy_ros.core.run.session import GearSession, SpeedSchedule

RATE_HZ = 200.0
STEPS = 5


def _recording(tmp_path):
    files = sorted((tmp_path / 'runs').glob('*.mcap'))
    assert len(files) == 1, files
    with warnings.catch_warnings():
        warnings.simplefilter('error', TruncatedRunWarning)
        return mcap_io.read_run(files[0])


def test_states_and_forces_match_the_core_stepped_offline(run, tmp_path):
    node, probe = run(f'publish_rate_hz:={RATE_HZ}', 'velocity.constant_m_s:=2.0')
    bump_start = 30.0
    bump = runway.cosine_bump(0.02, 1.0, start_m=bump_start)
    probe.publish('runway_profile', msgs.path_from_profile(0, bump))
    states = probe.subscribe('gear_states', msgs.Qos('reliable', 'volatile', 1000))
    wrenches = probe.subscribe('tire_wrench', msgs.Qos('reliable', 'volatile', 1000))
    probe.subscribe('diagnostics')
    radius = load_parameters().wheel_radius_m

    def profile_arrived():
        status = probe.diagnostics()
        return status is not None and '"topic"' in values(status)['runway_profile']
    probe.spin_until(profile_arrived, what='runway profile received by the node')
    assert float(values(probe.diagnostics())['runway_profile_age_s']) >= 0.0
    assert states[-1][1]['position'][5] * radius < bump_start - 5.0   # before the bump
    for speed in (12.0, 20.0):
        probe.publish_until('velocity', msgs.twist(0, speed),
                            lambda: states[-1][1]['velocity'][5] == speed / radius,
                            f'speed {speed}')
    probe.spin_until(lambda: states[-1][1]['position'][5] * radius > bump_start + 3.0,
                     what='bump passed')
    assert node.stop(signal.SIGINT) == 0

    rec = _recording(tmp_path)
    recorded = [m for _, m in rec.decoded('/' + probe.topic('gear_states').lstrip('/'))]
    rec_wrench = [m for _, m in rec.decoded(probe.topic('tire_wrench'))]
    assert len(recorded) == len(rec_wrench) > 100
    assert len(wrenches) > 0
    # the live stream over DDS is exactly what was recorded
    by_stamp = {msgs.stamp_to_ns(m['header']['stamp']): m for m in recorded}
    for _, m in states:
        assert by_stamp[msgs.stamp_to_ns(m['header']['stamp'])] == m

    # the core, stepped offline with the same inputs, gives the same numbers
    session = GearSession(load_parameters(), SpeedSchedule('constant', 2.0, 0, 0, 0), bump,
                          1e-3, STEPS, 1e-3)
    wheel_rate = {v / radius: v for v in (2.0, 12.0, 20.0)}
    on_bump = 0
    for m, w in zip(recorded, rec_wrench):
        speed = wheel_rate[m['velocity'][5]]
        if speed != 2.0 or session.external_speed_m_s is not None:
            session.set_external_speed(speed)
        sample = session.run_period()
        expected = msgs.joint_state(0, sample.state, sample.rates, sample.speed_m_s,
                                    sample.distance_m, radius, load_parameters()
                                    .relaxation_length_m)
        assert m['position'] == expected['position'] and m['velocity'] == expected['velocity']
        force = msgs.tire_wrench(0, sample.outputs)['wrench']
        assert w['wrench'] == force
        on_bump += abs(force['force']['z']) > 100.0
    assert on_bump > 5          # the profile reached the model: the tire was loaded by the bump


def test_bad_inputs_are_rejected_counted_and_the_simulation_goes_on(run):
    node, probe = run(f'publish_rate_hz:={RATE_HZ}', 'runway.max_points:=50', 'record:=false')
    states = probe.subscribe('gear_states')
    probe.subscribe('diagnostics')
    probe.spin_until(lambda: len(states) > 5, what='first states')
    bad_inputs = [
        ('velocity', msgs.twist(0, float('nan')), 'velocity_non_finite'),
        ('velocity', msgs.twist(0, float('inf')), 'velocity_non_finite'),
        ('velocity', msgs.twist(0, -3.0), 'velocity_negative'),
        ('velocity', msgs.twist(0, 1e6), 'velocity_absurd'),
        ('runway_profile', _path([], []), 'profile_empty'),
        ('runway_profile', _path([0.0, 2.0, 1.0], [0.0, 0.0, 0.0]), 'profile_non_monotonic'),
        ('runway_profile', _path([0.0, 1.0, 2.0], [0.0, float('nan'), 0.0]),
         'profile_non_finite'),
        ('runway_profile', _path(list(np.arange(51.0)), [0.0] * 51), 'profile_oversized'),
    ]
    sent = {}

    def count(kind):
        status = probe.diagnostics()
        return int(values(status).get(f'rejected.{kind}', 0)) if status else 0
    for key, message, kind in bad_inputs:
        before = count(kind)
        sent[kind] = sent.get(kind, 0) + probe.publish_until(
            key, message, lambda: count(kind) > before, f'{kind} counted')
    count_states = len(states)
    v = values(probe.diagnostics())
    for kind, n in sent.items():       # counted once per message received, never more
        assert 1 <= int(v[f'rejected.{kind}']) <= n, (kind, v)
    assert int(v['rejected_total']) == sum(int(v[f'rejected.{k}']) for k in sent)
    assert v['velocity_source'] == 'constant' and v['speed_m_s'] == '15'
    probe.spin_until(lambda: len(states) > count_states + 20, what='states after bad inputs')
    for _, m in states:
        assert all(math.isfinite(x) for x in m['position'] + m['velocity'])
    assert 'rejected velocity' in node.log()
    assert node.stop() == 0


def _path(s, z):
    """A nav_msgs/Path dict from raw columns (bypassing the profile's own validation)."""
    header = {'stamp': msgs.stamp(0), 'frame_id': 'runway'}
    return {'header': header,
            'poses': [{'header': header,
                       'pose': {'position': {'x': a, 'y': 0.0, 'z': b},
                                'orientation': {'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}}}
                      for a, b in zip(s, z)]}


def test_parameter_changes_are_validated_and_applied_atomically(run):
    node, probe = run('record:=false')
    probe.subscribe('diagnostics')
    bad = _set(probe, 'gear.aircraft_mass_kg', -5.0)
    assert not bad.successful and 'aircraft_mass_kg' in bad.reason and 'positive' in bad.reason
    ro = _set(probe, 'publish_rate_hz', 500.0)
    assert not ro.successful and 'read-only' in ro.reason
    wrong = _set(probe, 'gear.gear_length_m', 'long')
    assert not wrong.successful
    choice = _set(probe, 'velocity_source', 'rocket')
    assert not choice.successful and 'constant, ramp' in choice.reason
    ok = _set(probe, 'gear.gyroscopic_swivelling', False)
    assert ok.successful

    def applied():
        status = probe.diagnostics()
        return status is not None and values(status)['rejected_total'] == '4'
    probe.spin_until(applied, what='parameter rejections counted')
    v = values(probe.diagnostics())
    assert v['rejected.parameter_invalid'] == '2' and v['rejected.parameter_type'] == '1'
    assert v['rejected.parameter_read_only'] == '1'
    # swivelling couple off: the critical velocity moves (tilting and vertical remain)
    assert v['critical_velocity_km_h'] != '61.0003'
    ramp = _set(probe, 'velocity_source', 'ramp')
    assert ramp.successful
    probe.spin_until(lambda: values(probe.diagnostics())['velocity_source'] == 'ramp',
                     what='ramp source')
    assert node.stop() == 0


def test_services_reset_disturb_pause_and_divergence(run):
    # the paper's cubic tire law (a string gear parameter): its force reverses, so it diverges
    node, probe = run(f'publish_rate_hz:={RATE_HZ}', 'record:=false',
                      'initial_disturbance_rad:=0.0', 'velocity.constant_m_s:=10.0',
                      'gear.tire_law:=paper_cubic')
    states = probe.subscribe('gear_states')
    probe.subscribe('diagnostics')
    probe.spin_until(lambda: len(states) > 5, what='first states')
    assert states[-1][1]['position'][0] == 0.0        # straight rolling, no disturbance
    result = probe.call(Trigger, 'disturb', Trigger.Request())
    assert result.success
    probe.spin_until(lambda: abs(states[-1][1]['position'][0]) > 1e-4, what='disturbed psi')

    assert probe.call(SetBool, 'pause', SetBool.Request(data=True)).success
    probe.spin_for(0.2)
    frozen = len(states)
    probe.spin_for(0.5)
    assert len(states) == frozen
    assert probe.call(SetBool, 'pause', SetBool.Request(data=False)).success
    probe.spin_until(lambda: len(states) > frozen + 10, what='states after resume')

    # far above the critical velocity the disturbance grows until the model diverges
    probe.publish_until('velocity', msgs.twist(0, 60.0),
                        lambda: states[-1][1]['velocity'][5] == 60.0 / 0.18, 'speed 60')
    probe.call(Trigger, 'disturb', Trigger.Request())

    def diverged():
        status = probe.diagnostics()
        return status is not None and values(status)['verdict'] == 'diverged'
    probe.spin_until(diverged, timeout=20.0, what='divergence reported')
    assert probe.diagnostics()['level'] == 2 and 'reset' in probe.diagnostics()['message']
    for _, m in states:
        assert all(math.isfinite(x) for x in m['position'] + m['velocity'])
    assert not probe.call(Trigger, 'disturb', Trigger.Request()).success
    probe.publish_until('velocity', msgs.twist(0, 10.0),
                        lambda: values(probe.diagnostics())['speed_m_s'] == '10', 'speed 10')
    count = len(states)
    assert probe.call(Trigger, 'reset', Trigger.Request()).success
    probe.spin_until(lambda: len(states) > count + 10, what='states after reset')
    assert states[-1][1]['position'][0] == 0.0
    assert node.stop() == 0


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_ends_the_node_cleanly_and_finalises_the_recording(run, tmp_path, sig):
    node, probe = run(f'publish_rate_hz:={RATE_HZ}')
    states = probe.subscribe('gear_states')
    probe.spin_until(lambda: len(states) > 10, what='first states')
    assert node.stop(sig) == 0
    rec = _recording(tmp_path)
    assert rec.complete and rec.profile == 'ros2'
    assert len(rec.channels[probe.topic('gear_states')].messages) >= len(states)
    assert 'recording finalised' in node.log()


def test_params_file_from_config_and_overrides(run):
    node, probe = run('velocity.ramp_end_m_s:=25.0', 'record:=false',
                      params_file=REPO / 'config' / 'take_off_roll.yaml')
    probe.subscribe('diagnostics')
    probe.spin_until(lambda: probe.diagnostics() is not None, what='diagnostics')
    log = node.log()
    assert 'ramp 0 -> 25 m/s at 1.5 m/s^2' in log          # the -p override wins
    assert 'on an ISO 8608 runway of class' in log and 'real time at 1000 Hz' in log
    assert values(probe.diagnostics())['velocity_source'] == 'ramp'
    assert node.stop() == 0


def test_start_up_error_names_the_bad_parameter(run):
    node, _ = run('gear.aircraft_mass_kg:=-5.0')
    assert node.proc.wait(60) == 2
    assert "'aircraft_mass_kg' must be positive" in node.log()


def test_time_modes_give_the_same_trajectory(run, tmp_path):
    """Real time, as fast as possible and lockstep with an external /clock: same states."""
    common = ('velocity_source:=ramp', 'velocity.ramp_start_m_s:=14.0',
              'velocity.ramp_rate_m_s2:=5.0', 'velocity.ramp_end_m_s:=19.0',
              f'publish_rate_hz:={RATE_HZ}', 'record:=false')
    streams = {}
    node, probe = run(*common, 'as_fast_as_possible:=true', 'duration_s:=6.0',
                      'wait_for_subscribers:=1')
    fast = probe.subscribe('gear_states', msgs.Qos('reliable', 'volatile', 1000))
    probe.spin_until(lambda: node.proc.poll() is not None, 60.0, 'the end of the batch run')
    assert node.proc.returncode == 0
    probe.spin_for(0.2)
    streams['fast'] = fast

    node, probe = run(*common)
    real = probe.subscribe('gear_states', msgs.Qos('reliable', 'volatile', 1000))
    probe.spin_until(lambda: len(real) > 0 and real[-1][1]['position'][5] > 0, what='real time')
    probe.spin_for(0.5)
    node.stop()
    streams['realtime'] = real

    node, probe = run(*common, 'use_sim_time:=true')
    ext = probe.subscribe('gear_states', msgs.Qos('reliable', 'volatile', 1000))
    probe.wait_matched('clock')          # the node listens before the first tick
    for k in range(0, 201):
        probe.publish('clock', msgs.clock(1_000_000_000 + k * 5_000_000))
        probe.spin_for(0.005)
    probe.spin_for(0.3)
    node.stop()
    streams['external'] = ext

    # the wheel angle s / R identifies a simulated instant (the speed is never zero)
    fast = {m['position'][5]: m['position'] for _, m in streams['fast']}
    assert len(fast) == 1200           # every period of the 6 s batch run, none dropped
    for name in ('realtime', 'external'):
        other = {m['position'][5]: m['position'] for _, m in streams[name]}
        shared = [key for key in other if key in fast]
        assert len(shared) > 50, (name, len(other))
        for key in shared:
            assert other[key] == fast[key], name
