"""shimmy_report: analyse run files (MCAP) and report the shimmy of each run.

Per run: speed range, peak shimmy angle, growth rate and dominant frequency of the shimmy
mode, the onset of self-excited growth beside the analysed critical velocity (closed loop
when the run's controller closed it), the settled limit cycle (amplitude and frequency) of
a run that ends in sustained shimmy, the verdict (docs/verdicts.md), and for a run with an
actuator in the loop its commanded moment (peak, rms; plotted next to psi with the applied
one). Optionally writes a JSON or CSV summary, PNG plots (runs overlaid), and a comparison
of two runs.
"""

import argparse
import csv
import functools
import json
import math
from pathlib import Path
import sys

from shimmy_ros.core.analysis import run_report
from shimmy_ros.tools.common import (
    EXIT_REFUSED, number, numbers, Parser, run_tool, say, warner)

PROG = 'shimmy_report'

EPILOG = """examples:
  shimmy_report shimmy_runs/gear_sim_*.mcap
  shimmy_report run.mcap --json summary.json --plots plots/
  shimmy_report before.mcap after.mcap --compare
  shimmy_report run.mcap --animation gear.gif --window 4:5      # the gear moving, 10x slower
"""
FIELDS = ['run', 'samples', 'duration_s', 'speed_min_m_s', 'speed_max_m_s',
          'peak_shimmy_angle_rad', 'peak_lateral_force_n', 'growth_rate_per_s', 'frequency_hz',
          'estimate_speed_m_s', 'estimate_window_s', 'onset_speed_m_s',
          'limit_cycle_amplitude_rad', 'limit_cycle_frequency_hz', 'verdict', 'commands',
          'peak_command_nm', 'rms_command_nm', 'peak_applied_nm', 'loop',
          'critical_velocity_m_s', 'onset_rate_offset_per_s']


def build_parser():
    """The command-line interface."""
    parser = Parser(prog=PROG, description=__doc__.split('\n\n')[0], epilog=EPILOG,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('runs', nargs='+', type=Path, help='run files (.mcap)')
    parser.add_argument('--json', type=Path, metavar='FILE', help='write the summary as JSON '
                        "('-' for standard output)")
    parser.add_argument('--csv', type=Path, metavar='FILE', help='write the summary as CSV')
    parser.add_argument('--plots', type=Path, metavar='DIR', help='write PNG plots to DIR')
    parser.add_argument('--compare', action='store_true', help='compare the first two runs')
    parser.add_argument('--animation', type=Path, metavar='OUT.gif|OUT.mp4',
                        help='write a top-view and side-view animation of the gear (one run; '
                             'MP4 needs ffmpeg)')
    parser.add_argument('--window', type=_window, metavar='T0:T1',
                        help='--animation: the time window, s from the first state (default: '
                             'the last second)')
    parser.add_argument('--fps', type=functools.partial(number, name='--fps', lo=1.0, hi=60.0),
                        default=20.0, help='--animation: frames per second (default 20)')
    parser.add_argument('--slow-motion', type=functools.partial(
        number, name='--slow-motion', lo=0.01, hi=1000.0), default=10.0, metavar='X',
        help='--animation: the animation lasts X times the window (default 10)')
    parser.add_argument('--angle-scale', type=functools.partial(
        number, name='--angle-scale', lo=1.0, hi=1e6), metavar='K',
        help='--animation: draw psi and delta K times larger (default: the largest psi of '
             'the window drawn as 15 deg)')
    return parser


def _window(text):
    t0, t1 = numbers(text, '--window', 2, 'T0:T1 (s)',
                     [('T0', 0.0, 1e7, False), ('T1', 0.0, 1e7, False)])
    if not t1 > t0:
        raise argparse.ArgumentTypeError(f'--window must be T0:T1 with T1 > T0, got {text!r}')
    return t0, t1


def _fmt(value, unit='', scale=1.0, digits=3):
    if value is None:
        return '-'
    if isinstance(value, float):
        return f'{value * scale:.{digits}f}{unit}'
    return str(value)


def main(argv=None) -> int:
    """Entry point of ``shimmy_report``."""
    return run_tool(PROG, lambda: _report(build_parser().parse_args(argv)))


def _report(args) -> int:
    if args.animation is not None:
        if len(args.runs) != 1:
            say(PROG, 'error', f'--animation takes one run, got {len(args.runs)}')
            return EXIT_REFUSED
        return _animate(args)
    if args.compare and len(args.runs) < 2:
        say(PROG, 'error', '--compare needs two runs')
        return EXIT_REFUSED
    series, summaries = [], []
    for path in args.runs:
        if args.plots is None:       # streamed: memory flat in the run's length
            summaries.append(run_report.summarize_file(path, report=warner(PROG)))
            continue
        s = run_report.load_series(path, report=warner(PROG))    # plots need the series
        series.append(s)
        summaries.append(run_report.summarize(s))
    result = {'runs': summaries}
    if args.compare:
        result['comparison'] = run_report.compare(summaries[0], summaries[1])
    if args.json is not None:
        text = json.dumps(result, indent=2)
        if str(args.json) == '-':
            print(text)
        else:
            args.json.write_text(text + '\n')
    if args.csv is not None:
        with open(args.csv, 'w', newline='') as handle:
            writer = csv.DictWriter(handle, fieldnames=FIELDS)
            writer.writeheader()
            for row in summaries:
                writer.writerow({k: row.get(k) for k in FIELDS})
    if str(args.json) != '-':
        for r in summaries:
            print(f'{r["run"]}: {r["verdict"]}; speed {_fmt(r["speed_min_m_s"], digits=1)}-'
                  f'{_fmt(r["speed_max_m_s"], " m/s", digits=1)}; peak psi '
                  f'{_fmt(r["peak_shimmy_angle_rad"], " mrad", 1e3)}; growth '
                  f'{_fmt(r["growth_rate_per_s"], " 1/s")} at '
                  f'{_fmt(r["frequency_hz"], " Hz", digits=2)}'
                  f' (at {_fmt(r["estimate_speed_m_s"], " m/s", digits=2)}); onset '
                  f'{_fmt(r["onset_speed_m_s"], " m/s", digits=2)}'
                  + ('' if r['loop'] is None else
                     f' (analysed {_fmt(r["critical_velocity_m_s"], " m/s", digits=2)}; '
                     f'loop {r["loop"]})')
                  + ('' if r['limit_cycle_amplitude_rad'] is None else
                     f'; limit cycle {_fmt(r["limit_cycle_amplitude_rad"], " deg", 180 / math.pi)}'
                     f' at {_fmt(r["limit_cycle_frequency_hz"], " Hz", digits=2)}')
                  + ('' if r.get('commands') is None else
                     f'; {r["commands"]} actuator commands, peak '
                     f'{_fmt(r["peak_command_nm"], " N m")} (rms '
                     f'{_fmt(r["rms_command_nm"], " N m")})'))
        if args.compare:
            c = result['comparison']
            deltas = ', '.join(f'{k[6:]} {v:+.4g}' for k, v in c.items() if k.startswith('delta_'))
            print(f'compare {c["runs"][1]} - {c["runs"][0]}: {deltas}; verdicts '
                  f'{c["verdicts"][0]} -> {c["verdicts"][1]}')
    if args.plots is not None:
        from shimmy_ros.core.analysis import plots
        for path in plots.write_run_plots(series, args.plots):
            print(f'wrote {path}', file=sys.stderr)
    return 0


def _animate(args) -> int:
    from shimmy_ros.core.analysis import animation
    animation.writer_for(args.animation, args.fps)         # refused before the run is read
    s = run_report.load_series(args.runs[0], report=warner(PROG))
    geometry = animation.GearGeometry.from_parameters(s.meta.get('gear_parameters') or {})
    frames = animation.prepare(s.time_s, s.psi_rad, s.delta_rad, s.lateral_force_n,
                               s.speed_m_s, args.window, args.fps, args.slow_motion,
                               args.angle_scale)
    animation.write_animation(frames, geometry, args.animation, args.fps, title=s.name)
    print(f'wrote {args.animation}: {len(frames)} frames at {args.fps:g} fps of t = '
          f'{frames.time_s[0]:g} to {frames.time_s[-1]:g} s ({args.slow_motion:g}x slow '
          f'motion; angles drawn x{frames.angle_scale:.3g})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
