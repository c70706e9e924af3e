"""Runs to MCAP: node recordings read by independent readers, crash safety, replay, failures."""

import json
import resource
import signal
import subprocess
import sys
import warnings

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rosbags.highlevel import AnyReader
from std_srvs.srv import SetBool, Trigger

from conftest import REPO
from rosutil import node_env, Probe, set_parameter, values
from runfiles import check_rosbag2_record, MALFORMED_VELOCITY
from shimmy_ros.core.errors import RecordingError
from shimmy_ros.core.formats import mcap_io
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.formats.mcap_io import RunWriter, TruncatedRunWarning
from shimmy_ros.core.physics import runway
from shimmy_ros.core.run import replay
from shimmy_ros.tools import repair_cli

RATE = 'publish_rate_hz:=200.0'


def _files(tmp_path):
    return sorted((tmp_path / 'runs').glob('*.mcap'))


def _drive(probe, with_events=True, malformed=False):
    """Inputs of a run: a latched profile, two speeds, a disturbance, a parameter change."""
    states = probe.subscribe('gear_states')
    probe.subscribe('diagnostics')
    probe.publish('runway_profile', msgs.path_from_profile(0, runway.cosine_bump(0.02, 0.5, 8.0)))
    probe.spin_until(lambda: len(states) > 10, what='first states')

    def has_profile():
        status = probe.diagnostics()
        return status is not None and '"topic"' in values(status)['runway_profile']
    probe.spin_until(has_profile, what='profile received')
    probe.publish_until('velocity', msgs.twist(0, 12.0),
                        lambda: abs(states[-1][1]['velocity'][5] - 12.0 / 0.18) < 1e-9,
                        'speed 12')
    if with_events:
        assert probe.call(Trigger, 'disturb', Trigger.Request()).success
        assert set_parameter(probe, 'gear.torsional_damping_nm_s_per_rad', 9.0).successful
    probe.publish('velocity', msgs.twist(0, float('nan')))          # rejected, still recorded
    for _ in range(3 if malformed else 0):           # undecodable: rejected, still recorded
        probe.publisher('velocity').publish(MALFORMED_VELOCITY)
        probe.spin_for(0.05)
    probe.publish_until('velocity', msgs.twist(0, 18.0),
                        lambda: abs(states[-1][1]['velocity'][5] - 18.0 / 0.18) < 1e-9,
                        'speed 18')
    probe.spin_for(0.5)
    return states


def test_recording_is_read_intact_by_two_independent_readers(run, tmp_path):
    node, probe = run(RATE)
    _drive(probe)
    assert node.stop() == 0
    (path,) = _files(tmp_path)
    ours = mcap_io.read_run(path)
    assert ours.complete and ours.profile == 'ros2'
    expected = {t: [m[0] for m in c.messages] for t, c in ours.channels.items()}
    assert all(len(v) > 0 for k, v in expected.items() if not k.endswith('/clock')), expected

    # reader 1: the mcap library with the mcap_ros2 decoder (seeking, through the summary)
    got = {}
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
        assert summary.statistics.message_count == sum(len(v) for v in expected.values())
        assert summary.chunk_indexes and all(c.compression == 'zstd'
                                             for c in summary.chunk_indexes)
        for schema in summary.schemas.values():
            assert schema.encoding == 'ros2msg'
        for channel in summary.channels.values():
            assert channel.message_encoding == 'cdr'
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
            assert 'reliability:' in channel.metadata['offered_qos_profiles']
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            got.setdefault(channel.topic, []).append(message.log_time)
            if channel.topic.endswith('gear_states'):
                assert list(decoded.name) == list(msgs.JOINT_NAMES)
    assert got == expected

    # reader 2: rosbags (strict CDR sizes; parses the QoS metadata)
    got2 = {}
    with AnyReader([path]) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        for connection, timestamp, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)       # raises on a size mismatch
            got2.setdefault(connection.topic, []).append(timestamp)
    assert {k: sorted(v) for k, v in got2.items()} == expected
    profile_qos = qos[probe.topic('runway_profile')][0]
    assert profile_qos.durability.name == 'TRANSIENT_LOCAL'
    assert profile_qos.reliability.name == 'RELIABLE'

    meta = ours.run_metadata
    assert meta['gear_parameters']['aircraft_mass_kg'] == 1100.0
    assert meta['node_parameters']['publish_rate_hz'] == 200.0
    assert meta['package_version'] and meta['runway_profile'] == {'kind': 'flat'}
    events = [json.loads(m['data'])['event'] for _, m in ours.decoded(probe.topic('events'))]
    assert events == ['disturb', 'parameters']


def test_resimulation_reproduces_the_recording_exactly(run, tmp_path):
    node, probe = run(RATE)
    _drive(probe, malformed=True)
    assert node.stop() == 0
    (path,) = _files(tmp_path)
    recorded = mcap_io.read_run(path)
    stats = {}
    out, published = replay.resimulate(recorded, tmp_path / 'again.mcap', progress=False,
                                       stats=stats)
    again = mcap_io.read_run(out)
    for key in ('gear_states', 'tire_wrench'):
        topic = probe.topic(key)
        assert again.channels[topic].messages == recorded.channels[topic].messages
    assert published == len(recorded.channels[probe.topic('gear_states')].messages) > 100
    # the malformed velocity messages the node received are rejected the same way
    velocity = [d for _, d in recorded.channels[probe.topic('velocity')].messages]
    assert velocity.count(MALFORMED_VELOCITY) >= 1
    assert stats['rejections'].get('velocity_malformed') == velocity.count(MALFORMED_VELOCITY)
    assert stats['rejections'].get('velocity_non_finite') == 1

    changed, _ = replay.resimulate(recorded, tmp_path / 'light.mcap',
                                   ['wheel_polar_inertia_kg_m2=0.05'], progress=False)
    light = mcap_io.read_run(changed)
    topic = probe.topic('gear_states')
    assert light.channels[topic].messages != recorded.channels[topic].messages
    assert light.run_metadata['overrides'] == ['wheel_polar_inertia_kg_m2=0.05']
    assert light.run_metadata['gear_parameters']['wheel_polar_inertia_kg_m2'] == 0.05


def test_sigkill_leaves_a_file_readable_up_to_its_last_chunk(run, tmp_path):
    node, probe = run(RATE, 'record_flush_interval_s:=0.5')
    states = probe.subscribe('gear_states')
    probe.spin_until(lambda: len(states) > 600, what='3 s of states')
    received = len(states)
    last_live = msgs.stamp_to_ns(states[-1][1]['header']['stamp'])
    node.proc.kill()
    node.proc.wait(10)
    (path,) = _files(tmp_path)
    with pytest.warns(TruncatedRunWarning, match='not finalised'):
        cut = mcap_io.read_run(path)
    assert not cut.complete
    kept = cut.channels[probe.topic('gear_states')].messages
    # everything up to the last flushed chunk: at most about a flush interval (+ a tick) lost
    assert kept and kept[0][0] < last_live - 2_000_000_000
    assert last_live - kept[-1][0] < 1_200_000_000
    assert len(kept) >= received - 240
    report = subprocess.run([sys.executable, '-m', 'shimmy_ros.tools.report_cli', str(path),
                             '--json', '-'], capture_output=True, text=True, cwd=REPO,
                            env=node_env(), timeout=120)
    assert report.returncode == 0, report.stderr
    assert 'warning' in report.stderr and 'not finalised' in report.stderr
    assert json.loads(report.stdout)['runs'][0]['samples'] == len(kept)
    # strict readers refuse the cut file; repaired, it opens with everything that was kept
    with pytest.raises(Exception):
        with AnyReader([path]) as reader:
            list(reader.messages())
    fixed = tmp_path / 'repaired.mcap'
    assert repair_cli.main([str(path), '-o', str(fixed)]) == 0
    with AnyReader([fixed]) as reader:
        states = [raw for connection, _, raw in reader.messages()
                  if connection.topic == probe.topic('gear_states')
                  and reader.deserialize(raw, connection.msgtype) is not None]
    assert states == [data for _, data in kept]


def test_unwritable_directory_is_reported_at_once_and_the_simulation_goes_on(run, tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    node, probe = run(RATE, f'record_dir:={blocker / "runs"}')
    states = probe.subscribe('gear_states')
    probe.subscribe('diagnostics')
    probe.spin_until(lambda: len(states) > 50, what='states without recording')
    probe.spin_until(lambda: probe.diagnostics() is not None, what='diagnostics')
    status = values(probe.diagnostics())['recording']
    assert status.startswith('failed') and 'cannot create recording directory' in status
    assert 'cannot record, the simulation goes on without' in node.log()
    assert not probe.call(SetBool, 'record', SetBool.Request(data=True)).success
    assert node.stop() == 0


def test_full_disk_stops_recording_but_not_the_simulation(run, tmp_path):
    """A file-size limit (RLIMIT_FSIZE, EFBIG) stands in for a full disk (ENOSPC)."""
    limit = 300_000

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    node, probe = run(RATE, 'record_flush_interval_s:=0.2', preexec_fn=small_files)
    states = probe.subscribe('gear_states')
    probe.subscribe('diagnostics')

    def failed():
        status = probe.diagnostics()
        return status is not None and values(status)['recording'].startswith('failed')
    probe.spin_until(failed, timeout=40.0, what='the recording failure in diagnostics')
    assert 'File too large' in values(probe.diagnostics())['recording']
    count = len(states)
    probe.spin_until(lambda: len(states) > count + 100, what='states after the failure')
    assert 'recording stopped, the simulation goes on' in node.log()
    assert node.stop() == 0


def test_stop_then_start_gives_a_new_file_and_never_overwrites(run, tmp_path):
    node, probe = run(RATE)
    states = probe.subscribe('gear_states')
    probe.spin_until(lambda: len(states) > 20, what='states')
    assert probe.call(SetBool, 'record', SetBool.Request(data=False)).success
    (first,) = _files(tmp_path)
    size = first.stat().st_size
    assert mcap_io.read_run(first).complete
    assert probe.call(SetBool, 'record', SetBool.Request(data=True)).success
    probe.spin_for(0.3)
    assert node.stop() == 0
    files = _files(tmp_path)
    assert len(files) == 2 and first.stat().st_size == size
    second = mcap_io.read_run(files[1])
    assert second.complete and second.run_metadata['start']['sim_time_s'] > 0.0


def test_writer_refuses_an_existing_name_and_writes_after_close(tmp_path):
    library = MessageLibrary()
    path = tmp_path / 'run.mcap'
    writer = RunWriter(path, {'k': 'v'}, library, exclusive_suffix=False)
    channel = writer.channel('/x', msgs.CLOCK, msgs.CLOCK_QOS)
    writer.write(channel, 1, library.codec(msgs.CLOCK).encode(msgs.clock(1)))
    writer.close()
    with pytest.raises(RecordingError, match='closed'):
        writer.write(channel, 2, b'')
    with pytest.raises(RecordingError, match='cannot create recording.*exists'):
        RunWriter(path, {}, library, exclusive_suffix=False)
    renamed = RunWriter(path, {}, library)          # the default: a fresh name beside it
    renamed.close()
    assert renamed.path != path and renamed.path.name == 'run_1.mcap'
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        assert mcap_io.read_run(path).complete


def test_republishing_delivers_the_recording_with_its_latched_profile(tmp_path):
    library = MessageLibrary()
    path = tmp_path / 'play.mcap'
    writer = RunWriter(path, {}, library, exclusive_suffix=False)
    ns = f'/play{tmp_path.name[-6:]}'
    profile_ch = writer.channel(f'{ns}/runway_profile', msgs.PATH, msgs.LATCHED)
    states_ch = writer.channel(f'{ns}/gear_states', msgs.JOINT_STATE, msgs.STREAM)
    bump = runway.cosine_bump(0.01, 1.0, 3.0)
    writer.write(profile_ch, 0, library.codec(msgs.PATH).encode(msgs.path_from_profile(0, bump)))
    import numpy as np
    codec = library.codec(msgs.JOINT_STATE)
    sent = []
    for k in range(1, 201):
        data = codec.encode(msgs.joint_state(k * 5_000_000, np.full(9, k * 1e-3), np.zeros(9),
                                             10.0, k * 0.05, 0.18, 0.15))
        writer.write(states_ch, k * 5_000_000, data)
        sent.append(data)
    writer.close()
    probe = Probe(ns)
    player = subprocess.Popen([sys.executable, '-m', 'shimmy_ros.ros.play', str(path),
                               '--rate', '2.0', '--wait-for-subscribers', '1', '--hold', '20'],
                              cwd=REPO, env=node_env(), stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT)
    try:
        got = probe.subscribe('gear_states', msgs.Qos('reliable', 'volatile', 1000))
        early = probe.subscribe('runway_profile')
        probe.spin_until(lambda: len(got) == 200, timeout=40.0, what='all 200 states')
        assert [probe_msg for _, probe_msg in got] == [codec.decode(d) for d in sent]
        assert len(early) == 1
        # a subscriber that comes late still gets the latched profile
        late = Probe(ns)
        try:
            profile = late.subscribe('runway_profile')
            late.spin_until(lambda: len(profile) == 1, timeout=20.0, what='latched profile')
            assert msgs.profile_from_path(profile[0][1]).elevation(3.5) == pytest.approx(0.01)
        finally:
            late.close()
    finally:
        probe.close()
        player.send_signal(signal.SIGINT)
        assert player.wait(30) == 0


def test_lockstep_recording_follows_the_clock_and_carries_rosbag2_metadata(run, tmp_path):
    """Log times follow /clock from the first message; /clock is recorded; rosbag2's record."""
    import time
    node, probe = run('use_sim_time:=true', RATE)
    states = probe.subscribe('gear_states', msgs.Qos('reliable', 'volatile', 1000))
    assert probe.call(Trigger, 'disturb', Trigger.Request()).success    # before any /clock
    probe.wait_matched('clock')
    t = 2000 * 10 ** 9
    sent = []
    end = time.monotonic() + 30.0
    while len(states) < 40 and time.monotonic() < end:
        t += 5_000_000
        probe.publish('clock', msgs.clock(t))
        sent.append(t)
        probe.spin_for(0.01)
    assert len(states) >= 40
    assert node.stop() == 0
    (path,) = _files(tmp_path)
    rec = mcap_io.read_run(path)
    first = min(m[0] for c in rec.channels.values() for m in c.messages)
    clocks = [m[0] for m in rec.channels['/clock'].messages]
    assert first == clocks[0] and set(clocks) <= set(sent) and len(clocks) >= 40
    assert first > 1000 * 10 ** 9                     # no record at 1970 before the clock
    stamps = [(log, msgs.stamp_to_ns(m['header']['stamp']))
              for log, m in rec.decoded(probe.topic('gear_states'))]
    assert stamps and all(log == stamp for log, stamp in stamps)
    events = list(rec.decoded(probe.topic('events')))
    assert json.loads(events[0][1]['data'])['event'] == 'disturb' and events[0][0] == first
    assert rec.run_metadata['epoch_ns'] == first

    assert len(check_rosbag2_record(path)) == 2     # at the start, and complete at the end


def test_a_csv_runway_travels_in_the_recording(run, tmp_path):
    profile = tmp_path / 'runway.csv'
    profile.write_text('distance_m,elevation_m\n0,0\n4,0\n4.5,0.02\n5,0\n400,0\n')
    node, probe = run(RATE, 'runway.kind:=csv', f'runway.csv_file:={profile}')
    states = probe.subscribe('gear_states')
    probe.spin_until(lambda: len(states) > 300, what='1.5 s of states')
    assert node.stop() == 0
    profile.unlink()                          # the replay needs the recording only
    (path,) = _files(tmp_path)
    recorded = mcap_io.read_run(path)
    assert recorded.run_metadata['runway_points']['points'] == 5
    out, _ = replay.resimulate(recorded, tmp_path / 'again.mcap', progress=False)
    topic = probe.topic('gear_states')
    assert mcap_io.read_run(out).channels[topic].messages == recorded.channels[topic].messages


def test_inputs_recorded_every_period_keep_the_period_batch_and_every_channel_order(
        tmp_path, monkeypatch):
    """A 1 kHz input leaves the output batch whole, and each channel keeps its order.

    (An actuator command recorded every period used to cut the batch into one-period
    writes.)
    """
    library = MessageLibrary()
    topics = {'/a': (msgs.CLOCK, msgs.STREAM), '/b': (msgs.CLOCK, msgs.STREAM),
              '/cmd': (msgs.STRING, msgs.STREAM)}
    recorder = mcap_io.Recorder(topics, library)
    path = recorder.start(tmp_path, {'kind': 'test'})
    groups = []
    real = recorder.writer.write_groups
    monkeypatch.setattr(recorder.writer, 'write_groups',
                        lambda *a, **k: groups.append(len(a[1])) or real(*a, **k))
    clock = library.codec(msgs.CLOCK)
    text = library.codec(msgs.STRING)
    n = 250
    for k in range(n):
        stamp = 1_000_000 * (k + 1)
        a = clock.encode({'clock': {'sec': 0, 'nanosec': stamp}})
        recorder.write_period(('/a', '/b'), stamp, a, a)
        recorder.write('/cmd', stamp - 500_000, text.encode({'data': f'command {k}'}))
    recorder.stop()
    per_batch = recorder.MAX_BATCH_NS // 1_000_000                  # periods of 1 ms
    assert sum(groups) == n and len(groups) <= -(-n // per_batch)     # batched, not 1 by 1
    with open(path, 'rb') as handle:                     # an independent reader
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        got = {}
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            got.setdefault(channel.topic, []).append((message.log_time, decoded))
    assert [d.data for _, d in got['/cmd']] == [f'command {k}' for k in range(n)]
    assert [t for t, _ in got['/cmd']] == [1_000_000 * (k + 1) - 500_000 for k in range(n)]
    for name in ('/a', '/b'):
        assert [d.clock.nanosec for _, d in got[name]] == [1_000_000 * (k + 1)
                                                           for k in range(n)]
