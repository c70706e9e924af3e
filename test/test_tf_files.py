"""Offline run files carry /robot_description, /tf_static and /tf; re-simulation repeats them.

Read back by the mcap library with the mcap_ros2 decoder (an independent CDR decoder that
parses the ros2msg schemas) and by rosbags.
"""

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rosbags.highlevel import AnyReader

from shimmy_ros.core.formats import mcap_io
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.run import replay
from shimmy_ros.tools import simulate_cli

TF_TOPICS = ('/robot_description', '/tf_static', '/tf')


def _simulate(path, *extra):
    assert simulate_cli.main(['--speed', '18', '--duration', '0.5', '--rate', '200',
                              '--quiet', '-o', str(path), *extra]) == 0
    return mcap_io.read_run(path)


@pytest.mark.parametrize('extra, every', [((), 1), (('--node-param', 'tf.rate_hz=50'), 4),
                                          (('--damper-gain', '3'), 1)])
def test_offline_tf_is_read_back_and_resimulated_byte_for_byte(tmp_path, extra, every):
    run = _simulate(tmp_path / 'run.mcap', *extra)
    states = [t for t, _ in run.channels['/gear_states'].messages]
    tf = run.channels['/tf'].messages
    assert [t for t, _ in tf] == states[::every]
    assert len(run.channels['/tf_static'].messages) == 1
    assert len(run.channels['/robot_description'].messages) == 1
    decoded = {}
    with open(run.path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, value in reader.iter_decoded_messages(
                topics=list(TF_TOPICS)):
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            decoded.setdefault(channel.topic, []).append((message.log_time, value))
    for log_time, value in decoded['/tf']:
        stamps = {t.header.stamp.sec * 10 ** 9 + t.header.stamp.nanosec
                  for t in value.transforms}
        assert stamps == {log_time}                          # stamped with the state's stamp
    (static_time, static), = decoded['/tf_static']
    assert static_time == states[0]
    assert {t.child_frame_id for t in static.transforms} >= {msgs.IMU_FRAME, msgs.STRUT_FRAME}
    assert '<robot name=' in decoded['/robot_description'][0][1].data
    with AnyReader([run.path]) as reader:
        connections = [c for c in reader.connections if c.topic in TF_TOPICS]
        assert len(connections) == 3
        n = sum(1 for c, _, raw in reader.messages(connections=connections)
                if reader.deserialize(raw, c.msgtype) is not None)
    assert n == len(tf) + 2
    if '--damper-gain' in extra:
        return                                     # (a closed loop re-simulates open loop)
    out, _ = replay.resimulate(run, tmp_path / 'again.mcap', progress=False)
    again = mcap_io.read_run(out)
    for topic in TF_TOPICS + ('/gear_states',):
        assert again.channels[topic].messages == run.channels[topic].messages, topic


def test_tf_off_writes_no_tf(tmp_path):
    run = _simulate(tmp_path / 'off.mcap', '--node-param', 'tf.enabled=false')
    assert not set(TF_TOPICS) & set(run.channels)


def test_periods_whose_topics_change_are_all_recorded(tmp_path):
    """A period with another set of topics (/tf at half the rate) starts a new batch.

    Before the fix its messages went to the flushed batch's list and were lost.
    """
    from shimmy_ros.core.formats.cdr import MessageLibrary
    from shimmy_ros.core.formats.mcap_io import Recorder
    library = MessageLibrary()
    clock = library.codec(msgs.CLOCK)
    recorder = Recorder({'/a': (msgs.CLOCK, msgs.STREAM), '/b': (msgs.CLOCK, msgs.STREAM)},
                        library)
    path = recorder.start(tmp_path, {'note': 'test'})
    for k in range(1, 41):
        data = clock.encode(msgs.clock(k))
        if k % 2:
            recorder.write_period(('/a', '/b'), k, data, data)
        else:
            recorder.write_period(('/a',), k, data)
    recorder.stop()
    run = mcap_io.read_run(path)
    assert [t for t, _ in run.channels['/a'].messages] == list(range(1, 41))
    assert [t for t, _ in run.channels['/b'].messages] == list(range(1, 41, 2))
