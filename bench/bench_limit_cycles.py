#!/usr/bin/env python3
"""Benchmark of the limit-cycle analysis on the shipped default gear, on one core.

(a) one limit cycle by shooting (Newton on the return map with the monodromy matrix), at
    twice the critical velocity, from the end of a 10 s simulation (not timed).
(b) the whole branch of limit cycles from the Hopf point to 150 m/s by pseudo-arclength
    continuation, with Floquet multipliers at every point.
(c) the brute-force alternative at the same speeds: time simulation speed by speed (6 s to
    settle, 2 s to measure, from the previous end state), which finds only the stable
    cycles; the ratio (c) / (b) and the largest amplitude difference where both have a cycle.

Targets, as ratios to the brute-force peer (c) of the same run (the old absolute targets, 50
ms and 5 s, had margins of 4.8x and 10x over the README's figures; the ratios keep them): one
cycle by shooting <= 25x the sweep's time per speed; the branch <= 30x the whole sweep; the
amplitudes of both within 0.1 % above 1.1 v_c. Exits 1 when one is missed (printed).

Each timing is the min and median of --repeat runs (default 3) after a warm-up run (numba
compilation or cache load). Run: python bench/bench_limit_cycles.py [--repeat N]
"""

import argparse
from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import timed  # noqa: E402 (before numpy: one thread per process)
import numpy as np  # noqa: E402
from targets import Targets  # noqa: E402

from shimmy_ros.core.analysis import limit_cycles, stability  # noqa: E402
from shimmy_ros.core.physics.parameters import load_parameters  # noqa: E402

#: one cycle by shooting, against the brute-force sweep's time per speed
TARGET_CYCLE_RATIO = 25.0
#: the branch by continuation, against the brute-force sweep at the same speeds
TARGET_BRANCH_RATIO = 30.0
#: largest relative amplitude difference of branch and sweep above 1.1 v_c
TARGET_AMPLITUDE = 1e-3


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=3, help='timed runs per item (>= 3)')
    args = parser.parse_args(argv)
    repeat = max(3, args.repeat)
    params = load_parameters()
    vc = stability.critical_velocity(params).speed_m_s
    print(f'default gear ({params.tire_law}): critical velocity {vc:.3f} m/s; '
          f'min / median of {repeat} runs after a warm-up')

    speed = 2.0 * vc
    state, period = limit_cycles.guess_from_simulation(params, speed, 10.0)
    lo, med, cyc = timed(lambda: limit_cycles.find_limit_cycle(params, speed, state, period),
                         repeat)
    print(f'(a) one cycle by shooting at {speed:.2f} m/s: {1e3 * lo:.1f} / {1e3 * med:.1f} ms '
          f'-- {cyc.iterations} Newton iterations, '
          f'{cyc.steps_per_period} RK4 steps a period, psi amplitude '
          f'{np.degrees(cyc.psi_amplitude_rad):.3f} deg, {cyc.frequency_hz:.3f} Hz, '
          f'max |mu| {cyc.max_multiplier:.4f}, |mu_trivial - 1| '
          f'{abs(cyc.trivial_multiplier - 1):.1e}')

    lo_b, med_b, branch = timed(lambda: limit_cycles.continue_branch(params), repeat)
    h = branch.hopf
    print(f'(b) branch Hopf -> 150 m/s: {lo_b:.2f} / {med_b:.2f} s '
          f'-- {len(branch.cycles)} cycles, {len(branch.folds)} folds, '
          f'end: {branch.end}; Hopf {h.speed_m_s:.3f} m/s {h.kind}, l1 = '
          f'{h.lyapunov_coefficient:.4g} 1/(s rad^2)')

    speeds = np.unique(np.round(branch.speeds_m_s, 6))
    lo_s, med_s, sweep = timed(lambda: limit_cycles.sweep(params, speeds), repeat)
    both = [(v, a, c.psi_amplitude_rad) for v, a, c, verdict in
            zip(speeds, sweep.amplitudes_rad, [branch.cycle_at(v) for v in speeds],
                sweep.verdicts) if c is not None and verdict == 'limit_cycle']
    far = [abs(a / b - 1.0) for v, a, b in both if v > 1.1 * vc]
    near = [abs(a / b - 1.0) for v, a, b in both if v <= 1.1 * vc]
    print(f'(c) brute-force sweep at the same {speeds.size} speeds: {lo_s:.2f} / {med_s:.2f} s '
          f'-- ratio sweep / branch {med_s / med_b:.2f} (median); amplitude against the '
          f'branch above 1.1 v_c: max {100 * max(far):.3f} % over {len(far)} speeds; within '
          f'10 % of v_c ({len(near)} speeds) 8 s do not settle: max '
          f'{100 * max(near, default=0.0):.0f} %')
    targets = Targets('bench_limit_cycles')
    per_speed = med_s / speeds.size
    targets.check('(a) one cycle by shooting / sweep time per speed (medians)', med / per_speed,
                  '<=', TARGET_CYCLE_RATIO, 'one speed of the brute-force sweep')
    targets.check('(b) branch by continuation / brute-force sweep (medians)', med_b / med_s,
                  '<=', TARGET_BRANCH_RATIO, 'the sweep at the same speeds')
    targets.check('(c) amplitude, branch against sweep above 1.1 v_c, relative',
                  max(far, default=float('nan')), '<=', TARGET_AMPLITUDE)
    return targets.report()


if __name__ == '__main__':
    sys.exit(main())
