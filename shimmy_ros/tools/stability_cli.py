"""shimmy_stability: offline stability analysis of a gear parameter file.

Prints the critical (shimmy onset) velocity with and without the gyroscopic couples, and
each couple on its own, a velocity sweep of the least stable mode, then the shimmy past the
onset: the branch of limit cycles continued from the Hopf point to the top of the speed
range (Hopf classification, folds, amplitude, frequency and stability at round speeds).
``--json`` prints a machine-readable result instead; ``--figures DIR`` writes PNG figures
mirroring the paper's and the bifurcation diagram. ``--damper-gain K`` adds the closed loop
with the shimmy damper (M_a = -K psi_dot(t - T) through the loop delay T ``--loop-delay``):
its critical velocity from the delay equation itself, the Pade approximant's beside it with
its error, and a sweep with the delay margin at each speed, so the onset a damper gives and
the latency it tolerates are known before the node pair runs. A gear file of another plant
(``model:``, or ``--model``) gets the same report through the plant interface
(:mod:`shimmy_ros.tools.plant_stability_report`).
"""

import argparse
import json
import math
from pathlib import Path
import sys
import time

import numpy as np

from shimmy_ros import __version__
from shimmy_ros.core import plants
from shimmy_ros.core.analysis import closed_loop, delay, limit_cycles, paper, stability
from shimmy_ros.core.analysis.continuation import friction
from shimmy_ros.core.errors import ConvergenceError, ShimmyError
from shimmy_ros.core.physics.parameters import (
    apply_overrides, default_parameter_file, field_info, field_names, load_parameters)
from shimmy_ros.tools import chart_report, plant_stability_report
from shimmy_ros.tools.common import number, numbers, Parser, run_tool, say

EPILOG = """examples:
  shimmy_stability                                  # the shipped default gear
  shimmy_stability my_gear.yaml --set aircraft_mass_kg=1300
  shimmy_stability --set gyroscopic_tilting=false --json
  shimmy_stability --figures figures/               # PNGs like the paper's Figs 2-4
  shimmy_stability --set tire_law=paper_cubic       # the paper's cubic tire law
  shimmy_stability --set torsional_freeplay_rad=0.0087 --table-speeds 5:30:5
  shimmy_stability --damper-gain 2 --loop-delay 0.0025   # with the shimmy damper in the loop
  shimmy_stability --chart torsional_damping_nm_s_per_rad:1:40   # (V, C_psi) chart, PNG
  shimmy_stability --model thota2009 --chart vertical_force_n:5000:100000
  shimmy_stability config/plant_towed_wheel.yaml     # any plant: onset, sweep, cycles
parameter names (SI units): """
#: The loop delay of gear_sim and shimmy_damper with their default parameters, s.
PAIR_DELAY_S = closed_loop.pipeline_delay_s(1.0 / 200.0)


#: Most speeds in one sweep.
MAX_SWEEP_SPEEDS = 10_000
#: Highest speed analysed, m/s (a sweep or the critical-velocity search).
MAX_SPEED_M_S = 1000.0


def _speeds(text: str) -> np.ndarray:
    lo, hi, step = numbers(text, '--speeds', 3, 'MIN:MAX:STEP in m/s', [
        ('MIN', 0.0, MAX_SPEED_M_S, False), ('MAX', 0.0, MAX_SPEED_M_S, False),
        ('STEP', 0.0, MAX_SPEED_M_S, False)])
    if not (0.0 < lo <= hi and step > 0.0):
        raise argparse.ArgumentTypeError(f'--speeds: need 0 < MIN <= MAX and STEP > 0, got '
                                         f'{text!r}'[:120])
    count = math.floor((hi - lo) / step + 0.5) + 1
    if count > MAX_SWEEP_SPEEDS:
        raise argparse.ArgumentTypeError(f'--speeds {text[:60]} gives {count} speeds, more than '
                                         f'the limit of {MAX_SWEEP_SPEEDS}')
    return np.arange(lo, hi + 0.5 * step, step)


def _max_speed(text: str) -> float:
    return number(text, '--max-speed', 1.0, MAX_SPEED_M_S)


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    parser = Parser(
        prog='shimmy_stability', description=__doc__.split('\n\n')[0],
        epilog=EPILOG + ', '.join(field_names()),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('params', nargs='?', type=Path, default=None,
                        help='gear parameter YAML (default: the shipped light-aircraft set)')
    parser.add_argument('--set', dest='overrides', action='append', default=[],
                        metavar='NAME=VALUE', help='override one parameter (repeatable)')
    parser.add_argument('--speeds', type=_speeds, default=_speeds('5:60:5'),
                        metavar='MIN:MAX:STEP', help='sweep speeds, m/s (default 5:60:5)')
    parser.add_argument('--max-speed', type=_max_speed, default=paper.SPEED_LIMIT_M_S,
                        metavar='M_S', help='upper end of the critical-velocity search, m/s '
                        f'(default {paper.SPEED_LIMIT_M_S:g})')
    parser.add_argument('--table-speeds', type=_speeds, default=None, metavar='MIN:MAX:STEP',
                        help='speeds of the limit-cycle table, m/s (default: 10 speeds from '
                             'the Hopf point to the top of the range)')
    parser.add_argument('--no-limit-cycles', action='store_true',
                        help='skip the limit-cycle branch (only the linear analysis)')
    parser.add_argument('--damper-gain', type=lambda t: number(t, '--damper-gain', 0.0, 1e6),
                        metavar='K', help='also analyse the closed loop with the shimmy damper '
                        'M_a = -K psi_dot, K in N m s/rad')
    parser.add_argument('--loop-delay', type=lambda t: number(t, '--loop-delay', 0.0, 1.0),
                        default=PAIR_DELAY_S, metavar='S',
                        help='delay of the damper loop, s (default '
                        f'{PAIR_DELAY_S:g}: the node pair at 200 Hz; see '
                        'closed_loop.pipeline_delay_s)')
    parser.add_argument('--pade-order', type=lambda t: int(number(t, '--pade-order', 1, 10,
                                                                  integer=True)),
                        default=closed_loop.DEFAULT_PADE_ORDER, metavar='N',
                        help='order of the Pade approximant compared with the exact delay '
                        f'analysis (default {closed_loop.DEFAULT_PADE_ORDER})')
    parser.add_argument('--delay-chart-speed', type=lambda t: number(
                            t, '--delay-chart-speed', 0.5, MAX_SPEED_M_S),
                        default=25.0, metavar='M_S',
                        help='with --damper-gain and --figures: the speed of the stability '
                        'chart in (K, loop delay), m/s (default 25)')
    parser.add_argument('--json', action='store_true', help='print a JSON result only')
    parser.add_argument('--findings', action='store_true',
                        help="also check the paper's six findings on this parameter set, "
                        'and findings 4-6 as curves over a range')
    parser.add_argument('--figures', type=Path, metavar='DIR',
                        help='write PNG figures (paper Figs 2-4, stability boundary) to DIR')
    parser.add_argument('--chart', type=chart_report.parse_chart, metavar='NAME:MIN:MAX',
                        help='two-parameter chart instead: Hopf curves in (V, NAME), their '
                        'codimension-two points and the regions; writes a PNG')
    parser.add_argument('--model', choices=plants.names(), default=None,
                        help='the plant when the gear file names none (default '
                        f'{plants.DEFAULT_PLANT}; its shipped values without a file)')
    parser.add_argument('--chart-speeds', type=chart_report.parse_speed_range, default=None,
                        metavar='MIN:MAX', help='speed range of --chart, m/s (default 0.5 to '
                        '--max-speed)')
    parser.add_argument('--chart-folds', type=lambda t: int(number(t, '--chart-folds', 0, 50,
                                                                   integer=True)),
                        default=0, metavar='N',
                        help='with --chart: also the fold-of-cycles curve from each Bautin (GH) '
                        'point, N points each (slow: a cycle branch per point; default 0)')
    parser.add_argument('--chart-file', type=Path, default=None, metavar='PNG',
                        help='where --chart writes its figure (default '
                        'chart_<model>_<NAME>.png)')
    parser.add_argument('--version', action='version', version=f'shimmy_ros {__version__}')
    return parser


def _verdict(real: float) -> str:
    return 'growing' if real > 0.0 else 'decaying'


def limit_cycle_analysis(params, max_speed, table_speeds=None, branch=None):
    """Return the limit-cycle result (JSON-ready) and the Branch itself (for the figure).

    The result is the branch and a table of cycles at round speeds. ``branch``: one already
    continued up to ``max_speed`` (otherwise continued here).
    """
    t0 = time.perf_counter()
    try:
        if branch is None:
            branch = limit_cycles.continue_branch(params, max_speed)
    except ConvergenceError as exc:      # the linear results stand; say why there is no branch
        return {'error': str(exc), 'hopf': None, 'speed_limit_m_s': max_speed,
                'table': []}, None
    elapsed = time.perf_counter() - t0
    result = branch.to_dict()
    result['compute_time_s'] = elapsed
    if branch.hopf is None or not branch.cycles:
        result['table'] = []
        return result, branch
    if table_speeds is None:      # just past the lowest cycle, then round speeds
        lo = branch.lowest_speed_m_s
        step = 10.0 if max_speed - lo > 60.0 else 5.0
        table_speeds = np.concatenate([[round(1.02 * lo, 2)], np.arange(
            step * math.ceil(1.1 * lo / step), max_speed, step), [max_speed]])
    table = limit_cycles.cycles_at(params, branch, [float(v) for v in table_speeds])
    result['table'] = [c.to_dict() for c in table]
    return result, branch


#: A Pade critical velocity further than this from the exact one (relative) is warned about.
PADE_TOLERANCE = 1e-3


def analyse_closed_loop(params, loop, speeds, max_speed, open_loop: dict) -> dict:
    """The closed-loop part of the result (JSON-ready).

    The delay is analysed exactly (:mod:`delay`); the Pade approximant of ``loop``'s order
    is computed beside it with its error, and the lowest order within
    :data:`PADE_TOLERANCE` is named.
    """
    rng = (stability.DEFAULT_SPEED_RANGE_M_S[0], max_speed)
    k, t = loop.gain_nm_s_per_rad, loop.delay_s
    critical = delay.critical_velocity(params, k, t, rng)
    rows = []
    for v in speeds:
        root = delay.rightmost_roots(params, float(v), k, t).roots[0]
        margin = delay.delay_margin(params, float(v), k, t) if root.real < 0.0 else None
        rows.append({'speed_m_s': float(v), 'real_per_s': float(root.real),
                     'frequency_hz': abs(float(root.imag)) / (2 * math.pi),
                     'verdict': _verdict(root.real),
                     'delay_margin_s': None if margin is None else margin.margin_s})
    pade, error = delay.pade_error(params, k, t, loop.pade_order, critical, rng)
    enough = None
    if t > 0.0:
        for order in range(1, 11):
            _, e = delay.pade_error(params, k, t, order, critical, rng) \
                if order != loop.pade_order else (pade, error)
            if e is not None and abs(e) <= PADE_TOLERANCE:
                enough = order
                break
    out = {'gain_nm_s_per_rad': k, 'delay_s': t, 'method': 'exact delay (spectral collocation)',
           'critical_velocity': critical.to_dict(), 'sweep': rows, 'onset_shift_m_s': None,
           'pade': {'order': loop.pade_order, 'critical_velocity': pade.to_dict(),
                    'relative_error': error, 'lowest_order_within_tolerance': enough,
                    'tolerance': PADE_TOLERANCE}}
    if critical.found and open_loop['speed_m_s'] is not None and \
            not open_loop['unstable_from_start']:
        out['onset_shift_m_s'] = critical.speed_m_s - open_loop['speed_m_s']
    return out


def _pade_line(p: dict) -> str:
    """How the Pade approximant of the loop delay compares with the exact analysis."""
    error = p['relative_error']
    head = f'  Pade order {p["order"]}:' + ' ' * (21 - len(str(p['order'])))
    head += _describe(p['critical_velocity'])
    if error is None:
        return head + ' (the same as exact)'
    if math.isinf(error):
        return head + ' (WARNING: the exact analysis finds a different kind of onset)'
    text = f'{head} ({error * 100:+.3f} % from exact)'
    if abs(error) > p['tolerance']:
        better = p['lowest_order_within_tolerance']
        text += (f'\n  WARNING: Pade order {p["order"]} is off by {abs(error) * 100:.2f} %: '
                 + (f'order {better} is within {p["tolerance"] * 100:g} %'
                    if better is not None else 'no order up to 10 is close enough'))
    return text


def analyse(params, speeds, max_speed):
    """Return the analysis as a JSON-ready dict."""
    rng = (stability.DEFAULT_SPEED_RANGE_M_S[0], max_speed)
    variants = {
        'as_configured': params,
        'with_gyroscopic': params.with_gyroscopic(True),
        'without_gyroscopic': params.with_gyroscopic(False),
        'tilting_only': params.with_gyroscopic(False).replace(gyroscopic_tilting=True),
        'swivelling_only': params.with_gyroscopic(False).replace(gyroscopic_swivelling=True),
        'vertical_only': params.with_gyroscopic(False).replace(gyroscopic_vertical=True),
    }
    critical = {k: stability.critical_velocity(p, rng).to_dict() for k, p in variants.items()}
    sweep = stability.sweep(params, speeds)
    rows = [{'speed_m_s': v, 'speed_km_h': kmh, 'real_per_s': re, 'frequency_hz': f,
             'damping_ratio': z, 'verdict': _verdict(re)}
            for v, kmh, re, f, z in sweep.rows()]
    return {
        'critical_velocity': critical,
        'sweep': rows,
        'parameters': params.to_dict(),
        'units': {n: field_info(n)['unit'] for n in field_names()},
    }


LABELS = {
    'as_configured': 'as configured',
    'with_gyroscopic': 'with all gyroscopic couples',
    'without_gyroscopic': 'without gyroscopic couples',
    'tilting_only': 'tilting couple (5) only',
    'swivelling_only': 'swivelling couple (6) only',
    'vertical_only': 'vertical couple (7) only',
}


def _describe(cv: dict) -> str:
    lo, hi = cv['speed_range_m_s']
    if cv['speed_m_s'] is None:
        return f'none in the range {lo:g}-{hi:g} m/s'
    if cv['unstable_from_start']:
        return f'unstable already at {lo:g} m/s'
    return (f'{cv["speed_m_s"]:7.3f} m/s = {cv["speed_km_h"]:6.2f} km/h, onset '
            f'{cv["frequency_hz"]:.2f} Hz ({cv["kind"]})')


def print_report(result: dict, out=None) -> None:
    """Print the human-readable report."""
    out = sys.stdout if out is None else out
    plant_stability_report.print_header(result, out, model=False)
    for key, label in LABELS.items():
        print(f'  {label:30s} {_describe(result["critical_velocity"][key])}', file=out)
    print('velocity sweep, least stable mode (couples as configured):', file=out)
    print('  speed m/s   km/h   Re 1/s   freq Hz  damping  verdict', file=out)
    for r in result['sweep']:
        print(f'  {r["speed_m_s"]:9.2f} {r["speed_km_h"]:6.1f} {r["real_per_s"]:8.3f} '
              f'{r["frequency_hz"]:9.2f} {r["damping_ratio"]:8.4f}  {r["verdict"]}', file=out)
    if 'closed_loop' in result:
        c = result['closed_loop']
        shift = c['onset_shift_m_s']
        print(f'closed loop, damper M_a = -K psi_dot with K = {c["gain_nm_s_per_rad"]:g} '
              f'N m s/rad through {c["delay_s"] * 1e3:g} ms of delay (exact delay '
              'equation):', file=out)
        print(f'  critical velocity              {_describe(c["critical_velocity"])}'
              + ('' if shift is None else f' ({shift:+.3f} m/s from the open loop)'),
              file=out)
        print(_pade_line(c['pade']), file=out)
        print('  speed m/s   Re 1/s   freq Hz  delay margin ms  verdict', file=out)
        for r in c['sweep']:
            m = r['delay_margin_s']
            margin = '-' if m is None else f'{m * 1e3:.2f}'
            print(f'  {r["speed_m_s"]:9.2f} {r["real_per_s"]:8.3f} {r["frequency_hz"]:9.2f}  '
                  f'{margin:>15s}  {r["verdict"]}', file=out)
    if 'limit_cycles' in result:
        print_limit_cycles(result['limit_cycles'], out)


def print_limit_cycles(lc: dict, out) -> None:
    """Print the limit-cycle part of the report."""
    print(f'limit cycles (shimmy past the onset; flat runway, tire law '
          f'{lc["tire_law"]}):', file=out)
    hopf = lc['hopf']
    if 'error' in lc:
        print(f'  no branch: {lc["error"]}', file=out)
        return
    if hopf is None:
        print(f'  no Hopf point up to {lc["speed_limit_m_s"]:g} m/s: no branch of cycles',
              file=out)
        return
    print(f'  Hopf point      {hopf["speed_m_s"]:.3f} m/s = {hopf["speed_km_h"]:.2f} km/h, '
          f'{hopf["frequency_hz"]:.2f} Hz: {hopf["kind"]} (v - v_c = '
          f'{hopf["branch_coefficient_m_s_per_rad2"]:.4g} m/s/rad^2 A^2; first Lyapunov '
          f'coefficient {hopf["lyapunov_coefficient_per_s_rad2"]:.4g} 1/(s rad^2))', file=out)
    folds = ', '.join(f'{f["speed_m_s"]:.3f} m/s ({f["psi_amplitude_deg"]:.2f} deg)'
                      for f in lc['folds']) or 'none'
    print(f'  folds           {folds}', file=out)
    others = [c for c in lc['stability_changes'] if c['kind'] != 'fold']
    if others:
        text = ', '.join(f'{c["kind"]} {"at" if c["located"] else "near"} '
                         f'{c["speed_m_s"]:.3f} m/s (|mu| {c["multiplier_abs"]:.4f})'
                         for c in others)
        print(f'  other changes   {text}', file=out)
    low = lc['lowest_stable_speed_m_s']
    print(f'  sustained shimmy (a stable cycle) from '
          f'{"-" if low is None else f"{low:.3f} m/s = {low * 3.6:.2f} km/h"}', file=out)
    print(f'  branch          {len(lc["cycles"])} cycles, end: {lc["end"]} '
          f'({lc["compute_time_s"]:.2f} s)', file=out)
    print('  speed m/s   km/h  psi amp deg  freq Hz  F_R amp N  max|mu|  stable', file=out)
    for c in lc['table']:
        print(f'  {c["speed_m_s"]:9.3f} {c["speed_km_h"]:6.1f} {c["psi_amplitude_deg"]:12.3f} '
              f'{c["frequency_hz"]:8.3f} {c["lateral_force_amplitude_n"]:10.1f} '
              f'{c["max_multiplier"]:8.4f}  {"yes" if c["stable"] else "no"}', file=out)


def main(argv=None) -> int:
    """Entry point of ``shimmy_stability``."""
    return run_tool('shimmy_stability', lambda: _main(build_parser().parse_args(argv)))


def _interface_plant(args):
    """(plant, values, file) of a plant analysed through the plant interface, or None.

    None for a plant with the compiled kernels of the 5-DOF analyses (``batch_kernels``):
    the path below, whose loader also reports a file that cannot be read.
    """
    if args.params is None and args.model is None:
        return None
    try:
        plant, values = plants.load_file(args.params, args.model)
    except (ShimmyError, ValueError):
        if args.model is None or plants.get(args.model).batch_kernels:
            return None
        raise
    if plant.batch_kernels:
        return None
    where = str(args.params) if args.params is not None else f'the shipped {plant.name} values'
    return plant, values, where


def _main(args) -> int:
    if args.chart is not None:
        try:
            return chart_report.run(args)
        except (ShimmyError, ValueError) as exc:
            say('shimmy_stability', 'error', exc)
            return 2
    try:
        other = _interface_plant(args)
        if other is not None:
            return plant_stability_report.run(args, *other)
    except (ShimmyError, ValueError) as exc:
        say('shimmy_stability', 'error', exc)
        return 2
    try:
        path = args.params if args.params is not None else default_parameter_file()
        params = apply_overrides(load_parameters(path), args.overrides)
        trends = []
        result = {'package_version': __version__, 'parameter_file': str(path),
                  'overrides': list(args.overrides)}
        result.update(analyse(params, args.speeds, args.max_speed))
        note = friction.smoothing_note(plants.get(plants.DEFAULT_PLANT), params.to_dict())
        if note:
            result['friction_note'] = note
        loop = None
        if args.damper_gain is not None:
            loop = closed_loop.DamperLoop(args.damper_gain, args.loop_delay, args.pade_order)
            result['closed_loop'] = analyse_closed_loop(
                params, loop, args.speeds, args.max_speed,
                result['critical_velocity']['as_configured'])
        branch = None
        if not args.no_limit_cycles:
            result['limit_cycles'], branch = limit_cycle_analysis(
                params, args.max_speed, args.table_speeds)
            result['limit_cycles']['tire_law'] = params.tire_law
        if args.findings:
            result['findings'] = [
                {'number': f.number, 'claim': f.claim, 'passed': f.passed, 'detail': f.detail}
                for f in paper.check_findings(params)]
            trends = paper.check_trends(params)
            result['trends'] = [t.to_dict() for t in trends]
    except (ShimmyError, ValueError) as exc:
        say('shimmy_stability', 'error', exc)
        return 2
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print_report(result)
        for f in result.get('findings', []):
            print(f'  [{"PASS" if f["passed"] else "FAIL"}] finding {f["number"]}: '
                  f'{f["claim"]}\n      {f["detail"]}')
        if trends:
            print('findings 4-6 as trends over a range (gyroscopic couples on):')
        for t in trends:
            print(f'  [{"PASS" if t.monotonic else "FAIL"}] trend {t.number}: {t.claim}')
            for line in t.lines():
                print(f'      {line}')
    if args.figures is not None:
        from shimmy_ros.core.analysis import plots
        args.figures.mkdir(parents=True, exist_ok=True)
        for i, (name, make) in enumerate(plots.FIGURES.items(), start=1):
            t0 = time.perf_counter()
            if make is plots.figure_bifurcation:
                if branch is None and 'limit_cycles' in result:
                    continue                 # the continuation failed: no diagram to draw
                make(params, args.figures / name, branch=branch)
            else:
                make(params, args.figures / name)
            print(f'[{i}/{len(plots.FIGURES)}] wrote {args.figures / name} '
                  f'({time.perf_counter() - t0:.1f} s)', file=sys.stderr)
        if loop is not None:
            path = args.figures / 'closed_loop_critical_velocity.png'
            plots.figure_closed_loop(params, path, loop, args.max_speed)
            print(f'wrote {path}', file=sys.stderr)
            path = args.figures / 'delay_stability_chart.png'
            plots.figure_delay_chart(params, path, loop, args.delay_chart_speed)
            print(f'wrote {path}', file=sys.stderr)
            path = args.figures / 'onset_against_delay.png'
            plots.figure_onset_against_delay(params, path, loop, args.max_speed)
            print(f'wrote {path}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
