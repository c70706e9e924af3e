"""The quantities a study computes per sample: a registry of small classes.

A quantity reads its options from the specification (raising :class:`SpecError` naming
the bad key), declares its result columns (units in the names) and computes them for a
:class:`Chunk` of samples at once. To add one::

    @register
    class PeakLateralForce(Quantity):
        name = 'peak_lateral_force'
        description = 'largest lateral tire force of a disturbance response at a speed'

        def __init__(self, options, where):
            super().__init__(options, where, allowed=('speed_m_s',))
            self.speed_m_s = opt.number(self.options, 'speed_m_s', where, minimum=0.0,
                                        exclusive=True)

        def columns(self):
            return [Column(f'peak_lateral_force_n_at_{tag(self.speed_m_s)}_m_s',
                           'float64', 'N', self.description)]

        def compute(self, chunk):
            return {self.columns()[0].name: [peak_force(p, self.speed_m_s)
                                             for p in chunk.params]}

        def to_mapping(self):
            return {'speed_m_s': self.speed_m_s}

Float columns use NaN for "no value"; they are stored as nulls.
"""

import dataclasses
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence

import numpy as np

from shimmy_ros.core.analysis import fast_stability, limit_cycles
from shimmy_ros.core.analysis.fast_stability import Onset
from shimmy_ros.core.errors import ConvergenceError
from shimmy_ros.core.physics import runway
from shimmy_ros.core.physics.integrate import integrate, Status
from shimmy_ros.core.physics.model import N_STATES, Output, RUNAWAY_LIMITS, State
from shimmy_ros.core.physics.parameters import GearParameters
from shimmy_ros.core.study import options as opt
from shimmy_ros.core.study.options import SpecError
from shimmy_ros.core.study.sampling import RUNWAY_STREAM, stream

#: Torsional participation above which the onset mode is called torsional (else lateral).
TORSIONAL_SHARE_THRESHOLD = 0.5
#: Computing time of the critical-velocity search per sample, s (measured: 0.2-0.3 ms).
CRITICAL_COST_S = 3e-4
#: Most integration steps of a time-domain run: its record (states, outputs, speeds) takes
#: about 170 bytes a step, 170 MB at this limit (1000 s at the default 1 ms step).
MAX_TIME_DOMAIN_STEPS = 1_000_000
#: Most speeds of a spectral_abscissa quantity (one result column each).
MAX_SPEEDS = 256


@dataclasses.dataclass(frozen=True)
class Column:
    """One result column: name (with its unit), Arrow type, unit and meaning."""

    name: str
    kind: str            # 'float64', 'int64', 'string' or 'bool'
    unit: str
    description: str


class Chunk:
    """Samples ``start..stop-1`` of a study: their parameter sets, packed, with shared results.

    ``values`` holds the varied values (one column per varied parameter);
    ``speed_range_m_s`` and ``grid_step_m_s`` are the study's critical-velocity search
    settings; ``seed`` is the study seed (see :func:`stream`).
    """

    def __init__(self, start: int, params: Sequence[GearParameters], coefficients: np.ndarray,
                 seed: int, speed_range_m_s: tuple, grid_step_m_s: float,
                 values: Optional[np.ndarray] = None, plant=None):
        """``plant``: the samples' plant (:mod:`shimmy_ros.core.plants`; None: the default)."""
        from shimmy_ros.core import plants
        self.plant = plant or plants.get(plants.DEFAULT_PLANT)
        self.start = start
        self.values = values
        self.params = list(params)
        self.coefficients = coefficients
        self.seed = seed
        self.speed_range_m_s = speed_range_m_s
        self.grid_step_m_s = grid_step_m_s
        self._critical = None

    def __len__(self) -> int:
        return len(self.params)

    @property
    def computed_critical(self) -> bool:
        """True when a quantity asked for the critical velocities."""
        return self._critical is not None

    @property
    def indices(self) -> np.ndarray:
        """The study-wide sample indices of this chunk."""
        return np.arange(self.start, self.start + len(self.params))

    def stream(self, row: int, purpose: int) -> np.random.Generator:
        """The random stream of the sample in ``row`` for ``purpose``."""
        return stream(self.seed, self.start + row, purpose)

    def critical(self) -> fast_stability.CriticalBatch:
        """Critical velocities of the chunk (computed once, shared by the quantities)."""
        if self._critical is None:
            self._critical = self.plant.critical_batch(
                self.coefficients, self.speed_range_m_s, self.grid_step_m_s, self.params)
        return self._critical


class Quantity:
    """Base class: options, columns, compute and a cost estimate (s per sample)."""

    name = ''
    description = ''
    #: True when the quantity reads :meth:`Chunk.critical` (computed once per chunk).
    uses_critical = False
    #: True when it needs the compiled batch kernels of the default plant (Plant.batch_kernels).
    needs_batch_kernels = False

    def __init__(self, options: Optional[Mapping[str, Any]], where: str,
                 allowed: Sequence[str] = ()):
        options = {} if options is None else options
        if allowed:
            self.options = dict(opt.mapping(options, where, allowed))
        elif options:
            raise SpecError(where, f'takes no options, got {opt.brief(options)}')
        else:
            self.options = {}
        self.where = where

    def columns(self) -> List[Column]:
        """The columns this quantity adds to every row."""
        raise NotImplementedError

    def compute(self, chunk: Chunk) -> Dict[str, Any]:
        """Column name -> one value per sample of ``chunk``."""
        raise NotImplementedError

    def cost_s(self) -> float:
        """Estimated computing time per sample, s (sizes the chunks).

        Without the shared critical-velocity search (:data:`CRITICAL_COST_S`).
        """
        return 1e-4

    def to_mapping(self) -> Dict[str, Any]:
        """The normalised options."""
        return dict(self.options)


QUANTITIES: Dict[str, type] = {}


def register(cls: type) -> type:
    """Class decorator: make a quantity available to study specifications by its name."""
    QUANTITIES[cls.name] = cls
    return cls


def tag(speed_m_s: float) -> str:
    """A speed as a column-name fragment: 12.5 -> '12p5'."""
    return f'{speed_m_s:g}'.replace('.', 'p').replace('-', 'm').replace('+', '')


def parse(entries: Any, where: str = 'quantities') -> List[Quantity]:
    """Read the ``quantities`` list: names, or ``{name: options}`` single-key mappings."""
    if not isinstance(entries, list) or not entries:
        raise SpecError(where, f'must be a non-empty list of quantities (known: '
                               f'{", ".join(QUANTITIES)}), got {opt.brief(entries)}')
    out = []
    seen = set()
    for i, entry in enumerate(entries):
        key = opt.join(where, i)
        if isinstance(entry, str):
            name, options = entry, None
        elif isinstance(entry, Mapping) and len(entry) == 1:
            name, options = next(iter(entry.items()))
        else:
            raise SpecError(key, f'expected a quantity name or {{name: options}}, got '
                                 f'{opt.brief(entry)}')
        if name not in QUANTITIES:
            raise SpecError(key, f'unknown quantity {opt.brief(name)} (known: '
                                 f'{", ".join(QUANTITIES)})')
        if name in seen:
            raise SpecError(key, f'quantity {opt.brief(name)} is listed twice')
        seen.add(name)
        out.append(QUANTITIES[name](options, opt.join(key, name)))
    return out


def _nan_where(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    out = np.array(values, dtype=float)
    out[mask] = np.nan
    return out


@register
class CriticalVelocity(Quantity):
    """The lowest speed at which straight rolling loses stability, and the onset frequency."""

    name = 'critical_velocity'
    description = 'critical (shimmy onset) velocity and onset frequency, from the eigenvalues'
    uses_critical = True

    def columns(self) -> List[Column]:
        return [
            Column('critical_velocity_m_s', 'float64', 'm/s',
                   'lowest speed in the search range where the least stable eigenvalue '
                   'crosses zero (null: stable over the range; the range start: unstable '
                   'from the start)'),
            Column('onset_frequency_hz', 'float64', 'Hz',
                   'frequency of the least stable mode at the critical velocity'),
            Column('onset_status', 'string', '-', 'found, none or unstable_from_start'),
            Column('onset_kind', 'string', '-',
                   'hopf (oscillatory), divergence (real eigenvalue) or none'),
        ]

    def compute(self, chunk: Chunk) -> Dict[str, Any]:
        crit = chunk.critical()
        none = crit.onset == Onset.NONE
        status = {Onset.NONE: 'none', Onset.FOUND: 'found',
                  Onset.UNSTABLE_FROM_START: 'unstable_from_start'}
        kinds = []
        for onset, freq in zip(crit.onset, crit.frequency_hz):
            kinds.append('none' if onset == Onset.NONE else
                         ('hopf' if freq > 0.0 else 'divergence'))
        return {
            'critical_velocity_m_s': _nan_where(crit.speed_m_s, none),
            'onset_frequency_hz': _nan_where(crit.frequency_hz, none),
            'onset_status': [status[Onset(int(o))] for o in crit.onset],
            'onset_kind': kinds,
        }

    def cost_s(self) -> float:
        return 1e-6


@register
class OnsetMode(Quantity):
    """Torsional or lateral: which coordinates take part most in the onset mode."""

    name = 'onset_mode'
    description = 'mode of the onset by eigenvector participation (torsion psi or bending delta)'
    uses_critical = True

    def columns(self) -> List[Column]:
        return [
            Column('onset_mode', 'string', '-',
                   'torsional or lateral (null: no onset in the range)'),
            Column('torsional_participation_fraction', 'float64', '1',
                   'participation of psi, psi_dot against delta, delta_dot in the onset '
                   'mode (participation factors of right and left eigenvectors), 0-1'),
        ]

    def compute(self, chunk: Chunk) -> Dict[str, Any]:
        crit = chunk.critical()
        none = crit.onset == Onset.NONE
        share = _nan_where(crit.torsional_share, none)
        modes = [None if n else ('torsional' if s > TORSIONAL_SHARE_THRESHOLD else 'lateral')
                 for n, s in zip(none, share)]
        return {'onset_mode': modes, 'torsional_participation_fraction': share}

    def cost_s(self) -> float:
        return 1e-6


@register
class SpectralAbscissa(Quantity):
    """The largest eigenvalue real part at given speeds (growth rate of the least stable mode)."""

    name = 'spectral_abscissa'
    description = 'largest real part of the eigenvalues at given speeds'

    def __init__(self, options, where):
        super().__init__(options, where, allowed=('speeds_m_s',))
        given = self.options.get('speeds_m_s')
        if isinstance(given, list) and len(given) > MAX_SPEEDS:
            raise SpecError(opt.join(where, 'speeds_m_s'), f'{len(given)} speeds, more than '
                                                           f'the limit of {MAX_SPEEDS}')
        self.speeds_m_s = opt.numbers(self.options, 'speeds_m_s', where, minimum=0.0,
                                      exclusive=True)
        tags = [tag(v) for v in self.speeds_m_s]
        if len(set(tags)) != len(tags):
            raise SpecError(opt.join(where, 'speeds_m_s'),
                            f'repeated speed in {opt.brief(self.speeds_m_s)}')

    def columns(self) -> List[Column]:
        return [Column(f'spectral_abscissa_per_s_at_{tag(v)}_m_s', 'float64', '1/s',
                       f'largest eigenvalue real part at {v:g} m/s (positive: growing)')
                for v in self.speeds_m_s]

    def compute(self, chunk: Chunk) -> Dict[str, Any]:
        values = chunk.plant.spectral_abscissae(chunk.coefficients, self.speeds_m_s)
        return {c.name: values[:, j] for j, c in enumerate(self.columns())}

    def cost_s(self) -> float:
        return 3e-5 * len(self.speeds_m_s)

    def to_mapping(self) -> Dict[str, Any]:
        return {'speeds_m_s': list(self.speeds_m_s)}


@register
class TimeDomain(Quantity):
    """A simulated run from a shimmy-angle disturbance over a runway with a speed schedule."""

    name = 'time_domain'
    needs_batch_kernels = True
    description = ('time-domain run (RK4) on a runway with a speed schedule: peak psi, '
                   'RMS lateral force, settled amplitude')
    KEYS = ('duration_s', 'dt_s', 'disturbance_rad', 'settle_window_s', 'speed', 'runway')

    def __init__(self, options, where):
        super().__init__(options, where, allowed=self.KEYS)
        o = self.options
        self.duration_s = opt.number(o, 'duration_s', where, 10.0, minimum=0.0, exclusive=True)
        self.dt_s = opt.number(o, 'dt_s', where, 1e-3, minimum=0.0, exclusive=True)
        ratio = self.duration_s / self.dt_s
        if not ratio <= MAX_TIME_DOMAIN_STEPS + 0.5:
            raise SpecError(opt.join(where, 'duration_s'),
                            f'{self.duration_s:g} s at steps of {self.dt_s:g} s is more than '
                            f'the limit of {MAX_TIME_DOMAIN_STEPS} steps')
        self.steps = int(round(ratio))
        if self.steps < 1 or abs(self.steps * self.dt_s - self.duration_s) > 1e-9 * (
                self.duration_s):
            raise SpecError(opt.join(where, 'duration_s'), f'{self.duration_s:g} s is not a '
                                                           f'whole number of steps of '
                                                           f'{self.dt_s:g} s')
        self.disturbance_rad = opt.number(o, 'disturbance_rad', where, 1e-3)
        self.settle_window_s = opt.number(o, 'settle_window_s', where,
                                          min(1.0, self.duration_s), minimum=0.0,
                                          exclusive=True)
        if self.settle_window_s > self.duration_s:
            raise SpecError(opt.join(where, 'settle_window_s'),
                            f'{self.settle_window_s:g} s is longer than the run '
                            f'({self.duration_s:g} s)')
        self.speed = self._speed(o.get('speed'), opt.join(where, 'speed'))
        self.speeds = self._schedule()
        self.distance_m = float(np.sum(self.speeds) * self.dt_s)
        self.runway = self._runway(o.get('runway', {'kind': 'flat'}),
                                   opt.join(where, 'runway'))

    @staticmethod
    def _speed(entry, where):
        entry = opt.mapping(entry, where, ('constant_m_s', 'ramp_start_m_s', 'ramp_rate_m_s2',
                                           'ramp_end_m_s'))
        if 'constant_m_s' in entry:
            if len(entry) > 1:
                raise SpecError(opt.join(where, next(k for k in entry if k != 'constant_m_s')),
                                'give either constant_m_s or the ramp keys, not both')
            return {'constant_m_s': opt.number(entry, 'constant_m_s', where, minimum=0.0)}
        return {'ramp_start_m_s': opt.number(entry, 'ramp_start_m_s', where, minimum=0.0),
                'ramp_rate_m_s2': opt.number(entry, 'ramp_rate_m_s2', where, minimum=0.0),
                'ramp_end_m_s': opt.number(entry, 'ramp_end_m_s', where, minimum=0.0)}

    def _schedule(self) -> np.ndarray:
        """Forward speed held over each step (sampled at the step start), m/s."""
        s = self.speed
        if 'constant_m_s' in s:
            return np.full(self.steps, s['constant_m_s'])
        t = self.dt_s * np.arange(self.steps)
        start, end = s['ramp_start_m_s'], s['ramp_end_m_s']
        sign = 1.0 if end >= start else -1.0
        return np.clip(start + sign * s['ramp_rate_m_s2'] * t, min(start, end), max(start, end))

    def _runway(self, entry, where):
        entry = opt.mapping(entry, where)
        kind = opt.choice(entry, 'kind', where, ('flat', 'bump', 'iso8608'))
        if kind == 'flat':
            opt.mapping(entry, where, ('kind',))
            return {'kind': 'flat'}
        if kind == 'bump':
            opt.mapping(entry, where, ('kind', 'height_m', 'length_m', 'start_m'))
            return {'kind': 'bump', 'height_m': opt.number(entry, 'height_m', where),
                    'length_m': opt.number(entry, 'length_m', where, minimum=0.0,
                                           exclusive=True),
                    'start_m': opt.number(entry, 'start_m', where, 0.0)}
        opt.mapping(entry, where, ('kind', 'class', 'seed', 'spacing_m'))
        classes = entry.get('class', 'C')
        classes = [classes] if isinstance(classes, str) else classes
        if not isinstance(classes, list) or not classes:
            raise SpecError(opt.join(where, 'class'), f'must be a class A-H or a list of '
                                                      f'them, got {opt.brief(classes)}')
        for i, cls in enumerate(classes):
            if cls not in runway.ISO8608_CLASS_GD_N0_M3:
                raise SpecError(opt.join(opt.join(where, 'class'), i),
                                f'ISO 8608 class must be one of A-H, got {opt.brief(cls)}')
        out = {'kind': 'iso8608', 'class': classes,
               'spacing_m': opt.number(entry, 'spacing_m', where, 0.05, minimum=0.0,
                                       exclusive=True)}
        if 'seed' in entry:
            out['seed'] = opt.number(entry, 'seed', where, integer=True, minimum=0)
        points = (self.distance_m + 1.0) / out['spacing_m'] + 2
        if points > runway.MAX_PROFILE_POINTS:
            raise SpecError(opt.join(where, 'spacing_m'),
                            f'the run covers {self.distance_m:.0f} m: {points:.0f} profile '
                            f'points at {out["spacing_m"]:g} m, more than the limit of '
                            f'{runway.MAX_PROFILE_POINTS}')
        return out

    @property
    def random_runway(self) -> bool:
        """True when each sample draws its own ISO 8608 profile."""
        return self.runway['kind'] == 'iso8608'

    def columns(self) -> List[Column]:
        cols = [
            Column('peak_psi_rad', 'float64', 'rad', 'largest |psi| over the run'),
            Column('rms_lateral_force_n', 'float64', 'N',
                   'RMS of the tire lateral force F_R over the run'),
            Column('settled_amplitude_rad', 'float64', 'rad',
                   f'largest |psi| over the last {self.settle_window_s:g} s (inf: the run '
                   f'left the model range)'),
            Column('run_status', 'string', '-', 'ok, non_finite or runaway'),
        ]
        if self.random_runway:
            cols += [Column('runway_class', 'string', '-', 'ISO 8608 class of the profile'),
                     Column('runway_seed', 'int64', '-', 'seed of the ISO 8608 profile')]
        return cols

    def _profile(self, chunk: Chunk, row: int, shared):
        if not self.random_runway:
            return shared, None, None
        rng = chunk.stream(row, RUNWAY_STREAM)
        classes = self.runway['class']
        cls = classes[int(rng.integers(len(classes)))] if len(classes) > 1 else classes[0]
        seed = self.runway.get('seed')
        seed = int(rng.integers(2 ** 31)) if seed is None else int(seed)
        profile = runway.iso8608(cls, seed, self.distance_m + 1.0, self.runway['spacing_m'])
        return profile, cls, seed

    def compute(self, chunk: Chunk) -> Dict[str, Any]:
        n = len(chunk)
        peak, rms, settled = np.empty(n), np.empty(n), np.empty(n)
        status, classes, seeds = [], [], []
        shared = None
        if self.runway['kind'] == 'flat':
            shared = runway.flat()
        elif self.runway['kind'] == 'bump':
            shared = runway.cosine_bump(self.runway['height_m'], self.runway['length_m'],
                                        self.runway['start_m'])
        window = max(1, int(round(self.settle_window_s / self.dt_s)))
        x0 = np.zeros(N_STATES)
        x0[State.PSI] = self.disturbance_rad
        for row in range(n):
            profile, cls, seed = self._profile(chunk, row, shared)
            seg = integrate(x0, 0.0, self.speeds, self.dt_s, chunk.coefficients[row], profile, 1)
            psi = np.abs(seg.states[:, State.PSI])
            force = seg.outputs[:, Output.LATERAL_FORCE]
            peak[row] = max(abs(self.disturbance_rad), float(psi.max()) if psi.size else 0.0)
            rms[row] = math.sqrt(float(np.mean(force ** 2))) if force.size else 0.0
            settled[row] = float(psi[-window:].max()) if seg.status == Status.OK else math.inf
            status.append(seg.status.name.lower())
            classes.append(cls)
            seeds.append(seed)
        out = {'peak_psi_rad': peak, 'rms_lateral_force_n': rms,
               'settled_amplitude_rad': settled, 'run_status': status}
        if self.random_runway:
            out['runway_class'] = classes
            out['runway_seed'] = seeds
        return out

    def cost_s(self) -> float:
        profile = (self.distance_m / self.runway.get('spacing_m', 1.0) * 2e-8
                   if self.random_runway else 0.0)
        return self.steps * 3e-7 + profile

    def to_mapping(self) -> Dict[str, Any]:
        return {'duration_s': self.duration_s, 'dt_s': self.dt_s,
                'disturbance_rad': self.disturbance_rad,
                'settle_window_s': self.settle_window_s, 'speed': dict(self.speed),
                'runway': dict(self.runway)}


@register
class LimitCycleAmplitude(Quantity):
    """The shimmy limit cycle at a speed: amplitude and frequency of the stable one.

    The branch of periodic orbits is continued from the Hopf point
    (:func:`limit_cycles.continue_branch`) to a little above the larger of the speed and the
    critical velocity, so that a branch that first runs down in speed (a subcritical Hopf
    point, freeplay or dry friction) and folds back is followed past the speed too. Every
    crossing of the speed by the branch is solved exactly there by shooting
    (:func:`limit_cycles.find_limit_cycle`); the largest stable cycle is reported (the
    shimmy a disturbance settles into), else the largest unstable one. A plant without the
    dsj2023 kernels takes the same steps through the plant interface
    (:func:`shimmy_ros.core.analysis.continuation.cycles.continue_branch` and
    :func:`~shimmy_ros.core.analysis.continuation.cycles.cycles_at`); its amplitude is that
    of the plant's amplitude state (psi for the plants shipped).
    """

    name = 'limit_cycle_amplitude'
    description = 'shimmy limit cycle at a speed (continuation from the Hopf point, shooting)'
    uses_critical = True
    #: The branch is continued to this factor times max(speed, V_c), plus 0.5 m/s.
    BRANCH_MARGIN = 1.05

    def __init__(self, options, where):
        super().__init__(options, where, allowed=('speed_m_s',))
        self.speed_m_s = opt.number(self.options, 'speed_m_s', where, minimum=0.0,
                                    exclusive=True)
        suffix = f'at_{tag(self.speed_m_s)}_m_s'
        self.amplitude_col = f'limit_cycle_amplitude_rad_{suffix}'
        self.frequency_col = f'limit_cycle_frequency_hz_{suffix}'
        self.status_col = f'limit_cycle_status_{suffix}'

    def columns(self) -> List[Column]:
        v = self.speed_m_s
        return [
            Column(self.amplitude_col, 'float64', 'rad',
                   f'half the peak-to-peak psi of the limit cycle at {v:g} m/s (the largest '
                   f'stable one; null: none)'),
            Column(self.frequency_col, 'float64', 'Hz', f'its frequency at {v:g} m/s'),
            Column(self.status_col, 'string', '-',
                   'stable, unstable (only unstable cycles at the speed), none (the branch '
                   'does not reach the speed, or no Hopf point in the range), runaway (the '
                   "branch leaves the model's range first) or failed (no convergence)"),
        ]

    def cycle(self, params: GearParameters, critical_m_s: float):
        """(status, cycle or None) at the speed for one parameter set."""
        v = self.speed_m_s
        if not math.isfinite(critical_m_s):
            return 'none', None
        limit = self.BRANCH_MARGIN * max(v, critical_m_s) + 0.5
        try:
            branch = limit_cycles.continue_branch(params, speed_limit_m_s=limit)
        except ConvergenceError:
            return 'failed', None
        found = []
        for a, b in zip(branch.cycles, branch.cycles[1:]):
            if a.speed_m_s == b.speed_m_s or (a.speed_m_s - v) * (b.speed_m_s - v) > 0.0:
                continue
            frac = (v - a.speed_m_s) / (b.speed_m_s - a.speed_m_s)
            state = a.state + frac * (b.state - a.state)
            period = a.period_s + frac * (b.period_s - a.period_s)
            try:
                found.append(limit_cycles.find_limit_cycle(params, v, state, period,
                                                           a.steps_per_period))
            except ConvergenceError:
                continue
        stable = [c for c in found if c.stable]
        if stable or found:
            best = max(stable or found, key=lambda c: c.psi_amplitude_rad)
            return ('stable' if best.stable else 'unstable'), best
        if any(c.psi_max_rad > RUNAWAY_LIMITS[State.PSI]
               for c in branch.cycles):
            return 'runaway', None
        return 'none', None

    def plant_cycle(self, plant, gear, critical_m_s: float, lowest_m_s: float):
        """(status, amplitude, frequency) at the speed for a plant's gear (generic cycles)."""
        from shimmy_ros.core.analysis.continuation import cycles
        v = self.speed_m_s
        if not math.isfinite(critical_m_s):
            return 'none', math.nan, math.nan
        limit = self.BRANCH_MARGIN * max(v, critical_m_s) + 0.5
        try:
            branch = cycles.continue_branch(plant, gear.values, critical_m_s,
                                            (lowest_m_s, limit))
            found = cycles.cycles_at(plant, gear.values, branch, [v])
        except ConvergenceError:
            return 'failed', math.nan, math.nan
        stable = [c for c in found if c.stable]
        if stable or found:
            best = max(stable or found, key=lambda c: c.amplitude)
            return ('stable' if best.stable else 'unstable'), best.amplitude, \
                best.frequency_hz
        limits = dict(plant.runaway_limits)
        cap = limits.get(plant.amplitude_state, math.inf)
        if any(c.amplitude > cap for c in branch.cycles):
            return 'runaway', math.nan, math.nan
        return 'none', math.nan, math.nan

    def compute(self, chunk: Chunk) -> Dict[str, Any]:
        crit = chunk.critical()
        amplitude, frequency, status = [], [], []
        for row, params in enumerate(chunk.params):
            vc = crit.speed_m_s[row] if crit.onset[row] == Onset.FOUND else math.nan
            if not chunk.plant.batch_kernels:
                state, amp, freq = self.plant_cycle(chunk.plant, params, vc,
                                                    float(chunk.speed_range_m_s[0]))
                status.append(state)
                amplitude.append(amp)
                frequency.append(freq)
                continue
            state, cyc = self.cycle(params, vc)
            status.append(state)
            amplitude.append(cyc.psi_amplitude_rad if cyc is not None else math.nan)
            frequency.append(cyc.frequency_hz if cyc is not None else math.nan)
        return {self.amplitude_col: amplitude, self.frequency_col: frequency,
                self.status_col: status}

    def cost_s(self) -> float:
        return 1.0

    def to_mapping(self) -> Dict[str, Any]:
        return {'speed_m_s': self.speed_m_s}
