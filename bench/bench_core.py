#!/usr/bin/env python3
"""Benchmark of the model core, measured side by side in one run on one core.

(a) 60 s of the paper's case (flat runway, psi0 = 0.001 rad, just below the critical
    velocity) with 1 kHz output: fixed-step RK4 against scipy's solve_ivp (RK45) tuned to
    reach the same accuracy, both measured as max |psi| error against a DOP853 reference at
    rtol 1e-12 (atol 1e-14). Targets: >= 100x faster than real time, >= 2x faster than solve_ivp.
(b) one critical-velocity search, against its peer: the naive search, eigenvalues of the
    Jacobian at 100 speeds from 0.5 to 100 m/s (1 m/s resolution, coarser than the search's).
    Target: <= 4x the naive scan (was <= 20 ms; 1.8x measured under load: the old
    target's margin, 20 / 3.9 ms, kept roughly).
(c) a sweep of 1000 runs of 10 s (1000 speeds), against looping solve_ivp at the accuracy of
    (a), measured on a subset and scaled (or all with --full). Target: >= 45x (was <= 5 s;
    README 2.0 s at 112x: the same margin).

Exits 1 when a target is missed (printed). ``--quick``: 10 s in (a) and 100 runs in (c), the
same targets (a check that it runs, on a loaded machine).

Run: python bench/bench_core.py [--full | --quick]
"""

import os

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('NUMBA_NUM_THREADS', '1')

import argparse  # noqa: E402, I100 (os first: thread settings precede numpy)
from pathlib import Path  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from targets import Targets  # noqa: E402, I100

from shimmy_ros.core.analysis import stability  # noqa: E402
from shimmy_ros.core.physics import model  # noqa: E402
from shimmy_ros.core.physics.integrate import Simulator  # noqa: E402
from shimmy_ros.core.physics.model import RUNAWAY_LIMITS, State  # noqa: E402
from shimmy_ros.core.physics.parameters import load_parameters  # noqa: E402

DT = 1e-3


def rk4_run(params, speed, duration, record_every=1):
    sim = Simulator(params, dt_s=DT)
    sim.disturb(1e-3)
    seg = sim.advance(int(round(duration / DT)), speed, record_every=record_every)
    return seg.states[:, State.PSI]


def _runaway(t, x):
    # the same stop as the fixed-step integrator's: |psi| beyond the model's range
    return abs(x[State.PSI]) - RUNAWAY_LIMITS[State.PSI]


_runaway.terminal = True


def ivp_run(params, speed, duration, method, rtol, atol):
    c = model.pack(params)
    x0 = np.zeros(9)
    x0[State.PSI] = 1e-3
    t_eval = np.arange(1, int(round(duration / DT)) + 1) * DT
    sol = solve_ivp(lambda t, x: model.rhs(x, speed, 0.0, 0.0, c), (0.0, duration), x0,
                    method=method, rtol=rtol, atol=atol, t_eval=t_eval, events=_runaway)
    return sol.y[State.PSI]


def timed(fn, repeat=3):
    best = float('inf')
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--full', action='store_true',
                        help='run solve_ivp on all 1000 sweep runs instead of a subset')
    parser.add_argument('--quick', action='store_true',
                        help='10 s in (a), 100 runs in (c): a short check, same targets')
    args = parser.parse_args()
    targets = Targets('bench_core')
    if hasattr(os, 'sched_setaffinity'):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    params = load_parameters()
    vc = stability.critical_velocity(params).speed_m_s
    speed = round(vc - 0.9, 1)
    print(f'shimmy_ros core benchmark (one core), critical velocity {vc:.3f} m/s')

    t0 = time.perf_counter()
    rk4_run(params, speed, 0.01)
    print(f'  numba warm-up (first call, compiled or loaded from cache): '
          f'{time.perf_counter() - t0:.2f} s')

    # (a) --------------------------------------------------------------------------
    duration = 10.0 if args.quick else 60.0
    print(f'\n(a) {duration:g} s at {speed} m/s, psi0 = 1 mrad, 1 kHz output')
    t_ref, ref = timed(lambda: ivp_run(params, speed, duration, 'DOP853', 1e-12, 1e-14), 1)
    t_rk4, psi_rk4 = timed(lambda: rk4_run(params, speed, duration))
    err_rk4 = float(np.max(np.abs(psi_rk4 - ref)))
    print(f'    reference DOP853 rtol 1e-12, atol 1e-14: {t_ref:.2f} s')
    print(f'    RK4 dt = 1 ms:  {t_rk4 * 1e3:8.1f} ms  max|psi err| {err_rk4:.2e} rad  '
          f'-> {duration / t_rk4:7.0f}x real time (target >= 100x)')
    chosen = None
    for rtol in (1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 1e-9):
        psi = ivp_run(params, speed, duration, 'RK45', rtol, rtol * 1e-3)
        err = float(np.max(np.abs(psi - ref)))
        if err <= err_rk4:
            chosen = (rtol, err)
            break
    rtol, err_ivp = chosen
    t_ivp, _ = timed(lambda: ivp_run(params, speed, duration, 'RK45', rtol, rtol * 1e-3))
    print(f'    solve_ivp RK45 rtol {rtol:.0e} (loosest reaching it): {t_ivp * 1e3:8.1f} ms  '
          f'max|psi err| {err_ivp:.2e} rad')
    print(f'    ratio solve_ivp / RK4: {t_ivp / t_rk4:.1f}x (target >= 2x)')
    targets.check(f'(a) RK4 {duration:g} s run, x real time', duration / t_rk4, '>=', 100.0,
                  'real time')
    targets.check('(a) solve_ivp RK45 / RK4 at the same accuracy', t_ivp / t_rk4, '>=', 2.0,
                  'the RK4 run')

    # (b) --------------------------------------------------------------------------
    times = []
    for _ in range(50):
        t0 = time.perf_counter()
        stability.critical_velocity(params)
        times.append(time.perf_counter() - t0)
    c = model.pack(params)
    scan = []
    for _ in range(10):
        t0 = time.perf_counter()
        for v in np.linspace(0.5, 100.0, 100):
            np.linalg.eigvals(model.jacobian(float(v), c))
        scan.append(time.perf_counter() - t0)
    ratio = statistics.median(times) / statistics.median(scan)
    print(f'\n(b) critical velocity search: median {statistics.median(times) * 1e3:.2f} ms, '
          f'max {max(times) * 1e3:.2f} ms over 50; the naive scan (eigenvalues at 100 speeds) '
          f'median {statistics.median(scan) * 1e3:.2f} ms over 10: ratio {ratio:.2f} '
          f'(target <= 4)')
    targets.check('(b) critical velocity search / naive 100-speed scan', ratio, '<=', 4.0,
                  'the scan')

    # (c) --------------------------------------------------------------------------
    speeds = np.linspace(5.0, 40.0, 100 if args.quick else 1000)
    t0 = time.perf_counter()
    peaks = [float(np.max(np.abs(rk4_run(params, v, 10.0, record_every=10)))) for v in speeds]
    t_sweep = time.perf_counter() - t0
    subset = speeds if args.full else speeds[:: len(speeds) // 20]
    t0 = time.perf_counter()
    for v in subset:
        ivp_run(params, float(v), 10.0, 'RK45', rtol, rtol * 1e-3)
    t_ivp_subset = time.perf_counter() - t0
    t_ivp_all = t_ivp_subset * len(speeds) / len(subset)
    print(f'\n(c) sweep of {len(speeds)} runs x 10 s (RK4, 1 ms; runs that leave the model '
          f'range stop there, in both solvers): {t_sweep:.2f} s; '
          f'{len(peaks)} peaks computed')
    how = 'measured' if args.full else f'scaled from {len(subset)} runs'
    print(f'    looping solve_ivp RK45 rtol {rtol:.0e}: {t_ivp_all:.1f} s ({how}) '
          f'-> ratio {t_ivp_all / t_sweep:.1f}x (target >= 45x)')
    targets.check(f'(c) looping solve_ivp / RK4 sweep of {len(speeds)} runs',
                  t_ivp_all / t_sweep, '>=', 45.0, 'the RK4 sweep')
    return targets.report()


if __name__ == '__main__':
    sys.exit(main())
