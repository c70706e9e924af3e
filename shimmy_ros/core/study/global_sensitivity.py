"""Global sensitivity of a study: Sobol' indices and Morris screening, sampled per index.

A ``sensitivity:`` study varies its parameters over the same truncated distributions as a
Monte Carlo study (:class:`~shimmy_ros.core.study.sampling.Distribution`), on a design in
the unit hypercube mapped through each distribution's inverse CDF:

* ``sobol``: Saltelli's design for first-order and total indices (Saltelli et al. 2010,
  Comput. Phys. Commun. 181, 259-270) on a scrambled Sobol' sequence of dimension 2k (its
  first k columns the matrix A, the last k the matrix B). Base point i gives the k + 2
  samples ``A_i, AB_i^(1), ..., AB_i^(k), B_i`` (AB^(j): A with column j from B): sample
  index s is base point ``s // (k + 2)``, position ``s % (k + 2)``, SALib's order. N base
  points cost N (k + 2) model evaluations.
* ``morris``: r random one-at-a-time trajectories on a grid of p levels (Morris 1991,
  Technometrics 33, 161-174), k + 1 samples each: sample s is step ``s % (k + 1)`` of
  trajectory ``s // (k + 1)``; every factor moves once per trajectory by p / (2 (p - 1))
  of its range. Level l is the quantile (l + 1/2) / p of the distribution (so unbounded
  ones work), and every step moves a quantile by 1/2.

Both designs are deterministic per index: a Sobol' point is the scrambled sequence (its
scrambling seeded by the study seed alone) fast-forwarded to the point; a trajectory draws
from its own stream ``SeedSequence(seed, spawn_key=(trajectory, MORRIS_STREAM))``. So the
samples, and the results, are the same on any number of workers and after ``--resume``.

The indices are computed by SALib (``SALib.analyze.sobol`` / ``.morris``) from the results
column named by ``output``, with bootstrap confidence intervals (``bootstrap`` resamples,
seeded by the study seed).
"""

import dataclasses
import math
from typing import Any, Dict, Mapping, Optional, Sequence
import warnings

import numpy as np

from shimmy_ros.core.study import options as opt
from shimmy_ros.core.study import sampling
from shimmy_ros.core.study.options import SpecError

SOBOL = 'sobol'
MORRIS = 'morris'
METHODS = (SOBOL, MORRIS)
#: Stream purposes (beside sampling.PARAMETER_STREAM and RUNWAY_STREAM).
MORRIS_STREAM = 2
BOOTSTRAP_STREAM = 3
SOBOL_SCRAMBLE_STREAM = 4
#: Default bootstrap resamples and confidence level of the indices.
DEFAULT_BOOTSTRAP = 1000
DEFAULT_CONFIDENCE = 0.95
DEFAULT_OUTPUT = 'critical_velocity_m_s'
KEYS = ('method', 'samples', 'seed', 'parameters', 'output', 'bootstrap', 'confidence',
        'levels')


@dataclasses.dataclass(frozen=True)
class Design:
    """The sampling plan of a sensitivity study (``samples``: base points or trajectories)."""

    method: str
    samples: int
    seed: int
    distributions: tuple
    output: str
    bootstrap: int
    confidence: float
    levels: int

    @property
    def dim(self) -> int:
        """Number of varied parameters."""
        return len(self.distributions)

    @property
    def per_point(self) -> int:
        """Samples (model evaluations) per base point or trajectory."""
        return self.dim + 2 if self.method == SOBOL else self.dim + 1

    @property
    def evaluations(self) -> int:
        """Samples of the whole study (model evaluations)."""
        return self.samples * self.per_point

    def problem(self) -> Dict[str, Any]:
        """SALib's problem description (bounds: the unit interval of the design)."""
        return {'num_vars': self.dim, 'names': [d.name for d in self.distributions],
                'bounds': [[0.0, 1.0]] * self.dim}

    def bootstrap_seed(self) -> int:
        """The seed of SALib's bootstrap (positive: SALib treats 0 as no seed)."""
        state = np.random.SeedSequence(self.seed, spawn_key=(BOOTSTRAP_STREAM,))
        return int(state.generate_state(1)[0]) + 1

    def unit_values(self, start: int, stop: int) -> np.ndarray:
        """Design points of samples ``start..stop-1`` in (0, 1)^k (quantiles)."""
        if self.method == SOBOL:
            return _sobol_rows(self, start, stop)
        levels, _ = _morris_levels(self, start, stop)
        return (levels + 0.5) / self.levels

    def design_x(self, start: int, stop: int) -> np.ndarray:
        """Morris design in SALib's units: level / (p - 1), in [0, 1]."""
        levels, _ = _morris_levels(self, start, stop)
        return levels / (self.levels - 1)

    def values(self, start: int, stop: int) -> np.ndarray:
        """Varied parameter values of samples ``start..stop-1``, (n, k)."""
        u = self.unit_values(start, stop)
        u = np.where(u == 0.0, 0.5 * np.finfo(float).tiny, u)
        return np.column_stack([d.from_uniform(u[:, j])
                                for j, d in enumerate(self.distributions)])

    def to_mapping(self, entries: Mapping[str, Any]) -> Dict[str, Any]:
        """The normalised section (``entries``: the parameters as written, means explicit)."""
        out = {'method': self.method, 'samples': self.samples, 'seed': self.seed,
               'output': self.output, 'bootstrap': self.bootstrap,
               'confidence': self.confidence, 'parameters': dict(entries)}
        if self.method == MORRIS:
            out['levels'] = self.levels
        return out


def _sobol_rows(design: Design, start: int, stop: int) -> np.ndarray:
    from scipy.stats import qmc
    k, step = design.dim, design.per_point
    first, last = start // step, (stop - 1) // step
    rng = np.random.default_rng(np.random.SeedSequence(design.seed,
                                                       spawn_key=(SOBOL_SCRAMBLE_STREAM,)))
    engine = qmc.Sobol(2 * k, scramble=True, rng=rng)
    if first:
        engine.fast_forward(first)
    with warnings.catch_warnings():         # balance needs powers of 2: the study's choice
        warnings.simplefilter('ignore', UserWarning)
        points = engine.random(last - first + 1)
    index = np.arange(start, stop)
    base, pos = index // step - first, index % step
    a, b = points[base, :k], points[base, k:]
    out = a.copy()
    is_b = pos == k + 1
    out[is_b] = b[is_b]
    for j in range(k):
        swap = pos == j + 1
        out[swap, j] = b[swap, j]
    return out


def _morris_levels(design: Design, start: int, stop: int):
    """Levels (0..p-1) of samples ``start..stop-1`` and their trajectory numbers."""
    k, step, p = design.dim, design.per_point, design.levels
    jump = p // 2                           # Delta = p / (2 (p - 1)) of the range
    out = np.empty((stop - start, k))
    trajectories = np.arange(start, stop) // step
    cache = {}
    for row, s in enumerate(range(start, stop)):
        t = s // step
        if t not in cache:
            rng = sampling.stream(design.seed, t, MORRIS_STREAM)
            base = rng.integers(0, p, size=k)
            order = rng.permutation(k)
            moved = np.where(base < jump, base + jump, base - jump)
            path = np.empty((step, k))
            path[0] = base
            for i, j in enumerate(order):
                path[i + 1] = path[i]
                path[i + 1, j] = moved[j]
            cache.clear()
            cache[t] = path
        out[row] = cache[t][s % step]
    return out, trajectories


def parse(section: Any, base, where: str = 'sensitivity') -> Design:
    """Read the ``sensitivity:`` section of a study specification."""
    section = opt.mapping(section, where, KEYS, ('method', 'samples', 'seed', 'parameters'))
    method = opt.choice(section, 'method', where, METHODS)
    samples = opt.number(section, 'samples', where, minimum=2 if method == SOBOL else 1,
                         integer=True)
    seed = opt.number(section, 'seed', where, minimum=0, integer=True)
    dists = tuple(sampling.parse_axes(section['parameters'], opt.join(where, 'parameters'),
                                      base, sampling.Distribution.parse))
    output = section.get('output', DEFAULT_OUTPUT)
    if not isinstance(output, str):
        raise SpecError(opt.join(where, 'output'), f'must be a result column name, got '
                                                   f'{opt.brief(output)}')
    bootstrap = opt.number(section, 'bootstrap', where, DEFAULT_BOOTSTRAP, minimum=10,
                           integer=True)
    if bootstrap > 100_000:
        raise SpecError(opt.join(where, 'bootstrap'), f'{bootstrap} resamples is more than '
                                                      f'the limit of 100000')
    confidence = opt.number(section, 'confidence', where, DEFAULT_CONFIDENCE, minimum=0.0,
                            exclusive=True)
    if not confidence < 1.0:
        raise SpecError(opt.join(where, 'confidence'), f'must be below 1, got {confidence:g}')
    levels = 4
    if method == MORRIS:
        levels = opt.number(section, 'levels', where, 4, minimum=2, integer=True)
        if levels % 2 or levels > 1000:
            raise SpecError(opt.join(where, 'levels'), f'must be an even number of levels '
                                                       f'(2-1000), got {levels}')
    elif 'levels' in section:
        raise SpecError(opt.join(where, 'levels'), 'levels apply to method morris only')
    return Design(method, samples, seed, dists, output, bootstrap, confidence, levels)


def analyze(design: Design, y: np.ndarray) -> Dict[str, Any]:
    """Indices of ``y`` (the output of samples 0..evaluations-1, in order), with intervals.

    Sobol': ``first_order``, ``total`` and their confidence half-widths for every
    parameter; Morris: ``mu``, ``mu_star`` (mean |elementary effect|: the change of the
    output, in its unit, when the parameter moves by half of its quantile range), its
    half-width, and ``sigma`` (their spread: nonlinearity or interactions). A sample with
    no value (NaN: e.g. no onset in the search range) makes the indices undefined: the
    result says so and gives none.
    """
    y = np.asarray(y, dtype=float)
    out: Dict[str, Any] = {'method': design.method, 'output': design.output,
                           'base_samples' if design.method == SOBOL else 'trajectories':
                           design.samples, 'evaluations': int(y.size),
                           'bootstrap': design.bootstrap, 'confidence': design.confidence}
    missing = int(np.sum(~np.isfinite(y)))
    if missing:
        out['note'] = (f'{missing} of {y.size} samples have no {design.output} (e.g. no onset '
                       f'in the search range): the indices need a value for every sample '
                       f'(widen speed_range_m_s or narrow the distributions)')
        out['parameters'] = []
        return out
    if not np.ptp(y) > 0.0:
        out['note'] = (f'{design.output} is the same for every sample: no variance to '
                       f'apportion (are the tolerances zero?)')
        out['parameters'] = []
        return out
    names = [d.name for d in design.distributions]
    with warnings.catch_warnings(), np.errstate(all='ignore'):
        warnings.simplefilter('ignore')
        if design.method == SOBOL:
            from SALib.analyze import sobol
            res = sobol.analyze(design.problem(), y, calc_second_order=False,
                                num_resamples=design.bootstrap,
                                conf_level=design.confidence, seed=design.bootstrap_seed())
            rows = [{'name': n, 'first_order': float(res['S1'][j]),
                     'first_order_conf': float(res['S1_conf'][j]),
                     'total': float(res['ST'][j]), 'total_conf': float(res['ST_conf'][j])}
                    for j, n in enumerate(names)]
            out['first_order_sum'] = float(np.sum(res['S1']))
            out['variance'] = float(np.var(y))
        else:
            from SALib.analyze import morris
            x = design.design_x(0, y.size)
            res = morris.analyze(design.problem(), x, y, num_resamples=design.bootstrap,
                                 conf_level=design.confidence, num_levels=design.levels,
                                 seed=design.bootstrap_seed())
            # SALib divides by its Delta p / (2 (p - 1)); the step here is 1/2 of the
            # quantile range: report the output's change over that step itself.
            f = design.levels / (2.0 * (design.levels - 1))
            rows = [{'name': n, 'mu': f * float(res['mu'][j]),
                     'mu_star': f * float(res['mu_star'][j]),
                     'mu_star_conf': f * float(res['mu_star_conf'][j]),
                     'sigma': f * float(res['sigma'][j])} for j, n in enumerate(names)]
    key = 'total' if design.method == SOBOL else 'mu_star'
    rows.sort(key=lambda r: -r[key] if math.isfinite(r[key]) else math.inf)
    out['parameters'] = rows
    return out


def ranking(result: Mapping[str, Any], key: Optional[str] = None) -> Sequence[str]:
    """Parameter names by decreasing index (``key``: first_order, total, mu_star)."""
    key = key or ('total' if result['method'] == SOBOL else 'mu_star')
    return [r['name'] for r in sorted(result['parameters'], key=lambda r: -r[key])]
