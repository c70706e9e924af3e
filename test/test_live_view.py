"""The live view without ROS: shimmy_simulate / shimmy_play --foxglove (docs/live_view.md).

A Foxglove WebSocket client written here from the protocol (test/liveclient.py, with the
``websockets`` package) subscribes to every advertised channel; each payload is decoded by
the independent ``mcap_ros2`` decoder from the schema the server advertised, and compared
with the run file as the ``mcap`` library reads it.
"""

import os
import re
import signal
import socket
import sys
import time

from liveclient import collect, SUBPROTOCOLS, Tool
from mcap.reader import make_reader
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
import pytest

from conftest import REPO
from rosutil import start_gear_sim
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.formats.mcap_io import Recorder
from shimmy_ros.core.live.server import latched_of, LiveChannel, LiveServer
from shimmy_ros.core.live.stream import node_tap, Pacer, recorder_channels, TappedRecorder

SIMULATE = [sys.executable, '-m', 'shimmy_ros.tools.simulate_cli', '--quiet']
PLAY = [sys.executable, '-m', 'shimmy_ros.ros.play']
#: A short run: 1 s at 100 Hz through a bump (so psi moves), streamed 20 times real time.
RUN_ARGS = ['--speed', '20', '--duration', '1', '--rate', '100', '--runway', 'bump:0.03:1:2']


def _env():
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(REPO)] + [p for p in env.get(
        'PYTHONPATH', '').split(os.pathsep) if p])
    return env


def _file_messages(path):
    """{topic: [(log time, bytes)]} and {topic: (schema name, schema data)} read by mcap."""
    out, schemas = {}, {}
    with open(path, 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            schemas[channel.topic] = (schema.name, schema.data)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append((message.log_time, message.data))
    return out, schemas


def _check_session(session, path):
    """The client saw every channel of the file, with its schema, and the same messages."""
    expected, schemas = _file_messages(path)
    assert session.subprotocol in SUBPROTOCOLS
    assert session.closed_by_server                       # the run ended: the server closed
    assert set(session.channels) == set(schemas)
    factory = DecoderFactory()
    for topic, channel in session.channels.items():
        assert channel['encoding'] == 'cdr' and channel['schemaEncoding'] == 'ros2msg'
        assert channel['schemaName'] == schemas[topic][0]
        assert channel['schema'].encode() == schemas[topic][1]
        decode = factory.decoder_for('cdr', Schema(
            id=channel['id'], name=channel['schemaName'], encoding='ros2msg',
            data=channel['schema'].encode()))
        got = session.messages.get(topic, [])
        assert got == expected.get(topic, []), topic
        for _, data in got:
            decoded = decode(data)
            if topic.endswith('gear_states'):
                assert list(decoded.name) == list(msgs.JOINT_NAMES)
    assert sum(len(v) for v in session.messages.values()) > 250     # 100 periods x 3 topics
    assert len(session.messages['/gear_states']) == 100


@pytest.fixture(scope='module')
def plain_run(tmp_path_factory):
    """The run file written without a live view (the reference)."""
    path = tmp_path_factory.mktemp('plain') / 'run.mcap'
    tool = Tool(SIMULATE + RUN_ARGS + ['-o', str(path)], env=_env(), cwd=REPO)
    assert tool.finish() == 0, tool.log()
    return path


def test_simulate_streams_the_run_file_and_writes_the_same_file(plain_run, tmp_path):
    path = tmp_path / 'run.mcap'                          # (the name is in the file)
    tool = Tool(SIMULATE + RUN_ARGS + ['-o', str(path), '--foxglove', '0', '--foxglove-rate',
                                       '20'], env=_env(), cwd=REPO)
    port = tool.port()
    session = collect(f'ws://127.0.0.1:{port}')
    assert tool.finish() == 0, tool.log()
    assert path.read_bytes() == plain_run.read_bytes()    # the live view changes nothing
    _check_session(session, path)
    # the time capability: the clients' clock follows the run's time, never backwards
    assert 'time' in session.server_info['capabilities']
    assert session.times and session.times == sorted(session.times)
    assert session.times[-1] == session.messages['/gear_states'][-1][0]


def test_play_streams_every_message_of_the_file(plain_run):
    tool = Tool(PLAY + [str(plain_run), '--foxglove', '0', '--rate', '20'], env=_env(),
                cwd=REPO)
    session = collect(f'ws://127.0.0.1:{tool.port()}')
    assert tool.finish() == 0, tool.log()
    _check_session(session, plain_run)


def test_ctrl_c_ends_the_live_tools_with_status_0(plain_run, tmp_path):
    path = tmp_path / 'long.mcap'
    sim = Tool(SIMULATE + ['--speed', '20', '--duration', '600', '--rate', '100', '-o',
                           str(path), '--foxglove', '0'], env=_env(), cwd=REPO)
    play = Tool(PLAY + [str(plain_run), '--foxglove', '0', '--loop'], env=_env(), cwd=REPO)
    for tool in (sim, play):
        url = f'ws://127.0.0.1:{tool.port()}'
        session = collect(url, until=lambda s: len(s.messages.get('/gear_states', ())) >= 5)
        assert len(session.messages['/gear_states']) >= 5
        tool.proc.send_signal(signal.SIGINT)
        assert tool.finish() == 0, tool.log()
    assert 'ended by Ctrl-C' in sim.stdout, sim.stdout
    assert any('ended by Ctrl-C' in line for line in play.lines), play.log()
    expected, _ = _file_messages(path)                     # finalised: read via its summary
    assert 5 <= len(expected['/gear_states']) < 60000


def test_a_late_client_gets_the_latched_message_at_once():
    library = MessageLibrary()
    spec = LiveChannel('/runway_profile', msgs.TOPICS['runway_profile'].type_name,
                       library.schema(msgs.TOPICS['runway_profile'].type_name), latched=True)
    other = LiveChannel('/clock', msgs.CLOCK, library.schema(msgs.CLOCK))
    server = LiveServer([spec, other], port=0)
    try:
        server.publish('/runway_profile', 5, b'\x00\x01\x00\x00latched')
        server.publish('/clock', 6, b'\x00\x01\x00\x00volatile')
        session = collect(server.url, until=lambda s: '/runway_profile' in s.messages,
                          idle_s=10)
    finally:
        server.close()
    assert session.messages == {'/runway_profile': [(5, b'\x00\x01\x00\x00latched')]}


def test_latched_is_read_from_the_offered_qos():
    assert latched_of({'offered_qos_profiles': msgs.Qos('reliable', 'transient_local',
                                                        1).to_yaml()})
    assert not latched_of({'offered_qos_profiles': msgs.STREAM.to_yaml()})
    assert latched_of({'offered_qos_profiles': '- durability: 1\n'})
    for bad in ('', '[', '- 3', 'x' * 70000, '{a: 1}'):
        assert not latched_of({'offered_qos_profiles': bad})
    assert not latched_of({})


def test_the_pacer_releases_each_log_time_at_its_scaled_due_time():
    now = [100.0]
    slept = []

    def sleep(s):
        slept.append(s)
        now[0] += s
    pacer = Pacer(rate=4.0, clock=lambda: now[0], sleep=sleep, check=lambda: None)
    released = []
    for log_ns in (10**9, 2 * 10**9, 2 * 10**9, 6 * 10**9):
        pacer.wait(log_ns)
        released.append(now[0])
    # 1 s of log time is 0.25 s of wall time at x4; the first message goes at once
    assert released == pytest.approx([100.0, 100.25, 100.25, 101.25])
    assert max(slept) <= 0.1 + 1e-12                      # a Ctrl-C is seen this often
    with pytest.raises(ValueError):
        Pacer(rate=0.0)


def test_the_tapped_recorder_hands_each_message_once(tmp_path):
    topics = {'/a': (msgs.CLOCK, msgs.STREAM), '/b': (msgs.CLOCK, msgs.STREAM)}
    seen = []
    recorder = TappedRecorder(topics, MessageLibrary())
    assert isinstance(recorder, Recorder)
    recorder.tap = lambda topic, log, data: seen.append((topic, log, data))
    recorder.write('/a', 5, b'one')                        # not recording: still handed
    recorder.start(tmp_path, {'k': 'v'})
    recorder.write('/a', None, b'early')                   # unknown time base: kept
    recorder.write_period(('/a', '/b'), 10, b'x' * 8, b'y' * 8)
    recorder.set_time_origin(7)                            # written now, not handed again
    recorder.stop()
    assert seen == [('/a', 5, b'one'), ('/a', None, b'early'), ('/a', 10, b'x' * 8),
                    ('/b', 10, b'y' * 8)]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_the_node_serves_what_it_publishes_and_records(tmp_path):
    node, ns = start_gear_sim(tmp_path, ['publish_rate_hz:=100.0',
                                         f'foxglove_port:={_free_port()}'])
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and node.proc.poll() is None:
            match = re.search(r'serving Foxglove WebSocket on (ws://\S+)', node.log())
            if match:
                break
            time.sleep(0.1)
        assert match, node.log()
        topic = f'{ns}/gear_states'
        session = collect(match.group(1), until=lambda s: len(s.messages.get(topic, ())) >= 30)
    finally:
        assert node.stop() == 0, node.log()
    (path,) = sorted((tmp_path / 'runs').glob('*.mcap'))
    recorded, schemas = _file_messages(path)
    assert set(session.channels) == set(schemas)          # every recorded topic, no other
    for name, channel in session.channels.items():
        assert channel['schema'].encode() == schemas[name][1]
    got = session.messages[topic]
    assert len(got) >= 30
    assert set(got) <= set(recorded[topic])               # the very bytes, at their stamps
    assert got == sorted(got)


def test_a_topic_registered_later_is_advertised_at_its_first_message():
    library = MessageLibrary()
    recorder = TappedRecorder({'/clock': (msgs.CLOCK, msgs.STREAM)}, library)
    server = LiveServer(recorder_channels(recorder.topics, library), port=0)
    try:
        recorder.tap = node_tap(server, recorder, library)
        recorder.topics['/late'] = (msgs.STRING, msgs.Qos('reliable', 'transient_local', 1))
        recorder.write('/late', 3, b'\x00\x01\x00\x00late')
        recorder.write('/unknown', 4, b'\x00\x01\x00\x00nobody')   # not registered: dropped
        session = collect(server.url, until=lambda s: '/late' in s.messages, idle_s=10)
    finally:
        server.close()
    assert set(session.channels) == {'/clock', '/late'}
    assert session.channels['/late']['schemaName'] == msgs.STRING
    assert session.messages == {'/late': [(3, b'\x00\x01\x00\x00late')]}   # latched
