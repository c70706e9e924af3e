"""Run files open in Foxglove's TypeScript MCAP libraries (issue 19).

`test/ts_mcap/read_run.js` reads a run file with @mcap/core's indexed reader, parses every
channel's ros2msg schema with @foxglove/rosmsg and decodes every message from CDR with
@foxglove/rosmsg2-serialization (what Foxglove itself uses); what it reports is compared with
the Python `mcap` reader and the `mcap_ros2` decoder, two independent implementations.
The Node packages are pinned in `test/ts_mcap/package-lock.json` and installed by
`scripts/setup.sh` (`npm ci --prefix test/ts_mcap`); this test installs them itself when they
are missing.
"""

import json
import math
from pathlib import Path
import shutil
import subprocess

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest

from shimmy_ros.tools import repair_cli
from shimmy_ros.tools import simulate_cli

HERE = Path(__file__).resolve().parent
READER_DIR = HERE / 'ts_mcap'
REPO = HERE.parent
SAMPLES = 4
TOLERANCE = 1e-12
RIG_TOPICS = ('/actuator/command', '/actuator/applied', '/sensors/imu')

RUNS = {
    'open_loop': ('--speed', '18', '--duration', '0.5', '--rate', '200'),
    'closed_loop': ('--speed', '18', '--duration', '0.5', '--rate', '200', '--damper-gain', '3'),
    'sign_flip': ('--speed', '25', '--duration', '2.3', '--rate', '100', '--damper-gain', '10',
                  '--scenario', str(REPO / 'config' / 'scenario_sign_flip.yaml')),
}


@pytest.fixture(scope='module')
def node_reader():
    """The command that runs the Node reader; installs its pinned packages when missing."""
    node, npm = shutil.which('node'), shutil.which('npm')
    if node is None:
        pytest.fail('node is not installed: install Node.js (>= 18) and npm, then run '
                    'scripts/setup.sh (it runs npm ci --prefix test/ts_mcap)')
    if not (READER_DIR / 'node_modules' / '@mcap' / 'core').is_dir():
        if npm is None:
            pytest.fail('test/ts_mcap/node_modules is missing and npm is not installed: '
                        'install npm and run scripts/setup.sh')
        done = subprocess.run([npm, 'ci', '--prefix', str(READER_DIR), '--no-audit', '--no-fund'],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, ('npm ci --prefix test/ts_mcap failed (run scripts/setup.sh):'
                                      f'\n{done.stderr[-2000:]}')
    return [node, str(READER_DIR / 'read_run.js')]


def _read_ts(command, path):
    done = subprocess.run([*command, str(path), '--samples', str(SAMPLES)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def _read_python(path):
    """Per topic: schema, encodings, log times and decoded values, by mcap + mcap_ros2."""
    topics = {}
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            topics[channel.topic] = {'schema': schema.name, 'schema_encoding': schema.encoding,
                                     'message_encoding': channel.message_encoding,
                                     'log_times': [], 'values': []}
        for _, channel, message, value in reader.iter_decoded_messages(log_time_order=False):
            topics[channel.topic]['log_times'].append(message.log_time)
            topics[channel.topic]['values'].append(value)
    return summary, topics


def _transforms(value):
    return [{'stamp': str(t.header.stamp.sec * 10 ** 9 + t.header.stamp.nanosec),
             'frame_id': t.header.frame_id, 'child_frame_id': t.child_frame_id,
             'translation': [t.transform.translation.x, t.transform.translation.y,
                             t.transform.translation.z],
             'rotation': [t.transform.rotation.x, t.transform.rotation.y,
                          t.transform.rotation.z, t.transform.rotation.w]}
            for t in value.transforms]


def _assert_close(ts, py, what):
    assert len(ts) == len(py), what
    for a, b in zip(ts, py):
        assert math.isfinite(a) and abs(a - b) <= TOLERANCE, (what, a, b)


def _assert_transforms_equal(ts, py, what):
    assert [(t['stamp'], t['frame_id'], t['child_frame_id']) for t in ts] == \
        [(t['stamp'], t['frame_id'], t['child_frame_id']) for t in py], what
    for a, b in zip(ts, py):
        _assert_close(a['translation'], b['translation'], (what, a['child_frame_id']))
        _assert_close(a['rotation'], b['rotation'], (what, a['child_frame_id']))


def _assert_same_run(ts, path):
    """The Node reader's summary of ``path`` equals the Python readers' (1e-12 on floats)."""
    summary, py = _read_python(path)
    assert ts['profile'] == 'ros2'
    assert set(ts['topics']) == set(py)                          # every channel opened
    assert int(ts['statistics']['message_count']) == sum(len(p['log_times'])
                                                         for p in py.values())
    for topic, t in ts['topics'].items():
        p = py[topic]
        assert (t['schema'], t['schema_encoding'], t['message_encoding']) == \
            (p['schema'], p['schema_encoding'], p['message_encoding']) == \
            (p['schema'], 'ros2msg', 'cdr'), topic
        assert t['count'] == t['decoded'] == len(p['log_times']), topic   # every one decoded
        assert t['trailing_bytes'] == 0, topic
        assert t['log_times_ordered'], topic
        assert int(ts['statistics']['channel_message_counts'][topic]) == t['count'], topic
        if p['log_times']:
            assert (int(t['first_log_time']), int(t['last_log_time'])) == \
                (p['log_times'][0], p['log_times'][-1]), topic
    tf, tf_py = ts['topics']['/tf'], py['/tf']
    assert len(tf['samples']) == SAMPLES
    for k, sample in enumerate(tf['samples']):
        assert int(sample['log_time']) == tf_py['log_times'][k]
        _assert_transforms_equal(sample['transforms'], _transforms(tf_py['values'][k]), ('/tf', k))
    assert int(tf['last']['log_time']) == tf_py['log_times'][-1]
    _assert_transforms_equal(tf['last']['transforms'], _transforms(tf_py['values'][-1]),
                             '/tf last')
    (static,), (static_py,) = ts['topics']['/tf_static']['samples'], py['/tf_static']['values']
    _assert_transforms_equal(static['transforms'], _transforms(static_py), '/tf_static')
    assert len(static['transforms']) >= 2
    description = ts['topics']['/robot_description']
    assert description['count'] == 1
    assert description['data_length'] == len(py['/robot_description']['values'][0].data) > 1000
    assert description['robot_name']
    states, states_py = ts['topics']['/gear_states'], py['/gear_states']
    assert states['names'] == list(states_py['values'][0].name)
    assert [int(t) for t in states['log_times']] == states_py['log_times']
    assert len(states['positions']) == len(states_py['values']) > 0
    for k, (a, b) in enumerate(zip(states['positions'], states_py['values'])):
        _assert_close(a, list(b.position), ('/gear_states', k))
    return summary


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp('ts_mcap')
    paths = {}
    for name, options in RUNS.items():
        paths[name] = folder / f'{name}.mcap'
        assert simulate_cli.main([*options, '--quiet', '-o', str(paths[name])]) == 0
    return paths


@pytest.mark.parametrize('name', sorted(RUNS))
def test_run_file_reads_and_decodes_in_foxglove_typescript_libraries(node_reader, runs, name):
    ts = _read_ts(node_reader, runs[name])
    _assert_same_run(ts, runs[name])
    topics = ts['topics']
    assert topics['/tf']['count'] == topics['/gear_states']['count'] > 0
    if name == 'open_loop':
        assert not set(RIG_TOPICS) & set(topics)
    else:
        for topic in RIG_TOPICS:
            assert topics[topic]['count'] == topics['/gear_states']['count'], topic
    if name == 'sign_flip':
        assert topics['/gear_sim/events']['count'] >= 1           # the scenario's fault event


def test_truncated_file_is_refused_in_one_line_and_its_repair_reads(node_reader, runs, tmp_path):
    source = runs['sign_flip']
    with open(source, 'rb') as f:
        summary = make_reader(f).get_summary()
        chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) >= 2
    last = chunks[-1]
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(source.read_bytes()[:last.chunk_start_offset + last.chunk_length // 2])
    done = subprocess.run([*node_reader, str(cut)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stdout == ''
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'read_run: {cut}: '), done.stderr
    fixed = tmp_path / 'fixed.mcap'
    assert repair_cli.main([str(cut), '-o', str(fixed)]) == 0
    ts = _read_ts(node_reader, fixed)
    _assert_same_run(ts, fixed)
    kept = ts['topics']['/gear_states']['count']
    whole = sum(1 for _ in make_reader(open(source, 'rb')).iter_messages(topics=['/gear_states']))
    assert 0 < kept < whole
    _, original = _read_python(source)
    assert [int(t) for t in ts['topics']['/gear_states']['log_times']] == \
        original['/gear_states']['log_times'][:kept]
