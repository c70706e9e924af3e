#!/usr/bin/env python3
"""Benchmark of the offline tools against file length, measured side by side in one run.

For runs of 1, 5 and 10 minutes of simulated time at 1 kHz (15 m/s, flat runway, the
paper's 0.001 rad disturbance; three messages a period: gear_states, tire_wrench, /clock):

(a) ``shimmy_simulate`` writing the run file: times real time, for the whole process
    (imports and compiled-code cache included) and for the run itself (in this process,
    after a warm-up). Target: >= 200x real time.
(b) ``shimmy_resimulate`` of that file (same measures). Target: >= 200x real time.
(c) ``shimmy_report`` of that file: wall time and peak resident memory of the whole
    process, and the streamed read alone (in this process). Targets at 10 minutes:
    <= 3 s and < 300 MB; cost linear in the file length (the per-minute figures stay flat).

Each figure: min and median of --repeat runs (default 3). Timings on a shared machine are
indicative; run on an idle one for the record.

Run: python bench/bench_offline.py [--minutes 1 5 10] [--repeat 3] [--keep DIR]
"""

import os

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('NUMBA_NUM_THREADS', '1')

import argparse  # noqa: E402, I100 (os first: thread settings precede numpy)
from pathlib import Path  # noqa: E402
import shutil  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from shimmy_ros.core.analysis import run_report  # noqa: E402
from shimmy_ros.core.formats.mcap_io import read_run  # noqa: E402
from shimmy_ros.core.run.replay import resimulate  # noqa: E402
from shimmy_ros.tools import simulate_cli  # noqa: E402

SIMULATE_TARGET_X = 200.0
REPORT_TARGET_S = 3.0
REPORT_TARGET_MB = 300.0


#: Runs a tool module and reports its own peak resident memory (VmHWM of its address space
#: after exec). ``ru_maxrss`` of a child is not that: Linux carries over the high-water
#: mark of the address space the child had before exec, a copy of this (large) process.
PEAK_WRAPPER = """
import runpy, sys
sys.argv = sys.argv[1:]
try:
    runpy.run_module(sys.argv[0], run_name='__main__', alter_sys=True)
finally:
    with open('/proc/self/status') as status:
        peak = [line.split()[1] for line in status if line.startswith('VmHWM:')][0]
    sys.stderr.write(f'\\nPEAK_KB {peak}\\n')
"""


def child(args):
    """(wall s, peak resident MB) of a tool run as its own process."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, '-c', PEAK_WRAPPER] + args, cwd=REPO,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    wall = time.perf_counter() - t0
    err = proc.stderr.decode(errors='replace')
    if proc.returncode != 0:
        raise SystemExit(f'{" ".join(args)} failed: {err[-500:]}')
    return wall, int(err.rsplit('PEAK_KB ', 1)[1].split()[0]) / 1024.0


def stats(values):
    return min(values), statistics.median(values)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--minutes', type=float, nargs='+', default=[1.0, 5.0, 10.0])
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--keep', type=Path, help='keep the run files in this directory')
    args = parser.parse_args()
    work = Path(args.keep or tempfile.mkdtemp(prefix='shimmy_bench_'))
    work.mkdir(parents=True, exist_ok=True)
    # warm-up: compiled-code cache and first imports, not measured
    warm = work / 'warm.mcap'
    warm.unlink(missing_ok=True)
    simulate_cli.main(['--duration', '1', '-o', str(warm), '--quiet'])
    run_report.load_series(warm)
    rows = []
    for minutes in args.minutes:
        seconds = 60.0 * minutes
        sim_proc, sim_run, resim_proc, resim_run, rep_proc, rep_mb, rep_read = \
            [], [], [], [], [], [], []
        path = work / f'run_{minutes:g}min.mcap'
        for k in range(args.repeat):
            for p in (path, work / 'again.mcap'):
                p.unlink(missing_ok=True)
            sim = ['--speed', '15', '--duration', str(seconds), '--quiet', '-o', str(path)]
            sim_proc.append(child(['shimmy_ros.tools.simulate_cli'] + sim)[0])
            path.unlink()
            t0 = time.perf_counter()
            assert simulate_cli.main(sim) == 0
            sim_run.append(time.perf_counter() - t0)
            resim_proc.append(child(['shimmy_ros.tools.resimulate_cli', str(path), '-o',
                                     str(work / 'again.mcap'), '--quiet'])[0])
            (work / 'again.mcap').unlink()
            t0 = time.perf_counter()
            resimulate(read_run(path, keep=lambda c: False), work / 'again.mcap',
                       progress=False)
            resim_run.append(time.perf_counter() - t0)
            wall, mb = child(['shimmy_ros.tools.report_cli', str(path)])
            rep_proc.append(wall)
            rep_mb.append(mb)
            t0 = time.perf_counter()
            run_report.summarize(run_report.load_series(path))
            rep_read.append(time.perf_counter() - t0)
        size = path.stat().st_size / 1e6
        rows.append((minutes, seconds, size, sim_proc, sim_run, resim_proc, resim_run,
                     rep_proc, rep_mb, rep_read))
        print(f'measured {minutes:g} min ({size:.1f} MB)', file=sys.stderr, flush=True)

    def x(seconds, values):
        lo, med = stats(values)
        return f'{seconds / lo:7.0f}x /{seconds / med:5.0f}x'
    print(f'offline tools at 1 kHz, min / median of {args.repeat} runs '
          f'(figures as max / median for "x real time")')
    print('                        ' + ''.join(f'{m:>10g} min         ' for m, *_ in rows)
          + 'target')
    print('file size, MB           ' + ''.join(f'{r[2]:10.1f}           ' for r in rows))
    for label, index, target in (('simulate, process', 3, f'>= {SIMULATE_TARGET_X:g}x'),
                                 ('simulate, run', 4, f'>= {SIMULATE_TARGET_X:g}x'),
                                 ('resimulate, process', 5, f'>= {SIMULATE_TARGET_X:g}x'),
                                 ('resimulate, run', 6, f'>= {SIMULATE_TARGET_X:g}x')):
        print(f'{label:24s}' + ''.join(f'{x(r[1], r[index]):>21s}' for r in rows)
              + f'   {target}')
    for label, index, unit, target in (
            ('report, process', 7, 's', f'<= {REPORT_TARGET_S:g} s at 10 min'),
            ('report peak memory', 8, 'MB', f'< {REPORT_TARGET_MB:g} MB at 10 min'),
            ('report, read+analyse', 9, 's', 'linear in length')):
        print(f'{label:24s}' + ''.join(
            f'{stats(r[index])[0]:9.2f} /{stats(r[index])[1]:7.2f} {unit:3s}' for r in rows)
            + f'   {target}')
    print('report read, s per min  ' + ''.join(
        f'{stats(r[9])[0] / r[0]:9.3f} /{stats(r[9])[1] / r[0]:7.3f}    ' for r in rows)
        + '   flat = linear')
    if not args.keep:
        shutil.rmtree(work)
    return 0


if __name__ == '__main__':
    sys.exit(main())
