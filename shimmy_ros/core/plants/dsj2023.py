"""Plant ``dsj2023``: the 5-DOF nose gear of the seed paper (DSJ 2023), unchanged.

A wrapper: the equations are :mod:`shimmy_ros.core.physics.model` (``rhs``, analytic
``jacobian`` about straight rolling), the parameters :class:`GearParameters` and the
shipped file ``config/light_aircraft_nose_gear.yaml``, whose per-value comments are the
provenance. Packing goes through :func:`shimmy_ros.core.physics.model.pack`, so every number
is the one the node and the tools use (bit for bit).
"""

import functools
import math
import re
from typing import Any, Dict, Mapping

import numpy as np

from shimmy_ros.core.physics import model, parameters as gear
from shimmy_ros.core.physics.model import State
from shimmy_ros.core.plants.base import (
    finite_difference_jacobian, Joint, Parameter, Plant, Quantity)

#: (lower, upper, lower open, upper open) of each constraint of the gear parameters.
_INTERVALS = {
    gear.POSITIVE: (0.0, math.inf, True, True),
    gear.NON_NEGATIVE: (0.0, math.inf, False, True),
    gear.NON_POSITIVE: (-math.inf, 0.0, True, False),
    gear.FRACTION: (0.0, 1.0, True, False),
    gear.RAKE: (0.0, math.pi / 2.0, False, True),
    gear.FINITE: (-math.inf, math.inf, True, True),
}
_LINE = re.compile(r'^(\w+):\s*([^#]+?)\s*#\s*\[([^\]]*)\]\s*([^;]*);\s*(.*)$')
_DESCRIPTIONS = {
    State.PSI: 'shimmy (yaw) angle about the strut axis',
    State.PSI_DOT: 'shimmy rate',
    State.DELTA: 'lateral bending angle',
    State.DELTA_DOT: 'lateral bending rate',
    State.Z_T: 'tire (unsprung) vertical displacement',
    State.Z_T_DOT: 'tire vertical velocity',
    State.Z_S: 'strut (sprung) vertical displacement',
    State.Z_S_DOT: 'strut vertical velocity',
    State.ALPHA: 'tire slip angle lambda / sigma',
}


@functools.lru_cache(maxsize=1)
def _provenance() -> Dict[str, str]:
    """``{name: provenance}`` read from the comments of the shipped parameter file."""
    out = {}
    text = gear.default_parameter_file().read_text(encoding='utf-8')
    for line in text.splitlines():
        m = _LINE.match(line)
        if m:
            out[m.group(1)] = m.group(5).strip()
    return out


@functools.lru_cache(maxsize=1)
def _parameters() -> Dict[str, Parameter]:
    """GearParameters fields with the shipped values and their file comments."""
    shipped = gear.load_parameters()
    prov = _provenance()
    out = {}
    for name in gear.field_names():
        info = gear.field_info(name)
        kind = ('switch' if gear.is_switch(name) else
                'choice' if gear.is_choice(name) else 'number')
        out[name] = Parameter(name, info['unit'], getattr(shipped, name),
                              prov.get(name, 'shipped default file'), info['description'],
                              kind=kind)
    return out


class Dsj2023(Plant):
    """The seed paper's 9-state model (eqs 8, 10-15, 18), shipped parameter set."""

    name = 'dsj2023'
    title = '5-DOF nose gear with gyroscopic couples (torsion, lateral bending, vertical, tire)'
    source = ('Effect of Gyroscopic Couple on Aircraft Landing Gear Shimmy, Defence Science '
              'Journal 2023 (the seed paper); parameters identified in this project')
    states = tuple(Quantity(s.name.lower(), u, _DESCRIPTIONS[s])
                   for s, u in zip(State, model.STATE_UNITS))
    joints = (('shimmy', int(State.PSI)), ('lateral_bending', int(State.DELTA)))
    amplitude_state = int(State.PSI)
    # (what the compiled period step of core/run/stepper.py writes, declared for the docs
    # and for readers: this plant's runs keep their own, bit-pinned path)
    gear_states = (Joint('psi', int(State.PSI), int(State.PSI_DOT)),
                   Joint('delta', int(State.DELTA), int(State.DELTA_DOT)),
                   Joint('z_t', int(State.Z_T), int(State.Z_T_DOT)),
                   Joint('z_s', int(State.Z_S), int(State.Z_S_DOT)),
                   Joint('lambda', int(State.ALPHA), None, 'relaxation_length_m'))
    wheel_radius = 'wheel_radius_m'
    runaway_limits = tuple((int(k), v) for k, v in model.RUNAWAY_LIMITS.items())

    def parameters(self) -> Dict[str, Parameter]:
        """GearParameters fields with the shipped values and their file comments."""
        return dict(_parameters())

    def read_values(self, path, data):
        """Through the 5-DOF loader (every check it makes on a gear file)."""
        return gear.load_parameters(path).to_dict()

    def validate(self, values: Mapping[str, Any], source: str = 'parameters') -> Dict[str, Any]:
        """The GearParameters validation (every constraint of the 5-DOF model)."""
        return gear.from_mapping(values, source).to_dict()

    def apply_overrides(self, values, overrides):
        """The 5-DOF loader's overrides (switches, choices and numbers)."""
        return gear.apply_overrides(gear.from_mapping(values), overrides).to_dict()

    def smoothing_parameters(self, values):
        """The dry-friction regularisation width, when there is dry friction."""
        if values['torsional_friction_moment_nm'] > 0.0:
            return {'torsional_friction_smoothing_rad_s':
                    'the Coulomb moment M_f tanh(psi_dot / w_r) about the strut axis'}
        return {}

    def pack(self, values: Mapping[str, Any]) -> np.ndarray:
        """:func:`model.pack` of the validated GearParameters."""
        return model.pack(gear.from_mapping(values, 'dsj2023 parameters'))

    def pack_checked(self, values: Mapping[str, Any]) -> np.ndarray:
        """:func:`model.pack` of a complete set (GearParameters checks every value as it is built.

        a continuation step outside a valid range raises ParameterError).
        """
        return model.pack(gear.GearParameters(**values))

    def with_value(self, values, name, value):
        """A copy with one number changed (checked when packed)."""
        out = dict(values)
        out[name] = float(value)
        return out

    def rhs(self, x, v, c):
        """:func:`model.rhs` on a flat runway (q = q_dot = 0), no external moment."""
        return model.rhs(np.asarray(x, dtype=float), float(v), 0.0, 0.0, c)

    def jacobian(self, x, v, c):
        """The analytic :func:`model.jacobian` at straight rolling, else central differences."""
        x = np.asarray(x, dtype=float)
        if not np.any(x):
            return model.jacobian(float(v), c)
        return finite_difference_jacobian(self.rhs, x, v, c)

    def gear(self, values):
        """The validated :class:`GearParameters` (what GearSession and the analyses take)."""
        return gear.from_mapping(values, 'dsj2023 parameters')

    def new_session(self, params, schedule, profile, dt_s, steps_per_period,
                    initial_disturbance_rad):
        """The 5-DOF model's own :class:`~shimmy_ros.core.run.session.GearSession`."""
        from shimmy_ros.core.run.session import GearSession
        return GearSession(params, schedule, profile, dt_s, steps_per_period,
                           initial_disturbance_rad)

    def file_form(self, values):
        """The values alone: the form this plant's files have always had (no ``model``)."""
        return dict(values)

    def override(self, params, overrides):
        """:func:`parameters.apply_overrides` (switches, choices and numbers)."""
        return gear.apply_overrides(params, overrides)

    def describe_parameter(self, name):
        """The line gear_sim has always declared (symbol, equations, constraint)."""
        info = gear.field_info(name)
        must = (f'one of: {", ".join(info["choices"])}' if info['choices']
                else info['constraint'])
        return (f'{info["description"]} [{info["unit"]}], symbol {info["symbol"]}, '
                f'eq {info["equations"]}; must be {must}', info['accepted'])

    def check_value(self, name, value):
        """:func:`parameters.check_value`."""
        gear.check_value(name, value)

    @property
    def label(self):
        """The start-up line's words."""
        return '5-DOF nose gear'

    batch_kernels = True

    def interval(self, name):
        """The interval of the parameter's constraint (parameters.POSITIVE, ...)."""
        return _INTERVALS.get(gear.field_info(name)['constraint'],
                              (-math.inf, math.inf, True, True))

    def coefficients_of(self, params):
        """:func:`model.pack`."""
        return model.pack(params)

    def analysable(self, c, speed_range_m_s):
        """The coefficients and the analytic Jacobian at 0 and the range's top are finite."""
        if not np.all(np.isfinite(c)):
            return False
        with np.errstate(all='ignore'):
            return all(np.all(np.isfinite(model.jacobian(float(v), c)))
                       for v in (0.0, speed_range_m_s[1]))

    def spectral_abscissae(self, coefficients, speeds_m_s):
        """The compiled batch of :mod:`fast_stability`."""
        from shimmy_ros.core.analysis import fast_stability
        return fast_stability.spectral_abscissae(coefficients, speeds_m_s)

    def critical_batch(self, coefficients, speed_range_m_s, grid_step_m_s, gears=None):
        """The compiled batch of :mod:`fast_stability` (with its reference fallback)."""
        from shimmy_ros.core.analysis import fast_stability
        return fast_stability.critical_velocities(coefficients, speed_range_m_s, grid_step_m_s,
                                                  params=gears)

    def linear_analysis(self, params, settings):
        """:class:`verdict.LinearAnalysis`, closed loop when the settings' controller closes it."""
        from shimmy_ros.core.analysis import verdict
        return verdict.LinearAnalysis(params, verdict.loop_from_settings(settings))

    def from_recorded(self, values, where):
        """:func:`parameters.from_recorded` (files from before tire_law included)."""
        return gear.from_recorded(values, where)

    def wrench(self, x, v, c):
        """(F_R, F_v, strut-axis moment) of :func:`model.outputs` on a flat runway."""
        y = model.outputs(np.asarray(x, dtype=float), 0.0, c)
        return np.array([y[model.Output.LATERAL_FORCE], y[model.Output.VERTICAL_FORCE],
                         y[model.Output.STRUT_MOMENT]])

    def geometry(self, values):
        """The gear's kinematic tree (:func:`shimmy_ros.core.geometry.gear.dsj2023_gear`)."""
        from shimmy_ros.core.geometry.gear import dsj2023_gear
        return dsj2023_gear(values)

    def mode_weights(self, values):
        """Torsional (psi, sqrt I_z), lateral (delta, sqrt I_x), vertical (z_t, sqrt M_u)."""
        return {'torsional': (int(State.PSI), values['yaw_inertia_kg_m2'] ** 0.5),
                'lateral': (int(State.DELTA), values['bending_inertia_kg_m2'] ** 0.5),
                'vertical': (int(State.Z_T), values['unsprung_mass_kg'] ** 0.5)}
