"""The closed loop over DDS with real processes: gear_sim with its rig, and shimmy_damper.

Lockstep runs (as fast as possible, the plant waiting for each command) are short in wall
time; the real-time ones last a second or two. Every run is read back from its MCAP file,
with this package's reader and with the independent mcap_ros2 decoder.
"""

import math
from pathlib import Path
import signal
import subprocess
import sys
import time

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest

from rosutil import node_env, NodeProcess, Probe, start_gear_sim, values
from shimmy_ros.core.analysis import closed_loop as cl
from shimmy_ros.core.analysis import stability
from shimmy_ros.core.analysis.run_report import load_series, onset_speed
from shimmy_ros.core.control.damper import YawRateDamper
from shimmy_ros.core.formats import fixed_layout as fl
from shimmy_ros.core.formats import mcap_io
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.physics.parameters import load_parameters
from shimmy_ros.core.run import replay
from shimmy_ros.core.run.closed_loop import command_message, LockstepLoop
from shimmy_ros.core.run.settings import defaults

LIBRARY = MessageLibrary()
LOCKSTEP = ('as_fast_as_possible:=true', 'actuator.enabled:=true', 'actuator.lockstep:=true',
            'sensors.imu.enabled:=true')
#: The channels of a closed-loop run that must be the same bytes at the same log times.
COMPARED = ('gear_states', 'tire_wrench', 'imu', 'actuator_command', 'actuator_applied',
            'clock')


def start_damper(directory: Path, namespace: str, *params: str) -> NodeProcess:
    args = [sys.executable, '-m', 'shimmy_ros.ros.damper', '--ros-args', '-r',
            f'__ns:={namespace}']
    for p in params:
        args += ['-p', p]
    return NodeProcess(args, directory / 'damper.log', node_env())


def lockstep_pair(directory: Path, sim_params, gain: float, timeout: float = 120.0):
    """Run gear_sim (a batch run with duration_s) and shimmy_damper in lockstep to the end.

    Returns (run file, namespace).
    """
    directory.mkdir(parents=True)
    node, ns = start_gear_sim(directory, LOCKSTEP + tuple(sim_params))
    damper = start_damper(directory, ns, f'gain_nm_s_per_rad:={gain!r}')
    try:
        assert node.proc.wait(timeout) == 0, node.log()
    finally:
        node.stop(signal.SIGKILL)
        assert damper.stop(signal.SIGTERM) == 0, damper.log()
    assert 'lockstep: no command' not in node.log()
    (path,) = sorted((directory / 'runs').glob('*.mcap'))
    return path, ns


def topic(ns: str, key: str) -> str:
    name = msgs.TOPICS[key].name
    return name if name.startswith('/') else f'{ns}/{name}'


def psi_of(run: mcap_io.RunFile, ns: str) -> np.ndarray:
    decoded, ok = fl.joint_state_layout().decode_many(
        [data for _, data in run.channels[topic(ns, 'gear_states')].messages])
    assert ok.all()
    return decoded['position'][:, 0]


@pytest.fixture(scope='module')
def gear():
    return load_parameters()


def test_lockstep_closed_loop_is_the_same_twice_under_load_and_when_re_simulated(
        tmp_path, gear):
    params = ('duration_s:=4.0', 'velocity.constant_m_s:=25.0', 'sensors.seed:=5')
    assert stability.critical_velocity(gear).speed_m_s < 25.0 - 5.0    # open loop unstable
    first, ns = lockstep_pair(tmp_path / 'a', params, 10.0)
    hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(2)]
    try:
        loaded, ns_b = lockstep_pair(tmp_path / 'b', params, 10.0)
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    open_loop, ns_c = lockstep_pair(tmp_path / 'c', params, 0.0)
    a, b = mcap_io.read_run(first), mcap_io.read_run(loaded)
    for key in COMPARED:
        got_a = a.channels[topic(ns, key)].messages
        got_b = b.channels[topic(ns_b, key)].messages
        assert len(got_a) >= 799 and got_a == got_b, key
    # the damper keeps the gear stable where the open loop grows into a limit cycle
    psi = psi_of(a, ns)
    assert np.abs(psi[-200:]).max() < np.abs(psi[:200]).max() / 20
    free = psi_of(mcap_io.read_run(open_loop), ns_c)
    assert np.abs(free[-200:]).max() > 10 * np.abs(free[:200]).max()
    # re-simulated from the file (commands replayed open loop): the same bytes
    out, _ = replay.resimulate(a, tmp_path / 'again.mcap', progress=False)
    again = mcap_io.read_run(out)
    for key in COMPARED:
        assert again.channels[topic(ns, key)].messages == a.channels[topic(ns, key)].messages
    # and the in-process loop of the same protocol gives the same run
    session, meta = replay.session_from_run(a)
    written = {}
    loop = LockstepLoop(session, YawRateDamper(10.0, 50.0), 'imu', meta['epoch_ns'],
                        lambda key, t, data: written.setdefault(key, []).append((t, data)))
    loop.run(800)
    assert written['gear_states'] == a.channels[topic(ns, 'gear_states')].messages
    commands = a.channels[topic(ns, 'actuator_command')].messages
    assert len(commands) == 799                # the last sample's answer came after the end
    assert written['actuator_command'][:len(commands)] == commands


def test_the_onset_of_a_speed_ramp_through_the_pair_is_the_closed_loop_critical_velocity(
        tmp_path, gear):
    gain = 2.0
    noiseless = ('sensors.imu.gyro_noise_density_rad_s_sqrt_hz:=0.0',
                 'sensors.imu.accel_noise_density_m_s2_sqrt_hz:=0.0')
    settings = dict(defaults(), **{'actuator.enabled': True, 'sensors.imu.enabled': True})
    delay = cl.settings_delay_s(settings)
    critical = cl.critical_velocity(gear, cl.DamperLoop(gain, delay)).speed_m_s
    assert critical > stability.critical_velocity(gear).speed_m_s + 3.0
    ramp = ('velocity_source:=ramp', f'velocity.ramp_start_m_s:={critical - 2.0:.3f}',
            'velocity.ramp_rate_m_s2:=0.5', f'velocity.ramp_end_m_s:={critical + 2.0:.3f}',
            'duration_s:=9.0')
    path, _ = lockstep_pair(tmp_path / 'ramp', ramp + noiseless, gain)
    series = load_series(path)
    recorded = mcap_io.read_run(path).run_metadata['node_parameters']
    assert cl.settings_delay_s(recorded) == delay
    onset = onset_speed(series.time_s, series.speed_m_s, series.psi_rad)
    assert onset == pytest.approx(critical, abs=0.5)
    assert series.command_nm.size > 1700 and np.abs(series.command_nm).max() > 0.0


def test_a_stale_command_falls_to_zero_and_bad_ones_are_rejected_while_states_flow(run):
    node, probe = run('actuator.enabled:=true', 'actuator.timeout_s:=0.2',
                      'publish_rate_hz:=200.0')
    states = probe.subscribe('gear_states')
    probe.subscribe('diagnostics')
    probe.wait_matched('actuator_command')
    probe.spin_until(lambda: len(states) > 20, what='states')
    for _ in range(10):
        probe.publish_raw('actuator_command', command_message(0, 2.0))
        probe.spin_for(0.02)
    before = len(states)
    for value in (math.nan, math.inf, 1e9):
        probe.publish_raw('actuator_command', command_message(0, value))
    probe.publish_raw('actuator_command', b'\x00\x01\x00\x00' + b'\x07' * 9)
    status = probe.wait_diagnostics(
        lambda v: v.get('rejected.command_absurd') == '1' and v.get('actuator.stale') == 'True',
        'the bad commands counted and the command stale')
    assert status['rejected.command_non_finite'] == '2'
    assert status['rejected.command_malformed'] == '1'
    assert status['actuator.commands_accepted'] == '10'
    assert len(states) > before + 20                       # the states kept flowing
    assert node.stop() == 0
    (path,) = (Path(node.log_path).parent / 'runs').glob('*.mcap')
    recorded = mcap_io.read_run(path)
    commands = recorded.channels[probe.topic('actuator_command')].messages
    assert len(commands) == 14                             # every input is recorded
    good = [t for t, data in commands if data == command_message(0, 2.0)]
    applied = [(fl.stamps_ns(d)[0], d['torque'][0, 2]) for d in (
        fl.wrench_layout(msgs.STRUT_FRAME).decode_many([data])[0]
        for _, data in recorded.channels[probe.topic('actuator_applied')].messages)]
    period, timeout = 5_000_000, 200_000_000     # (20 ms between good commands)
    after_first = [m for t, m in applied if good[0] < t <= good[-1] + period]
    assert after_first and all(m == 2.0 for m in after_first)
    zero_from = min(t for t, m in applied if t > good[-1] and m == 0.0)
    assert zero_from <= good[-1] + period + timeout
    assert all(m == 0.0 for t, m in applied if t >= zero_from)


def test_sensor_noise_matches_its_parameters_and_the_seed_fixes_it_in_every_mode(
        tmp_path, run):
    density, bias, accel_density = 2e-3, 0.01, 0.05
    sensors = ('publish_rate_hz:=1000.0', 'sensors.imu.enabled:=true',
               'sensors.imu.rate_hz:=1000.0', 'sensors.encoder.enabled:=true',
               'sensors.encoder.rate_hz:=1000.0', 'sensors.seed:=9',
               f'sensors.imu.gyro_noise_density_rad_s_sqrt_hz:={density}',
               f'sensors.imu.gyro_bias_rad_s:={bias}',
               f'sensors.imu.accel_noise_density_m_s2_sqrt_hz:={accel_density}')
    # 10 s of the gear at rest: what the IMU reads is bias and noise
    (tmp_path / 'rest').mkdir()
    node, ns = start_gear_sim(tmp_path / 'rest', sensors + (
        'as_fast_as_possible:=true', 'duration_s:=10.0', 'initial_disturbance_rad:=0.0'))
    assert node.proc.wait(120) == 0, node.log()
    node.stop()
    (path,) = (tmp_path / 'rest' / 'runs').glob('*.mcap')
    gyro, accel, covariance = [], [], None
    with open(path, 'rb') as handle:                     # the independent reader
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        for _, channel, _, message in reader.iter_decoded_messages(
                topics=[topic(ns, 'imu')]):
            gyro.append(message.angular_velocity.z)
            accel.append(message.linear_acceleration.y)
            covariance = message.angular_velocity_covariance
            assert message.header.frame_id == msgs.IMU_FRAME
    gyro, accel = np.array(gyro), np.array(accel)
    assert gyro.size == 10_000
    assert gyro.std() == pytest.approx(density * math.sqrt(1000.0), rel=0.1)
    assert accel.std() == pytest.approx(accel_density * math.sqrt(1000.0), rel=0.1)
    assert gyro.mean() == pytest.approx(bias, abs=4 * density * math.sqrt(1000.0 / 10_000))
    assert covariance[8] == pytest.approx((density * math.sqrt(1000.0)) ** 2)

    # the same seed in real time and as fast as possible: the same sensor stream
    moving = sensors + ('initial_disturbance_rad:=0.002', 'velocity.constant_m_s:=15.0')
    (tmp_path / 'fast').mkdir()
    fast, ns_fast = start_gear_sim(tmp_path / 'fast', moving + ('as_fast_as_possible:=true',
                                                                'duration_s:=1.0'))
    assert fast.proc.wait(120) == 0, fast.log()
    fast.stop()
    node, probe = run(*moving)
    imu = probe.subscribe('imu')
    probe.spin_until(lambda: len(imu) > 300, timeout=30, what='IMU messages in real time')
    assert node.stop() == 0
    (path_live,) = (Path(node.log_path).parent / 'runs').glob('*.mcap')
    fast_run, live_run = mcap_io.read_run(path_fast := next(
        (tmp_path / 'fast' / 'runs').glob('*.mcap'))), mcap_io.read_run(path_live)
    assert path_fast != path_live
    for key, read in (('imu', lambda m: (m['angular_velocity']['z'],
                                         m['linear_acceleration']['y'])),
                      ('yaw_encoder', lambda m: (m['position'][0], m['velocity'][0]))):
        codec = LIBRARY.codec(msgs.TOPICS[key].type_name)
        offline = [read(codec.decode(data)) for _, data in
                   fast_run.channels[topic(ns_fast, key)].messages]
        live = [read(codec.decode(data)) for _, data in
                live_run.channels[probe.topic(key)].messages]
        assert len(live) >= 300 and live[:1000] == offline[:len(live[:1000])], key
    resolution = 2 * math.pi / 16384
    assert all(abs(p / resolution - round(p / resolution)) < 1e-9 for p, _ in live)
    assert len({p for p, _ in live}) > 5


def test_the_pair_runs_the_loop_in_real_time_and_both_report_it(tmp_path, run):
    node, probe = run('actuator.enabled:=true', 'sensors.imu.enabled:=true',
                      'publish_rate_hz:=1000.0', 'sensors.imu.rate_hz:=1000.0',
                      'velocity.constant_m_s:=25.0')
    damper = start_damper(tmp_path, probe.ns, 'gain_nm_s_per_rad:=10.0')
    try:
        probe.subscribe('diagnostics')
        # (a stall of the machine longer than actuator.timeout_s, 50 ms, makes the command
        # stale for a moment, rightly: wait for a window with the loop live and fresh)
        status = probe.wait_diagnostics(
            lambda v: int(v.get('loop.answered', '0')) > 300 and v.get('actuator.stale') ==
            'False', 'commands answering the IMU samples, fresh', timeout=40)
        assert float(status['loop.applied_p50_ms']) > 0.0
        assert float(status['loop.round_trip_p50_ms']) > 0.0
        assert status['loop.unmatched'] == '0'
        name = f'{probe.ns}/shimmy_damper: damper'

        def damper_reports():      # (its first status can come before its first command)
            return [values(s) for _, m in probe.received['diagnostics'] for s in m['status']
                    if s['name'] == name]
        probe.spin_until(lambda: any(int(v['commands_published']) > 0
                                     for v in damper_reports()),
                         what='the damper status with its commands')
        figures = damper_reports()[-1]
        assert int(figures['commands_published']) > 0 and figures['rejected_total'] == '0'
        assert float(figures['compute_p99_ms']) > 0.0
    finally:
        assert damper.stop(signal.SIGTERM) == 0, damper.log()
    assert node.stop() == 0


def test_the_damper_answers_every_good_measurement_and_a_bad_one_with_nothing(tmp_path):
    ns = f'/damper{int(time.monotonic() * 1000) % 100000}'
    damper = start_damper(tmp_path, ns, 'gain_nm_s_per_rad:=4.0', 'torque_limit_nm:=1.0')
    probe = Probe(ns)
    try:
        commands = probe.subscribe('actuator_command')
        probe.subscribe('diagnostics')
        probe.wait_matched('imu')
        imu = fl.imu_layout()

        def measurement(stamp, rate):
            numbers = {name: np.zeros((1, count)) for name, count in fl.IMU_FIELDS}
            numbers['angular_velocity'][0, 2] = rate
            return imu.encode_many(stamp_ns=np.array([stamp]), **numbers).tobytes()
        # (the first messages after a match can be lost: repeat one until it is answered)
        deadline = time.monotonic() + 20.0
        while not commands and time.monotonic() < deadline:
            probe.publish_raw('imu', measurement(0, 0.0))
            probe.spin_for(0.2)
        assert commands, 'the damper never answered'
        warm = len(commands)
        rates = [0.1, -0.2, math.nan, 1e300, 5.0]       # NaN and absurd: not answered
        for k, rate in enumerate(rates):
            probe.publish_raw('imu', measurement(1_000_000 * (k + 1), rate))
        probe.spin_until(lambda: len(commands) == warm + 3, what='three answers')
        probe.spin_for(0.3)
        got = [(msgs.stamp_to_ns(m['header']['stamp']), m['wrench']['torque']['z'])
               for _, m in commands[warm:]]
        assert got == [(1_000_000, -0.4), (2_000_000, 0.8), (5_000_000, -1.0)]
        assert all(m['header']['frame_id'] == msgs.STRUT_FRAME for _, m in commands)
        name = f'{ns}/shimmy_damper: damper'
        probe.spin_until(lambda: any(s['name'] == name and values(s).get('rejected_total') == '2'
                                     for _, m in probe.received['diagnostics']
                                     for s in m['status']), what='the rejection reported')
        last = [values(s) for _, m in probe.received['diagnostics'] for s in m['status']
                if s['name'] == name][-1]
        assert last['rejected.measurement_non_finite'] == '1'
        assert last['rejected.measurement_implausible'] == '1'
        assert last['commands_published'] == str(warm + 3)
    finally:
        probe.close()
        assert damper.stop(signal.SIGTERM) == 0, damper.log()
    assert 'Traceback' not in damper.log()


def test_the_damper_refuses_bad_parameters_in_one_line_and_names_typos(tmp_path):
    (tmp_path / 'bad').mkdir()
    (tmp_path / 'typo').mkdir()
    bad = start_damper(tmp_path / 'bad', '/damper_bad', 'gain_nm_s_per_rad:=-1')
    assert bad.proc.wait(60) == 2
    lines = [line for line in bad.log().splitlines() if line.strip()]
    assert any('gain_nm_s_per_rad = -1.0 is not allowed' in line for line in lines)
    assert 'Traceback' not in bad.log()
    typo = start_damper(tmp_path / 'typo', '/damper_typo', 'gain_nm_per_rad:=3',
                        'torque_limit_nm:=5')
    deadline = time.monotonic() + 60
    while 'shimmy damper M_a' not in typo.log() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert typo.stop(signal.SIGINT) == 0
    assert 'ignored parameter gain_nm_per_rad = 3: shimmy_damper has no such parameter (did ' \
           'you mean gain_nm_s_per_rad?)' in typo.log()
    assert 'limit 5 N m' in typo.log()                    # an int for a double is taken


def test_the_damper_leaves_with_the_plant_at_the_end_of_a_lockstep_run(tmp_path):
    # what the lockstep launch relies on: gear_sim ends its run, the damper follows
    node, ns = start_gear_sim(tmp_path, LOCKSTEP + ('duration_s:=2.0', 'record:=false'))
    damper = start_damper(tmp_path, ns, 'gain_nm_s_per_rad:=10.0', 'exit_with_plant:=true',
                          'plant_gone_s:=0.5')
    try:
        assert node.proc.wait(120.0) == 0, node.log()
        # it exits by itself with status 0 (the wait is a bound against a hang, not a timing
        # target: it needs plant_gone_s after the plant's publisher left the graph)
        assert damper.proc.wait(30.0) == 0, damper.log()
        assert 'the plant left' in damper.log()
    finally:
        node.stop(signal.SIGKILL)
        damper.stop(signal.SIGKILL)
