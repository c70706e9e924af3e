"""Sample values of a study: grid points and truncated distributions, per-sample random streams.

Every random number a sample uses comes from its own stream, seeded by the study seed and
the sample's index only (numpy ``SeedSequence(seed, spawn_key=(index, purpose))``): one
stream for the varied parameters, one for the runway. A sample's values are therefore the
same whichever chunk, worker or order computes it.

Varied parameters are generic over the numeric fields of
:class:`~shimmy_ros.core.physics.parameters.GearParameters`; switches and any other
non-numeric field are refused. Distributions are truncated to the parameter's valid range
(its constraint: positive, non-negative, ...) and to optional ``min``/``max`` bounds, by
inverse-CDF sampling: exactly one uniform number per parameter and sample.
"""

import dataclasses
import math
from typing import Any, Mapping, Sequence, Tuple

import numpy as np
from scipy.special import ndtr, ndtri

from shimmy_ros.core import plants
from shimmy_ros.core.physics import parameters as gear
from shimmy_ros.core.study import options as opt
from shimmy_ros.core.study.options import SpecError

#: Stream purposes: a sample's parameters and its runway have separate streams.
PARAMETER_STREAM = 0
RUNWAY_STREAM = 1

DISTRIBUTIONS = ('uniform', 'normal', 'lognormal')
#: Most values of one grid axis (a larger grid is a product of axes, or a Monte Carlo study).
MAX_AXIS_VALUES = 100_000
#: Most varied parameters of a study.
MAX_VARIED = 64


def stream(seed: int, index: int, purpose: int) -> np.random.Generator:
    """The random stream of one sample for one purpose (depends on nothing else)."""
    return np.random.Generator(np.random.PCG64(
        np.random.SeedSequence(int(seed), spawn_key=(int(index), int(purpose)))))


def valid_interval(name: str, plant=None) -> Tuple[float, float, bool, bool]:
    """(lower, upper, lower open, upper open): the values a gear parameter may take.

    ``plant``: the study's plant (:mod:`shimmy_ros.core.plants`; None: the default one).
    """
    return (plant or plants.get(plants.DEFAULT_PLANT)).interval(name)


def in_interval(value: float, interval: Tuple[float, float, bool, bool]) -> bool:
    """True when ``value`` lies in the interval."""
    lo, hi, lo_open, hi_open = interval
    above = value > lo if lo_open else value >= lo
    below = value < hi if hi_open else value <= hi
    return above and below


def describe_interval(interval: Tuple[float, float, bool, bool]) -> str:
    """The interval in mathematical notation."""
    lo, hi, lo_open, hi_open = interval
    return f'{"(" if lo_open else "["}{lo:g}, {hi:g}{")" if hi_open else "]"}'


def check_variable(name: Any, base: gear.GearParameters, where: str) -> str:
    """Check that ``name`` is a numeric gear parameter that a study may vary."""
    known = plants.plant_of(base).parameters()
    if not isinstance(name, str) or name not in known:
        raise SpecError(where, f'unknown gear parameter {opt.brief(name)} (known: '
                               f'{", ".join(known)})')
    value = getattr(base, name)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(where, f'gear parameter {opt.brief(name)} is not numeric (its value is '
                               f'{value!r}): only numeric parameters can be varied; fix it '
                               f'with "set:" instead')
    return name


@dataclasses.dataclass(frozen=True)
class GridAxis:
    """One varied parameter of a grid study and its values."""

    name: str
    values: Tuple[float, ...]

    @classmethod
    def parse(cls, name: str, entry: Any, where: str, base: gear.GearParameters,
              room: int = MAX_AXIS_VALUES) -> 'GridAxis':
        """Read ``{min, max, count[, spacing]}`` or ``{values: [...]}``.

        ``room``: the most values this axis may have (the study's sample limit divided by
        the other axes' sizes); checked before any value is made.
        """
        check_variable(name, base, where)
        entry = opt.mapping(entry, where, ('min', 'max', 'count', 'spacing', 'values'))
        interval = valid_interval(name, plants.plant_of(base))
        if 'values' in entry:
            extra = [k for k in ('min', 'max', 'count', 'spacing') if k in entry]
            if extra:
                raise SpecError(opt.join(where, extra[0]), 'give either values or '
                                                           'min/max/count, not both')
            raw = entry['values'] if 'values' in entry else None
            if isinstance(raw, list) and len(raw) > min(room, MAX_AXIS_VALUES):
                raise _too_many(opt.join(where, 'values'), len(raw), room)
            values = opt.numbers(entry, 'values', where)
            if len(set(values)) != len(values):
                raise SpecError(opt.join(where, 'values'),
                                f'repeated value in {opt.brief(values)}')
            keys = [opt.join(opt.join(where, 'values'), i) for i in range(len(values))]
        else:
            lo = opt.number(entry, 'min', where)
            hi = opt.number(entry, 'max', where)
            if not lo < hi:
                raise SpecError(opt.join(where, 'max'),
                                f'empty range: min {lo:g} must be less than max {hi:g}')
            count = opt.number(entry, 'count', where, integer=True, minimum=2)
            if count > min(room, MAX_AXIS_VALUES):
                raise _too_many(opt.join(where, 'count'), count, room)
            spacing = opt.choice(entry, 'spacing', where, ('linear', 'log'), 'linear')
            if spacing == 'log':
                if lo <= 0.0:
                    raise SpecError(opt.join(where, 'min'),
                                    f'log spacing needs a positive min, got {lo:g}')
                values = np.geomspace(lo, hi, count).tolist()
            else:
                values = np.linspace(lo, hi, count).tolist()
            keys = [opt.join(where, 'min')] * (count - 1) + [opt.join(where, 'max')]
        for key, value in zip(keys, values):
            if not in_interval(value, interval):
                raise SpecError(key, f'{value:g} is outside the valid range '
                                     f'{describe_interval(interval)} of {opt.brief(name)}')
        return cls(name, tuple(float(v) for v in values))

    def to_mapping(self) -> dict:
        """The normalised form (explicit values)."""
        return {'values': list(self.values)}


@dataclasses.dataclass(frozen=True)
class Distribution:
    """A varied parameter of a Monte Carlo study: a truncated distribution.

    ``tolerance`` is the half-width for ``uniform`` (mean +/- tolerance) and the standard
    deviation for ``normal`` and ``lognormal`` (of the value itself, not of its log);
    ``lower``/``upper`` are the truncation bounds (the valid range, narrowed by min/max).
    """

    name: str
    kind: str
    mean: float
    tolerance: float
    lower: float
    upper: float
    lower_open: bool
    upper_open: bool

    @classmethod
    def parse(cls, name: str, entry: Any, where: str,
              base: gear.GearParameters) -> 'Distribution':
        """Read ``{distribution, mean, tolerance | tolerance_rel, min, max}``."""
        check_variable(name, base, where)
        entry = opt.mapping(entry, where, ('distribution', 'mean', 'tolerance',
                                           'tolerance_rel', 'min', 'max'))
        kind = opt.choice(entry, 'distribution', where, DISTRIBUTIONS)
        mean = opt.number(entry, 'mean', where, float(getattr(base, name)))
        if ('tolerance' in entry) == ('tolerance_rel' in entry):
            raise SpecError(opt.join(where, 'tolerance'),
                            "give exactly one of tolerance (in the parameter's unit) and "
                            'tolerance_rel (a fraction of the mean)')
        if 'tolerance' in entry:
            tol = opt.number(entry, 'tolerance', where, minimum=0.0)
        else:
            tol = opt.number(entry, 'tolerance_rel', where, minimum=0.0) * abs(mean)
        lo, hi, lo_open, hi_open = valid_interval(name, plants.plant_of(base))
        if 'min' in entry:
            user_lo = opt.number(entry, 'min', where)
            if user_lo > lo or (user_lo == lo and not lo_open):
                lo, lo_open = user_lo, False
        if 'max' in entry:
            user_hi = opt.number(entry, 'max', where)
            if user_hi < hi or (user_hi == hi and not hi_open):
                hi, hi_open = user_hi, False
        if not lo < hi:
            raise SpecError(opt.join(where, 'max'), f'empty range: the truncation bounds '
                                                    f'{lo:g}..{hi:g} leave no value')
        interval = (lo, hi, lo_open, hi_open)
        if not in_interval(mean, interval):
            raise SpecError(opt.join(where, 'mean'), f'{mean:g} is outside the range '
                                                     f'{describe_interval(interval)}')
        if kind == 'lognormal' and mean <= 0.0:
            raise SpecError(opt.join(where, 'mean'),
                            f'a lognormal distribution needs a positive mean, got {mean:g}')
        if kind == 'uniform' and tol > 0.0:
            if not (mean - tol < hi and mean + tol > lo):
                raise SpecError(opt.join(where, 'tolerance'), 'empty range')
        return cls(name, kind, mean, tol, lo, hi, lo_open, hi_open)

    def to_mapping(self) -> dict:
        """The normalised form (absolute tolerance, explicit bounds)."""
        return {'distribution': self.kind, 'mean': self.mean, 'tolerance': self.tolerance,
                'min': self.lower, 'max': self.upper}

    def from_uniform(self, u: np.ndarray) -> np.ndarray:
        """Map uniform numbers in (0, 1) to values of the truncated distribution."""
        u = np.asarray(u, dtype=float)
        if self.tolerance == 0.0:
            return np.full(u.shape, self.mean)
        lo, hi = self.lower, self.upper
        if self.kind == 'uniform':
            a, b = max(lo, self.mean - self.tolerance), min(hi, self.mean + self.tolerance)
            x = a + u * (b - a)
        elif self.kind == 'normal':
            x = self.mean + self.tolerance * _truncated_standard_normal(
                u, (lo - self.mean) / self.tolerance, (hi - self.mean) / self.tolerance)
        else:
            s2 = math.log1p((self.tolerance / self.mean) ** 2)
            s = math.sqrt(s2)
            mu = math.log(self.mean) - 0.5 * s2
            with np.errstate(divide='ignore'):
                a = (math.log(lo) - mu) / s if lo > 0.0 else -math.inf
            b = (math.log(hi) - mu) / s if math.isfinite(hi) else math.inf
            x = np.exp(mu + s * _truncated_standard_normal(u, a, b))
        x = np.clip(x, lo, hi)
        if self.lower_open:
            x = np.where(x <= lo, np.nextafter(lo, math.inf), x)
        if self.upper_open:
            x = np.where(x >= hi, np.nextafter(hi, -math.inf), x)
        return x


def _truncated_standard_normal(u: np.ndarray, a: float, b: float) -> np.ndarray:
    """Inverse CDF of the standard normal truncated to [a, b] (upper tail by symmetry)."""
    if a > 0.0:
        return -_truncated_standard_normal(1.0 - u, -b, -a)
    fa, fb = ndtr(a), ndtr(b)
    return ndtri(fa + u * (fb - fa))


def grid_values(axes: Sequence[GridAxis], start: int, stop: int) -> np.ndarray:
    """Values of grid samples ``start..stop-1`` (row-major: the last axis varies fastest)."""
    shape = tuple(len(a.values) for a in axes)
    index = np.unravel_index(np.arange(start, stop), shape)
    return np.column_stack([np.asarray(a.values)[i] for a, i in zip(axes, index)])


def monte_carlo_values(distributions: Sequence[Distribution], seed: int, start: int,
                       stop: int) -> np.ndarray:
    """Values of Monte Carlo samples ``start..stop-1``: one uniform per parameter and sample."""
    u = np.empty((stop - start, len(distributions)))
    for row, index in enumerate(range(start, stop)):
        u[row] = stream(seed, index, PARAMETER_STREAM).random(len(distributions))
    u = np.where(u == 0.0, 0.5 * np.finfo(float).tiny, u)     # open interval (0, 1)
    return np.column_stack([d.from_uniform(u[:, j]) for j, d in enumerate(distributions)]) \
        if distributions else np.empty((stop - start, 0))


def _too_many(where: str, count: int, room: int) -> SpecError:
    if count > MAX_AXIS_VALUES:
        return SpecError(where, f'{opt.brief(count)} values on one axis, more than the limit of '
                                f'{MAX_AXIS_VALUES} (a larger study: more axes, or Monte Carlo)')
    return SpecError(where, f'{count} values: the grid would have more samples than the '
                            f'study limit (this axis can have at most {room})')


def parse_axes(entries: Mapping[str, Any], where: str, base: gear.GearParameters,
               parse, max_samples: int = 0) -> list:
    """Parse a non-empty ``{parameter: entry}`` mapping with ``parse`` (GridAxis/Distribution).

    With ``max_samples`` (grid axes), each axis is given the room the axes before it leave
    (exact integer arithmetic), so no grid larger than the limit is ever made.
    """
    entries = opt.mapping(entries, where)
    if not entries:
        raise SpecError(where, 'no parameter is varied')
    if len(entries) > MAX_VARIED:
        raise SpecError(where, f'{len(entries)} varied parameters, more than the limit of '
                               f'{MAX_VARIED}')
    out = []
    size = 1
    for name, entry in entries.items():
        if max_samples:
            item = parse(name, entry, opt.join(where, name), base, max_samples // size)
            size *= len(item.values)
        else:
            item = parse(name, entry, opt.join(where, name), base)
        out.append(item)
    return out
