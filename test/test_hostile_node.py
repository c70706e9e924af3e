"""The nodes under hostile input over DDS (issue 18, items 1 and 2).

Gear values at the ends of the float range, an IMU flood of NaN and absurd samples into the
closed loop, commands refused downstream, a damper parameter out of bounds.
"""

import math
import signal
import time

import numpy as np
from rcl_interfaces.srv import DescribeParameters
from test_hil_node import start_damper

from rosutil import set_parameter, values

from shimmy_ros.core.formats import fixed_layout as fl
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.physics.parameters import accepted_range
from shimmy_ros.ros.interfaces import message_class, to_qos

LIBRARY = MessageLibrary()

CLOSED_LOOP = ('actuator.enabled:=true', 'sensors.imu.enabled:=true',
               'velocity.constant_m_s:=25.0', 'record:=false')


def _damper_reports(probe, ns):
    name = f'{ns}/shimmy_damper: damper'
    return [values(s) for _, m in probe.received.get('diagnostics', []) for s in m['status']
            if s['name'] == name]


def _imu(stamp_ns: int, rate: float) -> bytes:
    numbers = {name: np.zeros((1, count)) for name, count in fl.IMU_FIELDS}
    numbers['angular_velocity'][0, 2] = rate
    return fl.imu_layout().encode_many(stamp_ns=np.array([stamp_ns]), **numbers).tobytes()


def _psi_peak(states, since: float) -> float:
    return max(abs(m['position'][0]) for t, m in states if t >= since)


def test_gear_values_at_the_ends_of_the_float_range_are_refused_and_the_node_runs_on(run):
    node, probe = run('record:=false')
    probe.subscribe('diagnostics')
    probe.wait_diagnostics(lambda v: float(v['sim_time_s']) > 0.0, 'running')
    # ros2 param describe: every gear.* number carries the range the model is analysed over
    described = probe.call(DescribeParameters, 'describe_parameters', DescribeParameters.Request(
        names=['gear.aircraft_mass_kg', 'gear.tire_c3_n_per_rad3'])).descriptors
    for d in described:
        r = d.floating_point_range[0]
        assert (r.from_value, r.to_value) == accepted_range(d.name[len('gear.'):])
    hostile = [1e-308, 1e308, 5e-324, -1e-308, 1.7976931348623157e308, 0.0]
    for name in ('gear.aircraft_mass_kg', 'gear.yaw_inertia_kg_m2', 'gear.relaxation_length_m'):
        for value in hostile:
            result = set_parameter(probe, name, value)
            assert not result.successful, (name, value)
            assert name[len('gear.'):] in result.reason and len(result.reason) < 300
    # each value alone is accepted, together they cannot be analysed: refused, named
    for name, value in (('gear.yaw_inertia_kg_m2', 1e-4), ('gear.tire_c2_per_rad', 2e4)):
        result = set_parameter(probe, name, value)
        assert result.successful, result.reason
    result = set_parameter(probe, 'gear.aircraft_mass_kg', 1e6)    # K_1 (R tau + e) / I_z
    assert not result.successful and 'cannot be analysed' in result.reason
    assert 'aircraft_mass_kg' in result.reason and 'yaw_inertia_kg_m2' in result.reason
    for name, value in (('gear.yaw_inertia_kg_m2', 0.548), ('gear.tire_c2_per_rad', 18.1)):
        assert set_parameter(probe, name, value).successful          # (the shipped values)
    assert set_parameter(probe, 'gear.aircraft_mass_kg', 1200.0).successful
    # a mistyped name: the closest one, at run time as at start-up
    typo = set_parameter(probe, 'gear.aircraft_mass', 1200.0)
    assert not typo.successful
    assert typo.reason == 'gear_sim has no parameter gear.aircraft_mass (did you mean ' \
                          'gear.aircraft_mass_kg?)'
    n = len(probe.statuses())
    last = probe.wait_diagnostics(lambda v: len(probe.statuses()) > n + 1, 'still reporting')
    assert int(last['rejected_total']) == 3 * len(hostile) + 2
    # two 100 Hz velocity publishers: 200 messages/s offered, two publishers, no flood
    topic = msgs.TOPICS['velocity']
    codec = LIBRARY.codec(topic.type_name)
    second = probe.node.create_publisher(message_class(topic.type_name),
                                         probe.topic('velocity'), to_qos(topic.qos))
    publishers = [probe.publisher('velocity'), second]
    probe.spin_until(lambda: all(p.get_subscription_count() for p in publishers),
                     what='both velocity publishers matched')
    end = time.monotonic() + 2.5
    while time.monotonic() < end:
        for p in publishers:
            p.publish(codec.encode(msgs.twist(0, 15.0)))
        probe.spin_for(0.01)
    n = len(probe.statuses())
    probe.spin_until(lambda: len(probe.statuses()) > n, what='a window of the two streams')
    window = values(probe.statuses()[-2])
    assert window['input.velocity.publishers'] == '2', window
    assert 120.0 < float(window['input.velocity.offered_hz']) < 220.0, window
    assert not any('flood' in status['message'] for status in probe.statuses())
    assert node.proc.poll() is None
    assert node.stop() == 0
    assert 'Traceback' not in node.log()


def test_a_gear_value_beyond_what_can_be_analysed_stops_the_start_in_one_line(run):
    node, _ = run('gear.aircraft_mass_kg:=1e308', 'record:=false')
    assert node.proc.wait(60) == 2
    lines = [text for text in node.log().splitlines() if text.strip()]
    assert len(lines) == 1 and 'gear.aircraft_mass_kg' in lines[0], lines
    assert 'must be in [0.7, 1.5e+06] kg' in lines[0] and len(lines[0]) < 400


def test_an_imu_flood_of_nan_and_absurd_samples_leaves_the_damped_loop_damped(run, tmp_path):
    node, probe = run(*CLOSED_LOOP)
    damper = start_damper(tmp_path, probe.ns, 'gain_nm_s_per_rad:=10.0')
    try:
        states = probe.subscribe('gear_states')
        probe.subscribe('diagnostics')
        probe.wait_matched('imu')
        probe.spin_until(lambda: any(int(v['commands_published']) > 200
                                     for v in _damper_reports(probe, probe.ns)),
                         timeout=40, what='the loop closed')
        probe.spin_for(2.0)                 # the closed loop without the flood
        quiet = _psi_peak(states, time.monotonic() - 1.0)
        bad = [math.nan, 1e300, -1e300, math.inf, 1e6]
        sent, end = 0, time.monotonic() + 3.0
        while time.monotonic() < end:       # about 1-2 kHz of bad samples beside 200 Hz good
            for k in range(10):
                probe.publish_raw('imu', _imu(sent, bad[sent % len(bad)]))
                sent += 1
            probe.spin_for(0.005)
        flooded = _psi_peak(states, time.monotonic() - 1.5)
        # the sensor noise floor: psi of the damped loop is noise, a few 1e-5 rad
        assert flooded < max(2.0 * quiet, quiet + 5e-5), (flooded, quiet)
        probe.spin_until(lambda: any(int(v['rejected_total']) >= sent // 4
                                     for v in _damper_reports(probe, probe.ns)),
                         timeout=10, what='the bad samples counted')
        last = _damper_reports(probe, probe.ns)[-1]
        # the damper's commands from its start: never a flood, not even the first window
        for status in probe.statuses():
            assert 'flood' not in status['message'], status['message']
            assert float(values(status)['input.actuator_command.offered_hz']) < 1000.0
        assert last['applied_window'] == 'yes'          # the good commands were applied
        assert int(last['rejected.measurement_non_finite']) > 0
        assert int(last['rejected.measurement_implausible']) > 0
    finally:
        assert damper.stop(signal.SIGTERM) == 0, damper.log()
    assert 'Traceback' not in damper.log()


def test_the_damper_warns_when_its_commands_are_refused_downstream(run, tmp_path):
    node, probe = run(*CLOSED_LOOP, 'actuator.max_torque_nm:=1e-3',     # refuses them all
                      'actuator.max_command_nm:=1e-3')
    damper = start_damper(tmp_path, probe.ns, 'gain_nm_s_per_rad:=10.0')
    try:
        probe.subscribe('diagnostics')
        probe.spin_until(lambda: any(v['applied_window'] == 'none'
                                     for v in _damper_reports(probe, probe.ns)),
                         timeout=40, what='the damper seeing its commands not applied')
        name = f'{probe.ns}/shimmy_damper: damper'
        status = [s for _, m in probe.received['diagnostics'] for s in m['status']
                  if s['name'] == name and values(s)['applied_window'] == 'none'][-1]
        assert status['level'] in (1, b'\x01') and 'not applied downstream' in status['message']
        probe.wait_diagnostics(lambda v: int(v['rejected_total']) > 0, 'gear_sim counting them')
        # a bounded command frame: a 2000-character frame stops the start in one line
        (tmp_path / 'long').mkdir()
        long = start_damper(tmp_path / 'long', '/damper_long', 'command_frame:=' + 'f' * 2000)
        assert long.proc.wait(60) == 2
        assert 'command_frame is 2000 bytes long' in long.log()
    finally:
        assert damper.stop(signal.SIGTERM) == 0, damper.log()
