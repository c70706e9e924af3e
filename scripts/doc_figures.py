#!/usr/bin/env python3
"""Draw the documentation's figures with the package's own analysis (docs/figures/*.png).

``shimmy_onset.png`` (the README's picture): on the left, the growth rate of the least stable
mode of straight rolling against speed, with and without the gyroscopic couples
(``stability.spectral_abscissa``), the critical velocity marked (``stability.critical_velocity``);
on the right, the shimmy limit cycles past it (``limit_cycles.continue_branch``: amplitude of
psi, stable solid, unstable dashed). Shipped gear, flat runway. About 10 s.

Usage: ``.venv/bin/python scripts/doc_figures.py [--output-dir docs/figures] [--max-speed 40]``
"""

import argparse
from pathlib import Path
import sys

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:          # run from a checkout: draw with this tree's code
    sys.path.insert(0, str(REPO))

from shimmy_ros.core.analysis import limit_cycles, stability  # noqa: E402
from shimmy_ros.core.physics.parameters import load_parameters  # noqa: E402


def shimmy_onset(path: Path, max_speed_m_s: float) -> dict:
    """Write the two-panel onset figure to ``path``; return the figures it shows."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    gear = load_parameters()
    without = gear.replace(gyroscopic_tilting=False, gyroscopic_swivelling=False,
                           gyroscopic_vertical=False)
    speeds = np.linspace(0.5, max_speed_m_s, 400)
    onset = stability.critical_velocity(gear)
    branch = limit_cycles.continue_branch(gear, max_speed_m_s)

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    left.plot(speeds, stability.spectral_abscissa(gear, speeds), color='C0',
              label='with the gyroscopic couples')
    left.plot(speeds, stability.spectral_abscissa(without, speeds), color='C7', ls='--',
              label='without them')
    left.axhline(0.0, color='k', lw=0.8)
    left.axvline(onset.speed_m_s, color='C3', lw=1.0, ls=':')
    left.annotate(f'critical velocity {onset.speed_m_s:.2f} m/s\n'
                  f'({onset.speed_m_s * stability.MS_TO_KMH:.1f} km/h, '
                  f'{onset.frequency_hz:.2f} Hz)',
                  (onset.speed_m_s, 0.0), xytext=(-120, 45), textcoords='offset points',
                  fontsize=8, color='C3',
                  arrowprops={'arrowstyle': '->', 'color': 'C3'})
    left.set_xlabel('forward speed (m/s)')
    left.set_ylabel('growth rate of the least stable mode (1/s)')
    left.set_title('Straight rolling: stable below, shimmy above', fontsize=10)
    left.legend(fontsize=8, loc='lower right')
    left.grid(alpha=0.3)

    v = branch.speeds_m_s
    amplitude = np.degrees(branch.amplitudes_rad)
    for k in range(len(v) - 1):
        both = branch.stable[k] and branch.stable[k + 1]
        right.plot(v[k:k + 2], amplitude[k:k + 2], '-' if both else '--', color='C0')
    right.plot([0.5, onset.speed_m_s], [0.0, 0.0], color='k', lw=1.5)
    right.plot([onset.speed_m_s, max_speed_m_s], [0.0, 0.0], '--', color='k', lw=1.5)
    right.plot([onset.speed_m_s], [0.0], '*', color='C3', ms=12,
               label=f'Hopf point ({branch.hopf.kind})')
    right.plot([], [], color='C0', label='limit cycles (stable)')
    right.plot([], [], '--', color='k', label='straight rolling, unstable')
    right.set_xlabel('forward speed (m/s)')
    right.set_ylabel('shimmy amplitude, half peak-to-peak psi (deg)')
    right.set_title(f'Past the onset: limit cycles ({gear.tire_law} tire)', fontsize=10)
    right.legend(fontsize=8, loc='lower right')
    right.grid(alpha=0.3)
    fig.suptitle('Shipped light-aircraft nose gear, flat runway (shimmy_ros)', fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, metadata={'Software': None})
    plt.close(fig)
    return {'critical_velocity_m_s': onset.speed_m_s, 'onset_frequency_hz': onset.frequency_hz,
            'hopf': branch.hopf.kind, 'cycles': len(branch.cycles)}


def main(argv=None) -> int:
    """Draw every figure of the documents."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--output-dir', type=Path, default=REPO / 'docs' / 'figures',
                        help='where the PNG files go (default: docs/figures)')
    parser.add_argument('--max-speed', type=float, default=40.0, metavar='M_S',
                        help='top of the speed axis, m/s (default 40)')
    args = parser.parse_args(argv)
    if not 20.0 <= args.max_speed <= 150.0:
        parser.error(f'--max-speed = {args.max_speed} is outside [20, 150]')
    path = args.output_dir / 'shimmy_onset.png'
    shown = shimmy_onset(path, args.max_speed)
    print(f'wrote {path}: ' + ', '.join(f'{k} {v}' for k, v in shown.items()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
