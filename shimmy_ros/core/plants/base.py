"""The plant interface: what every gear model declares, for analysis written once.

A plant is one module with one :class:`Plant` subclass. It declares

* its states (:class:`Quantity`: name, unit, description), in state-vector order;
* its parameters (:class:`Parameter`: unit, valid range, the shipped value and where that
  value comes from), as a flat ``{name: value}`` mapping (:meth:`Plant.defaults`);
* the name of its speed parameter (forward speed, m/s, passed separately to the
  right-hand side: it is the continuation parameter of every stability analysis);
* its right-hand side ``rhs(x, v, c)`` and Jacobian ``jacobian(x, v, c)`` on a packed
  coefficient vector ``c`` (:meth:`Plant.pack`), analytic or by central differences;
* the joint names it drives (one per angle state) and the mode families used to label
  unstable regions (:meth:`Plant.mode_weights`);
* what it puts in the node's messages (:attr:`Plant.gear_states` and :meth:`Plant.wrench`):
  the ``gear_states`` joints it has (those it lacks are left out, never faked) and the
  ``tire_wrench`` components, so that the node, offline runs and replays are written once
  (:mod:`shimmy_ros.core.run.plant_session`).

A plant written in this module's style declares its parameters in :attr:`Plant.table`
(declaration order is the packing order) and its compiled right-hand side (and wrench) as
:attr:`Plant.compiled_rhs` (:attr:`Plant.compiled_wrench`); :func:`central_differences`
is the one compiled central-difference Jacobian they share, :func:`lateral_wrench` the one
``tire_wrench`` of those with a constant vertical load. :class:`TorsionOnlyPlant` declares
the joint and the mode family of a gear whose one degree of freedom is the torsion.

Nothing outside :mod:`shimmy_ros.core.plants` asks which plant it has: analyses take a plant
and call these methods.
"""

import dataclasses
import math
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from shimmy_ros.core.errors import brief, ParameterError
from shimmy_ros.core.physics.compiled import njit


@dataclasses.dataclass(frozen=True)
class Quantity:
    """A named state (or output) with its SI unit."""

    name: str
    unit: str
    description: str = ''


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One plant parameter: unit, valid range (inclusive), shipped value and its provenance.

    ``low``/``high`` bound what the equations accept (``None``: unbounded); ``kind`` is
    'number', 'switch' or 'choice' (only numbers can be continued).
    """

    name: str
    unit: str
    value: Any
    provenance: str
    description: str = ''
    low: Optional[float] = None
    high: Optional[float] = None
    kind: str = 'number'

    def check(self, value: Any) -> Any:
        """Return ``value`` validated (ints become floats); ParameterError names it."""
        if self.kind != 'number':
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f'parameter {self.name!r} must be a number ({self.unit}), '
                                 f'got {brief(value)}')
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError(f'parameter {self.name!r} must be finite, got {value!r}')
        if (self.low is not None and value < self.low) or (
                self.high is not None and value > self.high):
            raise ParameterError(f'parameter {self.name!r} = {value!r} {self.unit} is outside '
                                 f'its valid range [{self.low}, {self.high}]')
        return value


@dataclasses.dataclass(frozen=True)
class Joint:
    """One joint of ``gear_states``: its name and how it is read from the state.

    position = scale * x[state]; velocity = scale * x[rate] when ``rate`` is a state index,
    else scale * dx/dt[state] (a first-order state such as the tire deflection); ``scale``
    is 1 or the value of the parameter it names (lambda = sigma alpha).
    """

    name: str
    state: int
    rate: Optional[int] = None
    scale: Optional[str] = None


@njit(cache=False, inline='always')
def central_differences(rhs, x, v, c):
    """Central-difference Jacobian of a compiled ``rhs(x, v, c)``: steps 1e-7 max(|x_i|, 1).

    Inlined into a plant's own compiled ``_jacobian`` (a compiled function taking another
    as argument cannot be cached by numba; its inlined caller can).
    """
    n = x.size
    jac = np.empty((n, n))
    for i in range(n):
        h = 1e-7 * max(abs(x[i]), 1.0)
        xp = x.copy()
        xm = x.copy()
        xp[i] += h
        xm[i] -= h
        jac[:, i] = (rhs(xp, v, c) - rhs(xm, v, c)) / (2.0 * h)
    return jac


@njit
def lateral_wrench(force_y, torque_z):
    """The ``tire_wrench`` of a plant with a constant vertical load: (F_y, 0, M_z) as an array.

    ``force_y``: the tire's side force, N; ``torque_z``: its moment about the strut (swivel)
    axis, N m; force.z is 0 (no vertical dynamics).
    """
    out = np.empty(3)
    out[0] = force_y
    out[1] = 0.0
    out[2] = torque_z
    return out


class Plant:
    """Base class of a gear model (see the module docstring). Subclasses set the class data."""

    #: Registry name (the ``model:`` key of a gear file).
    name: str = ''
    #: One line: what the model is.
    title: str = ''
    #: The publication (or file) the equations come from.
    source: str = ''
    #: States, in state-vector order.
    states: Tuple[Quantity, ...] = ()
    #: The speed parameter (forward speed), passed to rhs/jacobian as ``v``.
    speed: Quantity = Quantity('forward_speed_m_s', 'm/s', 'forward (rolling) speed')
    #: Joint names, one per angle state: (joint name, state index).
    joints: Tuple[Tuple[str, int], ...] = ()
    #: Index of the state whose amplitude is a cycle's amplitude (and normalises l_1).
    amplitude_state: int = 0
    #: Declared parameters, in packing order (plants that do not override parameters()).
    table: Tuple[Parameter, ...] = ()
    #: Compiled ``rhs(x, v, c)`` and ``jacobian(x, v, c)`` (staticmethods) of such plants.
    compiled_rhs = None
    compiled_jacobian = None
    #: Compiled ``wrench(x, v, c)`` -> (force.y, force.z, torque.z) of ``tire_wrench``.
    compiled_wrench = None
    #: ``gear_states`` joints, in message order (see :class:`Joint`).
    gear_states: Tuple[Joint, ...] = ()
    #: The parameter that turns distance into the wheel angle (``wheel`` joint: s / R,
    #: rate v / R); None: the plant has no wheel radius and no ``wheel`` joint.
    wheel_radius: Optional[str] = None
    #: |x[i]| beyond which the state has left the model's range (the run diverged).
    runaway_limits: Tuple[Tuple[int, float], ...] = ()
    #: True when the study's compiled batch kernels (time-domain runs, limit cycles,
    #: elasticities) exist for the plant; otherwise a study computes the linear quantities.
    batch_kernels = False

    # ------------------------------------------------------------------ declared data

    def parameters(self) -> Dict[str, Parameter]:
        """The parameters with their shipped values and provenance, in order."""
        return {p.name: p for p in self.table}

    def defaults(self) -> Dict[str, Any]:
        """The shipped parameter values, ``{name: value}``."""
        return {name: p.value for name, p in self.parameters().items()}

    def numeric_parameters(self):
        """Names of the parameters a continuation can vary."""
        return [n for n, p in self.parameters().items() if p.kind == 'number']

    @property
    def n_states(self) -> int:
        """Length of the state vector."""
        return len(self.states)

    def state_index(self, name: str) -> int:
        """Index of a state by name."""
        for i, s in enumerate(self.states):
            if s.name == name:
                return i
        raise ParameterError(f'plant {self.name!r} has no state {name!r}')

    # ------------------------------------------------------------------ values

    def validate(self, values: Mapping[str, Any], source: str = 'parameters') -> Dict[str, Any]:
        """Return a complete, checked copy of ``values`` (unknown or missing keys raise)."""
        params = self.parameters()
        unknown = [k for k in values if k not in params]
        if unknown:
            raise ParameterError(f'{source}: unknown parameter {brief(unknown[0])} of plant '
                                 f'{self.name!r} (known: {", ".join(params)})')
        missing = [k for k in params if k not in values]
        if missing:
            raise ParameterError(f'{source}: missing parameter {missing[0]!r} of plant '
                                 f'{self.name!r}')
        return {k: params[k].check(values[k]) for k in params}

    def read_values(self, path, data: Mapping[str, Any]) -> Dict[str, Any]:
        """The validated values of a gear file (``data``: its mapping without ``model``)."""
        return self.validate(data, str(path))

    def with_values(self, values: Mapping[str, Any], **changes: Any) -> Dict[str, Any]:
        """A validated copy of ``values`` with ``changes`` applied."""
        merged = dict(values)
        merged.update(changes)
        return self.validate(merged)

    def apply_overrides(self, values: Mapping[str, Any], overrides) -> Dict[str, Any]:
        """``values`` with command-line ``name=value`` overrides (numbers) applied."""
        params = self.parameters()
        changes = {}
        for text in overrides:
            if '=' not in text:
                raise ParameterError(f'override {brief(text)} must have the form name=value')
            name, raw = (s.strip() for s in text.split('=', 1))
            if name not in params:
                raise ParameterError(f'unknown parameter {brief(name)} of model {self.name!r} '
                                     f'(known: {", ".join(params)})')
            try:
                changes[name] = float(raw)
            except ValueError:
                raise ParameterError(f'parameter {name!r} must be a number, got '
                                     f'{brief(raw)}') from None
        return self.with_values(values, **changes)

    def smoothing_parameters(self, values: Mapping[str, Any]) -> Dict[str, str]:
        """Active regularisation widths that the linearisation depends on.

        ``{parameter: what it smooths}``; empty when none is active.
        """
        return {}

    def pack(self, values: Mapping[str, Any]) -> np.ndarray:
        """The coefficient vector of the compiled right-hand side (values validated)."""
        return self.pack_checked(self.validate(values))

    def pack_checked(self, values: Mapping[str, Any]) -> np.ndarray:
        """The coefficient vector of values already validated: :attr:`table` order."""
        return np.array([values[p.name] for p in self.table], dtype=float)

    def with_value(self, values: Mapping[str, Any], name: str, value: float) -> Dict[str, Any]:
        """Validated ``values`` (a complete, checked set) with one number changed, checked."""
        out = dict(values)
        out[name] = self.parameters()[name].check(value)
        return out

    # ------------------------------------------------------------------ equations

    def rhs(self, x: np.ndarray, v: float, c: np.ndarray) -> np.ndarray:
        """dx/dt at state x and speed v (m/s), flat runway, no external input."""
        return self.compiled_rhs(np.asarray(x, dtype=float), float(v), c)

    def jacobian(self, x: np.ndarray, v: float, c: np.ndarray) -> np.ndarray:
        """d(rhs)/dx at (x, v): the compiled one, else central differences."""
        if self.compiled_jacobian is not None:
            return self.compiled_jacobian(np.asarray(x, dtype=float), float(v), c)
        return finite_difference_jacobian(self.rhs, x, v, c)

    def wrench(self, x: np.ndarray, v: float, c: np.ndarray) -> np.ndarray:
        """(force.y, force.z, torque.z) of ``tire_wrench`` at (x, v) (see the docs)."""
        return self.compiled_wrench(np.asarray(x, dtype=float), float(v), c)

    # ------------------------------------------------------------------ runs

    def gear(self, values: Mapping[str, Any]):
        """What a run session takes: the validated values with their plant."""
        return PlantGear(self, self.validate(values))

    def new_session(self, gear, schedule, profile, dt_s, steps_per_period,
                    initial_disturbance_rad):
        """The run session of this plant (:mod:`shimmy_ros.core.run.plant_session`)."""
        from shimmy_ros.core.run.plant_session import PlantSession
        return PlantSession(gear, schedule, profile, dt_s, steps_per_period,
                            initial_disturbance_rad)

    def override(self, gear, overrides):
        """A gear with command-line ``name=value`` overrides applied."""
        return self.gear(self.apply_overrides(gear.values, overrides)) if overrides else gear

    def describe_parameter(self, name: str) -> Tuple[str, Optional[Tuple[float, float]]]:
        """(one line for a node's parameter descriptor, accepted range or None)."""
        p = self.parameters()[name]
        rng = None if p.low is None or p.high is None else (p.low, p.high)
        return (f'{p.description} [{p.unit}]; must be in [{p.low}, {p.high}] '
                f'(None: unbounded); value from {p.provenance}', rng)

    def check_value(self, name: str, value: Any) -> None:
        """Raise ParameterError naming the value when ``name`` does not accept it."""
        self.parameters()[name].check(value)

    @property
    def label(self) -> str:
        """A few words for a start-up line."""
        return f'{self.name} gear ({self.title})'

    # ------------------------------------------------------------------ studies

    def interval(self, name: str) -> Tuple[float, float, bool, bool]:
        """(lower, upper, lower open, upper open) of the values a parameter may take."""
        p = self.parameters()[name]
        return (-math.inf if p.low is None else p.low, math.inf if p.high is None else p.high,
                p.low is None, p.high is None)

    def coefficients_of(self, gear) -> np.ndarray:
        """The packed coefficients of a gear."""
        return gear.coefficients

    def analysable(self, c: np.ndarray, speed_range_m_s) -> bool:
        """True when the coefficients and the Jacobian at the range's ends are finite."""
        if not np.all(np.isfinite(c)):
            return False
        with np.errstate(all='ignore'):
            return all(np.all(np.isfinite(self.jacobian(self.equilibrium_guess(v, c), v, c)))
                       for v in (float(speed_range_m_s[0]), float(speed_range_m_s[1])))

    def spectral_abscissae(self, coefficients: np.ndarray, speeds_m_s) -> np.ndarray:
        """Largest eigenvalue real part of each coefficient row at each speed, (n, speeds)."""
        out = np.empty((coefficients.shape[0], len(speeds_m_s)))
        for i, c in enumerate(coefficients):
            for j, v in enumerate(speeds_m_s):
                out[i, j] = self._eigenvalues(c, float(v)).real.max()
        return out

    def _eigenvalues(self, c: np.ndarray, v: float) -> np.ndarray:
        jac = self.jacobian(self.equilibrium_guess(v, c), v, c)
        return np.linalg.eigvals(jac.astype(np.complex128))

    def critical_batch(self, coefficients: np.ndarray, speed_range_m_s, grid_step_m_s: float,
                       gears=None):
        """Critical velocities of many coefficient rows (a fast_stability.CriticalBatch).

        The lowest speed of the range where the least stable eigenvalue's real part crosses
        zero (bracketed on the grid, then Brent); the torsional share is the weight of the
        'torsional' family in the onset eigenvector (:meth:`mode_weights`), 0-1.
        """
        from scipy.optimize import brentq
        from shimmy_ros.core.analysis.fast_stability import CriticalBatch, Onset
        lo, hi = (float(v) for v in speed_range_m_s)
        grid = np.linspace(lo, hi, max(int(math.ceil((hi - lo) / grid_step_m_s)) + 1, 2))
        n = coefficients.shape[0]
        speed, freq = np.full(n, np.nan), np.full(n, np.nan)
        onset, share = np.zeros(n, dtype=np.int64), np.full(n, np.nan)
        solves = np.zeros(n, dtype=np.int64)
        weights = self.mode_weights(self.defaults() if gears is None else gears[0].values)
        for i, c in enumerate(coefficients):
            rates = np.array([self._eigenvalues(c, v).real.max() for v in grid])
            solves[i] = grid.size
            above = np.flatnonzero(rates > 0.0)
            if above.size == 0:
                onset[i] = Onset.NONE
                continue
            if above[0] == 0:
                v_c, onset[i] = lo, Onset.UNSTABLE_FROM_START
            else:
                k = int(above[0])
                v_c = brentq(lambda v: self._eigenvalues(c, v).real.max(), grid[k - 1],
                             grid[k], xtol=1e-6)
                onset[i] = Onset.FOUND
            jac = self.jacobian(self.equilibrium_guess(v_c, c), v_c, c)
            ev, vec = np.linalg.eig(jac)
            m = int(np.argmax(ev.real))
            speed[i], freq[i] = v_c, abs(ev[m].imag) / (2.0 * math.pi)
            parts = {label: (w * abs(vec[idx, m])) ** 2
                     for label, (idx, w) in weights.items()}
            total = sum(parts.values())
            share[i] = parts.get('torsional', 0.0) / total if total > 0.0 else np.nan
        return CriticalBatch(speed, freq, onset, share, solves, 0, (lo, hi))

    def linear_analysis(self, gear, settings: Mapping[str, Any]):
        """The run verdict's stability analysis of a gear (open loop: no actuator)."""
        from shimmy_ros.core.run.plant_session import PlantLinearAnalysis
        return PlantLinearAnalysis(gear)

    def from_recorded(self, values: Mapping[str, Any], where: str):
        """The gear of a run file's ``gear_parameters`` (without ``model``)."""
        return self.gear(self.validate(values, where))

    def file_form(self, values: Mapping[str, Any]) -> Dict[str, Any]:
        """Values as a gear file (or a run file's gear_parameters) has them: model first."""
        return dict({'model': self.name}, **values)

    def joint_names(self) -> Tuple[str, ...]:
        """The ``gear_states`` joint names, in message order."""
        return tuple(j.name for j in self.gear_states) + (
            ('wheel',) if self.wheel_radius is not None else ())

    def equilibrium_guess(self, v: float, c: np.ndarray) -> np.ndarray:
        """A starting point for the equilibrium of straight rolling (zeros)."""
        return np.zeros(self.n_states)

    def geometry(self, values: Mapping[str, Any]):
        """The gear's kinematic tree for a URDF and /tf (a GearModel), or None.

        A plant supplies its own (see :mod:`shimmy_ros.core.geometry.gear`); None: the plant
        has none, and its gear files get no URDF.
        """
        return None

    def mode_weights(self, values: Mapping[str, Any]) -> Dict[str, Tuple[int, float]]:
        """Mode families, to label eigenvectors.

        ``{label: (state index, weight)}``; an eigenvector belongs to the label whose weight
        times |component| is largest (weights: sqrt of inertias).
        """
        return {'mode': (self.amplitude_state, 1.0)}


def finite_difference_jacobian(rhs, x, v, c, relative: float = 1e-7) -> np.ndarray:
    """Central-difference Jacobian of ``rhs(x, v, c)``, steps ``relative * max(|x_i|, 1)``."""
    x = np.asarray(x, dtype=float)
    n = x.size
    jac = np.empty((n, n))
    for i in range(n):
        h = relative * max(abs(x[i]), 1.0)
        xp = x.copy()
        xm = x.copy()
        xp[i] += h
        xm[i] -= h
        jac[:, i] = (np.asarray(rhs(xp, v, c)) - np.asarray(rhs(xm, v, c))) / (2.0 * h)
    return jac


class TorsionOnlyPlant(Plant):
    """A gear whose one degree of freedom is the torsion (shimmy) angle psi, state 0.

    Its one joint is ``shimmy`` (psi) and its one mode family the torsional; psi_dot and a
    tire state follow in the subclass's :attr:`states`.
    """

    joints = (('shimmy', 0),)
    amplitude_state = 0

    def mode_weights(self, values):
        """One mode family: torsional (psi)."""
        return {'torsional': (0, 1.0)}


class PlantGear:
    """A plant with a complete, validated set of values (what a run of it takes).

    :meth:`to_dict` is the gear file's form: ``model`` and the flat values.
    """

    def __init__(self, plant: Plant, values: Mapping[str, Any]):
        self.plant = plant
        self.values = dict(values)
        self.coefficients = plant.pack_checked(self.values)

    def to_dict(self) -> Dict[str, Any]:
        """``{'model': name, **values}`` (:meth:`Plant.file_form`)."""
        return self.plant.file_form(self.values)

    def replace(self, **changes: Any) -> 'PlantGear':
        """A copy with ``changes`` applied (validated)."""
        return PlantGear(self.plant, self.plant.with_values(self.values, **changes))

    def __getattr__(self, name: str) -> Any:
        """A parameter's value by name (as GearParameters' fields are read)."""
        values = self.__dict__.get('values', {})
        if name in values:
            return values[name]
        raise AttributeError(name)

    def __eq__(self, other) -> bool:
        return isinstance(other, PlantGear) and other.to_dict() == self.to_dict()

    __hash__ = None
