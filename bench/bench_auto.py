#!/usr/bin/env python3
"""Benchmark: our continuation beside AUTO-07p's on the same branches, and their agreement.

For each case of ``scripts/run_auto.py`` (paper cubic and Magic Formula tires, dry friction
of 1 and 3 N m on the default gear), the same continuation by both codes: straight rolling
to its Hopf point, then the branch of limit cycles up to the case's top speed with its
folds and torus points located. Ours is ``limit_cycles.continue_branch`` (shooting with RK4,
pseudo-arclength); AUTO's is its equilibrium run and its periodic run (orthogonal
collocation, 40 mesh intervals of 4 points). Timed as CPU time (the machine may be shared;
AUTO's is its processes' CPU time), min of --repeat runs after a warm-up; wall-clock times
are printed beside.

Target: ours at most TARGET_RATIO times AUTO's CPU time on every case. Prints the
agreement table (quantity, ours, AUTO's, relative difference; ``--markdown`` for the form
of docs/auto_oracle.md). Exits 1 when a target is missed (naming it), 2 when AUTO-07p or
gfortran is not installed. Run: python bench/bench_auto.py [--repeat N] [--markdown]
"""

import os

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('NUMBA_NUM_THREADS', '1')

import argparse  # noqa: E402, I100 (os first: thread settings precede numpy)
import importlib.util  # noqa: E402
from pathlib import Path  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from shimmy_ros.core.analysis import limit_cycles  # noqa: E402
from shimmy_ros.core.physics.parameters import load_parameters  # noqa: E402

#: Our continuation may take at most this many times AUTO's CPU time, per case.
TARGET_RATIO = 2.0


def _runner():
    spec = importlib.util.spec_from_file_location('run_auto', REPO / 'scripts' / 'run_auto.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _ours(params, limit):
    t0, c0 = time.perf_counter(), time.process_time()
    branch = limit_cycles.continue_branch(params, limit)
    return branch, time.perf_counter() - t0, time.process_time() - c0


def comparison_rows(name, params, branch, auto):
    """(quantity, ours, AUTO's) of a case: Hopf, folds, torus points, cycle amplitudes."""
    rows = [(f'{name}: Hopf speed, m/s', branch.hopf.speed_m_s, auto['hopf']['speed_m_s']),
            (f'{name}: Hopf frequency, Hz', branch.hopf.frequency_hz,
             auto['hopf']['frequency_hz'])]
    for ours, theirs in zip(branch.folds, auto['folds']):
        rows.append((f'{name}: fold speed, m/s', ours.speed_m_s, theirs['speed_m_s']))
        rows.append((f'{name}: fold psi amplitude, rad', ours.psi_amplitude_rad,
                     theirs['psi_amplitude_rad']))
    tori = [c for c in branch.changes if c.kind == 'torus']
    for ours, theirs in zip(tori, auto['torus']):
        rows.append((f'{name}: torus speed, m/s', ours.speed_m_s, theirs['speed_m_s']))
    if branch.folds:
        low = branch.lowest_stable_speed_m_s
        rows.append((f'{name}: sustained shimmy from, m/s', low,
                     min(c['speed_m_s'] for c in auto['folds'])))
    for cyc in auto['cycles']:
        ours = [c for c in limit_cycles.cycles_at(params, branch, [cyc['speed_m_s']])
                if c.stable == cyc['stable']]
        mine = min(ours, key=lambda c: abs(c.psi_amplitude_rad - cyc['psi_amplitude_rad']),
                   default=None)
        rows.append((f'{name}: psi amplitude at {cyc["speed_m_s"]:.3f} m/s '
                     f'({"stable" if cyc["stable"] else "unstable"}), rad',
                     mine.psi_amplitude_rad if mine else float('nan'),
                     cyc['psi_amplitude_rad']))
        FREQUENCIES.append((mine.frequency_hz if mine else float('nan'), cyc['frequency_hz']))
    return rows


#: (ours, AUTO's) frequency of every compared cycle, Hz (filled by comparison_rows)
FREQUENCIES = []


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=3, help='timed runs per item (>= 1)')
    parser.add_argument('--markdown', action='store_true',
                        help='print the agreement table as Markdown')
    args = parser.parse_args(argv)
    run_auto = _runner()
    if not run_auto.available():
        print('bench_auto: AUTO-07p or gfortran is not installed '
              '(apt-get install -y auto-07p gfortran)', file=sys.stderr)
        return 2
    repeat = max(1, args.repeat)
    gear = load_parameters()
    failures, table = [], []
    print(f'{run_auto.auto_version()}; CPU time, min of {repeat} runs after a warm-up '
          f'(wall clock in brackets); target: ours <= {TARGET_RATIO:g} x AUTO')
    print(f'  {"case":18s} {"top m/s":>7s} {"ours s":>16s} {"AUTO s":>16s} {"ratio":>6s}  '
          f'points ours / AUTO')
    with tempfile.TemporaryDirectory(prefix='bench_auto_') as tmp:
        exe = run_auto._link(Path(tmp))
        for name, case in run_auto.CASES.items():
            params = gear.replace(**case['overrides'])
            limit = case['speed_limit_m_s']
            _ours(params, limit)
            auto = run_auto.run_case(name, exe, Path(tmp))
            ours = [_ours(params, limit) for _ in range(repeat)]
            theirs = [run_auto.run_case(name, exe, Path(tmp)) for _ in range(repeat)]
            branch, wall, cpu = min(ours, key=lambda r: r[2])
            best = min(theirs, key=lambda r: r['cpu_s'])
            ratio = cpu / max(best['cpu_s'], 1e-9)
            print(f'  {name:18s} {limit:7.0f} {cpu:7.2f} ({wall:6.2f}) '
                  f'{best["cpu_s"]:7.2f} ({best["time_s"]:6.2f}) {ratio:6.2f}  '
                  f'{len(branch.cycles)} / {auto["branch_points"]}')
            if ratio > TARGET_RATIO:
                failures.append(f'{name}: ours {cpu:.2f} s CPU is {ratio:.1f} x AUTO '
                                f'{best["cpu_s"]:.2f} s (target <= {TARGET_RATIO:g} x)')
            table += comparison_rows(name, params, branch, auto)
    worst = max(abs(o - a) / abs(a) for _, o, a in table)
    worst_f = max(abs(o - a) / abs(a) for o, a in FREQUENCIES)
    print(f'agreement with AUTO: {len(table)} quantities, largest relative difference '
          f'{worst:.2e}; frequencies of the {len(FREQUENCIES)} cycles: {worst_f:.2e}')
    if args.markdown:
        print('| quantity | ours | AUTO-07p | relative difference |')
        print('|---|---|---|---|')
    for quantity, o, a in table:
        rel = abs(o - a) / abs(a)
        if args.markdown:
            print(f'| {quantity} | {o:.6g} | {a:.6g} | {rel:.1e} |')
        else:
            print(f'  {quantity:58s} {o:12.6g} {a:12.6g} {rel:9.1e}')
    for text in failures:
        print(f'MISSED {text}')
    return 1 if failures else 0


if __name__ == '__main__':
    sys.exit(main())
