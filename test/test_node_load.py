"""gear_sim under load over DDS: input floods, a huge profile, a stalled node.

Wall-clock figures are not asserted where the machine's load could move them: the node
reports how much CPU time of its own thread a tick took (which other processes' load does
not change), whether periods were skipped (only after a backlog of max_catch_up_s = 1 s),
and its real-time factor over the run (a stall that is caught up leaves it at 1). The
stall test asserts lower bounds only (a stall can only look longer on a loaded machine).
"""

import signal
import subprocess
import sys
import time

import numpy as np

from conftest import REPO
from rosutil import LIBRARY, node_env, values
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.physics import runway

RATE = 'publish_rate_hz:=200.0'

FLOOD = """
import sys, time, rclpy
from rclpy.qos import qos_profile_sensor_data
from geometry_msgs.msg import TwistStamped
topic, rate, seconds, data = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
rclpy.init()
node = rclpy.create_node('flood')
pub = node.create_publisher(TwistStamped, topic, qos_profile_sensor_data)
payload = bytes.fromhex(data)
end = time.monotonic() + 30.0
while pub.get_subscription_count() == 0 and time.monotonic() < end:
    time.sleep(0.01)
sent, start = 0, time.monotonic()
while True:
    now = time.monotonic()
    if now - start >= seconds:
        break
    due = int((now - start) * rate)
    while sent < due:
        pub.publish(payload)
        sent += 1
print(sent / seconds, flush=True)
"""


def _flood(topic, rate_hz, seconds, message):
    data = LIBRARY.codec(msgs.TWIST_STAMPED).encode(message).hex()
    return subprocess.Popen([sys.executable, '-c', FLOOD, topic, str(rate_hz), str(seconds),
                             data], stdout=subprocess.PIPE, text=True, env=node_env(), cwd=REPO)


def _path_bytes(n: int, spacing_m: float = 0.5) -> bytes:
    """The CDR of a nav_msgs/Path of n poses, x = k spacing, built with numpy (fast)."""
    codec = LIBRARY.codec(msgs.PATH)

    def encoded(k):
        if k == 0:
            return codec.encode({'header': {'stamp': msgs.stamp(0),
                                            'frame_id': msgs.RUNWAY_FRAME}, 'poses': []})
        return codec.encode(msgs.path_from_profile(0, runway.RunwayProfile(
            np.arange(float(k)), np.zeros(k), {})))
    empty = encoded(0)
    two, three = encoded(2), encoded(3)
    stride = len(three) - len(two)             # the poses after the first are 8-aligned
    second = len(two) - stride                 # where the second pose starts
    pose = np.frombuffer(two[second:], dtype=np.uint8)
    out = np.empty(second + (n - 1) * stride, dtype=np.uint8)
    out[:second] = np.frombuffer(two[:second], dtype=np.uint8)
    out[second:] = np.tile(pose, n - 1)
    out[len(empty) - 4:len(empty)] = np.frombuffer(np.uint32(n).tobytes(), dtype=np.uint8)
    x = np.ndarray((n - 1,), dtype='<f8', buffer=out, offset=second + stride - 56,
                   strides=(stride,))
    x[:] = spacing_m * np.arange(1, n)
    return out.tobytes()


def test_path_bytes_helper_matches_the_codec():
    data = _path_bytes(5)
    decoded = LIBRARY.codec(msgs.PATH).decode(data)
    assert [p['pose']['position']['x'] for p in decoded['poses']] == [0.0, 0.5, 1.0, 1.5, 2.0]


def test_a_20_khz_flood_of_bad_velocities_does_not_starve_the_simulation(run):
    node, probe = run(RATE, 'record:=false')
    probe.subscribe('diagnostics')
    states = probe.subscribe('gear_states', msgs.Qos('reliable', 'volatile', 1000))
    probe.spin_until(lambda: len(states) > 20, what='first states')
    flood = _flood(probe.topic('velocity'), 20000.0, 3.0, msgs.twist(0, float('nan')))
    probe.spin_until(lambda: flood.poll() is not None, 60.0, 'the end of the flood')
    offered = float(flood.stdout.read())
    probe.spin_for(1.5)
    node.stop()
    statuses = [values(s) for s in probe.statuses()]
    flooded = [v for v in statuses if float(v['input.velocity.dropped']) > 0]
    assert offered > 10000.0                        # the flood really was a flood
    assert flooded, 'the diagnostics never reported the flood'
    status = probe.statuses()[-1]
    last = values(status)
    # every message taken was counted as a rejection; most were dropped by the transport
    taken = sum(float(v['input.velocity.taken_hz']) for v in statuses)
    assert int(last['rejected.velocity_non_finite']) >= 100
    assert float(max(flooded, key=lambda v: float(v['input.velocity.offered_hz']))[
        'input.velocity.offered_hz']) > 5 * taken / len(statuses)
    assert any('velocity flood' in s['message'] for s in probe.statuses())
    # the periods kept coming: nothing skipped, the run kept real time, bounded tick work
    assert int(last['skipped_periods']) == 0
    assert abs(float(last['real_time_factor_run']) - 1.0) < 0.01
    assert float(last['tick_work_max_run_ms']) < 50.0
    # and the received stream has every period of the grid (stamps 5 ms apart)
    stamps = sorted({msgs.stamp_to_ns(m['header']['stamp']) for _, m in states})
    assert set(np.diff(stamps)) == {5_000_000}
    log = node.log()
    assert log.count('rejected velocity message') == 1       # one line, then summaries
    assert 'more velocity messages (velocity_non_finite)' in log


def test_a_million_point_profile_is_refused_from_its_length_without_blocking(run):
    node, probe = run(RATE, 'record:=false')
    probe.subscribe('diagnostics')
    states = probe.subscribe('gear_states', msgs.Qos('reliable', 'volatile', 1000))
    probe.spin_until(lambda: len(states) > 20, what='first states')
    data = _path_bytes(1_000_000)
    assert len(data) > 70_000_000
    probe.wait_matched('runway_profile')
    probe.publish_raw('runway_profile', data)
    last = probe.wait_diagnostics(lambda v: v.get('rejected.profile_oversized') == '1',
                                  'the huge profile refused', timeout=60.0)
    count = len(states)
    probe.spin_until(lambda: len(states) > count + 50, what='states after the profile')
    peak_mb = _peak_rss_mb(node.proc.pid)
    node.stop()
    assert int(last['skipped_periods']) == 0
    assert float(last['tick_work_max_run_ms']) < 50.0
    assert 'larger than 200000 poses can be' in node.log()
    stamps = sorted({msgs.stamp_to_ns(m['header']['stamp']) for _, m in states})
    assert set(np.diff(stamps)) == {5_000_000}
    assert peak_mb < 1024.0, peak_mb


def _peak_rss_mb(pid):
    for line in open(f'/proc/{pid}/status'):
        if line.startswith('VmHWM:'):
            return int(line.split()[1]) / 1024.0
    return 0.0


def test_a_stalled_node_reports_the_lateness_and_the_gap_it_caused(run):
    """The node's thread is stopped for 60 ms (SIGSTOP): the honest figures show it."""
    node, probe = run('publish_rate_hz:=1000.0', 'record:=false')
    probe.subscribe('diagnostics')
    probe.wait_diagnostics(lambda v: int(v['published_periods']) > 0, 'diagnostics')
    node.proc.send_signal(signal.SIGSTOP)
    stopped = time.monotonic()
    while time.monotonic() - stopped < 0.06:
        pass
    node.proc.send_signal(signal.SIGCONT)
    stall_ms = 1e3 * (time.monotonic() - stopped)
    last = probe.wait_diagnostics(lambda v: float(v['tick_lateness_max_run_ms']) > 0.0 and
                                  float(v['publication_gap_max_run_ms']) >= 50.0,
                                  'the stall in the diagnostics')
    node.stop()
    assert stall_ms >= 60.0
    assert float(last['tick_lateness_max_run_ms']) >= 50.0
    assert float(last['publication_gap_max_run_ms']) >= 50.0
    assert int(last['skipped_periods']) == 0         # caught up: a 60 ms backlog < 1 s
