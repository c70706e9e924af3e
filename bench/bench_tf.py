#!/usr/bin/env python3
"""Benchmark of gear_sim's /tf: CPU at 1 kHz with tf on against tf off, side by side.

Each run starts gear_sim at publish_rate_hz 1000 with recording on (what a user runs: the
/tf messages are published and recorded), once with ``tf.enabled`` true (/tf every period,
/tf_static and /robot_description at the start) and once false, interleaved ``--runs``
times; this process subscribes to gear_states (and, with tf on, to /tf) with one reliable
subscription each, waits for the states, lets the node warm up, then measures the node's
CPU seconds (user + system, /proc) over ``--duration`` s of wall time. Printed: CPU share of
one core of each run, their medians and the ratio tf on / tf off. Target: the ratio <= 1.25
(tf costs at most 25 % more CPU). Exits 1 when it is missed.
"""

import argparse
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / 'bench'))
from processes import stop  # noqa: E402, I100
from targets import Targets  # noqa: E402

CLK_TCK = os.sysconf('SC_CLK_TCK')
TARGET = 1.25


def cpu_seconds(pid):
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def run_node(tf: bool, duration: float, workdir: Path, context) -> float:
    """CPU share of one core of gear_sim over ``duration`` s."""
    from sensor_msgs.msg import JointState
    tag = f'{"tf" if tf else "no"}{time.monotonic_ns() % 1_000_000}'
    ns = f'/bench_tf{os.getpid()}{tag}'
    args = [sys.executable, '-m', 'shimmy_ros.ros.gear_sim', '--ros-args', '-r', f'__ns:={ns}',
            '-p', 'publish_rate_hz:=1000.0', '-p', f'tf.enabled:={str(tf).lower()}',
            '-p', f'record_dir:={workdir / tag}', '-p', 'velocity.constant_m_s:=10.0']
    env = dict(os.environ, PYTHONPATH=str(REPO))
    log = open(workdir / f'{tag}.log', 'wb')
    proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=env)
    node = rclpy.create_node(f'bench_tf_{tag}', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    count = [0]
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(JointState, f'{ns}/gear_states',
                             lambda m: count.__setitem__(0, count[0] + 1), qos, raw=True)
    if tf:
        from tf2_msgs.msg import TFMessage
        node.create_subscription(TFMessage, '/tf', lambda m: None, qos, raw=True)

    def spin(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
    try:
        start = time.monotonic()
        while count[0] < 2000 and time.monotonic() - start < 120.0:
            spin(0.05)
        if count[0] < 2000:
            raise RuntimeError(f'gear_sim ({tag}) published no states: see {log.name}')
        spin(2.0)                                            # warm-up
        cpu0, wall0 = cpu_seconds(proc.pid), time.perf_counter()
        spin(duration)
        cpu1, wall1 = cpu_seconds(proc.pid), time.perf_counter()
    finally:
        stop(proc)
        executor.shutdown()
        node.destroy_node()
        log.close()
    return (cpu1 - cpu0) / (wall1 - wall0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=10.0, help='measured s per run')
    parser.add_argument('--runs', type=int, default=3, help='runs of each (interleaved)')
    args = parser.parse_args()
    context = rclpy.context.Context()
    rclpy.init(context=context)
    shares = {True: [], False: []}
    print(f'bench_tf: gear_sim at 1 kHz, recording on, {args.runs} runs of {args.duration:g} s '
          f'each, load average {os.getloadavg()[0]:.2f} at the start', flush=True)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for _ in range(args.runs):
                for tf in (False, True):
                    share = run_node(tf, args.duration, Path(tmp), context)
                    shares[tf].append(share)
                    print(f'  tf {"on " if tf else "off"}: CPU share {share:.3f}', flush=True)
    finally:
        rclpy.shutdown(context=context)
    on, off = statistics.median(shares[True]), statistics.median(shares[False])
    print(f'median CPU share: tf on {on:.3f}, tf off {off:.3f}; ratio {on / off:.3f}')
    targets = Targets('bench_tf')
    targets.check('CPU share with tf / without', on / off, '<=', TARGET, 'gear_sim, tf off')
    return targets.report()


if __name__ == '__main__':
    sys.exit(main())
