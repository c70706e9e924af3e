"""Dry friction done right: what a smoothed Coulomb gear's stability is, smoothing removed.

A regularised Coulomb moment M_f tanh(psi_dot / w) has the slope M_f / w at rest: to the
linearisation it is a viscous damper that grows without bound as w -> 0. So the critical
speed of straight rolling (a Hopf point) depends on the smoothing width and moves to
infinity in the limit (issue 22, measured on the shipped gear with M_f = 1 N m: w = 0.3 /
0.1 / 0.03 / 0.01 rad/s gives 23.7 / 35.7 / 81.9 m/s / none). What does not depend on w is
the fold of the limit cycles born there: the speed above which a disturbance of finite size
can start sustained shimmy (17.749 m/s in that case). :func:`fold_against_smoothing`
computes both for a list of widths (the limit as w -> 0); :func:`smoothing_note` is the
sentence the tools print for such a gear.
"""

import dataclasses
from typing import Any, List, Mapping, Optional, Sequence

from shimmy_ros.core.plants.base import Plant


def smoothing_note(plant: Plant, values: Mapping[str, Any]) -> Optional[str]:
    """One sentence for a plant with an active regularisation, else None."""
    active = plant.smoothing_parameters(values)
    if not active:
        return None
    names = ', '.join(f'{k} = {values[k]:g} ({v})' for k, v in active.items())
    return (f'smoothed nonlinearity: {names}. The Hopf curves and critical speeds of the '
            f'linearisation depend on that width (it acts as a damping at rest) and recede '
            f'as it goes to 0; the fold of limit cycles does not: read the onset of '
            f'shimmy from the fold (shimmy_stability without --chart prints it).')


@dataclasses.dataclass(frozen=True)
class SmoothingRow:
    """Hopf speed (linear, smoothing-dependent) and fold of cycles at one width."""

    width: float
    hopf_speed_m_s: Optional[float]
    fold_speed_m_s: Optional[float]


def fold_against_smoothing(params, widths: Sequence[float],
                           speed_limit_m_s: float = 100.0) -> List[SmoothingRow]:
    """Critical speed and fold of cycles against the dry-friction smoothing width.

    For the dsj2023 gear ``params`` with dry friction: the critical speed and the lowest fold
    of the cycle branch for each ``torsional_friction_smoothing_rad_s`` in ``widths``. The
    fold is that of the branch continued from the Hopf point; with no Hopf point in the range
    (small widths) there is no branch to continue and the fold is None.
    """
    from shimmy_ros.core.analysis import limit_cycles, stability
    rows = []
    for w in widths:
        p = params.replace(torsional_friction_smoothing_rad_s=float(w))
        vc = stability.critical_velocity(p, (stability.DEFAULT_SPEED_RANGE_M_S[0],
                                             speed_limit_m_s))
        fold = None
        if vc.found:
            branch = limit_cycles.continue_branch(p, speed_limit_m_s)
            if branch.folds:
                fold = min(f.speed_m_s for f in branch.folds)
        rows.append(SmoothingRow(float(w), vc.speed_m_s if vc.found else None, fold))
    return rows
