"""Offline tools: shimmy_simulate, shimmy_resimulate, shimmy_report."""

import csv
import json
import math

import pytest

from shimmy_ros.core.analysis import stability
from shimmy_ros.core.formats import mcap_io
from shimmy_ros.core.physics.parameters import load_parameters
from shimmy_ros.tools import report_cli, resimulate_cli, simulate_cli


@pytest.fixture(scope='module')
def unstable_run(tmp_path_factory):
    path = tmp_path_factory.mktemp('runs') / 'unstable.mcap'
    assert simulate_cli.main(['--speed', '22', '--duration', '6', '--disturbance', '1e-6',
                              '-o', str(path), '--quiet']) == 0
    return path


def test_report_growth_and_frequency_agree_with_the_eigenvalues(unstable_run, capsys):
    assert report_cli.main([str(unstable_run), '--json', '-']) == 0
    run = json.loads(capsys.readouterr().out)['runs'][0]
    eig = stability.least_stable(load_parameters(), 22.0)
    assert run['growth_rate_per_s'] == pytest.approx(eig.real, rel=0.05)
    assert run['frequency_hz'] == pytest.approx(eig.imag / (2 * math.pi), rel=0.05)
    assert run['verdict'] == 'growing'
    assert run['speed_min_m_s'] == pytest.approx(22.0) == run['speed_max_m_s']
    assert run['samples'] == 6000


def test_simulated_file_has_the_node_format(unstable_run):
    run = mcap_io.read_run(unstable_run)
    assert run.complete and run.profile == 'ros2'
    assert set(run.channels) == {'/gear_states', '/tire_wrench', '/clock', '/velocity',
                                 '/runway_profile', '/gear_sim/events', '/robot_description',
                                 '/tf_static', '/tf'}
    meta = run.run_metadata
    assert meta['mode'] == 'offline' and meta['node_parameters']['velocity.constant_m_s'] == 22.0
    stamps = [t for t, _ in run.channels['/gear_states'].messages]
    assert stamps[0] == 1_000_000 and stamps[-1] == 6_000_000_000


def test_take_off_roll_reports_the_onset_near_the_critical_velocity(tmp_path, capsys):
    path = tmp_path / 'roll.mcap'
    assert simulate_cli.main(['--ramp', '12:0.5:21', '--duration', '18', '--disturbance', '1e-3',
                              '-o', str(path), '--quiet']) == 0
    capsys.readouterr()
    assert report_cli.main([str(path), '--json', '-']) == 0
    run = json.loads(capsys.readouterr().out)['runs'][0]
    vc = stability.critical_velocity(load_parameters()).speed_m_s
    # the envelope stops shrinking where the least stable mode crosses zero
    assert run['onset_speed_m_s'] == pytest.approx(vc, abs=0.5)
    # the speed of the last step, which starts 1 ms before the end of the 18 s roll
    assert run['speed_min_m_s'] == 12.0 and run['speed_max_m_s'] == pytest.approx(21.0, abs=1e-3)


def test_report_writes_csv_plots_and_compares_two_runs(unstable_run, tmp_path, capsys):
    other = tmp_path / 'stable.mcap'
    assert simulate_cli.main(['--speed', '12', '--duration', '3', '-o', str(other),
                              '--quiet']) == 0
    table = tmp_path / 'summary.csv'
    assert report_cli.main([str(unstable_run), str(other), '--compare', '--csv', str(table),
                            '--plots', str(tmp_path / 'plots')]) == 0
    out = capsys.readouterr().out
    assert 'growing' in out and 'decaying' in out and 'compare' in out
    rows = list(csv.DictReader(table.open()))
    assert [r['verdict'] for r in rows] == ['growing', 'decaying']
    for name in ('time_histories.png', 'envelope_vs_speed.png', 'spectrum.png'):
        assert (tmp_path / 'plots' / name).read_bytes()[:4] == b'\x89PNG'


def test_resimulate_cli_reproduces_an_offline_run(unstable_run, tmp_path, capsys):
    out = tmp_path / 'again.mcap'
    assert resimulate_cli.main([str(unstable_run), '-o', str(out), '--quiet']) == 0
    a, b = mcap_io.read_run(unstable_run), mcap_io.read_run(out)
    assert a.channels['/gear_states'].messages == b.channels['/gear_states'].messages
    assert resimulate_cli.main([str(unstable_run), '-o', str(out), '--quiet']) == 2
    assert 'exists' in capsys.readouterr().err


@pytest.mark.parametrize('args,fragment', [
    (['--rate', '300', '--step', '0.001'], 'not a whole number of steps'),
    (['--duration', '-1'], '--duration = -1.0 is outside'),
    (['--set', 'wheel_radius_m=0'], "'wheel_radius_m' must be positive"),
    (['--runway', 'csv:/nonexistent.csv'], 'cannot read profile CSV'),
])
def test_simulate_errors_name_the_bad_value(tmp_path, capsys, args, fragment):
    assert simulate_cli.main(args + ['-o', str(tmp_path / 'x.mcap'), '--quiet']) == 2
    assert fragment in capsys.readouterr().err


def test_simulate_shows_progress(tmp_path, capsys):
    assert simulate_cli.main(['--duration', '2', '-o', str(tmp_path / 'p.mcap')]) == 0
    err = capsys.readouterr().err
    assert 'simulating [' in err and '100.0%' in err


def test_a_closed_loop_offline_run_is_replayed_by_its_commands_and_reported(tmp_path, capsys):
    path, again = tmp_path / 'damped.mcap', tmp_path / 'again.mcap'
    assert simulate_cli.main(['--speed', '25', '--duration', '3', '--rate', '200',
                              '--damper-gain', '10', '--node-param', 'sensors.seed=4',
                              '-o', str(path), '--quiet']) == 0
    assert 'with the damper (loop delay 2.5 ms)' in capsys.readouterr().out
    assert resimulate_cli.main([str(path), '-o', str(again), '--quiet']) == 0
    a, b = mcap_io.read_run(path), mcap_io.read_run(again)
    for name in ('/gear_states', '/actuator/command', '/actuator/applied', '/sensors/imu'):
        assert len(a.channels[name].messages) == 600
        assert a.channels[name].messages == b.channels[name].messages, name
    assert a.run_metadata['node_parameters']['sensors.seed'] == 4
    capsys.readouterr()
    assert report_cli.main([str(path), '--json', '-']) == 0
    run = json.loads(capsys.readouterr().out)['runs'][0]
    assert run['commands'] == 600 and run['verdict'] == 'decaying'
    assert 0.0 < run['rms_command_nm'] < run['peak_command_nm'] == pytest.approx(
        run['peak_applied_nm'])
    # the same run open loop (replayed without its commands) is unstable: it grows
    assert simulate_cli.main(['--speed', '25', '--duration', '3', '--rate', '200',
                              '-o', str(tmp_path / 'free.mcap'), '--quiet']) == 0
    capsys.readouterr()
    assert report_cli.main([str(tmp_path / 'free.mcap'), '--json', '-']) == 0
    verdict = json.loads(capsys.readouterr().out)['runs'][0]['verdict']
    assert verdict in ('growing', 'limit_cycle')
    assert simulate_cli.main(['--node-param', 'actuator.nothing=1', '-o',
                              str(tmp_path / 'x.mcap')]) == 2
