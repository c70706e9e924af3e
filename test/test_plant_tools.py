"""shimmy_stability and shimmy_report for plants other than dsj2023 (issue 22 item 1).

The towed wheel is the analytic check: its characteristic polynomial (Pacejka 2006, ch. 5;
docs/plants_and_charts.md) is written out here again from the gear file's values, and its
Routh-Hurwitz boundary, roots and limit cycle are computed with numpy and scipy alone, not
with the code under test.
"""

import functools
import json
import math
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import Writer
import numpy as np
from numpy.polynomial import Polynomial
import pyarrow.parquet as pq
import pytest
from scipy.integrate import solve_ivp
import yaml

from shimmy_ros.tools import report_cli, simulate_cli, stability_cli, study_cli

REPO = Path(__file__).resolve().parents[1]
TOWED = REPO / 'config' / 'plant_towed_wheel.yaml'


def _values():
    return yaml.safe_load(TOWED.read_text())


def _coefficients(v):
    """(a0, a1, a2, a3) of a0 s^3 + a1 s^2 + a2 s + a3 at speed v (v a number or Polynomial).

    Linearised towed wheel: I psi'' = -k psi - c psi' - D alpha, sigma alpha' = V psi +
    (e - a) psi' - V alpha, D = e C_F + C_M.
    """
    p = _values()
    inertia, k = p['yaw_inertia_kg_m2'], p['torsional_stiffness_nm_per_rad']
    c, e = p['torsional_damping_nm_s_per_rad'], p['caster_length_m']
    a, sigma = p['contact_half_length_m'], p['relaxation_length_m']
    d = e * p['cornering_stiffness_n_per_rad'] + p['aligning_stiffness_nm_per_rad']
    return (inertia * sigma, inertia * v + c * sigma, c * v + k * sigma + d * (e - a),
            (k + d) * v)


def _closed_form_boundary():
    """The lowest positive V of a1 a2 - a0 a3 = 0 (Routh-Hurwitz), and omega there."""
    v = Polynomial([0.0, 1.0])
    a0, a1, a2, a3 = _coefficients(v)
    roots = (a1 * a2 - a0 * a3).roots()
    speed = min(r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0.0)
    _, a1, _, a3 = _coefficients(speed)
    return speed, math.sqrt(a3 / a1)


def _least_stable_root(v):
    roots = np.roots(_coefficients(v))
    return roots[np.argmax(roots.real)]


def _stability(capsys, *argv):
    assert stability_cli.main([str(TOWED), '--json', *argv]) == 0
    return json.loads(capsys.readouterr().out)


def test_towed_wheel_critical_velocity_and_sweep_are_the_closed_form(capsys):
    result = _stability(capsys, '--no-limit-cycles', '--speeds', '5:10:5')
    v_c, omega = _closed_form_boundary()              # 4.3268 m/s, 108.7 rad/s
    cv = result['critical_velocity']['as_configured']
    assert cv['speed_m_s'] == pytest.approx(v_c, rel=1e-9)
    assert cv['frequency_hz'] == pytest.approx(omega / (2 * math.pi), rel=1e-8)
    assert cv['kind'] == 'hopf' and cv['mode'] == 'torsional'
    assert result['model'] == 'towed_wheel' and 'limit_cycles' not in result
    [change] = result['stability_changes']      # the second root (242.7 m/s) is above 150
    assert change['direction'] == 'loses' and change['speed_m_s'] == pytest.approx(v_c, 1e-9)
    for row in result['sweep']:
        root = _least_stable_root(row['speed_m_s'])
        assert row['real_per_s'] == pytest.approx(root.real, rel=1e-9)
        assert row['frequency_hz'] == pytest.approx(abs(root.imag) / (2 * math.pi), rel=1e-9)
        assert row['verdict'] == 'growing'


def _towed_rhs(t, x, p):
    """The towed wheel's equations (the plant's docstring), written again for the check."""
    psi, psi_dot, alpha = x
    f_max, c_f = p['peak_side_force_n'], p['cornering_stiffness_n_per_rad']
    e, a, sigma = p['caster_length_m'], p['contact_half_length_m'], p['relaxation_length_m']
    v = p['speed']
    f_y = f_max * math.tanh(c_f * alpha / f_max)
    moment = -(e + p['aligning_stiffness_nm_per_rad'] / c_f) * f_y
    return [psi_dot, (-p['torsional_stiffness_nm_per_rad'] * psi
                      - p['torsional_damping_nm_s_per_rad'] * psi_dot + moment)
            / p['yaw_inertia_kg_m2'],
            (v * math.sin(psi) + (e - a) * psi_dot * math.cos(psi) - v * alpha) / sigma]


@functools.lru_cache(maxsize=None)
def _settled_cycle(speed):
    """(psi amplitude rad, frequency Hz) a time-domain run (scipy DOP853) settles on."""
    p = dict(_values(), speed=speed)
    run = solve_ivp(_towed_rhs, (0.0, 10.0), [0.01, 0.0, 0.0], args=(p,), method='DOP853',
                    rtol=1e-10, atol=1e-12, dense_output=True)
    t = np.linspace(8.0, 10.0, 200001)
    psi = run.sol(t)[0]
    up = t[1:][(psi[:-1] < 0.0) & (psi[1:] >= 0.0)]
    return 0.5 * (psi.max() - psi.min()), (up.size - 1) / (up[-1] - up[0])


def test_towed_wheel_limit_cycle_is_the_one_a_time_domain_run_settles_on(capsys):
    result = _stability(capsys, '--max-speed', '12', '--speeds', '10:10:1',
                        '--table-speeds', '10:10:1')
    [branch] = result['limit_cycles']['branches']
    assert branch['hopf']['kind'] == 'supercritical'
    assert branch['hopf']['speed_m_s'] == pytest.approx(_closed_form_boundary()[0], rel=1e-6)
    assert branch['folds'] == [] and branch['end'] == 'speed_range'
    [row] = branch['table']
    assert row['speed_m_s'] == pytest.approx(10.0) and row['stable']
    amplitude, frequency = _settled_cycle(10.0)          # 0.3968 rad (22.7 deg), 16.74 Hz
    assert row['amplitude'] == pytest.approx(amplitude, rel=2e-4)
    assert row['frequency_hz'] == pytest.approx(frequency, rel=2e-4)


def test_study_limit_cycle_amplitude_of_the_towed_wheel(tmp_path):
    spec = tmp_path / 'towed.yaml'
    spec.write_text(f'base: {TOWED}\n'
                    'grid:\n  parameters:\n    caster_length_m: {values: [0.1]}\n'
                    'quantities: [{limit_cycle_amplitude: {speed_m_s: 10.0}}]\n'
                    'speed_range_m_s: [0.5, 20.0]\n')
    assert study_cli.main([str(spec), '-o', str(tmp_path / 'out'), '--workers', '1',
                           '--no-figures', '--quiet']) == 0
    table = pq.read_table(tmp_path / 'out' / 'results.parquet').to_pydict()
    amplitude, frequency = _settled_cycle(10.0)
    assert table['limit_cycle_status_at_10_m_s'] == ['stable']
    assert table['limit_cycle_amplitude_rad_at_10_m_s'][0] == pytest.approx(amplitude, 2e-4)
    assert table['limit_cycle_frequency_hz_at_10_m_s'][0] == pytest.approx(frequency, 2e-4)


@pytest.mark.parametrize('argv, text', [
    (['--damper-gain', '2'], "--damper-gain: model 'towed_wheel' has no rig"),
    (['--findings'], "--findings: model 'towed_wheel' has no findings"),
    (['--figures', 'figs'], "--figures: model 'towed_wheel' has no paper figures"),
    (['--set', 'bogus=1'], "unknown parameter 'bogus' of model 'towed_wheel'"),
    (['--model', 'thota2009'], "is for model 'towed_wheel', not 'thota2009'"),
])
def test_what_a_towed_wheel_cannot_do_is_one_line_and_status_2(argv, text, capsys, tmp_path):
    argv = [str(tmp_path / a) if a == 'figs' else a for a in argv]
    assert stability_cli.main([str(TOWED), *argv]) == 2
    err = capsys.readouterr().err
    assert text in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / 'figs').exists()


def _simulate(tmp_path, capsys, name, *speed):
    out = tmp_path / name
    assert simulate_cli.main(['--params', str(TOWED), *speed, '--duration', '3', '--rate',
                              '500', '-o', str(out), '--quiet']) == 0
    capsys.readouterr()                                 # its one line
    return out


def test_report_of_towed_wheel_runs_reads_the_speed_from_the_recorded_schedule(
        tmp_path, capsys):
    path = _simulate(tmp_path, capsys, 'constant.mcap', '--speed', '6')
    assert report_cli.main([str(path), '--json', '-']) == 0
    [run] = json.loads(capsys.readouterr().out)['runs']
    assert run['speed_min_m_s'] == run['speed_max_m_s'] == 6.0
    root = _least_stable_root(6.0)                         # 1.695 1/s at 17.42 Hz
    assert run['growth_rate_per_s'] == pytest.approx(root.real, rel=0.02)
    assert run['frequency_hz'] == pytest.approx(root.imag / (2 * math.pi), rel=0.005)
    assert run['critical_velocity_m_s'] == pytest.approx(_closed_form_boundary()[0], 1e-6)
    assert run['verdict'] == 'growing'
    ramp = _simulate(tmp_path, capsys, 'ramp.mcap', '--ramp', '2:2:8')
    assert report_cli.main([str(ramp), '--json', '-']) == 0
    [run] = json.loads(capsys.readouterr().out)['runs']
    # the first state is one 2 ms period after the start: 2 + 2 m/s^2 x 0.002 s
    assert run['speed_min_m_s'] == pytest.approx(2.004) and run['speed_max_m_s'] == 8.0


def test_report_refuses_a_run_without_wheel_joint_whose_speed_came_from_messages(
        tmp_path, capsys):
    path = _simulate(tmp_path, capsys, 'constant.mcap', '--speed', '6')
    copy = tmp_path / 'with_velocity.mcap'
    with open(path, 'rb') as src, open(copy, 'wb') as dst:
        reader = make_reader(src)
        writer = Writer(dst)
        writer.start('ros2', 'shimmy_ros test')
        schemas, channels = {}, {}
        for schema, channel, message in reader.iter_messages():
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                            schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id],
                    channel.metadata)
            writer.add_message(channels[channel.id], message.log_time, message.data,
                               message.publish_time, message.sequence)
        twist = writer.register_schema('geometry_msgs/msg/TwistStamped', 'ros2msg', b'')
        velocity = writer.register_channel('/velocity', 'cdr', twist)
        writer.add_message(velocity, 10_000_000, b'\0' * 8, 10_000_000)
        for record in reader.iter_metadata():
            writer.add_metadata(record.name, record.metadata)
        writer.finish()
    assert report_cli.main([str(copy)]) == 2
    err = capsys.readouterr().err
    assert "no wheel joint (model 'towed_wheel') and 1 velocity messages" in err
    assert len(err.strip().splitlines()) == 1


def test_thota_stability_changes_and_cycles_agree_with_auto(capsys):
    """AUTO-07p's committed continuation of thota2009 (auto/thota2009, scripts/run_auto.py)."""
    auto = json.loads((REPO / 'auto' / 'thota2009' / 'auto_output.json').read_text())
    shipped = yaml.safe_load((REPO / 'config' / 'plant_thota2009.yaml').read_text())
    assert {k: shipped[k] for k in auto['provenance']['values']} == pytest.approx(
        auto['provenance']['values'], rel=1e-12)      # AUTO ran the shipped values
    assert stability_cli.main(['--model', 'thota2009', '--json', '--max-speed', '60',
                               '--speeds', '10:10:1', '--table-speeds', '10:15:5']) == 0
    result = json.loads(capsys.readouterr().out)
    changes = result['stability_changes']
    expected = [h['speed_m_s'] for h in auto['result']['hopf_points']]   # 1.43, 9.71, 56.19
    assert [c['speed_m_s'] for c in changes] == pytest.approx(expected, rel=1e-6)
    assert [c['direction'] for c in changes] == ['regains', 'loses', 'regains']
    assert result['critical_velocity']['as_configured']['unstable_from_start']
    # the branch from 9.71 m/s ends at the Hopf point at 56.19 m/s: that one is not redone
    low, torsional = result['limit_cycles']['branches']
    assert torsional['end'] == 'hopf' and torsional['folds'] == []
    assert torsional['hopf']['speed_m_s'] == pytest.approx(expected[1], rel=1e-6)
    rows = {round(r['speed_m_s']): r for r in torsional['table']}
    for cycle in auto['result']['cycles']:
        if round(cycle['speed_m_s']) in (10, 15):
            row = rows[round(cycle['speed_m_s'])]
            assert row['amplitude'] == pytest.approx(cycle['psi_amplitude_rad'], rel=1e-3)
            assert row['frequency_hz'] == pytest.approx(cycle['frequency_hz'], rel=1e-3)
            assert row['stable'] == cycle['stable']
