"""Run files as data: reproducible offline runs, exact replays, damage detected, repair."""

import json
import struct
import warnings

from mcap.reader import make_reader
import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from runfiles import EPOCH_NS, LIBRARY, make_run, record_offsets, rewrite
from shimmy_ros.core.analysis import run_report
from shimmy_ros.core.errors import RunFileError
from shimmy_ros.core.formats import mcap_io
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.mcap_io import read_run, TruncatedRunWarning
from shimmy_ros.core.formats.mcap_write import McapWriter
from shimmy_ros.core.physics import runway
from shimmy_ros.core.physics.parameters import load_parameters
from shimmy_ros.core.run import replay
from shimmy_ros.tools import repair_cli, resimulate_cli, simulate_cli

OUTPUTS = ('/gear_states', '/tire_wrench')


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """A node-like recording (inputs, a malformed velocity, events), made offline."""
    return make_run(tmp_path_factory.mktemp('rec') / 'recorded.mcap')


def _quiet_read(path, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', TruncatedRunWarning)
        return read_run(path, **kwargs)


# writing ------------------------------------------------------------------------------------


@pytest.mark.parametrize('span_ns', [None, 7_000_000])
def test_group_writes_give_the_bytes_of_single_writes(tmp_path, span_ns):
    rng = np.random.default_rng(4)
    sizes = (13, 208, 1)
    periods = 3000
    logs = np.cumsum(rng.integers(0, 3_000_000, periods)).astype(np.uint64)
    payloads = [rng.integers(0, 256, (periods, size), dtype=np.uint8) for size in sizes]
    files = []
    for mode in ('single', 'groups'):
        path = tmp_path / f'{mode}.mcap'
        with open(path, 'wb') as handle:
            writer = McapWriter(handle, chunk_size=20_000, chunk_span_ns=span_ns)
            writer.start('ros2', 'test')
            for cid in (1, 2, 3):
                writer.add_channel(cid, 0, f'/t{cid}', 'cdr', {})
            if mode == 'single':
                for p in range(periods):
                    for k, cid in enumerate((1, 2, 3)):
                        writer.add_message(cid, int(logs[p]), int(logs[p]),
                                           payloads[k][p].tobytes(), 3 * p + k)
            else:
                for lo, hi in ((0, 1), (1, 777), (777, 2000), (2000, periods)):
                    writer.add_message_groups((1, 2, 3), logs[lo:hi],
                                              [pl[lo:hi] for pl in payloads], 3 * lo)
            writer.finish()
        files.append(path.read_bytes())
    assert files[0] == files[1]
    with open(tmp_path / 'groups.mcap', 'rb') as handle:
        summary = make_reader(handle, validate_crcs=True).get_summary()
        assert summary.statistics.message_count == 3 * periods
        assert len(summary.chunk_indexes) > 10


def test_offline_runs_are_byte_reproducible(tmp_path):
    profile = tmp_path / 'runway.csv'
    profile.write_text('distance_m,elevation_m\n0,0\n30,0.01\n60,0\n')
    outputs = []
    for name in ('a', 'b'):        # one file name: the rosbag2 record names its file
        (tmp_path / name).mkdir()
        args = ['--ramp', '5:2:25', '--duration', '4', '--runway', f'csv:{profile}',
                '-o', str(tmp_path / name / 'run.mcap'), '--quiet']
        assert simulate_cli.main(args) == 0
        outputs.append((tmp_path / name / 'run.mcap').read_bytes())
    assert outputs[0] == outputs[1]
    run = read_run(tmp_path / 'a' / 'run.mcap')
    with open(tmp_path / 'a' / 'run.mcap', 'rb') as handle:
        chunks = make_reader(handle).get_summary().chunk_indexes
    # chunks close on simulated time: one a second of simulated time (4 s at 1 kHz)
    assert len(chunks) in (4, 5)
    assert all(c.message_end_time - c.message_start_time <= 1_000_000_000 for c in chunks)
    assert run.run_metadata['runway_points']['points'] == 3


def test_block_engine_equals_the_period_loop(tmp_path, recorded):
    # (the same file names: the rosbag2 record names its file)
    by_period = make_run(tmp_path / recorded.name, by_period=True)
    assert by_period.read_bytes() == recorded.read_bytes()
    for k in ('a', 'b'):
        (tmp_path / k).mkdir()
    fives = [make_run(tmp_path / k / 'five.mcap', seconds=0.8, rate_hz=100.0, by_period=k == 'a',
                      node_changes={'model_step_s': 0.002, 'velocity_source': 'ramp',
                                    'velocity.ramp_start_m_s': 10.0})
             for k in ('a', 'b')]
    assert fives[0].read_bytes() == fives[1].read_bytes()


# replay ---------------------------------------------------------------------------------------


def test_replay_repeats_the_recording_and_rejects_the_malformed_input(tmp_path, recorded):
    run = read_run(recorded)
    stats = {}
    out, published = replay.resimulate(run, tmp_path / 'again.mcap', progress=False,
                                       stats=stats)
    again = read_run(out)
    for topic in OUTPUTS:
        assert again.channels[topic].messages == run.channels[topic].messages
    assert published == len(run.channels['/gear_states'].messages) == 400
    assert stats['rejections'] == {'velocity_malformed': 1, 'velocity_non_finite': 1}
    assert again.channels['/velocity'].messages == run.channels['/velocity'].messages


def test_replay_follows_the_time_base_and_ends_at_a_divergence(tmp_path):
    ev, tw = LIBRARY.codec(msgs.STRING), LIBRARY.codec(msgs.TWIST_STAMPED)
    shift = 3_000_000_000                  # the node held for 3 s (a pause) after 0.5 s
    inputs = [replay.TimedInput(EPOCH_NS + 500_000_000, 1, 'events',
                                ev.encode(msgs.event('timebase', epoch_ns=EPOCH_NS + shift))),
              replay.TimedInput(EPOCH_NS + shift + 700_000_000, 2, 'velocity',
                                tw.encode(msgs.twist(0, 60.0)))]
    cubic = load_parameters().replace(tire_law='paper_cubic')       # runs away when unstable
    path = make_run(tmp_path / 'held.mcap', seconds=20.0, inputs=inputs, gear=cubic)
    run = read_run(path)
    stamps = [t for t, _ in run.channels['/gear_states'].messages]
    assert stamps[99] == EPOCH_NS + 500_000_000 and stamps[100] == EPOCH_NS + shift + 505_000_000
    out, published = replay.resimulate(run, tmp_path / 'again.mcap', progress=False)
    again = read_run(out)
    for topic in OUTPUTS:
        assert again.channels[topic].messages == run.channels[topic].messages
    # at 60 m/s the model diverged: the run ended there, well before 20 s
    assert 100 < published == len(stamps) < 20 * 200


def test_csv_runs_carry_their_points_and_replay_opens_no_recorded_path(tmp_path, capsys):
    profile = tmp_path / 'runway.csv'
    profile.write_text('distance_m,elevation_m\n0,0\n10,0.02\n20,0\n')
    original = tmp_path / 'csv.mcap'
    assert simulate_cli.main(['--speed', '14', '--duration', '2', '--runway', f'csv:{profile}',
                              '-o', str(original), '--quiet']) == 0
    profile.unlink()                                 # the replay must not need it
    again = tmp_path / 'again.mcap'
    assert resimulate_cli.main([str(original), '-o', str(again), '--quiet']) == 0
    for topic in OUTPUTS:
        assert read_run(again).channels[topic].messages == \
            read_run(original).channels[topic].messages

    def forged(name, values):
        if name == 'shimmy_ros':
            meta = json.loads(values['node_parameters'])
            meta['runway.csv_file'] = '/etc/passwd'
            values['node_parameters'] = json.dumps(meta)
            values.pop('runway_points')
            values.pop('metadata_crc32')
        return values
    pointless = rewrite(original, tmp_path / 'forged.mcap', metadata=forged)
    capsys.readouterr()
    assert resimulate_cli.main([str(pointless), '-o', str(tmp_path / 'x.mcap'), '--quiet']) == 2
    err = capsys.readouterr().err
    assert 'does not carry its runway profile points' in err and '--runway-csv' in err
    assert 'root:' not in err and err.count('\n') == 1
    given = tmp_path / 'given.csv'
    given.write_text('distance_m,elevation_m\n0,0\n10,0.02\n20,0\n')
    assert resimulate_cli.main([str(pointless), '-o', str(tmp_path / 'y.mcap'), '--quiet',
                                '--runway-csv', str(given)]) == 0
    assert read_run(tmp_path / 'y.mcap').channels['/gear_states'].messages == \
        read_run(original).channels['/gear_states'].messages


def _metadata_edit(key, value):
    def edit(name, values):
        if name == 'shimmy_ros':
            meta = mcap_io.decode_run_metadata({'shimmy_ros': values})
            if value is KeyError:
                meta.pop(key)
            else:
                meta[key] = value
            return mcap_io.encode_metadata(meta)
        return values
    return edit


@pytest.mark.parametrize('key,value,fragment', [
    ('period_s', 0, 'period_s 0 is not'),
    ('steps_per_period', 10 ** 9, 'steps_per_period must be an integer in [1, 10000]'),
    ('model_step_s', 'fast', 'model_step_s must be a number'),
    ('epoch_ns', -5, 'epoch_ns must be an integer'),
    ('gear_parameters', [1, 2], 'gear_parameters must be a mapping'),
    ('node_parameters', {'publish_rate_hz': 'x' * 10 ** 6}, 'publish_rate_hz must be a float'),
    ('start', KeyError, "no 'start' in its shimmy_ros metadata"),
    ('topics', {'gear_states': 7}, 'topics must map names to topics'),
    ('runway_points', {'encoding': 'float64le-base64', 'points': 10 ** 9},
     'runway_points.points = 1000000000 is outside'),
])
def test_crafted_metadata_gets_one_line_naming_the_key(tmp_path, recorded, capsys,
                                                       key, value, fragment):
    crafted = rewrite(recorded, tmp_path / 'crafted.mcap', metadata=_metadata_edit(key, value))
    assert resimulate_cli.main([str(crafted), '-o', str(tmp_path / 'out.mcap'), '--quiet']) == 2
    err = capsys.readouterr().err
    assert err.startswith('shimmy_resimulate: error: ') and err.count('\n') == 1
    assert fragment in err and len(err) < 400


def test_a_far_future_log_time_does_not_run_for_ever(tmp_path, recorded, capsys):
    def late(cid, seq, log, pub, data):
        return (cid, seq, 2 ** 62 if seq == 1000 else log, pub, data)
    crafted = rewrite(recorded, tmp_path / 'late.mcap', message=late)
    assert resimulate_cli.main([str(crafted), '-o', str(tmp_path / 'out.mcap'), '--quiet']) == 2
    assert 'log times are damaged' in capsys.readouterr().err


# damage ---------------------------------------------------------------------------------------


def test_a_cut_at_any_record_boundary_reads_a_prefix(tmp_path, recorded):
    full = read_run(recorded)
    data = recorded.read_bytes()
    for offset in record_offsets(recorded)[1:-1]:
        cut = tmp_path / f'cut{offset}.mcap'
        cut.write_bytes(data[:offset])
        with pytest.warns(TruncatedRunWarning, match='not finalised or is damaged'):
            part = read_run(cut)
        for topic, channel in part.channels.items():
            assert channel.messages == full.channels[topic].messages[:len(channel.messages)]
        cut.unlink()


def test_a_flipped_byte_in_a_chunk_stops_reading_there(tmp_path, recorded):
    data = bytearray(recorded.read_bytes())
    with open(recorded, 'rb') as handle:
        chunks = make_reader(handle).get_summary().chunk_indexes
    second = chunks[1]
    data[second.chunk_start_offset + second.chunk_length // 2] ^= 0x10
    flipped = tmp_path / 'flipped.mcap'
    flipped.write_bytes(bytes(data))
    with pytest.warns(TruncatedRunWarning, match='CRC|decompress|cannot be used'):
        part = read_run(flipped)
    full = read_run(recorded)
    kept = part.channels['/gear_states'].messages
    assert 0 < len(kept) < len(full.channels['/gear_states'].messages)
    assert kept == full.channels['/gear_states'].messages[:len(kept)]


def test_damaged_metadata_is_refused_and_damaged_indexes_only_warned(tmp_path, recorded):
    data = bytearray(recorded.read_bytes())
    at = data.index(b'gear_parameters') + 40
    data[at] ^= 0x01
    (tmp_path / 'meta.mcap').write_bytes(bytes(data))
    with pytest.raises(RunFileError, match='metadata record is damaged'):
        read_run(tmp_path / 'meta.mcap')
    data = bytearray(recorded.read_bytes())
    with open(recorded, 'rb') as handle:
        index = make_reader(handle).get_summary().chunk_indexes[0]
    data[index.chunk_start_offset + index.chunk_length + 20] ^= 0x01   # in a message index
    (tmp_path / 'index.mcap').write_bytes(bytes(data))
    with pytest.warns(TruncatedRunWarning, match='data-section CRC does not match'):
        run = read_run(tmp_path / 'index.mcap')
    assert run.channels['/gear_states'].messages == \
        read_run(recorded).channels['/gear_states'].messages


def test_declared_sizes_are_checked_before_allocating(tmp_path, recorded):
    data = bytearray(recorded.read_bytes())
    with open(recorded, 'rb') as handle:
        first = make_reader(handle).get_summary().chunk_indexes[0]
    body = first.chunk_start_offset + 9
    huge = bytearray(data)
    huge[body + 16:body + 24] = struct.pack('<Q', 3 * 2 ** 30)     # uncompressed size 3 GiB
    (tmp_path / 'bomb.mcap').write_bytes(bytes(huge))
    with pytest.warns(TruncatedRunWarning, match='more than the reader.s limit'):
        assert read_run(tmp_path / 'bomb.mcap').channels == {}
    length = bytearray(data)
    length[first.chunk_start_offset + 1:first.chunk_start_offset + 9] = struct.pack('<Q', 2 ** 60)
    (tmp_path / 'long.mcap').write_bytes(bytes(length))
    with pytest.warns(TruncatedRunWarning, match='declares 1152921504606846976 bytes'):
        read_run(tmp_path / 'long.mcap')


# repair ---------------------------------------------------------------------------------------


@pytest.mark.parametrize('where', ['chunk boundary', 'inside a chunk'])
def test_repair_makes_a_cut_file_readable_by_strict_readers(tmp_path, where):
    source = make_run(tmp_path / 'run.mcap', seconds=6.0,
                      inputs=[], flush_clock='log')
    offsets = record_offsets(source)
    data = source.read_bytes()
    cut_at = offsets[len(offsets) // 2] if where == 'chunk boundary' else len(data) * 3 // 5
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:cut_at])
    with pytest.raises(Exception):
        with AnyReader([cut]) as reader:
            list(reader.messages())
    fixed = tmp_path / 'fixed.mcap'
    assert repair_cli.main([str(cut), '-o', str(fixed)]) == 0
    expected = _quiet_read(cut)
    counts = {topic: len(c.messages) for topic, c in expected.channels.items()}
    assert counts['/gear_states'] > 0
    with AnyReader([fixed]) as reader:
        got = {}
        for connection, timestamp, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            got[connection.topic] = got.get(connection.topic, 0) + 1
    assert got == {t: n for t, n in counts.items() if n}
    with open(fixed, 'rb') as handle:
        reader = make_reader(handle, validate_crcs=True)
        assert reader.get_summary().statistics.message_count == sum(counts.values())
        states = [m.data for _, c, m in reader.iter_messages(log_time_order=True)
                  if c.topic == '/gear_states']
    assert states == [d for _, d in expected.channels['/gear_states'].messages]
    repaired = read_run(fixed)
    assert repaired.complete and repaired.run_metadata == expected.run_metadata
    assert repair_cli.main([str(fixed), '-o', str(tmp_path / 'again.mcap')]) == 0
    assert not (tmp_path / 'again.mcap').exists()          # intact: nothing to do


# the streamed report -------------------------------------------------------------------------


def _reference_series(path):
    """The report's series as the reader before streaming built them: the reference.

    Every message decoded with the scalar codec, in (log time, sequence) order.
    """
    run = _quiet_read(path)
    meta = run.run_metadata

    def topic(key):
        name = meta.get('topics', {}).get(key)
        if name in run.channels:
            return name
        return next((n for n, c in run.channels.items()
                     if c.type_name == msgs.TOPICS[key].type_name), None)
    radius = meta.get('gear_parameters', {}).get('wheel_radius_m')
    t, psi, delta, speed = [], [], [], []
    for _, m in run.decoded(topic('gear_states'), LIBRARY):
        names = m['name']
        t.append(msgs.stamp_to_ns(m['header']['stamp']) * 1e-9)
        psi.append(m['position'][names.index('psi')])
        delta.append(m['position'][names.index('delta')])
        speed.append(m['velocity'][names.index('wheel')] * (radius or 1.0))
    force = [m['wrench']['force']['y'] for _, m in run.decoded(topic('tire_wrench'), LIBRARY)]
    diverged = False
    clock = topic('clock')
    if clock is not None and t and run.channels[clock].messages:
        diverged = run.channels[clock].messages[-1][0] * 1e-9 > \
            t[-1] + 2.5 * meta.get('period_s', 0.0)
    events = topic('events')
    if events is not None:
        diverged = diverged or any(json.loads(m['data']).get('event') == 'diverged'
                                   for _, m in run.decoded(events, LIBRARY))
    t = np.array(t)
    n = min(len(force), len(t))
    return (t - t[0], np.array(psi), np.array(delta), np.array(speed), np.array(force[:n]),
            diverged)


def test_streamed_report_equals_the_reference_reader(tmp_path, recorded):
    files = [recorded]
    for args, name, status in (
            (['--speed', '22', '--duration', '5', '--disturbance', '1e-5'], 'u', 0),
            (['--ramp', '12:1:21', '--duration', '14'], 'roll', 0),
            (['--speed', '80', '--duration', '3', '--set', 'tire_law=paper_cubic'],
             'diverging', 1)):                  # a diverged run exits 1, its file finalised
        path = tmp_path / f'{name}.mcap'
        assert simulate_cli.main(args + ['-o', str(path), '--quiet']) == status
        files.append(path)
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(files[2].read_bytes()[:files[2].stat().st_size // 2])
    files.append(cut)
    verdicts = []
    for path in files:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', TruncatedRunWarning)
            series = run_report.load_series(path)
        t, psi, delta, speed, force, diverged = _reference_series(path)
        for got, want in ((series.time_s, t), (series.psi_rad, psi), (series.delta_rad, delta),
                          (series.speed_m_s, speed), (series.lateral_force_n, force)):
            assert np.array_equal(got, want)
        assert series.diverged == diverged
        verdicts.append(run_report.summarize(series)['verdict'])
    assert verdicts[1:4] == ['growing', 'growing', 'diverged']


def test_report_reads_a_foreign_layout_with_the_scalar_codec(tmp_path):
    path = tmp_path / 'foreign.mcap'
    writer = mcap_io.RunWriter(path, {}, LIBRARY, exclusive_suffix=False)
    channel = writer.channel('/joints', msgs.JOINT_STATE, msgs.STREAM)
    codec = LIBRARY.codec(msgs.JOINT_STATE)
    for k in range(50):
        message = {'header': {'stamp': msgs.stamp(k * 10_000_000), 'frame_id': 'elsewhere'},
                   'name': ['wheel', 'delta', 'psi'], 'position': [0.0, 0.1, np.sin(k / 3)],
                   'velocity': [k * 1.0, 0.0, 0.0], 'effort': []}
        writer.write(channel, k * 10_000_000, codec.encode(message))
    writer.close()
    series = run_report.load_series(path)
    assert np.allclose(series.psi_rad, np.sin(np.arange(50) / 3))
    assert np.array_equal(series.speed_m_s, np.arange(50.0))


def test_runway_points_round_trip_exactly():
    profile = runway.iso8608('D', 3, 100.0)
    points = replay.profile_points(profile)
    back = replay.profile_from_points(points, profile.source, 'test')
    assert np.array_equal(back.distance_m, profile.distance_m)
    assert np.array_equal(back.elevation_m, profile.elevation_m)


def test_diverged_offline_runs_exit_1_with_a_finalised_file(tmp_path, capsys):
    original, again = tmp_path / 'runaway.mcap', tmp_path / 'again.mcap'
    args = ['--speed', '80', '--duration', '3', '--set', 'tire_law=paper_cubic', '--quiet']
    assert simulate_cli.main(args + ['-o', str(original)]) == 1       # as a batch node
    assert 'diverged at t = ' in capsys.readouterr().out
    # the replay ends at the recording's last state, before the step that diverged: status 0
    assert resimulate_cli.main([str(original), '-o', str(again), '--quiet']) == 0
    assert capsys.readouterr().out.rstrip().endswith(', ok')
    for path in (original, again):
        with open(path, 'rb') as handle:                # finalised: the indexed reader opens it
            summary = make_reader(handle).get_summary()
        assert summary is not None and summary.statistics.message_count > 0
    assert read_run(again).channels['/gear_states'].messages == \
        read_run(original).channels['/gear_states'].messages
