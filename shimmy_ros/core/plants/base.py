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
  unstable regions (:meth:`Plant.mode_weights`).

Nothing outside :mod:`shimmy_ros.core.plants` asks which plant it has: analyses take a plant
and call these methods.
"""

import dataclasses
import math
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from shimmy_ros.core.errors import brief, ParameterError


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

    # ------------------------------------------------------------------ declared data

    def parameters(self) -> Dict[str, Parameter]:
        """The parameters with their shipped values and provenance, in order."""
        raise NotImplementedError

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
        """The coefficient vector of values already validated (see :meth:`with_value`)."""
        raise NotImplementedError

    def with_value(self, values: Mapping[str, Any], name: str, value: float) -> Dict[str, Any]:
        """Validated ``values`` (a complete, checked set) with one number changed, checked."""
        out = dict(values)
        out[name] = self.parameters()[name].check(value)
        return out

    # ------------------------------------------------------------------ equations

    def rhs(self, x: np.ndarray, v: float, c: np.ndarray) -> np.ndarray:
        """dx/dt at state x and speed v (m/s), flat runway, no external input."""
        raise NotImplementedError

    def jacobian(self, x: np.ndarray, v: float, c: np.ndarray) -> np.ndarray:
        """d(rhs)/dx at (x, v): central differences unless a subclass is analytic."""
        return finite_difference_jacobian(self.rhs, x, v, c)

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
