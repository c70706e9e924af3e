#!/usr/bin/env python3
"""Benchmark of the closed loop: gear_sim with its rig and shimmy_damper, two processes.

Real time at 1 kHz (gear_sim publishing states and the IMU at 1 kHz, recording on; the
damper answering every IMU sample): the loop latency from the node's diagnostics, *round
trip* (IMU sample out -> the command answering it received by the middleware) and *applied*
(sample out -> command taken for the next period), p50/p99/max; the real-time factor over
the run and its lowest 0.1 s window, skipped periods, stale commands (the node reports the
percentiles per 1 s window: "median s" is the median over the windows, "worst s" the worst
window); CPU share of one core of each process (from /proc), the damper's own compute
time.

Lockstep (``as_fast_as_possible`` with ``actuator.lockstep``: the plant waits for each
period's command): throughput in simulated seconds per wall second, measured from a
subscriber's arrivals of gear_states (start-up excluded), with the same closed loop run in
one process without DDS (:class:`LockstepLoop`, no recording) beside it: the cost of the
handshake over DDS. Each cell is min / median of ``--runs`` runs.

The peer, run interleaved with each real-time run: a bare rclpy loop of two processes (an
IMU message out every millisecond, echoed back), its round trip p99 per second.

Targets, as ratios to the peer, the 1 ms period or real time (medians over the runs): the
round trip p99 (median second) <= 1.5x the bare loop's; applied loop latency p99 <= 2
periods, in the median second and in the worst one; commands answered
>= 0.99x the IMU rate; real-time factor within 1 +/- 0.001; no skipped period, no stale or
unmatched command; lockstep: no timeout; every process exits 0. Exits 1 when a target is
missed (printed).

Run: python bench/bench_hil.py [--duration 20] [--runs 3] [--lockstep-s 20]
"""

import argparse
import math
import os
from pathlib import Path
import signal
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_node import _median, cell, cpu_seconds, RELIABLE, REPO  # noqa: E402

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from shimmy_ros.core.control.damper import YawRateDamper  # noqa: E402
from shimmy_ros.core.formats import messages as msgs  # noqa: E402
from shimmy_ros.core.formats.cdr import MessageLibrary  # noqa: E402
from shimmy_ros.core.physics import runway  # noqa: E402
from shimmy_ros.core.physics.parameters import load_parameters  # noqa: E402
from shimmy_ros.core.run.closed_loop import LockstepLoop  # noqa: E402
from shimmy_ros.core.run.session import GearSession, SpeedSchedule  # noqa: E402
from shimmy_ros.core.run.settings import defaults  # noqa: E402
from shimmy_ros.ros.interfaces import to_qos  # noqa: E402
from targets import Targets  # noqa: E402, I100, I201

SPEED, GAIN = 25.0, 10.0
PERIOD_MS, IMU_RATE_HZ = 1.0, 1000.0

#: The bare peer of the loop: this process publishes an IMU message every millisecond on
#: ``ping`` (rclpy, steady timer, EventsExecutor), ECHO answers each with its bytes on
#: ``pong``; the round trip of each (receipt minus stamp), p99 per second, median over the
#: seconds: what the platform's loop costs without the simulation and the damper.
ECHO = """
import signal, sys, rclpy
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from sensor_msgs.msg import Imu
ns = sys.argv[1]
rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
stop = Future()
signal.signal(signal.SIGINT, lambda *a: stop.done() or stop.set_result(1))
node = rclpy.create_node('bare_echo', namespace=ns)
qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
pong = node.create_publisher(Imu, 'pong', qos)
node.create_subscription(Imu, 'ping', pong.publish, qos, raw=True)
ex = EventsExecutor()
ex.add_node(node)
while not stop.done():
    ex.spin_until_future_complete(stop, timeout_sec=0.5)
"""
PING = """
import statistics, struct, sys, time, rclpy
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu
ns, duration = sys.argv[1], float(sys.argv[2])
rclpy.init()
node = rclpy.create_node('bare_ping', namespace=ns)
qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
ping = node.create_publisher(Imu, 'ping', qos)
trips = []
def on_pong(data):
    sec, nanosec = struct.unpack_from('<iI', data, 4)
    now = time.time_ns()
    trips.append((now, now - (sec * 1_000_000_000 + nanosec)))
node.create_subscription(Imu, 'pong', on_pong, qos, raw=True)
message = Imu()
def tick():
    now = time.time_ns()
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(now, 1_000_000_000)
    ping.publish(message)
node.create_timer(0.001, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
ex = EventsExecutor()
ex.add_node(node)
end = time.monotonic() + 60.0
while time.monotonic() < end and len(trips) < 1000:      # discovery, warm-up
    ex.spin_once(timeout_sec=0.1)
trips.clear()
end = time.monotonic() + duration
while time.monotonic() < end:
    ex.spin_once(timeout_sec=0.1)
if trips:
    t = np.array([a for a, _ in trips]) // 1_000_000_000
    d = np.array([b for _, b in trips]) * 1e-6
    p99 = [float(np.percentile(d[t == s], 99)) for s in np.unique(t)[1:-1] if (t == s).sum() > 10]
    print(f'ROUND_TRIP {statistics.median(p99) if p99 else float("nan")} {len(trips) / duration}',
          flush=True)
"""
PLANT = ('actuator.enabled:=true', 'sensors.imu.enabled:=true', 'publish_rate_hz:=1000.0',
         'sensors.imu.rate_hz:=1000.0', f'velocity.constant_m_s:={SPEED}')


class Watcher:
    """This process: /diagnostics of both nodes, and optionally gear_states arrivals."""

    def __init__(self, ns, states=False):
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node(f'bench_hil_{os.getpid()}', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        codec = MessageLibrary().codec(msgs.DIAGNOSTIC_ARRAY)
        self.diags, self.arrivals = [], []
        self.node.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda d: self.diags.append((time.monotonic(), codec.decode(d))), 10, raw=True)
        if states:
            self.node.create_subscription(
                JointState, f'{ns}/gear_states',
                lambda d: self.arrivals.append(time.perf_counter()), to_qos(RELIABLE), raw=True)
        self.ns = ns

    def spin_for(self, seconds):
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            self.ex.spin_once(timeout_sec=0.005)

    def reports(self, suffix, since=0.0):
        """Values of this run's status named ``{ns}/...{suffix}`` received after ``since``."""
        out = []
        for t, message in self.diags:
            for status in message['status']:
                if t >= since and status['name'].startswith(self.ns) and \
                        status['name'].endswith(suffix):
                    out.append({v['key']: v['value'] for v in status['values']})
        return out

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def spawn(args, log, env):
    return subprocess.Popen([sys.executable, '-m', *args], stdout=log, stderr=subprocess.STDOUT,
                            env=env)


def ros_args(ns, params):
    out = ['--ros-args', '-r', f'__ns:={ns}']
    for p in params:
        out += ['-p', p]
    return out


def stop(*procs):
    codes = []
    for proc in procs:
        proc.send_signal(signal.SIGINT)
    for proc in procs:
        try:
            codes.append(proc.wait(30))
        except subprocess.TimeoutExpired:
            proc.kill()
            codes.append(proc.wait())
    return codes


def launch_pair(kind, work, plant_params, **watch):
    """A Watcher (``watch``: its options), then gear_sim and the damper in their own namespace.

    gear_sim gets PLANT + ``plant_params`` and records under ``work``; both log to one file.
    Returns (watcher, plant process, damper process, log file).
    """
    tag = f'{kind}{time.monotonic_ns() % 10_000_000}'
    ns = f'/bhil{os.getpid()}{tag}'
    env = dict(os.environ, PYTHONPATH=str(REPO))
    log = open(work / f'{tag}.log', 'wb')
    w = Watcher(ns, **watch)
    plant = spawn(['shimmy_ros.ros.gear_sim', *ros_args(ns, PLANT + tuple(plant_params) + (
        f'record_dir:={work / tag}',))], log, env)
    damper = spawn(['shimmy_ros.ros.damper', *ros_args(ns, (f'gain_nm_s_per_rad:={GAIN}',))],
                   log, env)
    return w, plant, damper, log


def realtime_run(duration, work):
    """One real-time closed-loop run; returns a dict of figures."""
    w, plant, damper, log = launch_pair('rt', work, ())
    try:
        start = time.monotonic()
        while time.monotonic() - start < 60.0 and not any(
                int(r.get('loop.answered', '0')) > 500 for r in w.reports(': simulation')):
            w.spin_for(0.1)
        w.spin_for(1.0)
        cpu0 = (cpu_seconds(plant.pid), cpu_seconds(damper.pid))
        wall0, t0 = time.perf_counter(), time.monotonic()
        w.spin_for(duration)
        cpu1 = (cpu_seconds(plant.pid), cpu_seconds(damper.pid))
        span = time.perf_counter() - wall0
        w.spin_for(1.2)
        plant_r = w.reports(': simulation', t0 + 1.0)
        damper_r = w.reports(': damper', t0 + 1.0)
    finally:
        codes = stop(damper, plant)
        w.close()
        log.close()
    out = {'cpu_plant': (cpu1[0] - cpu0[0]) / span, 'cpu_damper': (cpu1[1] - cpu0[1]) / span,
           'exit_plant': codes[1], 'exit_damper': codes[0]}
    if plant_r:
        def worst(key):
            return max(float(r[key]) for r in plant_r if key in r)

        def median(key):
            return statistics.median(float(r[key]) for r in plant_r if key in r)
        out.update({
            'rtf_run': float(plant_r[-1]['real_time_factor_run']),
            'rtf_short_min': min(float(r['real_time_factor_short_min']) for r in plant_r),
            'applied_p50_ms': median('loop.applied_p50_ms'),
            'applied_p99_ms': worst('loop.applied_p99_ms'),
            'applied_p99_typ_ms': median('loop.applied_p99_ms'),
            'applied_max_ms': worst('loop.applied_max_ms'),
            'round_p50_ms': median('loop.round_trip_p50_ms'),
            'round_p99_ms': worst('loop.round_trip_p99_ms'),
            'round_p99_typ_ms': median('loop.round_trip_p99_ms'),
            'answered_hz': sum(float(r['loop.answered']) for r in plant_r) / max(
                1e-9, len(plant_r)),
            'skipped': int(plant_r[-1]['skipped_periods']) - int(plant_r[0]['skipped_periods']),
            'stale_drops': int(plant_r[-1]['actuator.stale_drops']),
            'unmatched': int(plant_r[-1]['loop.unmatched']),
        })
    if damper_r:
        out['damper_compute_p99_ms'] = max(float(r['compute_p99_ms']) for r in damper_r)
    return out


def bare_loop_run(duration, work):
    """The bare peer of the loop (ECHO and PING): round-trip p99 ms (median s), answers/s."""
    ns = f'/bhilpeer{os.getpid()}{time.monotonic_ns() % 10_000_000}'
    env = dict(os.environ, PYTHONPATH=str(REPO))
    echo = subprocess.Popen([sys.executable, '-c', ECHO, ns], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        out = subprocess.run([sys.executable, '-c', PING, ns, str(duration)], env=env,
                             capture_output=True, timeout=duration + 120).stdout.decode()
    finally:
        stop(echo)
    line = [ln for ln in out.splitlines() if ln.startswith('ROUND_TRIP ')]
    p99, rate = (float(x) for x in line[0].split()[1:]) if line else (math.nan, math.nan)
    return {'round_p99_typ_ms': p99, 'answered_hz': rate}


def lockstep_run(sim_s, work):
    """One lockstep closed-loop run over DDS: simulated s per wall s after start-up."""
    w, plant, damper, log = launch_pair('ls', work, (
        'as_fast_as_possible:=true', 'actuator.lockstep:=true', f'duration_s:={sim_s}'),
        states=True)
    try:
        start = time.monotonic()
        while plant.poll() is None and time.monotonic() - start < 600.0:
            w.spin_for(0.05)
        w.spin_for(0.5)
        code = plant.wait(30)
        lockstep = [r for r in w.reports(': simulation') if 'lockstep.timeouts' in r]
    finally:
        codes = stop(damper)
        w.close()
        log.close()
    arrivals = w.arrivals
    skip = min(1000, len(arrivals) // 10)
    rate = ((len(arrivals) - 1 - skip) * 1e-3 / (arrivals[-1] - arrivals[skip])
            if len(arrivals) > skip + 1 else float('nan'))
    return {'throughput': rate, 'received': len(arrivals), 'exit_plant': code,
            'exit_damper': codes[0],
            'timeouts': int(lockstep[-1]['lockstep.timeouts']) if lockstep else -1}


def in_process(sim_s):
    """The same loop in one process (LockstepLoop, no DDS, no recording)."""
    node = dict(defaults(), **{'actuator.enabled': True, 'sensors.imu.enabled': True,
                               'sensors.imu.rate_hz': 1000.0, 'velocity_source': 'constant',
                               'velocity.constant_m_s': SPEED})
    session = GearSession(load_parameters(), SpeedSchedule.from_settings(node),
                          runway.from_settings(node), 0.0005, 2, 0.001)
    session.configure_rig(node)
    loop = LockstepLoop(session, YawRateDamper(GAIN, 50.0), 'imu')
    loop.run(100)                                       # compiled code warm
    t0 = time.perf_counter()
    n = loop.run(int(round(sim_s * 1000)))
    return {'throughput': n * 1e-3 / (time.perf_counter() - t0)}


REALTIME_ROWS = [
    ('loop latency, applied, p50 ms', 'applied_p50_ms', '{:.3f}', ''),
    ('loop latency, applied, p99 ms, median s', 'applied_p99_typ_ms', '{:.3f}', '<= 2 periods'),
    ('loop latency, applied, p99 ms, worst s', 'applied_p99_ms', '{:.3f}', '<= 2 periods'),
    ('loop latency, applied, max ms', 'applied_max_ms', '{:.2f}', ''),
    ('loop latency, round trip, p50 ms', 'round_p50_ms', '{:.3f}', ''),
    ('loop latency, round trip, p99, med. s', 'round_p99_typ_ms', '{:.3f}', ''),
    ('loop latency, round trip, p99, worst s', 'round_p99_ms', '{:.3f}', ''),
    ('commands answered per s', 'answered_hz', '{:.0f}', '>= 0.99x IMU'),
    ('real-time factor, run', 'rtf_run', '{:.4f}', '1.000 +/- 0.001'),
    ('real-time factor, lowest 0.1 s', 'rtf_short_min', '{:.3f}', ''),
    ('skipped periods', 'skipped', '{}', '0'),
    ('stale-command drops', 'stale_drops', '{}', '0'),
    ('unmatched commands', 'unmatched', '{}', '0'),
    ('CPU share, gear_sim (rec on)', 'cpu_plant', '{:.3f}', ''),
    ('CPU share, shimmy_damper', 'cpu_damper', '{:.3f}', ''),
    ('damper compute p99, ms', 'damper_compute_p99_ms', '{:.4f}', ''),
    ('exit status gear_sim / damper', 'exit_plant', '{}', '0'),
]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=20.0,
                        help='measured s per real-time run (default 20)')
    parser.add_argument('--runs', type=int, default=3, help='runs per configuration (>= 3 '
                        'for the published min/median)')
    parser.add_argument('--lockstep-s', type=float, default=20.0,
                        help='simulated s per lockstep run (default 20)')
    parser.add_argument('--only', choices=('realtime', 'lockstep'), help='one part only')
    args = parser.parse_args()
    targets = Targets('bench_hil')
    print(f'closed-loop benchmark at {SPEED:g} m/s, damper gain {GAIN:g} N m s/rad: '
          f'{args.runs} runs (min/median), ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, '
          f'load average {os.getloadavg()[0]:.2f} at the start', flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        if args.only != 'lockstep':
            report_realtime(args, work, targets)
        if args.only != 'realtime':
            report_lockstep(args, work, targets)
    return targets.report()


def report_realtime(args, work, targets):
    rt, bare = [], []
    for _ in range(args.runs):                        # interleaved: both see the same load
        rt.append(realtime_run(args.duration, work))
        bare.append(bare_loop_run(args.duration, work))
    print(f'\nreal time at 1 kHz (IMU at 1 kHz answered by the damper), '
          f'{args.duration:g} s measured per run')
    print(f'{"figure":36s} {"target":>16s} {"min/median":>16s}')
    for label, key, fmt, target in REALTIME_ROWS:
        print(f'{label:36s} {target:>16s} '
              f'{cell([r.get(key, float("nan")) for r in rt], fmt):>16s}')
    print(f'(exit status of the damper: {sorted({r["exit_damper"] for r in rt})})')
    print(f'bare rclpy loop (ping -> echo -> pong, 1 kHz): round trip p99 (median s) '
          f'{cell([r["round_p99_typ_ms"] for r in bare], "{:.3f}")} ms, answered '
          f'{cell([r["answered_hz"] for r in bare], "{:.0f}")} per s')

    def med(key):
        return _median([r.get(key, float('nan')) for r in rt])
    for key, what in (('applied_p99_typ_ms', 'median second'), ('applied_p99_ms', 'worst second')):
        targets.check(f'real time: applied loop latency p99, {what} / period', med(key)
                      / PERIOD_MS, '<=', 2.0, 'the 1 ms period')
    peer = _median([r['round_p99_typ_ms'] for r in bare])
    targets.check("real time: round trip p99, median second / bare peer's", med(
        'round_p99_typ_ms') / peer, '<=', 1.5, 'the bare rclpy ping-echo loop')
    targets.check('real time: commands answered / IMU rate', med('answered_hz') / IMU_RATE_HZ,
                  '>=', 0.99, 'the IMU rate')
    targets.within('real time: real-time factor over the run', med('rtf_run'), 0.999, 1.001,
                   'real time')
    for key in ('skipped', 'stale_drops', 'unmatched'):
        targets.check(f'real time: {key}', max(r.get(key, -1) for r in rt), '==', 0)
    targets.check('real time: exit status gear_sim, damper', max(
        max(r['exit_plant'], r['exit_damper']) for r in rt), '==', 0)


def report_lockstep(args, work, targets):
    ls = [lockstep_run(args.lockstep_s, work) for _ in range(args.runs)]
    local = [in_process(args.lockstep_s) for _ in range(args.runs)]
    print(f'\nlockstep closed loop, {args.lockstep_s:g} simulated s per run, '
          f'simulated s per wall s (min/median)')
    print(f'{"two processes over DDS (recording on)":44s} '
          f'{cell([r["throughput"] for r in ls], "{:.1f}"):>14s}   timeouts '
          f'{sorted({r["timeouts"] for r in ls})}, '
          f'exit {sorted({r["exit_plant"] for r in ls})}')
    print(f'{"one process, no DDS (LockstepLoop)":44s} '
          f'{cell([r["throughput"] for r in local], "{:.1f}"):>14s}')
    ratio = statistics.median(r['throughput'] for r in local) / statistics.median(
        r['throughput'] for r in ls)
    print(f'{"ratio (one process / over DDS), medians":44s} {ratio:>14.1f}')
    targets.check('lockstep: timeouts', max(r['timeouts'] for r in ls), '==', 0)
    targets.check('lockstep: exit status gear_sim, damper', max(
        max(r['exit_plant'], r['exit_damper']) for r in ls), '==', 0)


if __name__ == '__main__':
    sys.exit(main())
