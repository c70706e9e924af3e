"""gear_sim's tf over DDS: every frame resolves, stamps are the states', late joiners, files.

One node with tf, markers and the rig's outputs on; a probe subscribes to everything the
node publishes and walks the tree built from /tf_static and /tf (parent of each child frame)
from every frame_id it received up to ``runway``. A second probe, created later, must still
get /robot_description and /tf_static (transient local). The recording is read by rosbags
and re-simulated: /tf, /tf_static and /robot_description come back byte for byte.
"""

import io
import math

from rosbags.highlevel import AnyReader
import yourdfpy

from rosutil import Probe
from shimmy_ros.core.formats import mcap_io
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.run import replay

KEYS = ('gear_states', 'tire_wrench', 'tf', 'tf_static', 'robot_description', 'markers',
        'imu', 'yaw_encoder', 'actuator_applied', 'diagnostics')


def _frames(key, message):
    """Every frame_id a message names."""
    if key in ('tf', 'tf_static'):
        return [f for t in message['transforms']
                for f in (t['header']['frame_id'], t['child_frame_id'])]
    if key == 'markers':
        return [m['header']['frame_id'] for m in message['markers']]
    if key == 'robot_description':
        return []
    frame = message['header']['frame_id']
    return [frame] if frame or key != 'diagnostics' else []     # (diagnostics: none)


def _parents(messages):
    parents = {}
    for message in messages:
        for t in message['transforms']:
            parents[t['child_frame_id']] = t['header']['frame_id']
    return parents


def _resolves(frame, parents, root='runway'):
    seen = []
    while frame != root:
        assert frame in parents, f'{frame} does not resolve (chain {seen})'
        assert frame not in seen, f'a loop at {frame}'
        seen.append(frame)
        frame = parents[frame]
    return True


def test_every_frame_resolves_stamps_are_the_states_and_files_replay(run, tmp_path):
    node, probe = run('publish_rate_hz:=200.0', 'markers.enabled:=true',
                      'actuator.enabled:=true', 'sensors.imu.enabled:=true',
                      'sensors.encoder.enabled:=true')
    got = {key: probe.subscribe(key) for key in KEYS}
    probe.spin_until(lambda: all(got[k] for k in KEYS) and len(got['tf']) > 60,
                     timeout=60.0, what='a message on every topic')
    parents = _parents([m for _, m in got['tf_static'] + got['tf']])
    named = set()
    for key in KEYS:
        for _, message in got[key]:
            named.update(_frames(key, message))
    assert {msgs.GEAR_FRAME, msgs.CONTACT_FRAME, msgs.STRUT_FRAME, msgs.IMU_FRAME,
            msgs.RUNWAY_FRAME} <= named
    for frame in named:
        assert _resolves(frame, parents)

    tf_stamps = []
    for _, message in got['tf']:
        stamps = {msgs.stamp_to_ns(t['header']['stamp']) for t in message['transforms']}
        assert len(stamps) == 1                              # one stamp per message
        tf_stamps.append(stamps.pop())
    (_, description), = got['robot_description']
    robot = yourdfpy.URDF.load(io.StringIO(description['data']), load_meshes=False)
    assert set(robot.actuated_joint_names) == set(msgs.JOINT_NAMES)

    late = Probe(probe.ns)                                   # a late joiner
    try:
        latched = {key: late.subscribe(key) for key in ('robot_description', 'tf_static')}
        late.spin_until(lambda: all(latched.values()), timeout=20.0, what='latched messages')
        assert latched['robot_description'][0][1] == description
        assert latched['tf_static'][0][1] == got['tf_static'][0][1]
    finally:
        late.close()

    assert node.stop() == 0
    (path,) = sorted((tmp_path / 'runs').glob('*.mcap'))
    recorded = mcap_io.read_run(path)
    # /tf stamps are the states' (the file has them all): one /tf per state (tf.rate_hz 0)
    states = {msgs.stamp_to_ns(m['header']['stamp']): m
              for _, m in recorded.decoded(probe.topic('gear_states'))}
    assert set(tf_stamps) <= set(states)
    recorded_tf = list(recorded.decoded('/tf'))
    assert [msgs.stamp_to_ns(m['transforms'][0]['header']['stamp'])
            for _, m in recorded_tf] == list(states)
    # ... carrying the states' joints: psi turns the fork, z_s lifts the attachment
    for _, message in recorded_tf[::50]:
        t = {x['child_frame_id']: x['transform'] for x in message['transforms']}
        state = states[msgs.stamp_to_ns(message['transforms'][0]['header']['stamp'])]
        psi = state['position'][msgs.JOINT_NAMES.index('psi')]
        assert math.isclose(t['nose_gear_fork']['rotation']['z'], math.sin(psi / 2),
                            abs_tol=1e-15)
        z_s = state['position'][msgs.JOINT_NAMES.index('z_s')]
        assert t[msgs.GEAR_FRAME]['translation']['z'] == z_s
    # markers: the arrow is F_R (tire_wrench force.y) at 1e-4 m/N, from the contact patch
    wrench = {msgs.stamp_to_ns(m['header']['stamp']): m['wrench']['force']['y']
              for _, m in recorded.decoded(probe.topic('tire_wrench'))}
    checked = 0
    for _, message in got['markers']:
        arrow, trace, profile = message['markers']
        assert (arrow['ns'], trace['ns'], profile['ns']) == ('tire_force', 'contact_trace',
                                                             'runway_profile')
        stamp = msgs.stamp_to_ns(arrow['header']['stamp'])
        if stamp in wrench:
            assert arrow['points'][1]['y'] == wrench[stamp] * 1e-4
            checked += 1
        assert trace['points'] and all(p['z'] == 0.0 for p in profile['points'])   # flat
    assert checked > 0
    with AnyReader([path]) as reader:                        # an independent reader
        tf = [c for c in reader.connections if c.topic == '/tf']
        assert tf and tf[0].msgtype == 'tf2_msgs/msg/TFMessage'
        count = 0
        for connection, _, raw in reader.messages(connections=tf):
            message = reader.deserialize(raw, connection.msgtype)
            frames = [t.child_frame_id for t in message.transforms]
            assert frames[:2] == ['base_link', 'nose_gear_fork']
            count += 1
    assert count == len(recorded.channels['/tf'].messages) > 60
    out, _ = replay.resimulate(recorded, tmp_path / 'again.mcap', progress=False)
    again = mcap_io.read_run(out)
    for topic in ('/tf', '/tf_static', f'{probe.ns}/robot_description'):
        assert again.channels[topic].messages == recorded.channels[topic].messages, topic


def _file_stamps(tmp_path, ns):
    runs = [mcap_io.read_run(p) for p in sorted((tmp_path / 'runs').glob('*.mcap'))]
    (run,) = [r for r in runs if f'{ns}/gear_states' in r.channels]
    states = [msgs.stamp_to_ns(m['header']['stamp'])
              for _, m in run.decoded(f'{ns}/gear_states')]
    tf = [{msgs.stamp_to_ns(t['header']['stamp']) for t in m['transforms']}
          for _, m in run.decoded('/tf')]
    return states, tf


def test_tf_stamps_are_the_states_on_an_external_clock(run, tmp_path):
    node, probe = run('use_sim_time:=true', 'publish_rate_hz:=200.0')
    node_states = probe.subscribe('gear_states')
    probe.wait_matched('clock')

    def last():
        return msgs.stamp_to_ns(node_states[-1][1]['header']['stamp']) if node_states else None
    t = 1000 * 10 ** 9
    while not node_states:                      # until the node takes its first /clock
        t += 5_000_000
        probe.publish('clock', msgs.clock(t))
        probe.spin_for(0.02)
    t = last()
    for _ in range(30):                         # then one period (5 ms) of /clock at a time
        t += 5_000_000
        probe.publish('clock', msgs.clock(t))
        probe.spin_until(lambda: last() == t, 10.0, f'the state stamped {t}')
    end = t
    assert node.stop() == 0
    states, tf = _file_stamps(tmp_path, probe.ns)
    assert states and states[-1] == end and all(s > 1000 * 10 ** 9 for s in states)
    assert tf == [{s} for s in states]


def test_without_a_tf2_msgs_type_support_tf_is_recorded_not_published(tmp_path):
    """The pip fallback: tf2_msgs hidden, the node says so in one line and records /tf.

    As fast as possible, at tf.rate_hz 100 of 200 Hz: every other state's stamp.
    """
    import subprocess
    import sys
    from conftest import REPO
    from rosutil import node_env
    hidden = tmp_path / 'hide' / 'tf2_msgs'
    hidden.mkdir(parents=True)
    (hidden / '__init__.py').write_text("raise ImportError('no tf2_msgs here')\n")
    env = node_env()
    env['PYTHONPATH'] = f'{hidden.parent}:{env.get("PYTHONPATH", REPO)}'
    done = subprocess.run(
        [sys.executable, '-m', 'shimmy_ros.ros.gear_sim', '--ros-args', '-r',
         f'__ns:=/hide{id(tmp_path) % 10000}', '-p', 'as_fast_as_possible:=true',
         '-p', 'duration_s:=0.5', '-p', 'publish_rate_hz:=200.0', '-p', 'tf.rate_hz:=100.0',
         '-p', f'record_dir:={tmp_path / "runs"}'],
        env=env, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    lines = [line for line in (done.stdout + done.stderr).splitlines()
             if 'no type support' in line]
    assert len(lines) == 1 and '/tf and /tf_static are recorded but not published' in lines[0]
    (path,) = sorted((tmp_path / 'runs').glob('*.mcap'))
    run = mcap_io.read_run(path)
    states = [t for t, _ in run.channels[f'/hide{id(tmp_path) % 10000}/gear_states'].messages]
    tf = [{msgs.stamp_to_ns(t['header']['stamp']) for t in m['transforms']}
          for _, m in run.decoded('/tf')]
    assert len(states) == 100 and tf == [{s} for s in states[::2]]
    assert len(run.channels['/tf_static'].messages) == 1
