#!/usr/bin/env python3
"""Check of the rare-event estimate on the gear: against 10^6 plain samples, and at P ~ 1e-5.

The distributions are those of config/study_tolerances.yaml (6 parameters: damper
lognormal 20 %, mass uniform +-150 kg, inertias 10 %, stiffnesses 5 %).

(a) P(V_c < 5.3 m/s) ~ 1e-3: importance sampling about the design point (4000 samples)
    against a plain Monte Carlo study of 10^6 samples of the same distributions (the
    study's own sampling, 2 workers). Target: the two agree within their combined 95 %
    interval, |P_IS - P_MC| <= sqrt(h_IS^2 + h_MC^2) (h: half-widths; Clopper-Pearson for
    plain Monte Carlo), and the importance-sampling interval is narrower.
(b) P(V_c < 3.7 m/s) ~ 1e-5 (plain Monte Carlo would need about 4e7 samples for +-10 %):
    importance sampling within 10^4 model evaluations in all (design-point search
    included). Target: 95 % half-width <= 10 % of the estimate, evaluations <= 10^4.

Prints the figures; exits 1 when a target is missed. (a) takes a few minutes on 2 cores
(--plain N makes the Monte Carlo smaller: the check then is weaker, and is said so).
Run: python bench/bench_rare_event.py [--plain N]
"""

import argparse
import logging
import math
import os
from pathlib import Path
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import REPO, STUDY_TOLERANCES  # noqa: E402 (before numpy: one thread per process)
from targets import Targets  # noqa: E402
import yaml  # noqa: E402

from shimmy_ros.core.study import execution, rare_event, results  # noqa: E402
from shimmy_ros.core.study.spec import from_mapping  # noqa: E402

SPEED_1E3 = 5.3
SPEED_1E5 = 3.7


def spec(samples, speed, rare_samples):
    data = yaml.safe_load(STUDY_TOLERANCES.read_text())
    data['monte_carlo']['samples'] = samples
    data['quantities'] = ['critical_velocity']
    data['reference_speed_m_s'] = speed
    data['elasticities'] = False
    data['rare_event'] = {'samples': rare_samples, 'seed': 11}
    return from_mapping(data, base_dir=REPO / 'config')


def show(label, out):
    lo, hi = out['confidence_interval']
    print(f'    {label}: P = {out["probability"]:.4g}, 95 % CI [{lo:.4g}, {hi:.4g}] '
          f'(+-{100 * out["relative_half_width"]:.1f} %), {out["evaluations"]} evaluations '
          f'({out["search_evaluations"]} for the design point, beta {out["beta"]:.3f}, '
          f'FORM {out["form_probability"]:.3g})')


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--plain', type=int, default=10 ** 6,
                        help='plain Monte Carlo samples of (a) (default 10^6)')
    args = parser.parse_args()
    targets = Targets('bench_rare_event')

    print(f'(a) P(V_c < {SPEED_1E3} m/s): importance sampling against {args.plain} plain '
          f'samples (load average {os.getloadavg()[0]:.2f})')
    s = spec(args.plain, SPEED_1E3, 4000)
    t0 = time.perf_counter()
    out = rare_event.gear_estimate(s)
    t_is = time.perf_counter() - t0
    show(f'importance sampling ({t_is:.1f} s)', out)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run = execution.run_study(s, Path(tmp) / 'plain',
                                  lambda: execution.DaskExecutor(workers=2), progress=False)
        table = results.read_results(run.directory, ['critical_velocity_m_s'])
        plain = results.shimmy_probability(table.column('critical_velocity_m_s').to_numpy(
            zero_copy_only=False), SPEED_1E3)
        t_mc = time.perf_counter() - t0
    plo, phi = plain['confidence_interval']
    print(f'    plain Monte Carlo ({t_mc:.1f} s): P = {plain["probability"]:.4g} '
          f'({plain["shimmy_samples"]} of {plain["samples"]}), 95 % CI [{plo:.4g}, {phi:.4g}]')
    h_is = 0.5 * (out['confidence_interval'][1] - out['confidence_interval'][0])
    h_mc = 0.5 * (phi - plo)
    diff = abs(out['probability'] - plain['probability'])
    if args.plain < 10 ** 6:
        print(f'    (only {args.plain} plain samples: a weaker check than the 10^6 asked)')
    targets.check('(a) |P_IS - P_MC| / combined 95 % half-width', diff / math.hypot(h_is, h_mc),
                  '<=', 1.0)
    targets.check('(a) importance-sampling half-width / plain Monte Carlo half-width',
                  h_is / h_mc, '<=', 1.0, f'{args.plain} plain samples')

    print(f'\n(b) P(V_c < {SPEED_1E5} m/s) with at most 10^4 evaluations')
    s = spec(10, SPEED_1E5, 9000)
    t0 = time.perf_counter()
    out = rare_event.gear_estimate(s)
    show(f'importance sampling ({time.perf_counter() - t0:.1f} s)', out)
    targets.within('(b) estimate (expected about 1e-5)', out['probability'], 1e-6, 1e-4)
    targets.check('(b) 95 % half-width / estimate', out['relative_half_width'], '<=', 0.1)
    targets.check('(b) model evaluations, design point included', out['evaluations'], '<=',
                  10 ** 4)
    return targets.report()


if __name__ == '__main__':
    logging.getLogger('distributed').setLevel(logging.ERROR)
    sys.exit(main())
