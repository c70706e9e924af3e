"""Rare events: P(V_c < speed) by importance sampling about the most probable failure point.

Plain Monte Carlo needs about 400 / P samples for a +-10 % interval (10^6 at P = 4e-4).
This estimator spends its samples near the failure boundary instead:

1. Each varied parameter is written as a standard normal variable z_j through its own
   distribution (x_j = F_j^-1(Phi(z_j)), exact for independent parameters: Rosenblatt).
   The limit state is g(z) = V_c(x(z)) - speed: failure (shimmy below the speed) where
   g < 0; a gear stable over the whole search range has g = range top - speed.
2. The most probable failure point z* (the point of g = 0 nearest the origin, at distance
   beta; FORM's design point) is found by the HL-RF iteration (Hasofer & Lind 1974,
   Rackwitz & Fiessler 1978) with forward-difference gradients and a backtracking step on
   the merit |z|^2 / 2 + c |g| (Zhang & Der Kiureghian 1995), a few dozen evaluations.
3. n samples z_i = z* + e_i, e_i standard normal, each from its own stream
   ``SeedSequence(seed, spawn_key=(i, RARE_EVENT_STREAM))``, are weighted by the ratio of
   the densities, w_i = phi(z_i) / phi(z_i - z*) = exp(-z*.z_i + |z*|^2 / 2):
   P = mean(1[g(z_i) < 0] w_i), unbiased whatever z* is (a poor z* only widens the
   interval), with the normal-approximation interval from the sample variance of
   1[g < 0] w.

FORM's own estimate Phi(-beta) is reported beside it (exact for a linear g). When the mean
gear already fails (g(0) < 0) the event is not rare: the estimate is plain Monte Carlo
(z* = 0).
"""

import dataclasses
import math
from typing import Any, Callable, Dict, Optional

import numpy as np
from scipy.special import ndtr, ndtri

from shimmy_ros.core.study import options as opt
from shimmy_ros.core.study import sampling
from shimmy_ros.core.study.options import SpecError

#: Stream purpose of the importance samples (beside the other purposes of sampling.py).
RARE_EVENT_STREAM = 5
DEFAULT_SAMPLES = 2000
DEFAULT_CONFIDENCE = 0.95
#: Most limit-state evaluations of the design-point search.
MAX_SEARCH_EVALUATIONS = 600
#: Forward-difference step of the gradient, in standard deviations.
GRADIENT_STEP = 1e-4
KEYS = ('speed_m_s', 'samples', 'seed', 'confidence')

LimitState = Callable[[np.ndarray], np.ndarray]


@dataclasses.dataclass(frozen=True)
class RareEvent:
    """The ``rare_event:`` section: which speed, how many importance samples."""

    speed_m_s: float
    samples: int
    seed: int
    confidence: float

    def to_mapping(self) -> Dict[str, Any]:
        """The normalised section."""
        return dataclasses.asdict(self)


def parse(section: Any, reference_speed_m_s: Optional[float], seed: int,
          where: str = 'rare_event') -> RareEvent:
    """Read the section (speed default: reference_speed_m_s; seed: the study's)."""
    section = opt.mapping(section if section is not None else {}, where, KEYS)
    if 'speed_m_s' not in section and reference_speed_m_s is None:
        raise SpecError(opt.join(where, 'speed_m_s'), 'missing (or give reference_speed_m_s)')
    speed = opt.number(section, 'speed_m_s', where, reference_speed_m_s, minimum=0.0,
                       exclusive=True)
    samples = opt.number(section, 'samples', where, DEFAULT_SAMPLES, minimum=10, integer=True)
    if samples > 10 ** 8:
        raise SpecError(opt.join(where, 'samples'), f'{samples} is more than the limit of 10^8')
    seed = opt.number(section, 'seed', where, seed, minimum=0, integer=True)
    confidence = opt.number(section, 'confidence', where, DEFAULT_CONFIDENCE, minimum=0.0,
                            exclusive=True)
    if not confidence < 1.0:
        raise SpecError(opt.join(where, 'confidence'), f'must be below 1, got {confidence:g}')
    return RareEvent(float(speed), int(samples), int(seed), float(confidence))


class _Counted:
    """A limit state that counts its evaluations."""

    def __init__(self, g: LimitState):
        self.g = g
        self.evaluations = 0

    def __call__(self, z: np.ndarray) -> np.ndarray:
        z = np.atleast_2d(np.asarray(z, dtype=float))
        self.evaluations += z.shape[0]
        return np.asarray(self.g(z), dtype=float).reshape(-1)


def _value_and_gradient(g: _Counted, z: np.ndarray):
    dim = z.size
    points = np.vstack([z, z + GRADIENT_STEP * np.eye(dim)])
    values = g(points)
    return values[0], (values[1:] - values[0]) / GRADIENT_STEP


def design_point(g: LimitState, dim: int, max_evaluations: int = MAX_SEARCH_EVALUATIONS,
                 tolerance: float = 1e-4) -> Dict[str, Any]:
    """The most probable failure point of ``g`` in standard normal space (HL-RF).

    Returns ``point`` (z*), ``beta`` (|z*|), ``evaluations``, ``converged`` and
    ``iterations``. ``g`` maps an (n, dim) array to n values; failure is g < 0.
    """
    counted = _Counted(g)
    z = np.zeros(dim)
    value, grad = _value_and_gradient(counted, z)
    scale = max(abs(value), 1e-12)
    if value <= 0.0:
        return {'point': z, 'beta': 0.0, 'evaluations': counted.evaluations,
                'converged': True, 'iterations': 0, 'failed_at_mean': True}
    converged = False
    iterations = 0
    while counted.evaluations + 2 * (dim + 1) <= max_evaluations:
        iterations += 1
        norm2 = float(grad @ grad)
        if not norm2 > 0.0 or not math.isfinite(norm2):
            break
        target = (float(grad @ z) - value) / norm2 * grad          # HL-RF step
        c = 2.0 * max(float(np.linalg.norm(z)) / math.sqrt(norm2), 1.0)

        def merit(point, g_value, weight=c):
            return 0.5 * float(point @ point) + weight * abs(g_value)

        m0 = merit(z, value)
        step = 1.0
        while True:
            trial = z + step * (target - z)
            trial_value = float(counted(trial)[0])
            if (math.isfinite(trial_value) and merit(trial, trial_value) < m0) or step < 1e-3:
                break
            step *= 0.5
        moved = float(np.linalg.norm(trial - z))
        z = trial
        value, grad = _value_and_gradient(counted, z)
        if moved < tolerance * max(1.0, float(np.linalg.norm(z))) and \
                abs(value) < tolerance * scale:
            converged = True
            break
    return {'point': z, 'beta': float(np.linalg.norm(z)), 'evaluations': counted.evaluations,
            'converged': converged, 'iterations': iterations, 'failed_at_mean': False}


def standard_normals(seed: int, start: int, stop: int, dim: int) -> np.ndarray:
    """The standard normal vectors e_i of samples ``start..stop-1`` (one stream each)."""
    return np.array([sampling.stream(seed, i, RARE_EVENT_STREAM).standard_normal(dim)
                     for i in range(start, stop)]).reshape(stop - start, dim)


def estimate(g: LimitState, dim: int, samples: int, seed: int,
             confidence: float = DEFAULT_CONFIDENCE, batch: int = 4096,
             max_search_evaluations: int = MAX_SEARCH_EVALUATIONS) -> Dict[str, Any]:
    """P(g(Z) < 0), Z standard normal in ``dim`` dimensions, by importance sampling.

    The samples are shifted to the design point of :func:`design_point`; the result holds
    ``probability``, ``confidence_interval``, ``relative_half_width``, ``form_probability``
    (Phi(-beta)), the design point and every count of evaluations.
    """
    found = design_point(g, dim, max_search_evaluations)
    center = np.asarray(found['point'], dtype=float)
    counted = _Counted(g)
    total = 0.0
    total2 = 0.0
    hits = 0
    for a in range(0, samples, batch):
        b = min(a + batch, samples)
        z = center + standard_normals(seed, a, b, dim)
        fail = counted(z) < 0.0
        w = np.exp(-z @ center + 0.5 * float(center @ center))
        terms = np.where(fail, w, 0.0)
        total += float(terms.sum())
        total2 += float((terms * terms).sum())
        hits += int(fail.sum())
    p = total / samples
    var = max(total2 / samples - p * p, 0.0) * samples / max(samples - 1, 1)
    half = float(ndtri(0.5 + 0.5 * confidence)) * math.sqrt(var / samples)
    beta = found['beta']
    return {
        'probability': p,
        'confidence_interval': [max(0.0, p - half), p + half],
        'confidence': confidence,
        'relative_half_width': half / p if p > 0.0 else math.inf,
        'interval_method': 'normal approximation of the weighted indicator',
        'samples': samples, 'failures_among_samples': hits,
        'design_point': [float(v) for v in center], 'beta': beta,
        'form_probability': float(ndtr(-beta)),
        'design_point_converged': found['converged'],
        'failed_at_mean': found['failed_at_mean'],
        'search_evaluations': found['evaluations'],
        'evaluations': found['evaluations'] + counted.evaluations,
        'method': ('plain Monte Carlo (the mean gear fails)' if found['failed_at_mean'] else
                   'importance sampling about the most probable failure point (HL-RF)'),
    }


def to_parameters(distributions, z: np.ndarray) -> np.ndarray:
    """Parameter values (n, k) of standard normal points z (n, k): x_j = F_j^-1(Phi(z_j))."""
    z = np.atleast_2d(z)
    u = ndtr(z)
    u = np.clip(u, 0.5 * np.finfo(float).tiny, np.nextafter(1.0, 0.0))
    return np.column_stack([d.from_uniform(u[:, j]) for j, d in enumerate(distributions)])


def gear_limit_state(spec, speed_m_s: float) -> LimitState:
    """g(z) = V_c(x(z)) - speed for a Monte Carlo study's distributions (fast search)."""
    plant = spec.plant                  # (any plant: its batch of critical velocities)
    names = [d.name for d in spec.distributions]
    top = float(spec.speed_range_m_s[1])

    def g(z: np.ndarray) -> np.ndarray:
        values = to_parameters(spec.distributions, z)
        params = [spec.base.replace(**dict(zip(names, row))) for row in values.tolist()]
        coefs = np.array([plant.coefficients_of(p) for p in params]).reshape(len(params), -1)
        with np.errstate(all='ignore'):
            crit = plant.critical_batch(coefs, spec.speed_range_m_s, spec.grid_step_m_s,
                                        params)
        return np.nan_to_num(crit.speed_m_s, nan=top) - speed_m_s

    return g


def gear_estimate(spec) -> Dict[str, Any]:
    """The rare-event estimate of a Monte Carlo study with a ``rare_event:`` section."""
    r = spec.rare_event
    out = estimate(gear_limit_state(spec, r.speed_m_s), len(spec.distributions), r.samples,
                   r.seed, r.confidence)
    out['speed_m_s'] = r.speed_m_s
    out['speed_km_h'] = r.speed_m_s * 3.6
    out['design_point_parameters'] = dict(zip(
        [d.name for d in spec.distributions],
        to_parameters(spec.distributions, np.array(out['design_point']))[0].tolist()))
    return out
