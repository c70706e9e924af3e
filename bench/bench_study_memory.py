#!/usr/bin/env python3
"""Benchmark of a study client's memory: 10^6 samples in bounded memory.

``shimmy_study`` runs a Monte Carlo study of the critical velocity (the full gear model,
4 result columns, two of them strings) on a LocalCluster of 2 worker processes, in a
subprocess of its own; the subprocess reports its own peak resident memory
(``resource.getrusage(RUSAGE_SELF).ru_maxrss``: the client with the in-process scheduler,
not its worker processes) after the study, its results file and summary are written.

Targets: client peak <= 300 MB at 10^6 samples (issue 20), and <= 1.25x the peak of its
peer measured beside it, the same study at 10^4 samples (memory that does not grow with the
study: chunks written as they arrive, results assembled a row group at a time, the summary
read from the columns it needs).

10^6 critical velocities take about 2-4 minutes on 2 cores (--samples makes it smaller).
Run: python bench/bench_study_memory.py [--samples N]
"""

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))

from targets import Targets  # noqa: E402, I100

REPO = Path(__file__).resolve().parents[1]
TARGET_MB = 300.0
TARGET_RATIO = 1.25
CHILD = """
import json, resource, sys, time
from shimmy_ros.tools import study_cli
t0 = time.perf_counter()
status = study_cli.main(sys.argv[1:])
print(json.dumps({'status': status, 'seconds': time.perf_counter() - t0,
                  'maxrss_mb': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def spec(samples):
    return {'name': 'memory', 'monte_carlo': {'samples': samples, 'seed': 1, 'parameters': {
        'torsional_damping_nm_s_per_rad': {'distribution': 'lognormal', 'tolerance_rel': 0.2},
        'aircraft_mass_kg': {'distribution': 'uniform', 'tolerance': 150.0},
        'yaw_inertia_kg_m2': {'distribution': 'normal', 'tolerance_rel': 0.1}}},
        'quantities': ['critical_velocity'], 'reference_speed_m_s': 16.67,
        'elasticities': False}


def client_peak(samples, tmp: Path) -> dict:
    path = tmp / f'memory_{samples}.yaml'
    path.write_text(yaml.safe_dump(spec(samples)))
    env = dict(os.environ, PYTHONPATH=str(REPO))
    done = subprocess.run([sys.executable, '-c', CHILD, str(path), '-o',
                           str(tmp / f'study_{samples}'), '--quiet', '--no-figures',
                           '--workers', '2'], cwd=tmp, env=env, capture_output=True,
                          text=True, timeout=3600)
    lines = [line for line in done.stdout.splitlines() if line.startswith('{')]
    if done.returncode or not lines:
        print(done.stdout[-2000:], done.stderr[-2000:])
        return {'status': done.returncode, 'seconds': float('nan'),
                'maxrss_mb': float('nan')}
    out = json.loads(lines[-1])
    out['results_mb'] = (tmp / f'study_{samples}' / 'results.parquet').stat().st_size / 1e6
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--samples', type=int, default=10 ** 6)
    parser.add_argument('--peer', type=int, default=10 ** 4)
    args = parser.parse_args()
    targets = Targets('bench_study_memory')
    with tempfile.TemporaryDirectory() as tmp:
        peer = client_peak(args.peer, Path(tmp))
        big = client_peak(args.samples, Path(tmp))
    for n, r in ((args.peer, peer), (args.samples, big)):
        print(f'{n:>9d} samples: client peak {r["maxrss_mb"]:.0f} MB, {r["seconds"]:.1f} s, '
              f'results.parquet {r.get("results_mb", float("nan")):.1f} MB')
    if args.samples >= 10 ** 6:
        targets.check('client peak memory at 10^6 samples (MB)', big['maxrss_mb'], '<=',
                      TARGET_MB)
    targets.check(f'client peak at {args.samples} samples / at {args.peer}',
                  big['maxrss_mb'] / peer['maxrss_mb'], '<=', TARGET_RATIO,
                  f'the same study at {args.peer} samples')
    return targets.report()


if __name__ == '__main__':
    sys.exit(main())
