#!/usr/bin/env python3
"""Benchmark of the offline tools against file length, measured side by side in one run.

For runs of 1, 5 and 10 minutes of simulated time at 1 kHz (15 m/s, flat runway, the
paper's 0.001 rad disturbance; three messages a period: gear_states, tire_wrench, /clock):

(a) ``shimmy_simulate`` writing the run file: times real time, for the whole process
    (imports and compiled-code cache included) and for the run itself (in this process,
    after a warm-up). Target: >= 200x real time.
(b) ``shimmy_resimulate`` of that file (same measures). Target: >= 200x real time.
(c) ``shimmy_report`` of that file: wall time and peak resident memory of the whole
    process, and the streamed report alone (``summarize_file``, in this process) beside its
    peer, a bare scan of the same file (every chunk read and decompressed, nothing decoded).
(d) ``shimmy_report``'s peak memory on runs of ``--memory-minutes`` (default 10 and 60).

Targets, as ratios (medians): simulate and resimulate runs >= 200x real time (the whole
process too at 10 minutes and longer); the report <= 3x the bare scan of its file; its cost
per minute at the longest run <= 1.2x that at the shortest (linear), its peak memory there
<= 1.2x (flat); (d) the peak memory at the longest <= 1.2x that at the shortest, and
<= 300 MB. Exits 1 when a target is missed (printed).

Each figure: min and median of --repeat runs (default 3). Timings on a shared machine are
indicative; run on an idle one for the record.

Run: python bench/bench_offline.py [--minutes 1 5 10] [--repeat 3] [--memory-minutes 10 60]
[--keep DIR]
"""

import argparse
from pathlib import Path
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import REPO  # noqa: E402 (before numpy: one thread per process)
from targets import Targets  # noqa: E402

from shimmy_ros.core.analysis import run_report  # noqa: E402
from shimmy_ros.core.formats.mcap_io import read_run, RunScan  # noqa: E402
from shimmy_ros.core.run.replay import resimulate  # noqa: E402
from shimmy_ros.tools import simulate_cli  # noqa: E402

SIMULATE_TARGET_X = 200.0
#: the streamed report against a bare scan of the same file
REPORT_TARGET_RATIO = 3.0
#: longest against shortest run: report cost per minute, report peak memory
FLAT_RATIO = 1.2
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


def bare_scan(path):
    """Every chunk of the file read and decompressed, nothing decoded: the report's floor."""
    return sum(1 for _ in RunScan(path).batches())


def memory_part(minutes, work, targets):
    """(d): shimmy_report's peak memory on runs of these lengths, one file at a time."""
    peaks = []
    for m in minutes:
        path = work / f'memory_{m:g}min.mcap'
        path.unlink(missing_ok=True)
        assert simulate_cli.main(['--speed', '15', '--duration', str(60.0 * m), '--quiet',
                                  '-o', str(path)]) == 0
        size = path.stat().st_size / 1e6
        wall, mb = child(['shimmy_ros.tools.report_cli', str(path)])
        path.unlink()
        peaks.append(mb)
        print(f'(d) report of a {m:g}-minute run ({size:.0f} MB): peak memory {mb:.1f} MB, '
              f'{wall:.1f} s')
    if len(peaks) >= 2:
        targets.check(f'(d) report peak memory, {minutes[-1]:g} / {minutes[0]:g} min',
                      peaks[-1] / peaks[0], '<=', FLAT_RATIO, f'the {minutes[0]:g}-minute run')
        targets.check(f'(d) report peak memory at {minutes[-1]:g} min, MB', peaks[-1], '<=',
                      REPORT_TARGET_MB)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--minutes', type=float, nargs='+', default=[1.0, 5.0, 10.0])
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--memory-minutes', type=float, nargs='*', default=[10.0, 60.0],
                        help='run lengths of (d), shortest first (none: skip it)')
    parser.add_argument('--keep', type=Path, help='keep the run files in this directory')
    args = parser.parse_args()
    targets = Targets('bench_offline')
    work = Path(args.keep or tempfile.mkdtemp(prefix='shimmy_bench_'))
    work.mkdir(parents=True, exist_ok=True)
    # warm-up: compiled-code cache and first imports, not measured
    warm = work / 'warm.mcap'
    warm.unlink(missing_ok=True)
    simulate_cli.main(['--duration', '1', '-o', str(warm), '--quiet'])
    run_report.summarize_file(warm)
    rows = []
    for minutes in args.minutes:
        seconds = 60.0 * minutes
        sim_proc, sim_run, resim_proc, resim_run, rep_proc, rep_mb, rep_read, scans = \
            [], [], [], [], [], [], [], []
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
            bare_scan(path)
            scans.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            run_report.summarize_file(path)
            rep_read.append(time.perf_counter() - t0)
        size = path.stat().st_size / 1e6
        rows.append((minutes, seconds, size, sim_proc, sim_run, resim_proc, resim_run,
                     rep_proc, rep_mb, rep_read, scans))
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
            ('report, process', 7, 's', ''),
            ('report peak memory', 8, 'MB', f'flat: <= {FLAT_RATIO:g}x'),
            ('report, read+analyse', 9, 's', f'<= {REPORT_TARGET_RATIO:g}x the scan'),
            ('bare scan of the file', 10, 's', 'the peer')):
        print(f'{label:24s}' + ''.join(
            f'{stats(r[index])[0]:9.2f} /{stats(r[index])[1]:7.2f} {unit:3s}' for r in rows)
            + f'   {target}')
    print('report read, s per min  ' + ''.join(
        f'{stats(r[9])[0] / r[0]:9.3f} /{stats(r[9])[1] / r[0]:7.3f}    ' for r in rows)
        + f'   flat (<= {FLAT_RATIO:g}x) = linear')
    for r in rows:
        med = statistics.median
        for label, index in (('simulate', 4), ('resimulate', 6)):
            targets.check(f'{label}, run, {r[0]:g} min: x real time', r[1] / med(r[index]),
                          '>=', SIMULATE_TARGET_X, 'real time')
            if r[0] >= 10:
                targets.check(f'{label}, whole process, {r[0]:g} min: x real time',
                              r[1] / med(r[index - 1]), '>=', SIMULATE_TARGET_X, 'real time')
        targets.check(f'report / bare scan, {r[0]:g} min', med(r[9]) / med(r[10]), '<=',
                      REPORT_TARGET_RATIO, 'the bare scan of the file')
    if len(rows) >= 2:
        first, last = rows[0], rows[-1]
        med = statistics.median
        targets.check(f'report cost per minute, {last[0]:g} / {first[0]:g} min',
                      (med(last[9]) / last[0]) / (med(first[9]) / first[0]), '<=', FLAT_RATIO,
                      f'the {first[0]:g}-minute run')
        targets.check(f'report peak memory, {last[0]:g} / {first[0]:g} min',
                      med(last[8]) / med(first[8]), '<=', FLAT_RATIO,
                      f'the {first[0]:g}-minute run')
    if args.memory_minutes:
        memory_part(sorted(args.memory_minutes), work, targets)
    if not args.keep:
        shutil.rmtree(work)
    return targets.report()


if __name__ == '__main__':
    sys.exit(main())
