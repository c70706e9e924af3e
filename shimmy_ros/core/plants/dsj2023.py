"""Plant ``dsj2023``: the 5-DOF nose gear of the seed paper (DSJ 2023), unchanged.

A wrapper: the equations are :mod:`shimmy_ros.core.physics.model` (``rhs``, analytic
``jacobian`` about straight rolling), the parameters :class:`GearParameters` and the
shipped file ``config/light_aircraft_nose_gear.yaml``, whose per-value comments are the
provenance. Packing goes through :func:`shimmy_ros.core.physics.model.pack`, so every number
is the one the node and the tools use (bit for bit).
"""

import functools
import re
from typing import Any, Dict, Mapping

import numpy as np

from shimmy_ros.core.physics import model, parameters as gear
from shimmy_ros.core.physics.model import State
from shimmy_ros.core.plants.base import finite_difference_jacobian, Parameter, Plant, Quantity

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

    def geometry(self, values):
        """The gear's kinematic tree (:func:`shimmy_ros.core.geometry.gear.dsj2023_gear`)."""
        from shimmy_ros.core.geometry.gear import dsj2023_gear
        return dsj2023_gear(values)

    def mode_weights(self, values):
        """Torsional (psi, sqrt I_z), lateral (delta, sqrt I_x), vertical (z_t, sqrt M_u)."""
        return {'torsional': (int(State.PSI), values['yaw_inertia_kg_m2'] ** 0.5),
                'lateral': (int(State.DELTA), values['bending_inertia_kg_m2'] ** 0.5),
                'vertical': (int(State.Z_T), values['unsprung_mass_kg'] ** 0.5)}
