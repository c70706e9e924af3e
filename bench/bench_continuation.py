#!/usr/bin/env python3
"""Benchmark of the two-parameter continuation (shimmy_ros.core.analysis.continuation).

(a) a Hopf curve of 200 points: the dsj2023 default gear in (V, C_psi) from its Hopf point
    (pseudo-arclength, equilibrium solved along, first Lyapunov coefficient and mode family
    at every point). Target: <= 2 s. Peer, side by side: the same boundary the way a grid
    study gets it, the critical-velocity search (eigenvalue grid + Brent) at each of the
    curve's 200 C_psi values; the ratio and the largest speed difference are printed.
(b) the (V, F_z) chart of the thota2009 plant over V 0.5-200 m/s, F_z 5-200 kN: every Hopf
    curve in the box (seeded at 3 loads), its GH / HH / ZH points and the 60 x 40 region grid.
    Target: <= 10 s.

(c) AUTO-07p's time on the same curves, printed beside ours (when AUTO and gfortran are
    installed; ``scripts/run_auto.py`` drives it): the dsj2023 Hopf curve in (V, C_psi) from
    the same Hopf point, 200 points (AUTO's two-parameter HB continuation, ISW=2, its
    codim-2 detection on), and the thota2009 torsional Hopf loop in (V, F_z) once around
    (ours: continue_curve until it closes, with the GH/HH points located). AUTO's figure is
    its process's CPU time; ours wall time, both min of the runs. No target: AUTO is printed
    for comparison (issue 22).

Each timing is the min and median of --repeat runs after a warm-up (numba compilation or
cache load). Exits 1 when a target is missed, naming it.
Run: python bench/bench_continuation.py [--repeat N]
"""

import argparse
import importlib.util
from pathlib import Path
import shutil
import sys
import tempfile

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import REPO, timed  # noqa: E402 (before numpy: one thread per process)

from shimmy_ros.core import plants  # noqa: E402
from shimmy_ros.core.analysis import stability  # noqa: E402
from shimmy_ros.core.analysis.continuation import chart, codim2, hopf  # noqa: E402
from shimmy_ros.core.physics import parameters as gear  # noqa: E402

TARGET_CURVE_S = 2.0
TARGET_CHART_S = 10.0
CURVE_POINTS = 200


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=3, help='timed runs per item (>= 1)')
    args = parser.parse_args(argv)
    repeat = max(1, args.repeat)
    missed = []

    plant = plants.get('dsj2023')
    values = plant.defaults()
    vc = stability.critical_velocity(gear.load_parameters()).speed_m_s
    box = ((1.0, 150.0), (0.0, 1000.0))

    def curve():
        return hopf.curve_through(plant, values, 'torsional_damping_nm_s_per_rad', vc, box,
                                  points=CURVE_POINTS, ds_max=0.02)

    lo, med, result = timed(curve, repeat)
    v, c_psi, freq, _ = result.arrays()
    print(f'(a) dsj2023 Hopf curve in (V, C_psi), {len(v)} points: {lo:.2f} / {med:.2f} s '
          f'(target <= {TARGET_CURVE_S:g} s) -- V {v.min():.2f}-{v.max():.2f} m/s, C_psi '
          f'{c_psi.min():.3f}-{c_psi.max():.3f} N m s/rad, end {result.end}')
    if len(v) < CURVE_POINTS:
        missed.append(f'(a) the curve has {len(v)} < {CURVE_POINTS} points')
    if lo > TARGET_CURVE_S:
        missed.append(f'(a) Hopf curve {lo:.2f} s > {TARGET_CURVE_S:g} s')
    shipped = gear.load_parameters()

    def peer():
        return [stability.critical_velocity(shipped.replace(
            torsional_damping_nm_s_per_rad=float(c))).speed_m_s for c in c_psi]

    lo_p, med_p, speeds = timed(peer, repeat)
    diff = max(abs(a - b) for a, b in zip(speeds, v) if a is not None)
    print(f'    peer: critical-velocity search at the same {len(c_psi)} C_psi values: '
          f'{lo_p:.2f} / {med_p:.2f} s, {lo_p / lo:.2f} x the curve; largest speed '
          f'difference {diff:.2e} m/s')

    thota = plants.get('thota2009')

    def thota_chart():
        return chart.compute(thota, thota.defaults(), 'vertical_force_n', (5e3, 2e5),
                             (0.5, 200.0), max_points=2000)

    lo_c, med_c, ch = timed(thota_chart, repeat)
    codim2 = ', '.join(f'{p.kind} {p.speed_m_s:.2f} m/s {p.parameter:.0f} N'
                       for p in ch.codim2()) or 'none'
    print(f'(b) thota2009 (V, F_z) chart: {lo_c:.2f} / {med_c:.2f} s (target <= '
          f'{TARGET_CHART_S:g} s) -- {len(ch.curves)} curves, '
          f'{sum(len(c.points) for c in ch.curves)} points, regions {", ".join(ch.labels)}; '
          f'codim-2: {codim2}')
    if lo_c > TARGET_CHART_S:
        missed.append(f'(b) Thota chart {lo_c:.2f} s > {TARGET_CHART_S:g} s')
    auto_beside(repeat, lo, len(v), thota)
    for text in missed:
        print(f'MISSED: {text}')
    return 1 if missed else 0


def _runner():
    spec = importlib.util.spec_from_file_location(
        'run_auto', REPO / 'scripts' / 'run_auto.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def auto_beside(repeat, ours_curve_s, ours_points, thota):
    """(c): AUTO-07p's CPU time on the same two curves, beside ours."""
    run_auto = _runner()
    if not run_auto.available():
        print('(c) AUTO-07p not installed (apt-get install -y auto-07p gfortran): not compared')
        return
    with tempfile.TemporaryDirectory(prefix='shimmy_bench_auto_') as tmp:
        work = Path(tmp)
        exe = run_auto._link(work)
        eq, _ = run_auto.case_constants('magic_formula')      # the default gear's tire law
        rows, _ = run_auto._run(exe, work, run_auto.constants_text(eq))
        hb = [r for r in rows if r['type'] == 'HB'][0]
        shutil.copy(work / 'fort.8', work / 's.eq')
        index = run_auto.FIRST_GEAR_PAR + run_auto.GEAR_NAMES.index(
            'torsional_damping_nm_s_per_rad')
        curve = dict(run_auto.COMMON, IPS=1, ISW=2, ISP=2, ILP=0, IRS=hb['label'],
                     ICP=[1, index], NTST=20, NMX=CURVE_POINTS, DS=0.01, DSMAX=0.5,
                     UZSTOP={1: [1.0, 150.0], index: [0.0, 1000.0]})
        col = f'PAR({index})'
        up = None                     # the direction of growing C_psi, as ours
        for ds in (0.01, -0.01):
            text = run_auto.constants_text(dict(curve, DS=ds))
            try:
                crow, _ = run_auto._run(exe, work, text, restart=work / 's.eq')
            except RuntimeError:          # AUTO stopped at once (the box's edge that way)
                continue
            if crow[-1][col] > crow[0][col]:
                up = text
        cpu, n_auto = [], 0
        for _ in range(repeat):
            crow, (_, cpu_s) = run_auto._run(exe, work, up, restart=work / 's.eq')
            cpu.append(cpu_s)
            n_auto = len(crow)
        print(f'(c) AUTO-07p, the same dsj2023 curve: {n_auto} points in {min(cpu):.2f} s CPU '
              f'(ours {ours_points} points in {ours_curve_s:.2f} s: {ours_curve_s / min(cpu):.2f}'
              f' x AUTO) -- C_psi {min(r[col] for r in crow):.3f}-'
              f'{max(r[col] for r in crow):.3f} N m s/rad')
        exe = run_auto._link(work, run_auto.plant_equations('thota2009'))
        eq, _, hbc = run_auto.plant_constants('thota2009')
        rows, _ = run_auto._run(exe, work, run_auto.constants_text(eq, 'thota2009'))
        start = [r for r in rows if r['type'] == 'HB'][run_auto.PLANTS['thota2009']['hopf_index']]
        shutil.copy(work / 'fort.8', work / 's.eq')
        hbc.update(IRS=start['label'], NMX=400)
        text = run_auto.constants_text(hbc, 'thota2009')
        cpu = []
        for _ in range(repeat):
            trow, (_, cpu_s) = run_auto._run(exe, work, text, restart=work / 's.eq')
            cpu.append(cpu_s)
    values = thota.defaults()
    system = hopf.HopfSystem(thota, values, 'vertical_force_n')
    seed = min(hopf.seeds(system, values['vertical_force_n'], (0.5, 200.0)),
               key=lambda u: abs(u[0] * hopf.SPEED_SCALE_M_S - start['PAR(1)']))

    def loop():
        c = hopf.continue_curve(system, seed, ((0.5, 200.0), (5e3, 2e5)), max_points=2000)
        c.codim2 = codim2.locate(system, c)
        return c

    lo_l, _, ours = timed(loop, repeat)
    kinds = sum(1 for r in trow if r['type'] in ('GH', 'HH'))
    print(f'    AUTO-07p, the thota2009 torsional loop in (V, F_z): {len(trow)} points '
          f'({kinds} GH/HH detections) in {min(cpu):.2f} s CPU; ours once around '
          f'({ours.end}, {len(ours.points)} points, {len(ours.codim2)} codim-2 points located) '
          f'in {lo_l:.2f} s: {lo_l / min(cpu):.2f} x AUTO')


if __name__ == '__main__':
    sys.exit(main())
