#!/usr/bin/env python3
"""Benchmark of the exact delay analysis of the damper loop, side by side in one run on one core.

(a) one point of the (K, loop delay) stability chart: the collocated spectrum with its
    rightmost roots polished. Peer: LAPACK's eigenvalues of the same collocation matrix
    alone (the floor of the method). Target: <= 3x the peer; the issue's 50 ms per point is
    printed beside it.
(b) one exact closed-loop critical velocity, against the Pade approximant of order 10 (the
    accurate approximation; its answer is printed with the relative difference). Target:
    <= 40x the Pade search (the price of exactness, stated so a regression shows).
(c) one delay margin (gain crossovers on 400 frequencies a decade). Target: <= 2x (a).

Each figure is the min and median of --repeat runs. Exits 1 when a target is missed.

Run: python bench/bench_delay.py [--repeat N]
"""

import argparse
from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import timed  # noqa: E402 (before numpy: one thread per process)
import numpy as np  # noqa: E402
from targets import Targets  # noqa: E402

from shimmy_ros.core.analysis import closed_loop, delay  # noqa: E402
from shimmy_ros.core.physics import model  # noqa: E402
from shimmy_ros.core.physics.parameters import load_parameters  # noqa: E402

GAIN, DELAY_S, SPEED = 5.0, 0.04, 25.0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=7, help='runs per figure (default 7)')
    args = parser.parse_args(argv)
    params = load_parameters()
    c = model.pack(params)
    a, a1 = delay.loop_matrices(c, SPEED, GAIN)
    g = delay.generator_matrix(a, a1, DELAY_S)
    targets = Targets('bench_delay')

    point = timed(lambda: delay.rightmost_roots(c, SPEED, GAIN, DELAY_S, count=3,
                                                check=False), args.repeat)
    floor = timed(lambda: np.linalg.eigvals(g), args.repeat)
    print(f'(a) chart point at {SPEED:g} m/s, K = {GAIN:g}, T = {DELAY_S * 1e3:g} ms '
          f'({g.shape[0]} x {g.shape[0]} collocation): {point[0] * 1e3:.2f} / '
          f'{point[1] * 1e3:.2f} ms (min / median); LAPACK eigenvalues alone '
          f'{floor[0] * 1e3:.2f} / {floor[1] * 1e3:.2f} ms; the issue asks <= 50 ms')
    targets.check('chart point / eigenvalues alone (median)', point[1] / floor[1], '<=', 3.0)

    exact_cv = delay.critical_velocity(params, GAIN, DELAY_S)
    pade_loop = closed_loop.DamperLoop(GAIN, DELAY_S, 10)
    pade_cv = closed_loop.critical_velocity(params, pade_loop)
    exact = timed(lambda: delay.critical_velocity(params, GAIN, DELAY_S), args.repeat)
    pade = timed(lambda: closed_loop.critical_velocity(params, pade_loop), args.repeat)
    print(f'(b) critical velocity: exact {exact_cv.speed_m_s:.6f} m/s in {exact[0] * 1e3:.1f} / '
          f'{exact[1] * 1e3:.1f} ms; Pade order 10 {pade_cv.speed_m_s:.6f} m/s '
          f'({(pade_cv.speed_m_s / exact_cv.speed_m_s - 1) * 100:+.2e} %) in '
          f'{pade[0] * 1e3:.1f} / {pade[1] * 1e3:.1f} ms')
    targets.check('exact / Pade-10 critical velocity (median)', exact[1] / pade[1], '<=',
                  40.0)

    margin = timed(lambda: delay.delay_margin(params, 12.0, GAIN, 0.005), args.repeat)
    m = delay.delay_margin(params, 12.0, GAIN, 0.005)
    print(f'(c) delay margin: {m.describe()}; {margin[0] * 1e3:.2f} / {margin[1] * 1e3:.2f} ms')
    targets.check('delay margin / chart point (median)', margin[1] / point[1], '<=', 2.0)
    return targets.report()


if __name__ == '__main__':
    sys.exit(main())
