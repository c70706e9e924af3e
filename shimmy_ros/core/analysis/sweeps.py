"""Brute-force shimmy sweeps: the settled oscillation speed by speed, by time simulation.

The alternative to continuation (:mod:`limit_cycles`): the fixed-step simulator at each
speed in turn, each starting from the previous end state; it finds only the stable cycles,
and sweeping up then down shows the hysteresis of a subcritical Hopf point.
"""

import dataclasses
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from shimmy_ros.core.analysis import oscillation
from shimmy_ros.core.physics.integrate import PAPER_DISTURBANCE_RAD, Simulator, Status
from shimmy_ros.core.physics.model import State
from shimmy_ros.core.physics.parameters import GearParameters


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """Settled oscillation at each speed of a sweep by time simulation."""

    direction: str                  #: 'up' or 'down'
    speeds_m_s: np.ndarray
    amplitudes_rad: np.ndarray      #: half peak-to-peak psi over the measuring window
    frequencies_hz: np.ndarray      #: NaN where there is no oscillation to measure
    verdicts: List[str]
    end_state: np.ndarray

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready form."""
        return {'direction': self.direction,
                'speeds_m_s': [float(v) for v in self.speeds_m_s],
                'amplitudes_rad': [float(a) for a in self.amplitudes_rad],
                'frequencies_hz': [None if not math.isfinite(f) else float(f)
                                   for f in self.frequencies_hz],
                'verdicts': list(self.verdicts)}


def sweep(params: GearParameters, speeds_m_s: Sequence[float], settle_s: float = 6.0,
          measure_s: float = 2.0, disturbance_rad: float = PAPER_DISTURBANCE_RAD,
          state: Optional[np.ndarray] = None, direction: str = 'up',
          dt_s: float = 1e-3) -> SweepResult:
    """Sweep the speeds by time simulation (brute force), in the order given.

    At each speed in turn (from the previous end state, psi disturbed by
    ``disturbance_rad``), simulate ``settle_s``, then measure over ``measure_s``.
    A run that leaves the model is recorded as 'diverged' and restarted from straight
    rolling at the next speed.
    """
    sim = Simulator(params, dt_s=dt_s)
    if state is not None:
        sim.reset(state)
    n_settle = int(round(settle_s / dt_s))
    n_measure = int(round(measure_s / dt_s))
    amps, freqs, verdicts = [], [], []
    for v in speeds_m_s:
        if sim.status != Status.OK:
            sim.reset()
        if disturbance_rad:
            sim.disturb(disturbance_rad)
        sim.advance(n_settle, float(v))
        if sim.status == Status.OK:
            seg = sim.advance(n_measure, float(v), record_every=1)
        if sim.status != Status.OK:
            amps.append(math.nan)
            freqs.append(math.nan)
            verdicts.append('diverged')
            continue
        psi = seg.states[:, State.PSI]
        osc = oscillation.measure(np.arange(psi.size) * dt_s, psi)
        amps.append(0.5 * float(np.ptp(psi)))
        freqs.append(osc.frequency_hz if osc is not None else math.nan)
        verdicts.append(osc.verdict if osc is not None else 'decaying')
    return SweepResult(direction, np.asarray(speeds_m_s, dtype=float), np.array(amps),
                       np.array(freqs), verdicts, sim.state.copy())


def up_down_sweeps(params: GearParameters, speeds_m_s: Sequence[float], settle_s: float = 6.0,
                   measure_s: float = 2.0) -> Tuple[SweepResult, SweepResult]:
    """Sweep up, then down: hysteresis shows.

    The up-sweep starts from straight rolling, with the paper's disturbance at each speed;
    the down-sweep starts from the up-sweep's end state, with no further disturbance.
    """
    speeds = np.sort(np.asarray(speeds_m_s, dtype=float))
    up = sweep(params, speeds, settle_s, measure_s, PAPER_DISTURBANCE_RAD, None, 'up')
    down = sweep(params, speeds[::-1], settle_s, measure_s, 0.0, up.end_state, 'down')
    return up, down
