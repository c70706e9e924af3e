"""shimmy_study: run a design study (grid or Monte Carlo) locally or on a Dask cluster.

Reads a study specification (YAML), checks all of it, computes every sample in chunks
(all cores of this machine by default; an existing Dask cluster with --scheduler), and
writes results.parquet (one row per sample, units in the column names), summary.json
(specification, package version, timings, statistics, elasticities) and figures.
"""

import argparse
from pathlib import Path
import sys
import time

from shimmy_ros import __version__
from shimmy_ros.core.errors import ShimmyError
from shimmy_ros.core.text import plural
from shimmy_ros.tools.common import Parser, run_tool, say

EPILOG = """examples:
  shimmy_study mass_damper.yaml -o mass_damper/          # all cores of this machine
  shimmy_study tolerances.yaml -o mc/ --workers 1         # in this process, no cluster
  shimmy_study tolerances.yaml -o mc/ --resume            # complete an interrupted study
  shimmy_study tolerances.yaml --check                    # validate, print the plan only
  dask scheduler --host HOST &                            # on a cluster (docs/studies.md):
  dask worker tcp://HOST:8786 --nthreads 1 --nworkers 8 &
  shimmy_study tolerances.yaml -o mc/ --scheduler tcp://HOST:8786

specification (YAML):
  name: damper_tolerances
  base: light_aircraft_nose_gear.yaml        # gear file; default: the shipped set
  set: {aircraft_mass_kg: 1200.0}            # fixed changes
  monte_carlo:                               # or  grid: {parameters: {NAME: {min: .., max: ..,
    samples: 100000                          #            count: ..} or {values: [..]}}}
    seed: 2024
    parameters:
      torsional_damping_nm_s_per_rad: {distribution: lognormal, tolerance_rel: 0.2}
      aircraft_mass_kg: {distribution: uniform, tolerance: 150.0}
  quantities: [critical_velocity, onset_mode, {spectral_abscissa: {speeds_m_s: [25.0]}},
               {time_domain: {duration_s: 10, speed: {constant_m_s: 20},
                              runway: {kind: iso8608, class: C}}}]
  reference_speed_m_s: 25.0                  # P(shimmy below it)
quantities: critical_velocity, onset_mode, spectral_abscissa, time_domain,
  limit_cycle_amplitude ({limit_cycle_amplitude: {speed_m_s: 20.0}}: the stable shimmy cycle)
"""


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    parser = Parser(prog='shimmy_study', description=__doc__.split('\n\n')[0], epilog=EPILOG,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('spec', type=Path, help='study specification (YAML)')
    parser.add_argument('-o', '--out', type=Path, default=None,
                        help='study directory (default: shimmy_studies/<name>)')
    parser.add_argument('--resume', action='store_true',
                        help='complete an interrupted study: compute only missing chunks')
    where = parser.add_mutually_exclusive_group()
    where.add_argument('--workers', type=int, default=None, metavar='N',
                       help='local worker processes (default: all cores, or this process '
                            'for a study of a few seconds; 1: this process, no cluster)')
    where.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                       help='an existing Dask scheduler; its workers need shimmy_ros '
                            f'{__version__}')
    parser.add_argument('--chunk-size', type=int, default=None, metavar='SAMPLES',
                        help='samples per chunk (default: about 2 s of work per chunk)')
    parser.add_argument('--keep-chunks', action='store_true',
                        help='keep the chunk files after assembling results.parquet')
    parser.add_argument('--no-figures', action='store_true', help='write no figures')
    parser.add_argument('--check', action='store_true',
                        help='validate the specification and print the plan; compute nothing')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.add_argument('--version', action='version', version=f'shimmy_ros {__version__}')
    return parser


def _plan(spec, chunk_size, execution) -> str:
    size = chunk_size or execution.auto_chunk_size(spec)
    n = len(execution.chunk_ranges(spec.samples, size))
    cost = spec.cost_s() * spec.samples
    return (f'  {plural(n, "chunk")} of up to {plural(size, "sample")}; estimated '
            f'{cost:.0f} s of computing (one core)')


def main(argv=None) -> int:
    """Entry point of ``shimmy_study`` (exit 0 done, 2 refused, 3 internal error, 130 stopped)."""
    return run_tool('shimmy_study', lambda: _main(build_parser().parse_args(argv), argv))


def _main(args, argv) -> int:
    started = time.perf_counter()
    from shimmy_ros.core.study import execution, report, results
    from shimmy_ros.core.study.spec import describe, load_spec
    spec = load_spec(args.spec)
    if args.chunk_size is not None and args.chunk_size < 1:
        raise ShimmyError(f'--chunk-size must be at least 1, got {args.chunk_size}')
    if args.workers is not None and args.workers < 1:
        raise ShimmyError(f'--workers must be at least 1, got {args.workers}')
    if args.check:
        print(describe(spec))
        print(_plan(spec, args.chunk_size, execution))
        return 0
    out = args.out if args.out is not None else Path('shimmy_studies') / spec.name
    if not args.quiet:
        print(describe(spec), file=sys.stderr)
        print(_plan(spec, args.chunk_size, execution), file=sys.stderr)
    try:
        run = execution.run_study(
            spec, out, execution.executor_factory(args.scheduler, args.workers,
                                                  spec.cost_s() * spec.samples),
            resume=args.resume, chunk_size=args.chunk_size, progress=not args.quiet,
            keep_chunks=args.keep_chunks)
    except KeyboardInterrupt:
        say('shimmy_study', 'error', 'interrupted; the finished chunks are kept: run again '
                                     'with --resume')
        return 130
    summary = report.finish(spec, run, started, figures=not args.no_figures,
                            command=['shimmy_study'] + list(argv if argv is not None
                                                            else sys.argv[1:]))
    _print_summary(summary, out / results.RESULTS)
    return 0


def _print_summary(summary: dict, results_path: Path) -> None:
    t = summary['timings']
    ch = summary['chunks']
    rate = f', {t["samples_per_s"]:.0f} samples/s' if t.get('samples_per_s') else ''
    print(f'wrote {results_path}: {plural(summary["samples"], "sample")} '
          f'({plural(ch["computed"], "chunk")} computed, {ch["reused"]} reused) in '
          f'{t["total_s"]:.1f} s{rate}, '
          f'{summary["executor"]["kind"]} with '
          f'{plural(summary["executor"]["workers"], "worker")}')
    crit = summary.get('critical_velocity')
    if crit and 'median_m_s' in crit:
        print(f'critical velocity: median {crit["median_m_s"] * 3.6:.2f} km/h, range '
              f'{crit["min_m_s"] * 3.6:.2f}-{crit["max_m_s"] * 3.6:.2f} km/h; '
              f'{crit["none_in_range"]} without onset in the range')
    prob = summary.get('shimmy_below_reference_speed')
    if prob:
        lo, hi = prob['confidence_interval']
        print(f'P(shimmy below {prob["speed_km_h"]:.1f} km/h) = {prob["probability"]:.4f} '
              f'({100 * prob["confidence"]:.0f} % CI {lo:.4f}-{hi:.4f})')
    el = summary.get('elasticities', {}).get('elasticities')
    if el:
        top = ', '.join(f'{e["name"]} {e["elasticity"]:+.2f}' for e in el[:5])
        print(f'elasticities of V_c at the base gear (top 5): {top}')
    for path in summary['figures']:
        print(f'figure: {path}')


if __name__ == '__main__':
    sys.exit(main())
