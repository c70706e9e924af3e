"""shimmy_stability: the offline analysis command."""

import json

import pytest

from shimmy_ros.core.analysis import plots
from shimmy_ros.tools import stability_cli


def test_json_result_has_critical_velocities_sweep_and_parameters(capsys):
    assert stability_cli.main(['--json', '--speeds', '10:30:10']) == 0
    result = json.loads(capsys.readouterr().out)
    with_gyro = result['critical_velocity']['with_gyroscopic']
    assert with_gyro['speed_km_h'] == pytest.approx(with_gyro['speed_m_s'] * 3.6)
    assert 60.5 <= with_gyro['speed_km_h'] <= 61.5
    assert with_gyro['frequency_hz'] > 0 and with_gyro['kind'] == 'hopf'
    assert result['critical_velocity']['without_gyroscopic']['speed_m_s'] is None
    assert [row['speed_m_s'] for row in result['sweep']] == [10.0, 20.0, 30.0]
    assert [row['verdict'] for row in result['sweep']] == ['decaying', 'growing', 'growing']
    assert result['parameters']['aircraft_mass_kg'] == 1100.0
    assert result['units']['aircraft_mass_kg'] == 'kg'


def test_overrides_move_the_critical_velocity(capsys):
    stability_cli.main(['--json'])
    base = json.loads(capsys.readouterr().out)['critical_velocity']['as_configured']
    stability_cli.main(['--json', '--set', 'aircraft_mass_kg=1400'])
    heavy = json.loads(capsys.readouterr().out)
    assert heavy['parameters']['aircraft_mass_kg'] == 1400.0
    assert heavy['overrides'] == ['aircraft_mass_kg=1400']
    assert heavy['critical_velocity']['as_configured']['speed_m_s'] < base['speed_m_s']


def test_text_report(capsys):
    assert stability_cli.main(['--speeds', '5:10:5']) == 0
    out = capsys.readouterr().out
    assert 'with all gyroscopic couples' in out and 'km/h' in out
    assert 'none in the range' in out          # without the couples


@pytest.mark.parametrize('args,fragment', [
    (['--set', 'nope=1'], "unknown gear parameter 'nope'"),
    (['--set', 'gear_length_m=-1'], "'gear_length_m' must be positive"),
    (['missing.yaml'], 'cannot read gear parameter file'),
])
def test_errors_exit_2_with_the_bad_name(capsys, args, fragment):
    assert stability_cli.main(args) == 2
    assert fragment in capsys.readouterr().err


def test_bad_speed_grid_is_an_argparse_error(capsys):
    assert stability_cli.main(['--speeds', '10:5:1']) == 2
    err = capsys.readouterr().err
    assert 'MIN <= MAX' in err and err.count('\n') == 1


def test_figures_are_written_as_png(tmp_path, capsys):
    assert stability_cli.main(['--figures', str(tmp_path), '--speeds', '10:10:1']) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(plots.FIGURES)
    assert {'fig2a_velocity.png', 'fig2b_mass.png', 'fig3_gyroscopic.png',
            'fig4a_wheel_inertia.png', 'fig4b_gear_length.png', 'stability_boundary.png',
            'fig2b_mass_trend.png', 'fig4a_wheel_inertia_trend.png',
            'fig4b_gear_length_trend.png', 'bifurcation.png'} <= set(names)
    for p in tmp_path.iterdir():
        data = p.read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 10_000


def test_findings_flag_reports_all_six(capsys):
    assert stability_cli.main(['--json', '--findings', '--speeds', '10:10:1']) == 0
    result = json.loads(capsys.readouterr().out)
    findings = result['findings']
    assert [f['number'] for f in findings] == [1, 2, 3, 4, 5, 6]
    assert all(f['passed'] for f in findings), [f for f in findings if not f['passed']]
    trends = result['trends']
    assert [t['number'] for t in trends] == [4, 5, 6]
    assert all(t['monotonic'] and len(t['x']) == len(t['y']) >= 6 for t in trends)
    assert trends[2]['parameter'] == 'gear_length_m' and trends[2]['x'][0] == 0.4


def test_findings_flag_prints_each_trend_as_a_curve(capsys):
    assert stability_cli.main(['--findings', '--speeds', '10:10:1']) == 0
    out = capsys.readouterr().out
    assert out.count('[PASS] trend') == 3 and '[FAIL]' not in out
    rows = [line.split() for line in out.splitlines() if line.strip().startswith('V_c km/h')]
    assert len(rows) == 2                       # mass and wheel inertia
    for row in rows:
        values = [float(v) for v in row[2:]]
        assert len(values) >= 6 and values == sorted(values, reverse=True)
    assert 'monotonic over 0.4-1 (11 points)' in out


def test_limit_cycle_branch_in_json_and_text(capsys):
    assert stability_cli.main(['--json', '--speeds', '10:10:1', '--table-speeds',
                               '30:60:30']) == 0
    result = json.loads(capsys.readouterr().out)
    cycles = result['limit_cycles']
    hopf = cycles['hopf']
    assert hopf['speed_m_s'] == pytest.approx(
        result['critical_velocity']['as_configured']['speed_m_s'])
    assert hopf['kind'] in ('supercritical', 'subcritical')
    assert cycles['end'] == 'speed limit' and cycles['cycles'][-1]['speed_m_s'] == 150.0
    assert [row['speed_m_s'] for row in cycles['table']] == [30.0, 60.0]
    for row in cycles['table']:
        assert row['psi_amplitude_rad'] > 0.0 and row['frequency_hz'] > 0.0
        assert row['stable'] == (row['max_multiplier'] < 1.0)
    assert stability_cli.main(['--speeds', '10:10:1']) == 0
    out = capsys.readouterr().out
    assert 'limit cycles (shimmy past the onset' in out and 'Hopf point' in out
    assert stability_cli.main(['--json', '--no-limit-cycles', '--speeds', '10:10:1']) == 0
    assert 'limit_cycles' not in json.loads(capsys.readouterr().out)


def test_the_damper_option_gives_the_closed_loop_onset(capsys):
    args = ['--json', '--no-limit-cycles', '--speeds', '15:35:10', '--damper-gain', '3']
    assert stability_cli.main(args + ['--loop-delay', '0']) == 0
    result = json.loads(capsys.readouterr().out)
    damped = ['--set', 'torsional_damping_nm_s_per_rad='
              f'{result["parameters"]["torsional_damping_nm_s_per_rad"] + 3.0!r}']
    assert stability_cli.main(['--json', '--no-limit-cycles'] + damped) == 0
    added = json.loads(capsys.readouterr().out)['critical_velocity']['as_configured']
    loop = result['closed_loop']
    assert loop['critical_velocity']['speed_m_s'] == pytest.approx(added['speed_m_s'], abs=1e-5)
    assert loop['onset_shift_m_s'] > 3.0 and loop['delay_s'] == 0.0
    vc = loop['critical_velocity']['speed_m_s']
    assert [r['verdict'] for r in loop['sweep']] == [
        'growing' if r['speed_m_s'] > vc else 'decaying' for r in loop['sweep']]
    assert loop['sweep'][0]['verdict'] == 'decaying' != loop['sweep'][-1]['verdict']
    assert stability_cli.main(args + ['--loop-delay', '0.04']) == 0     # too slow a loop
    slow = json.loads(capsys.readouterr().out)['closed_loop']['critical_velocity']
    assert slow['speed_m_s'] < result['closed_loop']['critical_velocity']['speed_m_s']
    assert stability_cli.main(['--damper-gain', '3', '--loop-delay', '2']) == 2
    assert '--loop-delay' in capsys.readouterr().err
