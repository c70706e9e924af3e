#!/usr/bin/env python3
"""Benchmark of gear_sim: the node at 1 kHz, and its start-up, beside targets and a peer.

Node at 1 kHz (recording off/on, 0/1/5 reliable subscribers to gear_states and tire_wrench
in other processes; the first of them is this process, which measures): CPU share of one
core, real-time factor over the run and its lowest over 0.1 s windows, tick lateness from
the oldest missed deadline (p50/p99/max), the largest gap between publications, skipped
periods (all from the node's diagnostics), and from the subscriber's side the rate, the
largest gap between receptions, the lateness of each message (arrival minus stamp) and the
input-to-output latency (a velocity change seen in the next gear_states, measured on a
subscription of its own with depth 1, so that a backlog in the depth-100 subscription that
counts messages is not counted as latency), memory growth, recording size. Start-up: time
from exec to the first published state, warm (compiled code in the cache) and cold (an
empty cache), by the process's own account (gear_sim's diagnostics, the peer's first
publication); the time until a subscriber sees it is shown beside it: it adds DDS
discovery, the same for both.

The peer is a bare rclpy node on the same executor that publishes the same two messages
every millisecond (pre-encoded, no model) and echoes the latest velocity: what the platform
costs without the simulation. Each cell is min / median of ``--runs`` runs.

Targets, as ratios to the peer measured beside it or to the 1 ms period (medians; the old
absolute targets kept their margin over the README's figures): with recording and one
subscriber a CPU share <= 1.6x the peer's; for 0 and 1 subscribers a real-time factor
within 1 +/- 0.001, tick lateness p99 <= 1 period, no skipped period; for 1 subscriber a
received rate >= 0.999x the peer's and an input-to-output latency p99 <= 1.5x the peer's;
memory growth <= 5 % of the node's resident size; exit status 0. Start-up: warm <= 3x the
peer, cold <= 2x warm. With 5 subscriber processes on 2 cores the figures are shown only.
Exits 1 when a target is missed (printed).

Run: python bench/bench_node.py [--duration 20] [--runs 3] [--only node|startup]
"""

import argparse
import os
from pathlib import Path
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(Path(__file__).resolve().parent))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 50))
os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join(
    p for p in (os.environ.get('AMENT_PREFIX_PATH', ''), sys.prefix) if p)

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import TwistStamped, WrenchStamped  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from shimmy_ros.core.formats import fixed_layout  # noqa: E402
from shimmy_ros.core.formats import messages as msgs  # noqa: E402
from shimmy_ros.core.formats.cdr import MessageLibrary  # noqa: E402
from shimmy_ros.core.physics.parameters import load_parameters  # noqa: E402
from shimmy_ros.ros.interfaces import to_qos  # noqa: E402
from targets import Targets  # noqa: E402, I100, I201

CLK_TCK = os.sysconf('SC_CLK_TCK')
RELIABLE = msgs.Qos('reliable', 'volatile', 100)
#: the latency probe's subscription: only the newest state waits (no backlog to measure)
NEWEST = msgs.Qos('reliable', 'volatile', 1)
STAMP = struct.Struct('<iI')
F64 = struct.Struct('<d')
WHEEL_RATE_AT = fixed_layout.joint_state_layout().fields['velocity'][0] + 5 * 8

SUBSCRIBER = """
import sys, time, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from geometry_msgs.msg import WrenchStamped
ns = sys.argv[1]
rclpy.init()
node = rclpy.create_node('bench_subscriber')
qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
count = [0]
node.create_subscription(JointState, ns + '/gear_states', lambda m: None, qos, raw=True)
node.create_subscription(WrenchStamped, ns + '/tire_wrench', lambda m: None, qos, raw=True)
ex = SingleThreadedExecutor()
ex.add_node(node)
try:
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
except BaseException:
    pass
"""

PEER = """
import os, sys, time, struct, signal, rclpy
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.clock import Clock, ClockType
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from sensor_msgs.msg import JointState
from geometry_msgs.msg import WrenchStamped, TwistStamped
from shimmy_ros.core.formats import fixed_layout
ns, radius = sys.argv[1], float(sys.argv[2])
rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
stop = Future()
signal.signal(signal.SIGINT, lambda *a: stop.done() or stop.set_result(1))
node = rclpy.create_node('bare_peer', namespace=ns)
qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
states = node.create_publisher(JointState, 'gear_states', qos)
wrench = node.create_publisher(WrenchStamped, 'tire_wrench', qos)
js, ws = fixed_layout.JointStateEncoder(), fixed_layout.WrenchEncoder()
speed = [10.0]
first = []
def process_age_s():
    with open('/proc/self/stat') as stat, open('/proc/uptime') as uptime:
        start_ticks = int(stat.read().rsplit(')', 1)[1].split()[19])
        return float(uptime.read().split()[0]) - start_ticks / os.sysconf('SC_CLK_TCK')
def on_velocity(data):
    speed[0] = struct.unpack_from('<d', data, len(data) - 48)[0]
node.create_subscription(TwistStamped, 'velocity', on_velocity, qos_profile_sensor_data,
                         raw=True)
def tick():
    now = time.time_ns()
    states.publish(js.encode(now, [0.0] * 5 + [1.0], [0.0] * 5 + [speed[0] / radius]))
    wrench.publish(ws.encode(now, [0.0] * 3, [0.0] * 3))
    if not first:
        first.append(process_age_s())
        print(f'FIRST_PUBLISH_S {first[0]:.3f}', flush=True)
node.create_timer(0.001, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
ex = EventsExecutor()
ex.add_node(node)
while not stop.done():
    ex.spin_until_future_complete(stop, timeout_sec=0.5)
"""


def cpu_seconds(pid):
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def rss_mb(pid):
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    return float('nan')


class Measurer:
    """This process: a reliable subscriber to both outputs (when asked), diagnostics."""

    def __init__(self, ns, subscribe, library):
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node(f'bench_probe_{os.getpid()}', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.radius = load_parameters().wheel_radius_m
        self.arrivals, self.lateness, self.latencies, self.diags = [], [], [], []
        self.pending = {}
        diag_codec = library.codec(msgs.DIAGNOSTIC_ARRAY)
        if subscribe:
            self.node.create_subscription(JointState, f'{ns}/gear_states', self._on_state,
                                          to_qos(RELIABLE), raw=True)
            self.node.create_subscription(WrenchStamped, f'{ns}/tire_wrench', lambda d: None,
                                          to_qos(RELIABLE), raw=True)
            self.node.create_subscription(JointState, f'{ns}/gear_states', self._on_newest,
                                          to_qos(NEWEST), raw=True)
        self.node.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda d: self.diags.append((time.monotonic(), diag_codec.decode(d))), 10, raw=True)
        self.velocity = self.node.create_publisher(TwistStamped, f'{ns}/velocity',
                                                   to_qos(msgs.SENSOR_DATA))
        self.vel_codec = library.codec(msgs.TWIST_STAMPED)
        self.ns = ns

    def _on_state(self, data):
        now = time.perf_counter()
        sec, nanosec = STAMP.unpack_from(data, 4)
        self.arrivals.append(now)
        self.lateness.append(time.time_ns() - (sec * 1_000_000_000 + nanosec))

    def _on_newest(self, data):
        now = time.perf_counter()
        if self.pending:
            rate = F64.unpack_from(data, WHEEL_RATE_AT)[0]
            for speed, sent in list(self.pending.items()):
                if rate == speed / self.radius:
                    self.latencies.append(now - sent)
                    del self.pending[speed]

    def spin_for(self, seconds):
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            self.ex.spin_once(timeout_sec=0.001)

    def send_speed(self, speed):
        self.pending[speed] = time.perf_counter()
        self.velocity.publish(self.vel_codec.encode(msgs.twist(0, speed)))

    def reports(self, since, until):
        out = []
        for t, message in self.diags:
            if since <= t <= until and message['status'] and \
                    message['status'][0]['name'].startswith(self.ns):
                out.append(msgs.diagnostic_values(message))
        return out

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def _pct(values, q, scale=1.0):
    return scale * float(np.percentile(values, q)) if len(values) else float('nan')


def run_node(duration, record, subscribers, workdir, library, peer=False):
    """One run; returns a dict of figures."""
    tag = f'{"p" if peer else "n"}{int(record)}{subscribers}_{time.monotonic_ns() % 100000}'
    ns = f'/bench{os.getpid()}{tag}'
    env = dict(os.environ, PYTHONPATH=str(REPO))
    log = open(workdir / f'node_{tag}.log', 'wb')
    if peer:
        args = [sys.executable, '-c', PEER, ns, str(load_parameters().wheel_radius_m)]
    else:
        args = [sys.executable, '-m', 'shimmy_ros.ros.gear_sim', '--ros-args', '-r',
                f'__ns:={ns}', '-p', 'publish_rate_hz:=1000.0', '-p',
                f'record:={str(record).lower()}', '-p', f'record_dir:={workdir / tag}', '-p',
                'velocity.constant_m_s:=10.0']
    proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=env)
    extra = [subprocess.Popen([sys.executable, '-c', SUBSCRIBER, ns], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
             for _ in range(max(0, subscribers - 1))]
    m = Measurer(ns, subscribers > 0, library)
    try:
        start = time.perf_counter()
        while time.perf_counter() - start < 60.0 and (
                (subscribers and len(m.arrivals) < 2000) or
                (not subscribers and not peer and len(m.diags) < 3)):
            m.spin_for(0.05)
        m.spin_for(2.0)                                  # warm-up
        m.arrivals.clear(), m.lateness.clear(), m.latencies.clear()
        cpu0, wall0, rss0 = cpu_seconds(proc.pid), time.perf_counter(), rss_mb(proc.pid)
        t0 = time.monotonic()
        k, next_change = 0, wall0 + 0.25
        while time.perf_counter() < wall0 + duration:
            m.spin_for(0.01)
            if subscribers and time.perf_counter() >= next_change and not m.pending:
                k += 1
                m.send_speed(10.0 + 0.01 * (k % 50 + 1))
                next_change += 0.25
        cpu1, wall1, rss1 = cpu_seconds(proc.pid), time.perf_counter(), rss_mb(proc.pid)
        t1 = time.monotonic()
        arrivals, lateness, latencies = list(m.arrivals), list(m.lateness), list(m.latencies)
        m.spin_for(1.2)
        reports = m.reports(t0 + 1.0, time.monotonic())
    finally:
        for p in extra:
            p.send_signal(signal.SIGINT)
        proc.send_signal(signal.SIGINT)
        code = proc.wait(30)
        for p in extra:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        m.close()
        log.close()
    files = sorted((workdir / tag).glob('*.mcap')) if record else []
    span = wall1 - wall0
    gaps = np.diff(arrivals) if len(arrivals) > 1 else []
    out = {
        'exit': code, 'cpu_share': (cpu1 - cpu0) / span, 'rss_growth_mb': rss1 - rss0,
        'rss_growth_rel': (rss1 - rss0) / rss0,
        'sub_rate_hz': len(arrivals) / span if subscribers else float('nan'),
        'sub_gap_max_ms': 1e3 * float(max(gaps)) if len(gaps) else float('nan'),
        'sub_late_p50_ms': _pct(lateness, 50, 1e-6), 'sub_late_p99_ms': _pct(lateness, 99, 1e-6),
        'sub_late_max_ms': 1e-6 * max(lateness) if lateness else float('nan'),
        'latency_p50_ms': _pct(latencies, 50, 1e3), 'latency_p99_ms': _pct(latencies, 99, 1e3),
        'file_mb_per_min': (files[-1].stat().st_size / 1e6 / ((t1 - t0 + 3.0) / 60.0)
                            if files else float('nan')),
    }
    if reports:
        last = reports[-1]

        def worst(key):
            return max(float(r[key]) for r in reports)
        out.update({
            'rtf_run': float(last['real_time_factor_run']),
            'rtf_short_min': min(float(r['real_time_factor_short_min']) for r in reports),
            'late_p50_ms': statistics.median(float(r['tick_lateness_p50_ms']) for r in reports),
            'late_p99_ms': worst('tick_lateness_p99_ms'),
            'late_max_ms': worst('tick_lateness_max_ms'),
            'gap_max_ms': worst('publication_gap_max_ms'),
            'work_max_ms': worst('tick_work_max_ms'),
            'skipped': int(last['skipped_periods']) - int(reports[0]['skipped_periods']),
        })
    return out


def run_startup(cold, workdir, peer=False):
    """Seconds from exec to the first state published, and to its reception here.

    The first is the process's own figure; the second adds DDS discovery.
    """
    ns = f'/bstart{os.getpid()}_{time.monotonic_ns() % 100000}'
    env = dict(os.environ, PYTHONPATH=str(REPO))
    cache = None
    if cold:
        cache = tempfile.mkdtemp(prefix='numba_cold_', dir=workdir)
        env['NUMBA_CACHE_DIR'] = cache
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(f'bench_start_{os.getpid()}', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    got, diags = [], []
    node.create_subscription(JointState, f'{ns}/gear_states',
                             lambda d: got.append(time.monotonic()), to_qos(RELIABLE), raw=True)
    library = MessageLibrary()
    codec = library.codec(msgs.DIAGNOSTIC_ARRAY)
    node.create_subscription(DiagnosticArray, '/diagnostics',
                             lambda d: diags.append(codec.decode(d)), 10, raw=True)
    if peer:
        args = [sys.executable, '-c', PEER, ns, '0.18']
    else:
        args = [sys.executable, '-m', 'shimmy_ros.ros.gear_sim', '--ros-args', '-r',
                f'__ns:={ns}', '-p', 'record:=false']
    t0 = time.monotonic()
    proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE if peer else subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    first_node = float('nan')
    while time.monotonic() - t0 < 120.0:
        ex.spin_once(timeout_sec=0.01)
        mine = [d for d in diags if d['status'] and d['status'][0]['name'].startswith(ns)]
        if got and (peer or mine):
            if mine:
                value = msgs.diagnostic_values(mine[0])['first_state_after_start_s']
                first_node = float(value) if value != 'not yet' else float('nan')
            break
    first_sub = got[0] - t0 if got else float('nan')
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    if peer:
        lines = [ln for ln in (out or b'').decode().splitlines()
                 if ln.startswith('FIRST_PUBLISH_S ')]
        first_node = float(lines[0].split()[1]) if lines else float('nan')
    ex.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    return {'first_state_sub_s': first_sub, 'first_state_node_s': first_node}


def cell(values, fmt):
    good = [v for v in values if v == v]
    if not good:
        return '-'
    return f'{fmt.format(min(good))}/{fmt.format(statistics.median(good))}'


NODE_ROWS = [
    ('CPU share of one core', 'cpu_share', '{:.3f}', '<= 1.6x peer (rec, 1)'),
    ('real-time factor, run', 'rtf_run', '{:.4f}', '1 +/- 0.001 (0-1 sub)'),
    ('real-time factor, lowest 0.1 s', 'rtf_short_min', '{:.3f}', ''),
    ('tick lateness p50 (node), ms', 'late_p50_ms', '{:.3f}', ''),
    ('tick lateness p99 (node), ms', 'late_p99_ms', '{:.3f}', '<= 1 period (0-1)'),
    ('tick lateness max (node), ms', 'late_max_ms', '{:.2f}', ''),
    ('largest publication gap (node), ms', 'gap_max_ms', '{:.2f}', ''),
    ('most CPU in one tick (node), ms', 'work_max_ms', '{:.3f}', ''),
    ('skipped periods', 'skipped', '{}', '0 (0-1 sub)'),
    ('rate received, Hz', 'sub_rate_hz', '{:.1f}', '>= 0.999x peer'),
    ('largest gap received, ms', 'sub_gap_max_ms', '{:.2f}', ''),
    ('message lateness p50 (sub), ms', 'sub_late_p50_ms', '{:.3f}', ''),
    ('message lateness p99 (sub), ms', 'sub_late_p99_ms', '{:.3f}', ''),
    ('message lateness max (sub), ms', 'sub_late_max_ms', '{:.2f}', ''),
    ('input-to-output latency p50, ms', 'latency_p50_ms', '{:.3f}', ''),
    ('input-to-output latency p99, ms', 'latency_p99_ms', '{:.3f}', '<= 1.5x peer (1 sub)'),
    ('memory growth, MB', 'rss_growth_mb', '{:.2f}', '<= 5 % of RSS'),
    ('recording, MB per minute', 'file_mb_per_min', '{:.2f}', ''),
    ('exit status (SIGINT)', 'exit', '{}', '0'),
]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=20.0, help='measured s per run')
    parser.add_argument('--runs', type=int, default=3, help='runs per configuration (>= 3 '
                        'for the published min/median)')
    parser.add_argument('--only', choices=('node', 'startup'), help='one part only')
    parser.add_argument('--subscribers', type=int, nargs='+', default=[0, 1, 5])
    args = parser.parse_args()
    targets = Targets('bench_node')
    library = MessageLibrary()
    print(f'gear_sim benchmark: {args.runs} runs per configuration (min/median), '
          f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, load average '
          f'{os.getloadavg()[0]:.2f} at the start', flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        if args.only in (None, 'node'):
            configs = [(rec, n) for rec in (False, True) for n in args.subscribers]
            results = {c: [] for c in configs}
            peer = []
            for _ in range(args.runs):
                for c in configs:
                    results[c].append(run_node(args.duration, c[0], c[1], work, library))
                peer.append(run_node(args.duration, False, 1, work, library, peer=True))
            heads = [f'rec {"on" if r else "off"}, {n} sub' for r, n in configs]
            print(f'\nnode at 1 kHz, {args.duration:g} s measured per run')
            print(f'{"figure":36s} {"target":>24s} {"peer (bare, 1 sub)":>19s} ' +
                  ' '.join(f'{h:>17s}' for h in heads))
            for label, key, fmt, target in NODE_ROWS:
                row = [cell([r.get(key, float('nan')) for r in results[c]], fmt)
                       for c in configs]
                print(f'{label:36s} {target:>24s} '
                      f'{cell([r.get(key, float("nan")) for r in peer], fmt):>19s} ' +
                      ' '.join(f'{x:>17s}' for x in row))
            node_targets(targets, results, peer)
        if args.only in (None, 'startup'):
            print('\nstart-up to the first published state, s')
            rows = {'warm': [run_startup(False, work) for _ in range(args.runs)],
                    'cold (empty compile cache)': [run_startup(True, work)
                                                   for _ in range(args.runs)]}
            peer = [run_startup(False, work, peer=True) for _ in range(args.runs)]
            print(f'{"":30s} {"target":>12s} {"published (since exec)":>23s} '
                  f'{"peer, published":>16s} {"seen by a subscriber":>21s} {"peer, seen":>11s}')
            for (name, runs), target in zip(rows.items(), ('<= 3x peer', '<= 2x warm')):
                print(f'{name:30s} {target:>12s} '
                      f'{cell([r["first_state_node_s"] for r in runs], "{:.2f}"):>23s} '
                      f'{cell([r["first_state_node_s"] for r in peer], "{:.2f}"):>16s} '
                      f'{cell([r["first_state_sub_s"] for r in runs], "{:.2f}"):>21s} '
                      f'{cell([r["first_state_sub_s"] for r in peer], "{:.2f}"):>11s}')
            warm, cold = (_median([r['first_state_node_s'] for r in runs])
                          for runs in rows.values())
            bare = _median([r['first_state_node_s'] for r in peer])
            targets.check('start-up warm / bare peer, to the first state published', warm / bare,
                          '<=', 3.0, 'the bare rclpy peer')
            targets.check('start-up cold (empty cache) / warm', cold / warm, '<=', 2.0,
                          'the warm start')
    return targets.report()


def _median(values):
    good = [v for v in values if v == v]
    return statistics.median(good) if good else float('nan')


def node_targets(targets, results, peer):
    """The node part's targets (see the module docstring), medians over the runs."""
    def med(runs, key):
        return _median([r.get(key, float('nan')) for r in runs])
    for (rec, n), runs in results.items():
        tag = f'rec {"on" if rec else "off"}, {n} sub'
        targets.check(f'{tag}: exit status', max(r['exit'] for r in runs), '==', 0)
        targets.check(f'{tag}: memory growth / resident size', med(runs, 'rss_growth_rel'), '<=',
                      0.05, 'its RSS at the start')
        if n > 1:
            continue                   # shown, not judged: n + 2 processes on 2 cores
        targets.within(f'{tag}: real-time factor over the run', med(runs, 'rtf_run'), 0.999,
                       1.001, 'real time')
        targets.check(f'{tag}: tick lateness p99 / period', med(runs, 'late_p99_ms') / 1.0,
                      '<=', 1.0, 'the 1 ms period')
        targets.check(f'{tag}: skipped periods', max(r.get('skipped', -1) for r in runs), '==',
                      0)
        if n == 1:
            targets.check(f"{tag}: rate received / peer's", med(runs, 'sub_rate_hz')
                          / med(peer, 'sub_rate_hz'), '>=', 0.999, 'the bare peer')
            targets.check(f"{tag}: input-to-output latency p99 / peer's",
                          med(runs, 'latency_p99_ms') / med(peer, 'latency_p99_ms'), '<=', 1.5,
                          'the bare peer')
    cpu = med(results.get((True, 1), []), 'cpu_share') / med(peer, 'cpu_share')
    targets.check("rec on, 1 sub: CPU share / peer's", cpu, '<=', 1.6, 'the bare peer')


if __name__ == '__main__':
    sys.exit(main())
