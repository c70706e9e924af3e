"""``shimmy_stability --chart P:MIN:MAX``: the two-parameter (V, P) chart of any plant.

Prints the Hopf curves (a table every few points), their codimension-two points (GH Bautin,
HH Hopf-Hopf, ZH zero-Hopf) and the regions found, and writes the chart PNG. ``--model``
selects the plant when no gear file names one; ``--set NAME=VALUE`` overrides values.
"""

import argparse
import json
from pathlib import Path
import sys
import time
from typing import Tuple

from shimmy_ros.core import plants
from shimmy_ros.core.analysis.continuation import chart, friction
from shimmy_ros.core.errors import ParameterError
from shimmy_ros.tools.common import number

#: Most points per continued curve (each way).
MAX_CURVE_POINTS = 2000


def parse_chart(text: str) -> Tuple[str, float, float]:
    """``NAME:MIN:MAX`` -> (name, min, max), ArgumentTypeError naming the option."""
    parts = text.split(':')
    if len(parts) != 3 or not parts[0]:
        raise argparse.ArgumentTypeError(f'--chart must be NAME:MIN:MAX, got {text[:80]!r}')
    lo = number(parts[1], '--chart MIN', -1e12, 1e12)
    hi = number(parts[2], '--chart MAX', -1e12, 1e12)
    if not lo < hi:
        raise argparse.ArgumentTypeError(f'--chart needs MIN < MAX, got {text[:80]!r}')
    return parts[0], lo, hi


def parse_speed_range(text: str) -> Tuple[float, float]:
    """``MIN:MAX`` in m/s, 0 < MIN < MAX <= 1000."""
    parts = text.split(':')
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f'--chart-speeds must be MIN:MAX, got {text[:80]!r}')
    lo = number(parts[0], '--chart-speeds MIN', 1e-6, 1000.0)
    hi = number(parts[1], '--chart-speeds MAX', 1e-6, 1000.0)
    if not lo < hi:
        raise argparse.ArgumentTypeError(f'--chart-speeds needs MIN < MAX, got {text[:80]!r}')
    return lo, hi


def run(args, out=None) -> int:
    """The chart part of shimmy_stability; returns the exit status."""
    out = sys.stdout if out is None else out
    plant, values = plants.load_file(args.params, args.model)
    values = plant.apply_overrides(values, args.overrides)
    name, lo, hi = args.chart
    if name not in plant.numeric_parameters():
        raise ParameterError(f'--chart: {name[:60]!r} is not a numeric parameter of model '
                             f'{plant.name!r} (numeric: {", ".join(plant.numeric_parameters())})')
    for end in (lo, hi):                  # both ends valid: a range the model accepts
        try:
            plant.pack_checked(plant.with_value(values, name, end))
        except ParameterError as exc:
            raise ParameterError(f'--chart {name}:{lo:g}:{hi:g}: {exc}') from None
    speeds = args.chart_speeds or (0.5, args.max_speed)
    t0 = time.perf_counter()
    result = chart.compute(plant, values, name, (lo, hi), speeds,
                           max_points=MAX_CURVE_POINTS)
    if getattr(args, 'chart_folds', 0):
        result.fold_curves = chart.fold_curves(result, plant, values, args.chart_folds)
    elapsed = time.perf_counter() - t0
    path = args.chart_file or Path(f'chart_{plant.name}_{name}.png')
    chart.figure(result, path)
    note = friction.smoothing_note(plant, values)
    if args.json:
        data = result.to_dict()
        data.update({'compute_time_s': elapsed, 'figure': str(path), 'friction_note': note})
        print(json.dumps(data, indent=2), file=out)
        return 0
    print(f'{plant.name}: {plant.title}', file=out)
    print(f'source: {plant.source}', file=out)
    print(f'chart (V, {name}) over V {speeds[0]:g}-{speeds[1]:g} m/s, {name} {lo:g}-{hi:g} '
          f'{result.unit}: {len(result.curves)} Hopf curve(s) ({elapsed:.2f} s)', file=out)
    if note:
        print(f'NOTE: {note}', file=out)
    for i, curve in enumerate(result.curves):
        print(f'Hopf curve {i + 1}: {len(curve.points)} points, ends {curve.end}', file=out)
        print(f'  {"V m/s":>9} {name[:24]:>24} {"freq Hz":>9} {"Re c1":>11}  kind           '
              'mode', file=out)
        step = max(1, len(curve.points) // 12)
        shown = curve.points[::step]
        if shown[-1] is not curve.points[-1]:
            shown.append(curve.points[-1])
        for p in shown:
            print(f'  {p.speed_m_s:9.3f} {p.parameter:24.6g} {p.frequency_hz:9.3f} '
                  f'{p.lyapunov:11.4g}  {p.kind:13s}  {p.mode}', file=out)
    points = result.codim2()
    print('codimension-two points:' + ('' if points else ' none in the box'), file=out)
    for p in points:
        extra = (f', second mode {p.detail["second_frequency_hz"]:.3f} Hz'
                 if 'second_frequency_hz' in p.detail else '')
        print(f'  {p.kind}  V = {p.speed_m_s:.4f} m/s, {name} = {p.parameter:.6g} '
              f'{result.unit}, {p.omega_rad_s / 6.283185307179586:.3f} Hz, {p.mode}{extra}',
              file=out)
    for i, fold in enumerate(result.fold_curves):
        print(f'fold-of-cycles curve {i + 1} (from GH at {fold[0].speed_m_s:.4f} m/s):',
              file=out)
        for f in fold[1:]:
            print(f'  {name} = {f.parameter:.6g}: fold at {f.speed_m_s:.4f} m/s (Hopf '
                  f'{f.hopf_speed_m_s:.4f} m/s), amplitude {f.amplitude:.4g}', file=out)
    print(f'regions: {", ".join(result.labels)}', file=out)
    print(f'wrote {path}', file=out)
    return 0
