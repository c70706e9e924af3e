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
from shimmy_ros.core.study import clusters
from shimmy_ros.core.text import plural
from shimmy_ros.tools.common import number, Parser, run_tool, say

EPILOG = """examples:
  shimmy_study mass_damper.yaml -o mass_damper/          # all cores of this machine
  shimmy_study tolerances.yaml -o mc/ --workers 1         # in this process, no cluster
  shimmy_study tolerances.yaml -o mc/ --resume            # complete an interrupted study
  shimmy_study tolerances.yaml --check                    # validate, print the plan only
  dask scheduler --host HOST &                            # on a cluster (docs/study_cluster.md):
  dask worker tcp://HOST:8786 --nthreads 1 --nworkers 8 &
  shimmy_study tolerances.yaml -o mc/ --scheduler tcp://HOST:8786
  shimmy_study tolerances.yaml -o mc/ --scheduler-file ~/scheduler.json
  shimmy_study tolerances.yaml -o mc/ --cluster slurm --jobs 4 --cores 8 --walltime 02:00:00
  shimmy_study tolerances.yaml -o mc/ --array > job.sh     # a job array, no scheduler:
  sbatch job.sh                                           # each task: --chunk $SLURM_ARRAY_TASK_ID
  shimmy_study tolerances.yaml -o mc/ --resume            # then assemble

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
  rare_event: {speed_m_s: 5.0, samples: 2000} # P(V_c < 5 m/s) by importance sampling
  # sensitivity: {method: sobol, samples: 1024, seed: 1, parameters: {..as monte_carlo..}}
  #   instead of monte_carlo: Sobol' (or method: morris) indices (docs/sensitivity.md)
  cluster: {system: slurm, cores: 8, memory: 16GB, walltime: '02:00:00', queue: batch,
            account: proj42, jobs: 4, prologue: ['module load python']}   # optional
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
    where.add_argument('--workers', type=_count('--workers', 4096), default=None, metavar='N',
                       help='local worker processes (default: all cores, or this process '
                            'for a study of a few seconds; 1: this process, no cluster)')
    where.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                       help='an existing Dask scheduler; its workers need shimmy_ros '
                            f'{__version__}')
    where.add_argument('--scheduler-file', type=Path, metavar='PATH',
                       help='the scheduler file of a running Dask scheduler (dask scheduler '
                            '--scheduler-file, dask-mpi)')
    where.add_argument('--cluster', choices=clusters.BATCH_SYSTEMS,
                       help='start workers as batch jobs through dask-jobqueue (options: the '
                            "spec's cluster: section and --jobs, --cores, ...)")
    where.add_argument('--chunk', type=_index, metavar='I',
                       help='compute chunk I only, in this process, no scheduler (a task of '
                            'a job array; --resume assembles)')
    where.add_argument('--array', action='store_true',
                       help='print the job-array script that runs every chunk (system: '
                            "the spec's cluster.system, default slurm)")
    batch = parser.add_argument_group("batch-system options (override the spec's cluster:)")
    batch.add_argument('--jobs', type=_count('--jobs', 10000), help='batch jobs to submit')
    batch.add_argument('--cores', type=_count('--cores', 1024),
                       help='worker processes per job (one thread each)')
    batch.add_argument('--memory', help='memory per job, e.g. 16GB')
    batch.add_argument('--walltime', help='wall time per job, e.g. 02:00:00')
    batch.add_argument('--queue', help='queue or partition')
    batch.add_argument('--account', help='account or project')
    parser.add_argument('--connect-timeout', type=_seconds, default=clusters.CONNECT_TIMEOUT_S,
                        metavar='S', help='give up on a scheduler that does not connect and '
                                          'answer the Dask handshake within S seconds '
                                          f'(default {clusters.CONNECT_TIMEOUT_S:g})')
    parser.add_argument('--chunk-size', type=_count('--chunk-size', 10 ** 9), default=None,
                        metavar='SAMPLES',
                        help='samples per chunk (default: about 2 s of work per chunk)')
    parser.add_argument('--keep-chunks', action='store_true',
                        help='keep the chunk files after assembling results.parquet')
    parser.add_argument('--no-figures', action='store_true', help='write no figures')
    parser.add_argument('--check', action='store_true',
                        help='validate the specification and print the plan; compute nothing')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.add_argument('--version', action='version', version=f'shimmy_ros {__version__}')
    return parser


def _index(text: str) -> int:
    return int(number(text, '--chunk', 0, 10 ** 9, integer=True))


def _seconds(text: str) -> float:
    return number(text, '--connect-timeout', 0.1, 600.0)


def _count(name: str, hi: int):
    return lambda text: int(number(text, name, 1, hi, integer=True))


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
    overrides = {'system': args.cluster, 'jobs': args.jobs, 'cores': args.cores,
                 'memory': args.memory,
                 'walltime': args.walltime, 'queue': args.queue, 'account': args.account}
    batch = clusters.cluster_options(spec.cluster, overrides)
    scheduler = None
    if args.scheduler is not None:
        scheduler = clusters.parse_address(args.scheduler)
    elif args.scheduler_file is not None:
        scheduler = clusters.read_scheduler_file(args.scheduler_file)
    if args.check:
        print(describe(spec))
        print(_plan(spec, args.chunk_size, execution))
        return 0
    out = args.out if args.out is not None else Path('shimmy_studies') / spec.name
    if args.array:
        size = args.chunk_size or execution.auto_chunk_size(spec)
        n = len(execution.chunk_ranges(spec.samples, size))
        print(clusters.array_script(batch, str(args.spec.resolve()), str(out.resolve()), n,
                                    size), end='')
        return 0
    if args.chunk is not None:
        a, b, computed = execution.run_one_chunk(spec, out, args.chunk, args.chunk_size)
        print(f'chunk {args.chunk}: samples {a}-{b - 1} '
              f'{"computed" if computed else "already there (verified)"} in {out}')
        return 0
    if not args.quiet:
        print(describe(spec), file=sys.stderr)
        print(_plan(spec, args.chunk_size, execution), file=sys.stderr)
    try:
        run = execution.run_study(
            spec, out, execution.executor_factory(scheduler, args.workers,
                                                  spec.cost_s() * spec.samples,
                                                  batch if args.cluster else None,
                                                  args.connect_timeout),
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
    indices = summary.get('global_sensitivity')
    if indices and indices['parameters']:
        if indices['method'] == 'sobol':
            top = ', '.join(f'{r["name"]} {r["first_order"]:.3f}/{r["total"]:.3f}'
                            for r in indices['parameters'][:5])
            print(f'Sobol\' indices of {indices["output"]} (first order/total, largest total '
                  f'first): {top}; sum of first order {indices["first_order_sum"]:.3f}')
        else:
            top = ', '.join(f'{r["name"]} {r["mu_star"]:.3g}' for r in indices['parameters'][:5])
            print(f'Morris mu* of {indices["output"]} (largest first): {top}')
    elif indices:
        print(f'global sensitivity: {indices["note"]}')
    rare = summary.get('rare_event')
    if rare:
        lo, hi = rare['confidence_interval']
        print(f'rare event: P(V_c < {rare["speed_km_h"]:.1f} km/h) = {rare["probability"]:.3g} '
              f'({100 * rare["confidence"]:.0f} % CI {lo:.3g}-{hi:.3g}, importance sampling, '
              f'{rare["evaluations"]} evaluations; FORM {rare["form_probability"]:.3g})')
    el = summary.get('elasticities', {}).get('elasticities')
    if el:
        top = ', '.join(f'{e["name"]} {e["elasticity"]:+.2f}' for e in el[:5])
        print(f'elasticities of V_c at the base gear (top 5): {top}')
    for path in summary['figures']:
        print(f'figure: {path}')


if __name__ == '__main__':
    sys.exit(main())
