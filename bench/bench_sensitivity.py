#!/usr/bin/env python3
"""Benchmark of a global-sensitivity study: Sobol' indices of 6 parameters, N = 4096.

(a) A ``sensitivity:`` study (Sobol', 6 gear parameters, N = 4096 base points: 4096 x 8 =
    32768 critical velocities) end to end with ``run_study`` on a LocalCluster of 2 worker
    processes on 127.0.0.1, then ``report.finish`` (SALib's indices with 1000 bootstrap
    resamples; no figures, no elasticities). Targets: <= 30 s (issue 20, on 2 cores), and
    <= 1.3x its peer measured beside it: a Monte Carlo study of the same 32768 samples
    over the same distributions through the same path (what the design and the analysis
    add to the same model evaluations).
(b) The indices themselves: first-order sum at most 1 within the intervals (printed).

Each figure: min and median of --repeat runs (default 2). Exits 1 when a target is missed.
Run: python bench/bench_sensitivity.py [--repeat N]
"""

import argparse
import logging
import math
import os
from pathlib import Path
import statistics
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import tolerances  # noqa: E402 (before numpy: one thread per process)
from targets import Targets  # noqa: E402

from shimmy_ros.core.study import execution, report  # noqa: E402
from shimmy_ros.core.study.spec import from_mapping  # noqa: E402

#: the 6 parameters of config/study_tolerances.yaml, with its distributions
PARAMETERS = tolerances()
BASE_SAMPLES = 4096
TARGET_S = 30.0
TARGET_RATIO = 1.3


def sobol_spec():
    return from_mapping({'name': 'bench_sobol', 'sensitivity': {
        'method': 'sobol', 'samples': BASE_SAMPLES, 'seed': 1, 'bootstrap': 1000,
        'parameters': PARAMETERS}, 'quantities': ['critical_velocity'],
        'elasticities': False})


def peer_spec(samples):
    return from_mapping({'name': 'bench_mc', 'monte_carlo': {
        'samples': samples, 'seed': 1, 'parameters': PARAMETERS},
        'quantities': ['critical_velocity'], 'elasticities': False})


def end_to_end(spec):
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run = execution.run_study(spec, Path(tmp) / 'study',
                                  lambda: execution.DaskExecutor(workers=2), progress=False)
        t1 = time.perf_counter()
        summary = report.finish(spec, run, t0, figures=False)
        return time.perf_counter() - t0, time.perf_counter() - t1, summary


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=2)
    args = parser.parse_args()
    targets = Targets('bench_sensitivity')
    sobol = sobol_spec()
    peer = peer_spec(sobol.samples)
    print(f'(a) Sobol indices of {len(PARAMETERS)} parameters, N = {BASE_SAMPLES}: '
          f'{sobol.samples} critical velocities on 2 workers (load average '
          f'{os.getloadavg()[0]:.2f})')
    totals, peers, analyses = [], [], []
    for _ in range(max(1, args.repeat)):          # alternate: the same load for both
        total, analysis, summary = end_to_end(sobol)
        totals.append(total)
        analyses.append(analysis)
        peers.append(end_to_end(peer)[0])
    med, peer_med = statistics.median(totals), statistics.median(peers)
    print(f'    sensitivity study {min(totals):.1f} s best, {med:.1f} s median (of which the '
          f'report with SALib {statistics.median(analyses):.1f} s); peer Monte Carlo of the '
          f'same samples {min(peers):.1f} s best, {peer_med:.1f} s median')
    targets.check('(a) Sobol study, N = 4096, 6 parameters, 2 workers, end to end (s, '
                  'median)', med, '<=', TARGET_S)
    targets.check('(a) Sobol study / Monte Carlo study of the same samples (medians)',
                  med / peer_med, '<=', TARGET_RATIO, 'the Monte Carlo study beside it')
    out = summary['global_sensitivity']
    print('\n(b) the indices (first order, total; 95 % bootstrap half-widths)')
    for row in out['parameters']:
        print(f'    {row["name"]:34s} S1 {row["first_order"]:+.3f} +- '
              f'{row["first_order_conf"]:.3f}   ST {row["total"]:.3f} +- '
              f'{row["total_conf"]:.3f}')
    conf = math.sqrt(sum(r['first_order_conf'] ** 2 for r in out['parameters']))
    print(f'    sum of first-order indices {out["first_order_sum"]:.3f} (+- {conf:.3f})')
    targets.check('(b) sum of first-order indices - 1, within its interval',
                  out['first_order_sum'] - 1.0 - conf, '<=', 0.0)
    return targets.report()


if __name__ == '__main__':
    logging.getLogger('distributed').setLevel(logging.ERROR)
    sys.exit(main())
