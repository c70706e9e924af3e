#!/usr/bin/env python3
"""Benchmark of design studies: throughput serial and on 2 Dask workers, scheduler overhead.

(a) critical velocity (+ onset mode) per sample of a Monte Carlo study of the default gear
    (every sample has an onset): the fast batched search against the reference
    ``stability.critical_velocity``, serial (one core), then on a LocalCluster of 2 worker
    processes on 127.0.0.1 (ratio). Targets: 2-worker speed-up >= 1.8x (medians); the fast
    search >= 4x the reference (was <= 1 ms a sample; README 0.18 ms, 22x: the same margin).
(b) a 10 s time-domain run per sample (RK4 at 1 ms, an ISO 8608 class C profile each),
    serial and on 2 workers.
(c) scheduler overhead per chunk: chunks of one cheap sample through the same path
    (submit, compute_chunk, result back), wall time per chunk minus the compute.
(d) 10^5 critical velocities end to end with ``run_study`` on 2 workers (cluster start,
    Parquet chunks, results file, summary). Target: <= 0.75x the serial compute time of the
    same samples at the rate of (a) (was <= 60 s; README 11.1 s against 18 s serial, 0.61x);
    printed, not judged, with --quick (10^4 samples, where the cluster's start weighs more).
(e) accuracy of the fast critical velocity against the reference (xtol 1e-10) on random
    plausible sets and the default gear. Target: they agree on found / none for every set.

Each figure: min and median of >= 3 runs. Exits 1 when a target is missed (printed).
Run: python bench/bench_study.py [--quick]
"""

import argparse
import dataclasses
import logging
import os
from pathlib import Path
import statistics
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import tolerances  # noqa: E402 (before numpy: one thread per process)
import numpy as np  # noqa: E402
from targets import Targets  # noqa: E402

from shimmy_ros.core.analysis import fast_stability, stability  # noqa: E402
from shimmy_ros.core.physics import model  # noqa: E402
from shimmy_ros.core.physics.parameters import GearParameters, load_parameters  # noqa: E402
from shimmy_ros.core.study import execution, report  # noqa: E402
from shimmy_ros.core.study.spec import from_mapping  # noqa: E402

#: 4 of the parameters of config/study_tolerances.yaml, with its distributions
TOLERANCES = tolerances('torsional_damping_nm_s_per_rad', 'aircraft_mass_kg',
                        'yaw_inertia_kg_m2', 'wheel_polar_inertia_kg_m2')
CRITICAL = ['critical_velocity', 'onset_mode']
TIME_DOMAIN = [{'time_domain': {'duration_s': 10.0, 'speed': {'constant_m_s': 15.0},
                                'runway': {'kind': 'iso8608', 'class': 'C'}}}]


def spec(samples, quantities, seed=1):
    return from_mapping({'name': 'bench', 'monte_carlo': {
        'samples': samples, 'seed': seed, 'parameters': TOLERANCES},
        'quantities': quantities, 'reference_speed_m_s': 16.67})


def payload(s):
    return {'spec': s.normalized, 'sha256': s.sha256()}


def runs(fn, repeat):
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def show(label, seconds, per, unit='samples/s', target=''):
    lo, med = min(seconds), statistics.median(seconds)
    print(f'    {label:44s} {per / lo:10.0f} {unit} best, {per / med:10.0f} median '
          f'({len(seconds)} runs){"   " + target if target else ""}')
    return per / med


CPU = []      # CPU seconds of the last serial_rate / cluster_rate run (summed over chunks)


def serial_rate(s, n, repeat):
    p = payload(s)
    execution.compute_chunk(p, 0, min(n, 20))             # compile / load the cache
    return runs(lambda: CPU.append(execution.compute_chunk(p, 0, n)['cpu_s']), repeat)


def cluster_rate(executor, s, chunk, repeat):
    p = payload(s)
    ranges = execution.chunk_ranges(s.samples, chunk)
    list(executor.run(p, ranges[:executor.workers * 2]))   # every worker warm
    return runs(lambda: CPU.append(sum(r['cpu_s'] for r in executor.run(p, ranges))), repeat)


def accuracy(n, seed=5):
    base = load_parameters()
    rng = np.random.default_rng(seed)
    ranged = [f for f in dataclasses.fields(GearParameters)
              if f.metadata['plausible'] and f.metadata['plausible'][0]
              < f.metadata['plausible'][1]]
    sets = [base]
    for i in range(n):
        if i % 2:
            sets.append(base.replace(**{f.name: float(rng.uniform(*f.metadata['plausible']))
                                        for f in ranged}))
        else:
            sets.append(base.replace(**{f.name: getattr(base, f.name)
                                        * float(rng.uniform(0.75, 1.25)) for f in ranged}))
    batch = fast_stability.critical_velocities(np.array([model.pack(p) for p in sets]),
                                               params=sets)
    worst, worst_default, found, mismatch = 0.0, 0.0, 0, 0
    for i, p in enumerate(sets):
        ref = stability.critical_velocity(p, xtol_m_s=1e-10)
        ref6 = stability.critical_velocity(p)
        got = batch.result(i)
        if (ref.speed_m_s is None) != (got.speed_m_s is None):
            mismatch += 1
            continue
        if ref.speed_m_s is not None:
            found += 1
            worst = max(worst, abs(got.speed_m_s - ref.speed_m_s))
            worst_default = max(worst_default, abs(got.speed_m_s - ref6.speed_m_s))
    return len(sets), found, mismatch, worst, worst_default, batch.fallbacks


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--quick', action='store_true', help='fewer samples (a smoke run)')
    args = parser.parse_args()
    n_cv = 2000 if args.quick else 20000
    n_td = 100 if args.quick else 1000
    n_big = 10000 if args.quick else 100000
    repeat = 3
    targets = Targets('bench_study')
    print(f'shimmy_ros study benchmark, {os.cpu_count()} cores, load average '
          f'{os.getloadavg()[0]:.2f} (other work on the machine lowers the 2-worker figures)')
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else None

    s_cv = spec(n_cv, CRITICAL)
    s_td = spec(n_td, TIME_DOMAIN)
    base = load_parameters()
    t0 = time.perf_counter()
    with execution.DaskExecutor(workers=2) as ex:
        print(f'LocalCluster of 2 worker processes on 127.0.0.1 started in '
              f'{time.perf_counter() - t0:.2f} s')
        print('serial (this process, one core) and 2 workers, runs interleaved so that both '
              'see the same machine load; chunks sized as shimmy_study does')
        rates = {}
        cases = (('critical velocity + onset mode', s_cv, n_cv),
                 ('10 s run on ISO 8608 C', s_td, n_td))
        for label, s, n in cases:
            serial_t, par_t, serial_cpu, par_cpu = [], [], [], []
            execution.compute_chunk(payload(s), 0, 10)           # compile / load the cache
            chunk = execution.auto_chunk_size(s)
            cluster_rate(ex, s, chunk, 1)                        # warm the workers
            for _ in range(repeat):
                if cores:
                    os.sched_setaffinity(0, {cores[0]})
                serial_t += serial_rate(s, n, 1)
                serial_cpu.append(CPU[-1])
                if cores:
                    os.sched_setaffinity(0, set(cores))
                par_t += cluster_rate(ex, s, chunk, 1)
                par_cpu.append(CPU[-1])
            print(f'\n({"a" if s is s_cv else "b"}) {label}, {n} samples, chunks of {chunk}')
            one = show('serial', serial_t, n)
            show('2 workers', par_t, n)
            ratio = [min(serial_t) / min(par_t), statistics.median(serial_t)
                     / statistics.median(par_t)]
            aim = ' (target >= 1.8x)' if s is s_cv else ''
            print(f'    speed-up {ratio[0]:.2f}x best, {ratio[1]:.2f}x median{aim}; '
                  f'{1e3 / one:.3f} ms a sample serial')
            if s is s_cv:
                targets.check('(a) critical velocities: 2-worker speed-up (medians)', ratio[1],
                              '>=', 1.8, 'serial, interleaved')
            # independent of other load on the machine: CPU seconds per sample in the
            # workers (task thread and their communication) against this process
            cpu_ratio = min(serial_cpu) / min(par_cpu)
            busy = min(par_t)
            print(f'    CPU per sample: serial {1e3 * min(serial_cpu) / n:.3f} ms, in the workers '
                  f'{1e3 * min(par_cpu) / n:.3f} ms -> on 2 free cores {2 * cpu_ratio:.2f}x '
                  f'(workers busy {min(par_cpu) / (2 * busy):.0%} of the best wall time)')
            rates[label] = one
        ref = runs(lambda: [stability.critical_velocity(base) for _ in range(50)], repeat)
        ref_rate = show('reference stability.critical_velocity (serial)', ref, 50)
        print(f'    fast / reference: {rates[cases[0][0]] / ref_rate:.1f}x '
              f'({1e3 / ref_rate:.2f} ms a sample; target >= 4x)')
        targets.check('(a) fast critical velocity / stability.critical_velocity, rate',
                      rates[cases[0][0]] / ref_rate, '>=', 4.0, 'the reference search')

        print('\n(c) scheduler overhead per chunk')
        tiny = from_mapping({'name': 'tiny', 'monte_carlo': {'samples': 400, 'seed': 0,
                                                             'parameters': TOLERANCES},
                             'quantities': [{'spectral_abscissa': {'speeds_m_s': [20.0]}}]})
        compute = statistics.median(runs(lambda: execution.compute_chunk(
            payload(tiny), 0, 1), 20))
        walls = cluster_rate(ex, tiny, 1, repeat)
        per_chunk = [w / 400 - compute / 2 for w in walls]
        print(f'    400 one-sample chunks on 2 workers: {1e3 * min(per_chunk):.2f} ms best, '
              f'{1e3 * statistics.median(per_chunk):.2f} ms median per chunk beyond its '
              f'compute ({1e3 * compute:.2f} ms)')

    print(f'\n(d) {n_big} critical velocities end to end, run_study on 2 workers')
    big = spec(n_big, CRITICAL)
    totals, computes = [], []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            run = execution.run_study(big, Path(tmp) / 'study',
                                      lambda: execution.DaskExecutor(workers=2),
                                      progress=False)
            summary = report.finish(big, run, t0, figures=False)
            totals.append(time.perf_counter() - t0)
            computes.append(run.compute_wall_s)
    print(f'    total {min(totals):.1f} s best, {statistics.median(totals):.1f} s median '
          f'= {statistics.median(totals) * rates[cases[0][0]] / n_big:.2f}x the serial '
          f'compute (target <= 0.75x); computing {min(computes):.1f} s best; chunks of '
          f'{summary["chunks"]["size"]}; fallbacks {summary["critical_velocity_fallbacks"]}')
    if not args.quick:          # 10^4 samples: the cluster's start-up weighs 10x more
        targets.check('(d) run_study on 2 workers, end to end / serial compute (medians)',
                      statistics.median(totals) * rates[cases[0][0]] / n_big, '<=', 0.75,
                      'the serial compute at the rate of (a)')
    p = summary['shimmy_below_reference_speed']
    print(f'    P(shimmy below {p["speed_km_h"]:.0f} km/h) = {p["probability"]:.4f}, 95 % CI '
          f'{p["confidence_interval"][0]:.4f}-{p["confidence_interval"][1]:.4f}')

    print(f'\n(e) accuracy of the fast critical velocity (load average now '
          f'{os.getloadavg()[0]:.2f})')
    n, found, mismatch, worst, worst6, fallbacks = accuracy(100 if args.quick else 400)
    print(f'    {n} sets ({found} with an onset): {mismatch} disagree on found/none; '
          f'max |fast - reference| {worst:.1e} m/s (reference at xtol 1e-10), {worst6:.1e} m/s '
          f'(at its default xtol 1e-6); {fallbacks} fallbacks')
    targets.check('(e) sets where fast and reference disagree on found / none', mismatch, '==',
                  0)
    return targets.report()


if __name__ == '__main__':
    logging.getLogger('distributed').setLevel(logging.ERROR)
    sys.exit(main())
