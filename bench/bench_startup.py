#!/usr/bin/env python3
"""Benchmark of gear_sim's start-up: cold and warm, to the first state, beside a bare peer.

Three kinds of start, each ``--runs`` times, interleaved (min / median):

* warm: the compile cache of this user holds the compiled model;
* cold: a fresh user (an empty NUMBA_CACHE_DIR), on an install that built its compile
  cache for every user (``python -m shimmy_ros.core.precompile --ship``, which the
  benchmark runs first for the source tree it runs from, as scripts/setup.sh and colcon
  build do for the installed copy);
* peer: a bare rclpy process that advertises gear_states and publishes at once: what
  Python, rclpy and DDS discovery cost any node.

Each figure is the time from spawning the process to the first gear_states received by
this process; the start-up of the node itself is that minus the peer's (median), which
takes DDS discovery out. ``--truly-cold`` adds one start with no cache at all (it
compiles; informative, no target).

Targets (exit status 1 when one is missed, printing which): cold start-up <= 2 x warm
start-up (both without discovery, medians); and, on an idle machine only (1-minute load
average below half the cores), a cold first state <= 5 s after the spawn.

Run: python bench/bench_startup.py [--runs 3] [--truly-cold]
"""

import argparse
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / 'bench'))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 50))

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from processes import stop  # noqa: E402, I100

import shimmy_ros.core as core  # noqa: E402
from shimmy_ros.core.formats import messages as msgs  # noqa: E402
from shimmy_ros.ros.interfaces import to_qos  # noqa: E402

PEER = """
import sys, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('bare_peer', namespace=sys.argv[1])
pub = node.create_publisher(JointState, 'gear_states',
                            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
node.create_timer(0.001, lambda: pub.publish(JointState()))
try:
    rclpy.spin(node)
except BaseException:
    pass
"""
TIMEOUT_S = 300.0
COLD_TARGET_S = 5.0
RATIO_TARGET = 2.0


def first_state_s(kind: str, cache_dir: Path) -> float:
    """Seconds from spawning a start of ``kind`` to the first gear_states received."""
    ns = f'/bstartup{os.getpid()}_{time.monotonic_ns() % 1000000}'
    env = dict(os.environ, PYTHONPATH=str(REPO), NUMBA_CACHE_DIR=str(cache_dir))
    env.pop('SHIMMY_ROS_COMPILED_CACHE', None)
    if kind == 'truly cold':
        env['SHIMMY_ROS_COMPILED_CACHE'] = ''
    if kind == 'peer':
        args = [sys.executable, '-c', PEER, ns]
    else:
        args = [sys.executable, '-m', 'shimmy_ros.ros.gear_sim', '--ros-args', '-r',
                f'__ns:={ns}', '-p', 'record:=false']
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(f'bench_startup_{os.getpid()}', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    got = []
    node.create_subscription(JointState, f'{ns}/gear_states',
                             lambda data: got.append(time.monotonic()),
                             to_qos(msgs.Qos('reliable', 'volatile', 10)), raw=True)
    t0 = time.monotonic()
    proc = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        while not got and time.monotonic() - t0 < TIMEOUT_S and proc.poll() is None:
            executor.spin_once(timeout_sec=0.005)
    finally:
        stop(proc)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    return got[0] - t0 if got else float('nan')


def ship() -> None:
    """Build the compile cache for every user of this source tree, unless it is there."""
    shipped = core.PACKAGE_CACHE_ROOT / core.CACHE_NAME
    if (shipped / core.BUILD_ID).exists():
        print(f'compile cache for every user: {shipped} (built already)', flush=True)
        return
    t0 = time.monotonic()
    subprocess.run([sys.executable, '-m', 'shimmy_ros.core.precompile', '--ship', '--quiet'],
                   env=dict(os.environ, PYTHONPATH=str(REPO)), check=True)
    print(f'compile cache for every user: built in {time.monotonic() - t0:.1f} s '
          f'({shipped})', flush=True)


def cell(values) -> str:
    good = [v for v in values if v == v]
    if not good:
        return '-'
    return f'{min(good):.2f}/{statistics.median(good):.2f}'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=3, help='starts of each kind (>= 3 for '
                        'the published min/median)')
    parser.add_argument('--truly-cold', action='store_true',
                        help='one more start with no cache at all (compiles)')
    args = parser.parse_args()
    load0 = os.getloadavg()[0]
    cores = os.cpu_count() or 1
    print(f'gear_sim start-up: {args.runs} starts of each kind (min/median), '
          f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, {cores} cores, load average '
          f'{load0:.2f} at the start', flush=True)
    ship()
    kinds = ['warm', 'cold', 'peer']
    results = {kind: [] for kind in kinds}
    with tempfile.TemporaryDirectory(prefix='bench_startup_') as tmp:
        work = Path(tmp)
        warm_cache = work / 'warm'
        first_state_s('warm', warm_cache)           # seeds and loads once: warm from now on
        for i in range(args.runs):
            for kind in kinds:
                cache = warm_cache if kind == 'warm' else work / f'{kind}{i}'
                results[kind].append(first_state_s(kind, cache))
        if args.truly_cold:
            results['truly cold'] = [first_state_s('truly cold', work / 'truly_cold')]
    load1 = os.getloadavg()[0]
    peer = statistics.median(results['peer'])
    print('\nfirst state after the spawn, s (min/median); start-up = that - the median of '
          f'the peer, {peer:.2f} s (DDS discovery and rclpy taken out)')
    print(f'{"start":12s} {"first state":>14s} {"start-up":>14s}')
    startup = {}
    for kind, values in results.items():
        own = [v - peer for v in values]
        startup[kind] = statistics.median(own)
        print(f'{kind:12s} {cell(values):>14s} '
              f'{"-" if kind == "peer" else cell(own):>14s}')
    misses = []
    ratio = startup['cold'] / max(startup['warm'], 1e-9)
    print(f'\ncold / warm start-up (medians): {ratio:.2f} (target <= {RATIO_TARGET:g})')
    if not ratio <= RATIO_TARGET:
        misses.append(f'cold start-up {startup["cold"]:.2f} s is {ratio:.2f} x the warm '
                      f'{startup["warm"]:.2f} s (target <= {RATIO_TARGET:g} x)')
    cold = statistics.median(results['cold'])
    idle = max(load0, load1) < 0.5 * cores
    if idle:
        print(f'cold first state (median): {cold:.2f} s (target <= {COLD_TARGET_S:g} s)')
        if not cold <= COLD_TARGET_S:
            misses.append(f'cold first state {cold:.2f} s (target <= {COLD_TARGET_S:g} s)')
    else:
        print(f'cold first state (median): {cold:.2f} s; the <= {COLD_TARGET_S:g} s target is '
              f'for an idle machine, not checked at load {max(load0, load1):.2f} on {cores} '
              f'cores')
    for miss in misses:
        print(f'MISSED: {miss}')
    return 1 if misses else 0


if __name__ == '__main__':
    sys.exit(main())
