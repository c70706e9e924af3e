"""``shimmy_stability`` for a plant other than dsj2023 (without ``--chart``).

The same report as the dsj2023 gear's where it applies, through the plant interface
(:mod:`shimmy_ros.core.analysis.plant_stability`): the critical velocity with its onset
frequency and mode, every speed where straight rolling loses or regains stability (Hopf
points classified by their first Lyapunov coefficient), the growth-rate table against speed,
and the branches of limit cycles past the onset. What such a plant has no model for is
refused in one line: the shimmy damper loop (``--damper-gain``), the paper's findings
(``--findings``) and its figures (``--figures``).
"""

import json
import math
import sys

from shimmy_ros import __version__
from shimmy_ros.core.analysis import plant_stability, stability
from shimmy_ros.core.analysis.continuation import friction
from shimmy_ros.core.errors import ParameterError

#: The options of shimmy_stability that only the dsj2023 gear has a model for.
DSJ2023_ONLY = (('damper_gain', '--damper-gain', 'has no rig (the damper acts on the dsj2023 '
                 'axle)'),
                ('findings', '--findings', 'has no findings to check (they are those of the '
                 'dsj2023 paper)'),
                ('figures', '--figures', 'has no paper figures (they are those of the dsj2023 '
                 'paper; --chart draws any plant)'))


def refusal(args, plant):
    """The one-line reason an option does not apply to the plant, or None."""
    for attr, option, why in DSJ2023_ONLY:
        value = getattr(args, attr, None)
        if value is not None and value is not False:
            return f'{option}: model {plant.name!r} {why}'
    return None


def analyse(args, plant, values, parameter_file: str):
    """The JSON-ready result."""
    why = refusal(args, plant)
    if why:
        raise ParameterError(why)
    values = plant.apply_overrides(values, args.overrides)
    rng = (stability.DEFAULT_SPEED_RANGE_M_S[0], args.max_speed)
    critical = plant_stability.critical_velocity(plant, values, rng)
    changes = plant_stability.crossings(plant, values, rng)
    onset = next((c for c in changes if c.loses and abs(c.speed_m_s - (
        critical.speed_m_s or math.nan)) < 1e-6 * max(1.0, c.speed_m_s)), None)
    cv = critical.to_dict()
    cv['mode'] = None if onset is None else onset.mode
    units = {n: p.unit for n, p in plant.parameters().items()}
    result = {'package_version': __version__, 'parameter_file': parameter_file,
              'overrides': list(args.overrides), 'model': plant.name, 'title': plant.title,
              'source': plant.source,
              'critical_velocity': {'as_configured': cv},
              'stability_changes': [c.to_dict() for c in changes],
              'sweep': plant_stability.sweep(plant, values, args.speeds),
              'parameters': plant.file_form(values), 'units': units}
    note = friction.smoothing_note(plant, values)
    if note:
        result['friction_note'] = note
    if not args.no_limit_cycles:
        result['limit_cycles'] = plant_stability.limit_cycle_analysis(
            plant, values, changes, args.max_speed,
            None if args.table_speeds is None else [float(v) for v in args.table_speeds])
    return result


def _describe(cv) -> str:
    lo, hi = cv['speed_range_m_s']
    if cv['speed_m_s'] is None:
        return f'none in the range {lo:g}-{hi:g} m/s'
    if cv['unstable_from_start']:
        return f'unstable already at {lo:g} m/s'
    mode = f', {cv["mode"]} mode' if cv.get('mode') else ''
    return (f'{cv["speed_m_s"]:7.3f} m/s = {cv["speed_km_h"]:6.2f} km/h, onset '
            f'{cv["frequency_hz"]:.2f} Hz ({cv["kind"]}{mode})')


def _amp(row, unit) -> str:
    if 'amplitude_deg' in row:
        return f'{row["amplitude_deg"]:.3f} deg'
    return f'{row["amplitude"]:.4g} {unit}'


def print_header(result, out, model: bool) -> None:
    """The first lines of a stability report, any plant's: version, (model,) parameters."""
    print(f'shimmy_ros {result["package_version"]}: stability of straight rolling', file=out)
    if model:
        print(f'model: {result["model"]} ({result["title"]})', file=out)
    print(f'parameters: {result["parameter_file"]}', file=out)
    if result['overrides']:
        print(f'overrides:  {", ".join(result["overrides"])}', file=out)
    if result.get('friction_note'):
        print(f'NOTE: {result["friction_note"]}', file=out)
    print('critical velocity (least stable eigenvalue crossing zero):', file=out)


def print_report(result, out=None) -> None:
    """The human-readable report (the dsj2023 report's layout where it applies)."""
    out = sys.stdout if out is None else out
    print_header(result, out, model=True)
    print(f'  {"as configured":30s} {_describe(result["critical_velocity"]["as_configured"])}',
          file=out)
    print('stability changes of straight rolling:' + (
        '' if result['stability_changes'] else ' none in the range'), file=out)
    for c in result['stability_changes']:
        extra = '' if c['lyapunov_coefficient'] is None else (
            f', first Lyapunov coefficient {c["lyapunov_coefficient"]:.4g}')
        print(f'  {c["direction"]:7s} at {c["speed_m_s"]:9.4f} m/s = {c["speed_km_h"]:7.2f} '
              f'km/h, {c["frequency_hz"]:.3f} Hz, {c["mode"]} mode: {c["kind"]}{extra}',
              file=out)
    print('velocity sweep, least stable mode:', file=out)
    print('  speed m/s   km/h   Re 1/s   freq Hz  damping  verdict   mode', file=out)
    for r in result['sweep']:
        print(f'  {r["speed_m_s"]:9.2f} {r["speed_km_h"]:6.1f} {r["real_per_s"]:8.3f} '
              f'{r["frequency_hz"]:9.2f} {r["damping_ratio"]:8.4f}  {r["verdict"]:8s}  '
              f'{r["mode"]}', file=out)
    if 'limit_cycles' in result:
        print_limit_cycles(result['limit_cycles'], out)


def print_limit_cycles(lc, out) -> None:
    """The limit-cycle part of the report."""
    name, unit = lc['amplitude_state'], lc['amplitude_unit']
    print(f'limit cycles (shimmy past the onset; flat runway; amplitude of {name}):', file=out)
    if not lc['branches']:
        print(f'  no Hopf point up to {lc["speed_limit_m_s"]:g} m/s: no branch of cycles',
              file=out)
    for b in lc['branches']:
        h = b['hopf']
        print(f'  Hopf point      {h["speed_m_s"]:.3f} m/s = {h["speed_km_h"]:.2f} km/h, '
              f'{h["frequency_hz"]:.2f} Hz: {h["kind"]} (v - v_c = '
              f'{h["branch_coefficient"]:.4g} m/s/{unit}^2 A^2; first Lyapunov coefficient '
              f'{h["lyapunov_coefficient"]:.4g} 1/(s {unit}^2))', file=out)
        if 'error' in b:
            print(f'  no branch: {b["error"]}', file=out)
            continue
        for key, label in (('folds', 'folds'), ('torus', 'torus points'),
                           ('period_doubling', 'period doubling')):
            if key == 'folds' or b[key]:
                text = ', '.join(f'{f["speed_m_s"]:.3f} m/s ({_amp(f, unit)})'
                                 for f in b[key]) or 'none'
                print(f'  {label:15s} {text}', file=out)
        low = b['lowest_stable_speed_m_s']
        print(f'  sustained shimmy (a stable cycle) from '
              f'{"-" if low is None else f"{low:.3f} m/s = {low * 3.6:.2f} km/h"}', file=out)
        print(f'  branch          {b["points"]} cycles, end: {b["end"]} '
              f'({b["compute_time_s"]:.2f} s)', file=out)
        shown = 'deg' if unit == 'rad' else unit
        print(f'  speed m/s   km/h  {name} amp {shown:>6s}  freq Hz  max|mu|  stable', file=out)
        for c in b['table']:
            amp = c.get('amplitude_deg', c['amplitude'])
            print(f'  {c["speed_m_s"]:9.3f} {c["speed_km_h"]:6.1f} '
                  f'{amp:>{len(name) + 12}.4f} {c["frequency_hz"]:8.3f} '
                  f'{c["max_multiplier"]:8.4f}  {"yes" if c["stable"] else "no"}', file=out)


def run(args, plant, values, parameter_file: str, out=None) -> int:
    """Analyse and print; returns the exit status (errors raise ShimmyError/ValueError)."""
    result = analyse(args, plant, values, parameter_file)
    if args.json:
        print(json.dumps(result, indent=2), file=out or sys.stdout)
    else:
        print_report(result, out)
    return 0
