#!/usr/bin/env python3
"""The RK4 step of the gear model against its compiled floor, measured side by side.

The floor is ``bench/floor/gear_rk4.c``: a C transcription of the same step (same
operations in the same order), compiled here with ``gcc -O3 -ffp-contract=off``. For each
case the bench checks that both give the same bits, then times n steps of each
(interleaved, min and median of the repeats) and prints ns per step and the ratio.

Cases: the default gear (saturating tire) on a flat runway at 15 m/s and on an ISO 8608
class C runway at 25 m/s (a limit cycle), the paper's cubic law at 15 m/s, the default
gear at 25 m/s with an external strut-axis moment (an actuator's input); and a decaying
run whose states are already tiny (scaled to 1e-305), which without the flush of
``integrate.FLUSH_BELOW`` turns subnormal: the C floor is built twice, with and without
the flush, to show what the flush saves. Targets: project step within 1.5x of the floor in
every case, with the same bits; a tiny-state step costs at most 1.2x a normal one. The project's
and the floor's runs alternate (project, C, C, project, ...), so that a change of the
machine's speed during the run falls on both.

Exits 1 when a target is missed (printed). Run: python bench/bench_floor.py [--steps N]
[--repeat R]
"""

import os

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('NUMBA_NUM_THREADS', '1')

import argparse  # noqa: E402, I100 (os first: thread settings precede numpy)
import ctypes  # noqa: E402
from pathlib import Path  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from targets import Targets  # noqa: E402, I100

from shimmy_ros.core.fmu import build as fmu_build  # noqa: E402
from shimmy_ros.core.physics import integrate, model, runway  # noqa: E402
from shimmy_ros.core.physics.parameters import load_parameters  # noqa: E402

SOURCE = Path(__file__).resolve().parent / 'floor' / 'gear_rk4.c'
RATIO_TARGET = 1.5
DT = 1e-3


def build_floor(directory: Path, flush_below: float) -> ctypes.CDLL:
    """Compile the C floor with the model's layout; returns the loaded library."""
    tag = 'flush' if flush_below else 'noflush'
    work = directory / tag
    work.mkdir()
    (work / 'layout.h').write_text(fmu_build.layout_header(flush_below))
    lib = work / f'gear_rk4_{tag}.so'
    subprocess.run(['gcc', '-O3', '-ffp-contract=off', '-fPIC', '-shared', '-I', str(work),
                    '-I', str(fmu_build.C_DIR), '-o', str(lib), str(SOURCE), '-lm'],
                   check=True)
    so = ctypes.CDLL(str(lib))
    dbl, i64 = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int64)
    so.gear_integrate.argtypes = [dbl, dbl, dbl, dbl, ctypes.c_int64, ctypes.c_double, dbl,
                                  dbl, dbl, ctypes.c_int64, i64, dbl, ctypes.c_int64, i64]
    so.gear_integrate.restype = ctypes.c_int
    return so


def _ptr(a, kind=ctypes.c_double):
    return a.ctypes.data_as(ctypes.POINTER(kind))


def run_c(so, x0, speeds, c, profile, moments):
    """n steps of the floor; returns (state, distance, status, steps done)."""
    x = np.array(x0, dtype=float)
    s = np.zeros(1)
    done = np.zeros(1, dtype=np.int64)
    idx = np.ascontiguousarray(integrate._LIMIT_INDEX)
    val = np.ascontiguousarray(integrate._LIMIT_VALUE)
    ps, pz = profile.distance_m, profile.elevation_m
    status = so.gear_integrate(_ptr(x), _ptr(s), _ptr(speeds), _ptr(moments), speeds.size,
                               DT, _ptr(c),
                               _ptr(ps), _ptr(pz), ps.size, _ptr(idx, ctypes.c_int64),
                               _ptr(val), idx.size, _ptr(done, ctypes.c_int64))
    return x, float(s[0]), status, int(done[0])


def run_project(x0, speeds, c, profile, moments):
    """n steps of the project's compiled integrator (one record at the end)."""
    seg = integrate.integrate(x0, 0.0, speeds, DT, c, profile, record_every=speeds.size,
                              moments_nm=moments)
    return seg.state, seg.distance_end_m, int(seg.status), seg.steps_done


def interleaved(first, second, repeat):
    """Times of ``repeat`` runs of each, alternating (AB BA AB ...): (first's, second's)."""
    times = ([], [])
    for k in range(repeat):
        order = (0, 1) if k % 2 == 0 else (1, 0)
        for which in order:
            t0 = time.perf_counter()
            (first, second)[which]()
            times[which].append(time.perf_counter() - t0)
    return times


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--steps', type=int, default=200_000, help='steps per timed run')
    parser.add_argument('--repeat', type=int, default=5, help='timed runs per case (>= 3)')
    args = parser.parse_args()
    targets = Targets('bench_floor')
    gear = load_parameters()
    x_small = np.zeros(model.N_STATES)
    x_small[model.State.PSI] = 1e-3
    x_mixed = np.array([1e-3, 0.02, 1e-4, 3e-3, 1e-5, 2e-3, 1e-5, 1e-3, 5e-4])
    cases = [
        ('default gear, flat, 15 m/s', gear, runway.flat(), 15.0, x_small),
        ('default gear, ISO C, 25 m/s (limit cycle)', gear, runway.iso8608('C', 7, 6000.0),
         25.0, x_small),
        ('paper_cubic, flat, 15 m/s', gear.replace(tire_law='paper_cubic'), runway.flat(),
         15.0, x_small),
        ('decaying, states at 1e-305', gear, runway.flat(), 15.0, x_mixed * 1e-302),
        ('default gear, 25 m/s, strut moment 3 sin(60 t)', gear, runway.flat(), 25.0,
         x_small),
    ]
    with tempfile.TemporaryDirectory() as tmp:
        floor = build_floor(Path(tmp), integrate.FLUSH_BELOW)
        no_flush = build_floor(Path(tmp), 0.0)
        print(f'RK4 step of the gear model, {args.steps} steps a run, {args.repeat} runs '
              f'(ns per step: min / median)')
        print(f'{"case":44s} {"project":>17s} {"C floor":>17s} {"ratio":>6s} '
              f'{"target":>6s}  same bits')
        normal_ns = None
        for label, params, profile, speed, x0 in cases:
            c = model.pack(params)
            speeds = np.full(args.steps, speed)
            moments = np.zeros(args.steps)
            if 'moment' in label:        # an actuator's moment, held over each step
                moments = 3.0 * np.sin(60.0 * DT * np.arange(args.steps))
            run_project(x0, speeds[:10], c, profile, moments[:10])   # compile / load
            a = run_project(x0, speeds, c, profile, moments)
            b = run_c(floor, x0, speeds, c, profile, moments)
            same = bool(np.array_equal(a[0], b[0]) and a[1:] == b[1:])
            tp, tc = interleaved(lambda: run_project(x0, speeds, c, profile, moments),
                                 lambda: run_c(floor, x0, speeds, c, profile, moments),
                                 args.repeat)
            ns = [1e9 * min(t) / args.steps for t in (tp, tc)]
            med = [1e9 * statistics.median(t) / args.steps for t in (tp, tc)]
            ratio = ns[0] / ns[1]
            print(f'{label:44s} {ns[0]:7.1f} / {med[0]:7.1f} {ns[1]:7.1f} / {med[1]:7.1f} '
                  f'{ratio:6.2f} {RATIO_TARGET:6.2f}  {"yes" if same else "NO"}')
            targets.check(f'{label}: project / C floor, ns per step', ratio, '<=',
                          RATIO_TARGET, 'the C floor')
            targets.check(f'{label}: same bits as the C floor', float(same), '==', 1.0)
            if normal_ns is None:
                normal_ns = ns[0]
        c = model.pack(gear)
        x0 = x_mixed * 1e-302
        speeds = np.full(args.steps, 15.0)
        zero = np.zeros(args.steps)
        t_nf, t_p = interleaved(lambda: run_c(no_flush, x0, speeds, c, runway.flat(), zero),
                                lambda: run_project(x0, speeds, c, runway.flat(), zero),
                                args.repeat)
        nf = 1e9 * min(t_nf) / args.steps
        fl = 1e9 * min(t_p) / args.steps
        print(f'tiny states (1e-305): project with flush {fl:.1f} ns/step = '
              f'{fl / normal_ns:.2f}x a normal step (target <= 1.2x); C floor without the '
              f'flush {nf:.1f} ns/step = {nf / normal_ns:.1f}x')
        targets.check('tiny states: project step / normal project step', fl / normal_ns, '<=',
                      1.2, "the first case's step")
    return targets.report()


if __name__ == '__main__':
    sys.exit(main())
