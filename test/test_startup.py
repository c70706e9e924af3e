"""Start-up: inputs taken from the start, a cold start that says what it does, a shipped cache.

The DDS test starts gear_sim with an empty compile cache and no shipped one (a truly cold
start: it compiles for seconds) and publishes velocity messages as soon as a topic of the
node is visible (its ``velocity`` subscription or its ``gear_states``); every one of them
must be recorded, in order, and the last must set the speed of the first state. The
others run offline.
"""

import os
from pathlib import Path
import shutil
import signal
import sys
import threading

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest

from rosutil import node_env, NodeProcess, Probe
import shimmy_ros.core as core
from shimmy_ros.core import precompile
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.physics.parameters import load_parameters
from shimmy_ros.ros.inputs import InputPort

#: Period of the velocity messages the test sends, s (``ros2 topic pub -r 10``). The
#: subscription keeps the newest 5 (its depth), so the node may be descheduled for 0.5 s
#: on a loaded machine without losing one.
SEND_PERIOD_S = 0.1
#: Most messages a best-effort subscription may miss at its very start: discovery is not
#: symmetric, the publisher matches a new subscription before that subscription accepts
#: the publisher's data (drive.MATCH_SETTLE_S allows 0.5 s for it).
DISCOVERY_SLACK = 25


def _recorded(path: Path):
    """(topic, decoded message) of a recording, in log-time order (independent decoder)."""
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(channel.topic, message) for _, channel, _, message
                in reader.iter_decoded_messages(log_time_order=True)]


def test_cold_start_loses_no_velocity_message_sent_when_the_topic_appears(tmp_path):
    ns = f'/cold{os.getpid()}'
    probe = Probe(ns)
    node = None
    sent = []
    try:
        velocity = probe.publisher('velocity')          # exists before the node does
        env = node_env()
        env['NUMBA_CACHE_DIR'] = str(tmp_path / 'empty_cache')
        env['SHIMMY_ROS_COMPILED_CACHE'] = ''            # no shipped cache to seed from
        node = NodeProcess([sys.executable, '-m', 'shimmy_ros.ros.gear_sim', '--ros-args',
                            '-r', f'__ns:={ns}', '-p', f'record_dir:={tmp_path / "runs"}',
                            '-p', 'record:=true'], tmp_path / 'node.log', env)
        # a user publishes once any topic of the node is there: its outputs, or its input
        outputs = probe.topic('gear_states')
        probe.spin_until(lambda: velocity.get_subscription_count() > 0
                         or probe.node.count_publishers(outputs) > 0, 120.0,
                         'a topic of the node')
        states = probe.subscribe('gear_states')

        def send():
            sent.append(1.0 + 0.001 * len(sent))        # each message its own speed
            probe.publish('velocity', msgs.twist(0, sent[-1]))
            probe.spin_for(SEND_PERIOD_S)
        while not states and node.proc.poll() is None and len(sent) < 20000:
            send()
        for _ in range(5):                               # and a few once running
            send()
        wheel_radius = load_parameters().to_dict()['wheel_radius_m']
        wheel = msgs.JOINT_NAMES.index('wheel')
        probe.spin_until(lambda: states[-1][1]['velocity'][wheel] * wheel_radius
                         == pytest.approx(sent[-1], rel=1e-12), 60.0, 'the last speed applied')
        assert node.stop(signal.SIGINT) == 0
    finally:
        if node is not None:
            node.stop(signal.SIGKILL)
        probe.close()
    files = sorted((tmp_path / 'runs').glob('*.mcap'))
    assert len(files) == 1, files
    records = _recorded(files[0])
    received = [m.twist.linear.x for topic, m in records if topic == f'{ns}/velocity']
    assert received, 'no velocity message recorded'
    first_lost = sent.index(received[0])
    assert first_lost <= DISCOVERY_SLACK, (first_lost, len(sent))
    assert received == sent[first_lost:]                 # none lost from the first on
    topics = [topic for topic, _ in records]
    first_state = topics.index(f'{ns}/gear_states')
    before = [m.twist.linear.x for topic, m in records[:first_state]
              if topic == f'{ns}/velocity']
    # taken while the node compiled: more than the subscription's depth keeps
    assert len(before) > 2 * msgs.TOPICS['velocity'].qos.depth, len(before)
    first = records[first_state][1]
    wheel_rate = first.velocity[list(first.name).index('wheel')]
    assert wheel_rate * wheel_radius == pytest.approx(before[-1], rel=1e-12)
    log = node.log()
    assert 'holds no compiled period step for this CPU: compiling it now, about' in log, log
    assert 'compiled in' in log, log
    assert 'is compiled in a background process, about' in log, log


class _FakeTaker:
    """A taker over a list the test fills (what rcl would have waiting)."""

    def __init__(self):
        self.waiting = []
        self.lock = threading.Lock()
        self._last = b''

    def take(self):
        with self.lock:
            if not self.waiting:
                return None
            self._last = self.waiting.pop(0)
        return len(self._last), None

    def publisher(self):
        return None                       # (rcl gives the publisher's GID; unknown here)

    def head(self, n):
        return self._last[:n]

    def data(self):
        return self._last


class _FakeSubscription:
    topic_name = '/t/velocity'

    def __init__(self):
        self.taker = _FakeTaker()

    def destroy(self):
        pass


class _Sink:
    def __init__(self):
        self.recorded = []

    def received(self, port, log_ns, data):
        self.recorded.append(data)

    def refused(self, port, log_ns, length, error):
        self.recorded.append(('refused', length))

    def rejected(self, port, error):
        pass


def test_held_messages_are_handled_in_order_by_the_first_poll():
    subscription = _FakeSubscription()
    sink = _Sink()
    applied = []
    port = InputPort(subscription, 'velocity message', 2,
                     lambda length, head: None, lambda data, wall: applied.append(data), sink)
    port.hold()
    held = [b'm%d' % i for i in range(7)]       # more than the budget, more than a depth
    with subscription.taker.lock:
        subscription.taker.waiting.extend(held)
    done = threading.Event()
    while subscription.taker.waiting:           # the hold thread takes them all
        done.wait(0.01)
    assert applied == []                        # nothing applied before the first poll
    with subscription.taker.lock:
        subscription.taker.waiting.extend([b'late1', b'late2', b'late3'])
    assert port.poll(0, 0) == 7 + 2             # every held one, then the budget
    assert applied == held + [b'late1', b'late2']
    assert sink.recorded == applied
    assert port.poll(0, 0) == 1
    assert applied[-1] == b'late3'
    port.close()


def _fake_shipped(root: Path, build: str) -> Path:
    shipped = root / core.CACHE_NAME
    (shipped / 'physics_abc').mkdir(parents=True)
    (shipped / 'physics_abc' / 'model.f-1.py311.nbi').write_bytes(b'index ' + build.encode())
    (shipped / 'physics_abc' / 'model.f-1.py311.1.nbc').write_bytes(b'code')
    (shipped / core.BUILD_ID).write_text(build)
    return shipped


def test_seed_copies_the_shipped_cache_once_per_build(tmp_path, monkeypatch):
    monkeypatch.setattr(core, 'SHIPPED_ROOT', tmp_path / 'shipped')
    _fake_shipped(tmp_path / 'shipped', 'build-1')
    user = tmp_path / 'user'
    assert core.seed_cache(str(user)) == 2
    assert (user / 'physics_abc' / 'model.f-1.py311.nbi').read_bytes() == b'index build-1'
    assert core.seed_cache(str(user)) == 0            # this build was copied already
    shutil.rmtree(tmp_path / 'shipped')
    _fake_shipped(tmp_path / 'shipped', 'build-2')    # a new install of the same sources
    assert core.seed_cache(str(user)) == 2
    assert (user / 'physics_abc' / 'model.f-1.py311.nbi').read_bytes() == b'index build-2'
    assert not list(user.rglob('.seed-*'))            # no temporary file left


def test_no_seed_from_a_shipped_cache_still_being_built(tmp_path, monkeypatch):
    monkeypatch.setattr(core, 'SHIPPED_ROOT', tmp_path / 'shipped')
    (_fake_shipped(tmp_path / 'shipped', 'b') / core.BUILD_ID).unlink()
    assert core.seed_cache(str(tmp_path / 'user')) == 0
    assert not (tmp_path / 'user').exists()
    monkeypatch.setattr(core, 'SHIPPED_ROOT', None)   # SHIMMY_ROS_COMPILED_CACHE=''
    assert core.seed_cache(str(tmp_path / 'user')) == 0


def test_a_cold_notice_says_how_long_and_shows_progress():
    lines = []
    progressed = threading.Event()

    def info(line):
        lines.append(line)
        if line.startswith('compiling:'):
            progressed.set()
    with precompile.CompileNotice(info, True, interval_s=0.01) as notice:
        assert progressed.wait(30.0)
    assert notice.estimate_s >= precompile.COMPILE_CPU_S['period step']
    assert f'about {notice.estimate_s:.0f} s' in lines[0]
    assert 'precompile --ship' in lines[0]
    assert lines[1].startswith('compiling: ') and 'elapsed' in lines[1]
    assert lines[-1].startswith('compiled in ')


def test_a_warm_notice_says_nothing():
    lines = []
    with precompile.CompileNotice(lines.append, False):
        pass
    assert lines == []


def test_estimate_scales_with_the_load(monkeypatch):
    monkeypatch.setattr(os, 'cpu_count', lambda: 2)
    monkeypatch.setattr(os, 'getloadavg', lambda: (0.0, 0.0, 0.0))
    idle = precompile.compile_estimate_s()
    assert idle == precompile.COMPILE_CPU_S['period step']
    monkeypatch.setattr(os, 'getloadavg', lambda: (5.0, 0.0, 0.0))
    assert precompile.compile_estimate_s() == pytest.approx(3.0 * idle)   # 2 of 6 runnable
