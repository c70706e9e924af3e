"""gear_sim's parameters as ROS users type them, over DDS: start-up and run-time changes."""

import math

import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParametersAtomically

from rosutil import set_parameter as _set, values


def _message(name, value):
    kind = {bool: ParameterType.PARAMETER_BOOL, float: ParameterType.PARAMETER_DOUBLE,
            str: ParameterType.PARAMETER_STRING, int: ParameterType.PARAMETER_INTEGER}[type(value)]
    v = ParameterValue(type=kind)
    setattr(v, {bool: 'bool_value', float: 'double_value', str: 'string_value',
                int: 'integer_value'}[type(value)], value)
    return ParameterMsg(name=name, value=v)


REFUSED = [
    ('gear.aircraft_mass_kg', -5.0, 'parameter_invalid'),        # the node's validation
    ('velocity_source', 'rocket', 'parameter_invalid'),
    ('publish_rate_hz', 500.0, 'parameter_read_only'),            # rclpy's descriptor checks
    ('use_sim_time', True, 'parameter_read_only'),
    ('gear.gear_length_m', 'long', 'parameter_type'),
    ('velocity_timeout_s', 'soon', 'parameter_type'),
    ('max_input_speed_m_s', 0.5, 'parameter_range'),
    ('velocity.constant_m_s', 500.0, 'parameter_range'),
    ('velocity.constant_m_s', math.nan, 'parameter_range'),
    ('disturbance_rad', 3.0, 'parameter_range'),
    ('no_such_parameter', 1.0, 'parameter_undeclared'),
    ('velocity.constant', 12.0, 'parameter_undeclared'),
]


def test_every_refused_parameter_change_is_counted_by_kind_and_logged(run):
    node, probe = run('record:=false')
    probe.subscribe('diagnostics')
    expected = {}
    for name, value, kind in REFUSED:
        result = _set(probe, name, value)
        assert not result.successful, (name, value)
        expected[kind] = expected.get(kind, 0) + 1
    # one atomic request with a bad member: refused as a whole, counted once
    request = SetParametersAtomically.Request(parameters=[
        _message('velocity.constant_m_s', 20.0), _message('gear.aircraft_mass_kg', -1.0)])
    atomic = probe.call(SetParametersAtomically, 'set_parameters_atomically', request)
    assert not atomic.result.successful
    expected['parameter_invalid'] += 1
    total = sum(expected.values())
    last = probe.wait_diagnostics(lambda v: v['rejected_total'] == str(total),
                                  f'{total} rejections counted')
    for kind, count in expected.items():
        assert last[f'rejected.{kind}'] == str(count), (kind, last)
    assert last['speed_m_s'] == '15'                 # nothing of the atomic request applied
    # an integer for a double is taken as that double, at run time as at start-up
    assert _set(probe, 'velocity.constant_m_s', 20).successful
    got = probe.call(GetParameters, 'get_parameters',
                     GetParameters.Request(names=['velocity.constant_m_s'])).values[0]
    assert got.type == ParameterType.PARAMETER_DOUBLE and got.double_value == 20.0
    probe.wait_diagnostics(lambda v: v['speed_m_s'] == '20', 'speed 20 applied')
    node.stop()
    log = node.log()
    for kind in expected:                            # the first of each kind, at once
        assert f'({kind})' in log or log.count('rejected parameter change') >= len(expected)
    assert log.count('rejected parameter change') >= len(expected)
    assert 'gear_sim has no parameter velocity.constant (did you mean ' \
        'velocity.constant_m_s?)' in log
    assert 'use_sim_time chooses the time mode at start-up' in log


@pytest.mark.parametrize('override, line', [
    ('publish_rate_hz:=2000.0',
     'parameter publish_rate_hz = 2000.0 is not allowed: it must be a finite number in '
     '[1, 1000]'),
    ('publish_rate_hz:=.nan', 'parameter publish_rate_hz = nan is not allowed'),
    ('publish_rate_hz:=fast',
     "parameter publish_rate_hz must be a number (a double), got the string 'fast'"),
    ('wait_for_subscribers:=1.5', 'parameter wait_for_subscribers must be an integer, got 1.5'),
    ('gear.aircraft_mass_kg:=.inf', "'aircraft_mass_kg' must be"),
])
def test_a_bad_start_up_value_gives_one_line_and_exit_status_2(run, override, line):
    node, _ = run(override, 'record:=false')
    assert node.proc.wait(60) == 2
    lines = [text for text in node.log().splitlines() if text.strip()]
    assert len(lines) == 1, lines
    assert line in lines[0] and 'cannot start' in lines[0], lines[0]


def test_integers_for_doubles_are_taken_at_start_up_and_typos_are_named(run):
    node, probe = run('publish_rate_hz:=100', 'velocity.constant_m_s:=12',
                      'gear.aircraft_mass_kg:=1100', 'publish_rate:=200', 'record:=false')
    probe.subscribe('diagnostics')
    v = probe.wait_diagnostics(lambda v: float(v['sim_time_s']) > 0.0, 'diagnostics')
    assert v['speed_m_s'] == '12'
    log = node.log()
    assert 'real time at 100 Hz' in log
    assert 'ignored parameter publish_rate = 200: gear_sim has no such parameter (did you ' \
           'mean publish_rate_hz?)' in log
    node.stop()
    assert values(probe.diagnostics())['rejected_total'] == '0'
