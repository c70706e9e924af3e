"""The study specification: a YAML file, validated as a whole before any work starts.

Example (every key is described in docs/studies.md)::

    name: damper_tolerances
    base: light_aircraft_nose_gear.yaml     # gear file (relative to this file); default: shipped
    set: {aircraft_mass_kg: 1200.0}         # fixed changes to the base gear
    monte_carlo:                            # or grid: {parameters: {...}, seed: 0}
      samples: 100000
      seed: 2024
      parameters:
        torsional_damping_nm_s_per_rad: {distribution: lognormal, tolerance_rel: 0.2}
        aircraft_mass_kg: {distribution: uniform, tolerance: 150.0}
        tire_c2_per_rad: {distribution: normal, mean: 13.6, tolerance: 1.0, min: 10.0}
    quantities:
      - critical_velocity
      - onset_mode
      - spectral_abscissa: {speeds_m_s: [20.0, 30.0]}
      - time_domain: {duration_s: 10.0, speed: {constant_m_s: 20.0},
                      runway: {kind: iso8608, class: [B, C]}}
    reference_speed_m_s: 25.0               # P(shimmy below it); boundary on the maps
    speed_range_m_s: [0.5, 150.0]           # critical-velocity search range
    elasticities: true                      # tornado chart at the base gear

Every error is a :class:`~shimmy_ros.core.study.options.SpecError` naming the key path.
"""

import dataclasses
import hashlib
import json
import math
from pathlib import Path
import re
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from shimmy_ros.core import plants
from shimmy_ros.core.analysis import stability
from shimmy_ros.core.errors import brief, ParameterError
from shimmy_ros.core.physics import parameters as gear
from shimmy_ros.core.study import global_sensitivity
from shimmy_ros.core.study import options as opt
from shimmy_ros.core.study import quantities as qty
from shimmy_ros.core.study import rare_event
from shimmy_ros.core.study import sampling
from shimmy_ros.core.study import spec_file
from shimmy_ros.core.study.options import SpecError
from shimmy_ros.core.study.rare_event import RareEvent

TOP_KEYS = ('name', 'base', 'set', 'grid', 'monte_carlo', 'quantities', 'speed_range_m_s',
            'grid_step_m_s', 'reference_speed_m_s', 'elasticities', 'cluster', 'sensitivity',
            'rare_event')
#: The largest study accepted (samples): a bound against typing mistakes.
MAX_SAMPLES = 10 ** 9
#: Most speeds of the critical-velocity search grid.
MAX_GRID_POINTS = 100_000
#: A study name: it names the default study directory, so it is a plain file name.
MAX_NAME_CHARS = 64
NAME_RE = re.compile(r'^[A-Za-z0-9_][A-Za-z0-9._-]{0,%d}\Z' % (MAX_NAME_CHARS - 1))

GRID = 'grid'
MONTE_CARLO = 'monte_carlo'
SENSITIVITY = 'sensitivity'
KINDS = (GRID, MONTE_CARLO, SENSITIVITY)


@dataclasses.dataclass(frozen=True)
class StudySpec:
    """A validated study: what to vary, what to compute, with which search settings."""

    name: str
    kind: str                              # 'grid', 'monte_carlo' or 'sensitivity'
    base: gear.GearParameters              # the base gear with ``fixed`` applied
    fixed: Dict[str, Any]
    axes: Tuple[sampling.GridAxis, ...]
    distributions: Tuple[sampling.Distribution, ...]
    samples: int
    seed: int
    quantities: Tuple[qty.Quantity, ...]
    speed_range_m_s: Tuple[float, float]
    grid_step_m_s: float
    reference_speed_m_s: Optional[float]
    elasticities: bool
    normalized: Dict[str, Any]             # the plain mapping this spec is rebuilt from
    base_file: Optional[str] = None
    cluster: Optional[Mapping[str, Any]] = None   # where it may run: not in the digest
    design: Optional[global_sensitivity.Design] = None      # sensitivity studies
    rare_event: Optional[RareEvent] = None                  # monte_carlo studies

    @property
    def plant(self):
        """The plant of the study (the base gear's ``model``; default dsj2023)."""
        return plants.plant_of(self.base)

    @property
    def varied(self) -> List[str]:
        """Names of the varied gear parameters, in specification order."""
        items = self.axes if self.kind == GRID else self.distributions
        return [a.name for a in items]

    @property
    def random(self) -> Tuple[sampling.Distribution, ...]:
        """The distributions of the varied parameters (Monte Carlo and sensitivity)."""
        return self.distributions

    @property
    def grid_shape(self) -> Tuple[int, ...]:
        """Number of values per grid axis (grid studies)."""
        return tuple(len(a.values) for a in self.axes)

    def has(self, quantity: str) -> bool:
        """True when the study computes the named quantity."""
        return any(q.name == quantity for q in self.quantities)

    def columns(self) -> List[qty.Column]:
        """Every result column: sample index, varied values, then each quantity's columns."""
        cols = [qty.Column('sample_index', 'int64', '-', 'index of the sample in the study')]
        declared = self.plant.parameters()
        for name in self.varied:
            cols.append(qty.Column(name, 'float64', declared[name].unit,
                                   declared[name].description))
        for q in self.quantities:
            cols.extend(q.columns())
        return cols

    def values(self, start: int, stop: int) -> np.ndarray:
        """Varied values of samples ``start..stop-1``, (n, len(varied))."""
        if self.kind == GRID:
            return sampling.grid_values(self.axes, start, stop)
        if self.kind == SENSITIVITY:
            return self.design.values(start, stop)
        return sampling.monte_carlo_values(self.distributions, self.seed, start, stop)

    def chunk(self, start: int, stop: int) -> qty.Chunk:
        """The parameter sets of samples ``start..stop-1``, validated and packed."""
        names = self.varied
        values = self.values(start, stop)
        params = []
        for row, sample in enumerate(values.tolist()):
            try:
                params.append(self.base.replace(**dict(zip(names, sample))))
            except ParameterError as exc:
                raise ParameterError(f'sample {start + row}: {exc}') from None
        plant = self.plant
        coefs = np.array([plant.coefficients_of(p) for p in params]).reshape(len(params), -1)
        for row in range(coefs.shape[0]):
            if not plant.analysable(coefs[row], self.speed_range_m_s):
                raise ParameterError(
                    f'sample {start + row} ({_sample_text(names, values[row])}): the gear '
                    f'cannot be analysed: its linearised model is not finite')
        return qty.Chunk(start, params, coefs, self.seed, self.speed_range_m_s,
                         self.grid_step_m_s, values, plant)

    def cost_s(self) -> float:
        """Estimated computing time per sample, s."""
        shared = qty.CRITICAL_COST_S if any(q.uses_critical for q in self.quantities) else 0.0
        return 4e-5 + shared + sum(q.cost_s() for q in self.quantities)

    def sha256(self) -> str:
        """Digest of the normalised specification: equal digests, equal results."""
        text = json.dumps(self.normalized, sort_keys=True, separators=(',', ':'))
        return hashlib.sha256(text.encode()).hexdigest()


def _sample_text(names: Sequence[str], values: np.ndarray) -> str:
    return brief(', '.join(f'{n} = {v:g}' for n, v in zip(names, values)), 120).strip("'")


def load_spec(path: Path) -> StudySpec:
    """Read and validate a study specification file (bounded, strict YAML: see spec_file)."""
    path = Path(path)
    data = spec_file.read_spec_file(path)
    stem = path.stem if NAME_RE.match(path.stem) else 'study'
    return from_mapping(data if data is not None else {}, base_dir=path.parent,
                        default_name=stem, source=brief(str(path), 200).strip("'"))


def from_mapping(data: Any, base_dir: Optional[Path] = None, default_name: str = 'study',
                 source: str = '') -> StudySpec:
    """Validate a specification mapping; ``source`` prefixes error messages."""
    try:
        return _parse(data, Path(base_dir) if base_dir is not None else Path.cwd(),
                      default_name)
    except SpecError as exc:
        if source:
            error = SpecError('', f'{source}: {exc}')
            error.key = exc.key
            raise error from None
        raise


def _parse(data: Any, base_dir: Path, default_name: str) -> StudySpec:
    data = opt.mapping(data, '', TOP_KEYS)
    name = data.get('name', default_name)
    if not isinstance(name, str) or not NAME_RE.match(name):
        raise SpecError('name', f'must be a name of 1-{MAX_NAME_CHARS} letters, digits, '
                                f"'.', '_' or '-' (not starting with '.' or '-'), got "
                                f'{opt.brief(name)}')
    plant, base_values, base_file = _base(data.get('base'), base_dir)
    fixed, base = _fixed(data.get('set', {}), base_values, plant)
    given = [k for k in KINDS if k in data]
    if len(given) != 1:
        raise SpecError(given[0] if given else '', 'give exactly one of grid, monte_carlo and '
                        'sensitivity' if given else 'missing: a grid, monte_carlo or '
                        'sensitivity section')
    kind = given[0]
    has_grid = kind == GRID
    axes, dists, design = (), (), None
    if has_grid:
        section = opt.mapping(data[GRID], GRID, ('parameters', 'seed'), ('parameters',))
        axes = tuple(sampling.parse_axes(section['parameters'], 'grid.parameters', base,
                                         sampling.GridAxis.parse, MAX_SAMPLES))
        samples = math.prod(len(a.values) for a in axes)      # exact (Python integers)
        seed = opt.number(section, 'seed', GRID, 0, minimum=0, integer=True)
        where = 'grid.parameters'
    elif kind == MONTE_CARLO:
        section = opt.mapping(data[MONTE_CARLO], MONTE_CARLO, ('samples', 'seed', 'parameters'),
                              ('samples', 'seed', 'parameters'))
        samples = opt.number(section, 'samples', MONTE_CARLO, minimum=1, integer=True)
        seed = opt.number(section, 'seed', MONTE_CARLO, minimum=0, integer=True)
        dists = tuple(sampling.parse_axes(section['parameters'], 'monte_carlo.parameters', base,
                                          sampling.Distribution.parse))
        where = 'monte_carlo.parameters'
    else:
        design = global_sensitivity.parse(data[SENSITIVITY], base)
        section = data[SENSITIVITY]
        dists, seed, samples = design.distributions, design.seed, design.evaluations
        where = 'sensitivity.parameters'
    if samples > MAX_SAMPLES:
        raise SpecError(GRID if has_grid else f'{kind}.samples',
                        f'{opt.brief(samples)} samples is more than the limit of {MAX_SAMPLES}')
    for item in axes + dists:
        if item.name in fixed:
            raise SpecError(opt.join(where, item.name),
                            f'{item.name!r} is both varied and fixed by set:')
    if 'quantities' not in data:
        raise SpecError('quantities', f'missing (a list from: {", ".join(qty.QUANTITIES)})')
    quantities = tuple(qty.parse(data['quantities']))
    for i, q in enumerate(quantities):
        if q.needs_batch_kernels and not plant.batch_kernels:
            raise SpecError(opt.join('quantities', i), f'{q.name} is computed by the compiled '
                            f'batch kernels of the dsj2023 model; plant {plant.name!r} has the '
                            f'linear quantities (critical_velocity, onset_mode, '
                            f'spectral_abscissa) and limit_cycle_amplitude')
    speed_range = opt.numbers(data, 'speed_range_m_s', '',
                              list(stability.DEFAULT_SPEED_RANGE_M_S), minimum=0.0,
                              exclusive=True)
    if len(speed_range) != 2 or not speed_range[0] < speed_range[1]:
        raise SpecError('speed_range_m_s', f'must be [low, high] with 0 < low < high, got '
                                           f'{opt.brief(speed_range)}')
    step = opt.number(data, 'grid_step_m_s', '', stability.DEFAULT_GRID_STEP_M_S, minimum=0.0,
                      exclusive=True)
    if not (speed_range[1] - speed_range[0]) / step <= MAX_GRID_POINTS:
        raise SpecError('grid_step_m_s', f'{step:g} m/s over {speed_range[0]:g}-'
                                         f'{speed_range[1]:g} m/s is more than '
                                         f'{MAX_GRID_POINTS} search points')
    ref = data.get('reference_speed_m_s')
    if ref is not None:
        ref = opt.number(data, 'reference_speed_m_s', '', minimum=0.0, exclusive=True)
    elasticities = opt.boolean(data, 'elasticities', '', plant.batch_kernels)
    if elasticities and not plant.batch_kernels:
        raise SpecError('elasticities', f'are computed by the compiled kernels of the dsj2023 '
                                        f'model, not for plant {plant.name!r}: set false')
    rare = None
    if 'rare_event' in data:
        if kind != MONTE_CARLO:
            raise SpecError('rare_event', 'needs a monte_carlo section (its parameters are '
                                          'the distributions of the estimate)')
        rare = rare_event.parse(data['rare_event'], ref, seed)
    if design is not None:
        names = [c.name for q in quantities for c in q.columns() if c.kind == 'float64']
        if design.output not in names:
            raise SpecError('sensitivity.output', f'{opt.brief(design.output)} is not a '
                                                  f'numeric column of the quantities (they '
                                                  f'give: {", ".join(names)})')
    cluster = data.get('cluster')
    if cluster is not None:
        from shimmy_ros.core.study import clusters
        clusters.cluster_options(cluster, {})
    normalized = {
        'name': name, 'base': base_values, 'set': fixed,
        'quantities': [{q.name: q.to_mapping()} for q in quantities],
        'speed_range_m_s': list(speed_range), 'grid_step_m_s': step,
        'reference_speed_m_s': ref, 'elasticities': elasticities,
    }
    if has_grid:
        normalized[GRID] = {'parameters': {a.name: a.to_mapping() for a in axes}, 'seed': seed}
    elif design is None:
        normalized[MONTE_CARLO] = {'samples': samples, 'seed': seed,
                                   'parameters': _explicit_means(section['parameters'], dists)}
    else:
        normalized[SENSITIVITY] = design.to_mapping(
            _explicit_means(section['parameters'], dists))
    if rare is not None:
        normalized['rare_event'] = rare.to_mapping()
    return StudySpec(name, kind, base, fixed, axes, dists,
                     samples, seed, quantities, (speed_range[0], speed_range[1]), step, ref,
                     elasticities, normalized, base_file, cluster, design, rare)


def _base(entry: Any, base_dir: Path) -> Tuple[Any, Dict[str, Any], Optional[str]]:
    """(plant, base gear values, file): a file (relative to the spec), a mapping, the default.

    A file's or a mapping's ``model`` key names the plant (:mod:`shimmy_ros.core.plants`);
    the values are in the plant's file form (:meth:`Plant.file_form`), so the normalised
    spec names it.
    """
    try:
        if entry is None:
            path = gear.default_parameter_file()
            plant, values = plants.load_file(path)
        elif isinstance(entry, str):
            path = Path(entry) if Path(entry).is_absolute() else base_dir / entry
            plant, values = plants.load_file(path)
        elif isinstance(entry, Mapping):
            path = None
            values = dict(entry)
            plant = plants.get(values.pop(plants.MODEL_KEY, plants.DEFAULT_PLANT))
            values = plant.validate(values, 'base')
        else:
            raise SpecError('base', f'must be a gear parameter file or a mapping of gear '
                                    f'parameters, got {opt.brief(entry)}')
    except ParameterError as exc:
        raise SpecError('base', str(exc)) from None
    return plant, plant.file_form(values), None if path is None else str(path)


def _fixed(entry: Any, base_values: Dict[str, Any], plant) -> Tuple[Dict[str, Any], Any]:
    entry = opt.mapping(entry, 'set')
    values = {k: v for k, v in base_values.items() if k != plants.MODEL_KEY}
    base = plant.gear(values)
    known = plant.parameters()
    changes = {}
    for name, value in entry.items():
        key = opt.join('set', name)
        if name not in known:
            raise SpecError(key, f'unknown gear parameter (known: {", ".join(known)})')
        current = values[name]
        if (isinstance(value, int) and not isinstance(value, bool)
                and isinstance(current, float)):
            value = float(value)
        try:
            base.replace(**{name: value})
        except ParameterError as exc:
            raise SpecError(key, str(exc)) from None
        changes[name] = value
    return changes, base.replace(**changes) if changes else base


def _explicit_means(entries: Mapping[str, Any],
                    dists: Sequence[sampling.Distribution]) -> Dict[str, Any]:
    out = {}
    for d in dists:
        entry = dict(entries[d.name])
        entry['mean'] = d.mean
        out[d.name] = entry
    return out


def describe(spec: StudySpec) -> str:
    """A few lines for humans: what is varied, how many samples, what is computed."""
    lines = [f'study {spec.name!r}: {spec.kind.replace("_", " ")}, {spec.samples} samples']
    if spec.design is not None:
        d = spec.design
        lines.append(f'  {d.method}: {d.samples} '
                     f'{"base points" if d.method == "sobol" else "trajectories"} x '
                     f'{d.per_point} evaluations, indices of {d.output}')
    if spec.kind == GRID:
        for a in spec.axes:
            lines.append(f'  {a.name}: {len(a.values)} values {a.values[0]:g} .. '
                         f'{a.values[-1]:g}')
    else:
        lines.append(f'  seed {spec.seed}')
        for d in spec.distributions:
            lines.append(f'  {d.name}: {d.kind}, mean {d.mean:g}, tolerance {d.tolerance:g} '
                         f'(truncated to {d.lower:g} .. {d.upper:g})')
    if spec.rare_event is not None:
        r = spec.rare_event
        lines.append(f'  rare event: P(V_c < {r.speed_m_s:g} m/s) by importance sampling, '
                     f'{r.samples} samples about the most probable failure point')
    lines.append(f'  quantities: {", ".join(q.name for q in spec.quantities)}')
    return '\n'.join(lines)
