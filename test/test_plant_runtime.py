"""Every plant runs: shimmy_simulate, run files, re-simulation, report, the node over DDS.

The run files are read back with the mcap project's own reader and ROS 2 decoder (not this
package's), so what a plant's file carries is checked from outside. Joint names are written
out here from docs/plants_and_charts.md, not taken from the code under test.
"""

import math
import signal

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pyarrow.parquet as pq
import pytest

from conftest import REPO
from rosutil import set_parameter
from shimmy_ros.core.formats import mcap_io
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.plants import base, get, thota2009, towed_wheel
from shimmy_ros.tools import report_cli, resimulate_cli, simulate_cli, study_cli

#: gear_states joints per plant (docs/plants_and_charts.md); a plant's missing ones left out.
JOINTS = {'thota2009': ['psi', 'delta', 'lambda', 'wheel'],
          'somieski1997': ['psi', 'lambda'],
          'towed_wheel': ['psi', 'lambda']}
RATE_HZ = 1000.0


def _gear_file(name):
    return REPO / 'config' / f'plant_{name}.yaml'


def _simulate(tmp_path, name, speed, seconds=1.0, *extra, rate=RATE_HZ):
    out = tmp_path / f'{name}_{speed:g}_{seconds:g}.mcap'
    code = simulate_cli.main(['--params', str(_gear_file(name)), '--speed', str(speed),
                              '--duration', str(seconds), '--rate', str(rate),
                              '-o', str(out), '--quiet', *extra])
    return code, out


def _read(path):
    """(gear_states, tire_wrench) messages of a run file, by the mcap project's reader."""
    with open(path, 'rb') as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        got = {'/gear_states': [], '/tire_wrench': []}
        for _, channel, _, message in reader.iter_decoded_messages(topics=list(got)):
            got[channel.topic].append(message)
    return got['/gear_states'], got['/tire_wrench']


@pytest.mark.parametrize('name', sorted(JOINTS))
def test_each_plant_simulates_into_a_run_file_with_its_joints(tmp_path, name):
    speed = 12.0
    code, path = _simulate(tmp_path, name, speed, 0.5)
    assert code == 0
    states, wrenches = _read(path)
    assert len(states) == len(wrenches) == int(0.5 * RATE_HZ)
    for m in states:
        assert list(m.name) == JOINTS[name]
        assert all(math.isfinite(x) for x in list(m.position) + list(m.velocity))
    for w in wrenches:
        assert w.wrench.force.x == 0.0 and w.wrench.torque.x == w.wrench.torque.y == 0.0
        assert w.wrench.force.z == 0.0         # constant vertical load: no dynamic part
        assert math.isfinite(w.wrench.force.y) and math.isfinite(w.wrench.torque.z)
    psi = np.array([m.position[0] for m in states])
    psi_dot = np.array([m.velocity[0] for m in states])
    # the velocity column is the rate of the position column (central differences)
    dt = 1.0 / RATE_HZ
    estimate = (psi[2:] - psi[:-2]) / (2 * dt)
    scale = np.abs(psi_dot).max()
    assert np.abs(estimate - psi_dot[1:-1]).max() < 0.05 * scale
    run = mcap_io.read_run(path)
    assert run.run_metadata['gear_parameters']['model'] == name
    assert len(run.run_metadata['start']['state']) == get(name).n_states


def test_wheel_joint_turns_with_the_speed_of_the_thota_gear(tmp_path):
    code, path = _simulate(tmp_path, 'thota2009', 20.0, 0.5)
    assert code == 0
    states, _ = _read(path)
    radius = 0.362               # Thota et al.'s 5d.f, R in e_eff
    assert states[-1].velocity[3] == pytest.approx(20.0 / radius, rel=1e-12)
    assert states[-1].position[3] == pytest.approx(20.0 * 0.5 / radius, rel=1e-9)


def test_towed_wheel_decays_below_and_grows_above_its_closed_form_boundary(tmp_path):
    """The time domain of the generic session against the Routh-Hurwitz boundary."""
    v_c = towed_wheel.hopf_speeds(towed_wheel.TowedWheel().defaults())[0]   # 4.327 m/s
    peaks = {}
    for speed in (0.8 * v_c, 1.25 * v_c):
        code, path = _simulate(tmp_path, 'towed_wheel', speed, 2.0)
        assert code == 0
        states, _ = _read(path)
        peaks[speed] = max(abs(m.position[0]) for m in states[-200:])
    assert peaks[0.8 * v_c] < 1e-3 < peaks[1.25 * v_c]     # from the 1 mrad disturbance


def test_a_plant_run_resimulates_byte_for_byte(tmp_path):
    code, path = _simulate(tmp_path, 'thota2009', 25.0, 0.5, '--set',
                           'torsional_damping_nm_s_per_rad=80')
    assert code == 0
    recorded = mcap_io.read_run(path).run_metadata['gear_parameters']
    assert recorded['torsional_damping_nm_s_per_rad'] == 80.0
    again = tmp_path / 'again.mcap'
    assert resimulate_cli.main([str(path), '-o', str(again), '--quiet']) == 0
    first, second = mcap_io.read_run(path), mcap_io.read_run(again)
    for topic in ('/gear_states', '/tire_wrench', '/robot_description', '/tf_static', '/tf'):
        assert second.channels[topic].messages == first.channels[topic].messages, topic


def test_report_reads_a_plant_run_and_one_without_a_wheel_joint(tmp_path, capsys):
    code, path = _simulate(tmp_path, 'thota2009', 25.0, 3.0, rate=200.0)
    assert code == 0 and report_cli.main([str(path)]) == 0
    assert 'unknown' not in capsys.readouterr().out
    code, path = _simulate(tmp_path, 'towed_wheel', 3.0, 0.2)     # its speed: the schedule
    assert code == 0 and report_cli.main([str(path)]) == 0
    assert 'speed 3.0-3.0 m/s' in capsys.readouterr().out


@pytest.mark.parametrize('extra, words', [
    (('--runway', 'bump:0.02:1:5'), 'runway must be flat'),
    (('--damper-gain', '2'), 'has no rig'),
    (('--set', 'aircraft_mass_kg=1300'), "unknown parameter 'aircraft_mass_kg'"),   # dsj2023's
    (('--scenario', str(REPO / 'config' / 'scenario_runway.yaml')), 'takes no fault scenario'),
])
def test_what_a_plant_has_no_input_for_is_refused(tmp_path, capsys, extra, words):
    code, path = _simulate(tmp_path, 'thota2009', 10.0, 0.1, *extra)
    assert code == 2 and words in capsys.readouterr().err
    assert not path.exists()


def test_the_shared_compiled_jacobian_is_the_central_difference_one():
    plant = thota2009.Thota2009()
    c = plant.pack(plant.defaults())
    x = np.array([0.01, -0.3, 0.002, 0.1, 0.004])
    compiled = plant.jacobian(x, 30.0, c)
    python = base.finite_difference_jacobian(plant.rhs, x, 30.0, c)
    assert np.allclose(compiled, python, rtol=1e-12, atol=1e-9)


def test_node_runs_a_non_default_plant_over_dds(run):
    node, probe = run(f'gear_file:={_gear_file("somieski1997")}', 'publish_rate_hz:=200.0',
                      'velocity.constant_m_s:=8.0', 'model_step_s:=0.001',
                      'markers.enabled:=true')
    states = probe.subscribe('gear_states')
    tf, markers = probe.subscribe('tf'), probe.subscribe('markers')
    probe.subscribe('diagnostics')
    probe.spin_until(lambda: len(states) >= 50 and tf and markers,
                     timeout=90.0, what='50 gear_states, /tf and markers')  # (cold: compiles)
    for _, m in states:
        assert m['name'] == JOINTS['somieski1997']
        assert all(math.isfinite(x) for x in m['position'] + m['velocity'])
    # its /tf turns the fork by the states' psi (test_plant_geometry: every plant's files)
    psi = {msgs.stamp_to_ns(m['header']['stamp']): m['position'][0] for _, m in states}
    matched = 0
    for _, message in tf:
        fork = {t['child_frame_id']: t for t in message['transforms']}['nose_gear_fork']
        stamp = msgs.stamp_to_ns(fork['header']['stamp'])
        if stamp in psi:
            assert fork['transform']['rotation']['z'] == pytest.approx(
                math.sin(psi[stamp] / 2), abs=1e-15)
            matched += 1
    assert matched > 0 and markers[0][1]['markers'][0]['ns'] == 'tire_force'
    status = probe.wait_diagnostics(lambda v: v.get('critical_velocity_m_s') not in
                                    (None, 'pending'), 'critical velocity',
                                    timeout=120.0)     # (a cold start compiles the analysis)
    assert 5.0 < float(status['critical_velocity_m_s']) < 20.0    # 11.07 m/s linearised
    # the plant's own parameters are the node's gear.* ones, checked by the plant
    assert set_parameter(probe, 'gear.torsional_damping_nm_s_per_rad', 60.0).successful
    refused = set_parameter(probe, 'gear.relaxation_length_m', -0.3)
    assert not refused.successful and 'relaxation_length_m' in refused.reason
    assert not set_parameter(probe, 'gear.bending_inertia_kg_m2', 1.0).successful  # not its
    count = len(states)
    probe.spin_until(lambda: len(states) >= count + 20, what='states after the changes')
    assert all(math.isfinite(x) for _, m in states for x in m['position'] + m['velocity'])
    assert node.stop(signal.SIGINT) == 0


def _study(tmp_path, quantities, extra=''):
    spec = tmp_path / 'towed.yaml'
    spec.write_text(f'base: {_gear_file("towed_wheel")}\n'
                    'grid:\n  parameters:\n'
                    '    torsional_stiffness_nm_per_rad: {values: [5000.0, 10000.0, 20000.0]}\n'
                    f'quantities: {quantities}\nspeed_range_m_s: [0.5, 100.0]\n{extra}')
    return study_cli.main([str(spec), '-o', str(tmp_path / 'out'), '--workers', '1',
                           '--no-figures', '--quiet'])


def test_study_of_the_towed_wheel_finds_its_closed_form_boundary(tmp_path):
    assert _study(tmp_path, '[critical_velocity, {spectral_abscissa: {speeds_m_s: [50]}}]') == 0
    table = pq.read_table(tmp_path / 'out' / 'results.parquet').to_pydict()
    values = towed_wheel.TowedWheel().defaults()
    for k, v_c, f in zip(table['torsional_stiffness_nm_per_rad'],
                         table['critical_velocity_m_s'], table['onset_frequency_hz']):
        exact = dict(values, torsional_stiffness_nm_per_rad=k)
        v_exact = towed_wheel.hopf_speeds(exact)[0]         # Routh-Hurwitz, closed form
        assert v_c == pytest.approx(v_exact, rel=1e-6)
        assert f == pytest.approx(towed_wheel.hopf_frequency_rad_s(exact, v_exact)
                                  / (2 * math.pi), rel=1e-5)
    assert all(s > 0 for s in table['spectral_abscissa_per_s_at_50_m_s'])   # past onset


def test_study_of_a_plant_refuses_what_only_the_default_model_computes(tmp_path, capsys):
    assert _study(tmp_path, '[{time_domain: {speed: {constant_m_s: 20.0}}}]') == 2
    assert 'batch kernels' in capsys.readouterr().err


def test_the_docs_table_lists_each_plants_joints():
    """docs/plants_and_charts.md's table row of each plant names the joints its runs carry."""
    text = (REPO / 'docs' / 'plants_and_charts.md').read_text(encoding='utf-8')
    rows = {line.split('|')[1].strip(' `'): line.split('|')[3] for line in text.splitlines()
            if line.startswith('| `')}
    every = ('psi', 'delta', 'z_t', 'z_s', 'lambda', 'wheel')
    for name, joints in dict(JOINTS, dsj2023=list(every)).items():
        assert get(name).joint_names() == tuple(joints)
        assert [j for j in every if j in rows[name]] == joints
