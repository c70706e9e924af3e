"""Gear parameters: one frozen dataclass in SI units, loaded from YAML files in ``config/``.

Every field carries, in its metadata, the paper's symbol, the unit, the equations it
enters, the physical constraint it must satisfy and the plausible range for a light
aircraft nose gear (``docs/default_gear.md``). The nomenclature table of ``docs/model.md``
shows the same metadata (:func:`nomenclature_rows`).

Validation happens once, in ``__post_init__``: unknown keys, missing keys, wrong types,
non-finite and non-physical values raise :class:`ParameterError` naming key and value.
"""

import dataclasses
import math
from pathlib import Path
import re
import sys
from typing import Any, Dict, Iterable, List, Mapping, Optional, Tuple

from shimmy_ros.core.errors import brief, capped, ParameterError
from shimmy_ros.core.physics.tire import TIRE_LAW_NAMES

#: Standard gravity, m/s^2 (ISO 80000-3), for the static nose-gear load.
STANDARD_GRAVITY_M_S2 = 9.80665

#: The directory of shipped parameter files, installed to ``share/shimmy_ros/config``.
PACKAGE_CONFIG_DIR = Path(__file__).resolve().parents[3] / 'config'

#: File name of the shipped default gear parameter set.
DEFAULT_GEAR_FILE_NAME = 'light_aircraft_nose_gear.yaml'

# Constraint names used in the field metadata.
POSITIVE = 'positive'
NON_NEGATIVE = 'non-negative'
NON_POSITIVE = 'non-positive'
FRACTION = 'in (0, 1]'
RAKE = 'in [0, pi/2)'
FINITE = 'finite'
SWITCH = 'boolean'
CHOICE = 'one of the names listed'
SHAPE = 'in (0, 2)'

#: The gear parameters added with the saturating tire and the strut nonlinearities (issue 7),
#: with the values that give them the meaning of the files written before they existed:
#: those were recorded with the paper's cubic law (eq 10) and no freeplay or dry friction.
#: With ``paper_cubic`` and both nonlinearities at zero, the other values here are inert.
PRE_TIRE_LAW_MEANING = {
    'tire_law': 'paper_cubic',
    'tire_friction_coefficient': 0.8,
    'tire_shape_factor': 1.3,
    'torsional_freeplay_rad': 0.0,
    'torsional_freeplay_smoothing_rad': 1e-3,
    'torsional_friction_moment_nm': 0.0,
    'torsional_friction_smoothing_rad_s': 0.1,
}


#: How far beyond its plausible light-aircraft range a parameter is still accepted: a factor
#: of 1000 either way spans every nose gear from a model aircraft to an airliner, and keeps
#: every derived quantity of the model (:func:`derived_rates`) inside what the eigenvalue
#: analysis resolves (see :data:`MAX_RATE`).
ACCEPTED_FACTOR = 1e3


def _accepted(constraint: str, plausible: Optional[Tuple[float, float]],
              accepted: Optional[Tuple[float, float]]) -> Optional[Tuple[float, float]]:
    """The closed interval of values accepted for a numeric parameter (None: not numeric)."""
    if accepted is not None or constraint in (SWITCH, CHOICE):
        return accepted
    lo, hi = plausible
    upper = hi * ACCEPTED_FACTOR
    if constraint == POSITIVE:
        return (lo / ACCEPTED_FACTOR, upper)
    if constraint == NON_NEGATIVE:
        return (0.0, upper)
    raise ValueError(f'no accepted range for constraint {constraint!r}')   # a coding error


def _field(symbol: str, unit: str, equations: str, constraint: str,
           description: str, plausible: Optional[Tuple[float, float]] = None,
           choices: Optional[Tuple[str, ...]] = None,
           accepted: Optional[Tuple[float, float]] = None):
    return dataclasses.field(metadata={
        'symbol': symbol, 'unit': unit, 'equations': equations,
        'constraint': constraint, 'description': description, 'plausible': plausible,
        'choices': choices, 'accepted': _accepted(constraint, plausible, accepted)})


@dataclasses.dataclass(frozen=True)
class GearParameters:
    """Parameters of the 5-DOF nose-landing-gear model, SI units, radians for angles."""

    aircraft_mass_kg: float = _field(
        'MTOW', 'kg', '(2), (9)', POSITIVE,
        'maximum take-off mass of the aircraft', (700.0, 1500.0))
    nose_gear_load_fraction: float = _field(
        '-', '1', 'section 2', FRACTION,
        'share of the take-off weight carried by the nose gear (paper: 20 %)', (0.2, 0.2),
        accepted=(1e-3, 1.0))
    unsprung_mass_kg: float = _field(
        'M_u', 'kg', '(14)', POSITIVE, 'wheel, tire and fork mass', (5.0, 20.0))
    wheel_radius_m: float = _field(
        'R', 'm', '(5)-(8), (13)', POSITIVE, 'rolling radius of the wheel', (0.15, 0.22))
    tire_vertical_stiffness_n_per_m: float = _field(
        'K_t', 'N/m', '(10), (11), (14)', POSITIVE, 'tire vertical stiffness', (0.8e5, 3e5))
    tire_vertical_damping_n_s_per_m: float = _field(
        'C_t', 'N s/m', '(14)', NON_NEGATIVE, 'tire vertical damping', (50.0, 500.0))
    strut_stiffness_n_per_m: float = _field(
        'K_s', 'N/m', '(11), (14), (15)', POSITIVE, 'shock strut axial stiffness', (1e4, 8e4))
    strut_damping_n_s_per_m: float = _field(
        'C_s', 'N s/m', '(11), (14), (15)', NON_NEGATIVE, 'shock strut axial damping',
        (5e2, 3e3))
    relaxation_length_m: float = _field(
        'sigma', 'm', '(18)', POSITIVE, 'tire lateral relaxation length', (0.1, 0.25))
    contact_patch_length_m: float = _field(
        'a', 'm', '(18)', NON_NEGATIVE, 'tire contact patch length', (0.03, 0.08))
    caster_length_m: float = _field(
        'e (n)', 'm', '(8), (13)', NON_NEGATIVE, 'mechanical trail (caster) length',
        (0.02, 0.10))
    rake_angle_rad: float = _field(
        'tau', 'rad', '(8), (10)-(14)', RAKE, 'strut rake angle',
        (math.radians(5.0), math.radians(15.0)), accepted=(0.0, math.radians(80.0)))
    gear_length_m: float = _field(
        'l_g', 'm', '(12), (18)', POSITIVE, 'landing gear length (attachment to axle)',
        (0.4, 1.0))
    attachment_vertical_arm_m: float = _field(
        'B', 'm', '(7), (8), (12), (14)', POSITIVE,
        'vertical length from the wheel centre to the strut attachment', (0.3, 1.0))
    attachment_lateral_arm_m: float = _field(
        'A', 'm', '(8), (10), (11), (14)', NON_NEGATIVE,
        'lateral length from the wheel centre to the strut attachment', (0.0, 0.1))
    yaw_inertia_kg_m2: float = _field(
        'I_z', 'kg m^2', '(8)', POSITIVE, 'moment of inertia about the strut axis', (0.1, 1.0))
    bending_inertia_kg_m2: float = _field(
        'I_x', 'kg m^2', '(12)', POSITIVE,
        'moment of inertia in lateral bending (longitudinal axis)', (1.0, 10.0))
    torsional_stiffness_nm_per_rad: float = _field(
        'K_psi', 'N m/rad', '(8)', POSITIVE, 'torsional stiffness of the strut', (1e3, 2e4))
    torsional_damping_nm_s_per_rad: float = _field(
        'C_psi', 'N m s/rad', '(8)', NON_NEGATIVE, 'torsional (shimmy damper) damping',
        (5.0, 100.0))
    bending_stiffness_nm_per_rad: float = _field(
        'K_delta', 'N m/rad', '(12)', POSITIVE, 'lateral bending stiffness of the strut',
        (3e4, 5e5))
    bending_damping_nm_s_per_rad: float = _field(
        'C_delta', 'N m s/rad', '(12)', NON_NEGATIVE, 'lateral bending damping', (10.0, 200.0))
    wheel_polar_inertia_kg_m2: float = _field(
        'I_pw', 'kg m^2', '(5), (6), (8), (12), (14)', NON_NEGATIVE,
        'polar moment of inertia of the wheel', (0.04, 0.2))
    tire_polar_inertia_kg_m2: float = _field(
        'I_pt', 'kg m^2', '(7), (8), (12)', NON_NEGATIVE,
        'polar moment of inertia of the tire', (0.04, 0.2))
    tire_c1_n_per_rad: float = _field(
        'c_1', 'N/rad', '(9), (10)', FINITE,
        'load-independent part of the cornering stiffness K_1 = c_1 + c_2 F_z0',
        accepted=(-1e8, 1e8))
    tire_c2_per_rad: float = _field(
        'c_2', '1/rad', '(9), (10)', NON_NEGATIVE,
        'cornering stiffness per unit vertical load', (8.0, 20.0))
    tire_c3_n_per_rad3: float = _field(
        'c_3', 'N/rad^3', '(9), (10)', NON_POSITIVE,
        'cubic lateral force coefficient K_3 (negative: the force saturates)',
        accepted=(-1e12, 0.0))
    gyroscopic_tilting: bool = _field(
        'M_z,psi', '-', '(5) -> (12), (14)', SWITCH,
        'gyroscopic couple of the wheel tilting at psi_dot (I_pw v/R psi_dot)')
    gyroscopic_swivelling: bool = _field(
        'M_z,delta', '-', '(6) -> (8), (14)', SWITCH,
        'gyroscopic couple of the wheel swivelling at delta_dot (I_pw v/R delta_dot)')
    gyroscopic_vertical: bool = _field(
        'M_z,zt', '-', '(7) -> (8), (12)', SWITCH,
        'gyroscopic couple of the vertical tire deformation (I_pt/B v/R z_t_dot)')
    # Beyond the paper (issue 7): a saturating tire and the strut's nonlinearities.
    tire_law: str = _field(
        '-', '-', '(10)', CHOICE,
        'lateral-force law: paper_cubic (eq 10 as printed) or magic_formula '
        '(D sin(C atan(B alpha)), D = mu F_z, B C D = c_1 + c_2 F_z)',
        choices=tuple(TIRE_LAW_NAMES.values()))
    tire_friction_coefficient: float = _field(
        'mu', '1', '(10) magic_formula', POSITIVE,
        'tire-runway friction coefficient: the lateral force never exceeds mu F_z',
        (0.1, 1.0), accepted=(1e-3, 10.0))
    tire_shape_factor: float = _field(
        'C', '1', '(10) magic_formula', SHAPE,
        'Magic Formula shape factor: peak at B alpha = tan(pi / 2C), no reversal for C < 2',
        (1.0, 1.6), accepted=(1e-3, 1.999))
    torsional_freeplay_rad: float = _field(
        'f', 'rad', '(8)', NON_NEGATIVE,
        'torsional freeplay half-angle: the spring K_psi acts on a dead band of +/- f',
        (0.0, math.radians(2.0)), accepted=(0.0, math.radians(45.0)))
    torsional_freeplay_smoothing_rad: float = _field(
        'w_f', 'rad', '(8)', POSITIVE,
        'width over which the freeplay dead band is rounded (smooth for the integrator)',
        (1e-5, 1e-2))
    torsional_friction_moment_nm: float = _field(
        'M_f', 'N m', '(8)', NON_NEGATIVE,
        'dry (Coulomb) friction moment about the strut axis, M_f tanh(psi_dot / w_r)',
        (0.0, 50.0))
    torsional_friction_smoothing_rad_s: float = _field(
        'w_r', 'rad/s', '(8)', POSITIVE,
        'shimmy rate over which dry friction is regularised; M_f / (w_r I_z) is a rate the '
        'fixed step must resolve (RK4: below 2.7 / dt)', (1e-3, 1.0))

    def __post_init__(self):
        for f in dataclasses.fields(self):
            _check_value(f, getattr(self, f.name))
        check_derived(self)

    # Derived quantities -------------------------------------------------------------

    @property
    def sprung_mass_kg(self) -> float:
        """M_s: the share of the aircraft mass carried by the nose gear (section 2)."""
        return self.nose_gear_load_fraction * self.aircraft_mass_kg

    @property
    def nominal_tire_load_n(self) -> float:
        """F_z0: the static vertical tire load, M_s g (eq 10)."""
        return self.sprung_mass_kg * STANDARD_GRAVITY_M_S2

    @property
    def cornering_stiffness_n_per_rad(self) -> float:
        """K_1 = c_1 + c_2 F_z0 (eq 10)."""
        return self.tire_c1_n_per_rad + self.tire_c2_per_rad * self.nominal_tire_load_n

    @property
    def effective_caster_m(self) -> float:
        """e_eff = e cos(tau) + (R + e sin(tau)) tan(tau) (eq 13)."""
        tau = self.rake_angle_rad
        e = self.caster_length_m
        return e * math.cos(tau) + (self.wheel_radius_m + e * math.sin(tau)) * math.tan(tau)

    @property
    def any_gyroscopic(self) -> bool:
        """True when at least one of the three gyroscopic couples is switched on."""
        return self.gyroscopic_tilting or self.gyroscopic_swivelling or self.gyroscopic_vertical

    def with_gyroscopic(self, enabled: bool) -> 'GearParameters':
        """Return a copy with all three gyroscopic couples switched on or off together."""
        return dataclasses.replace(self, gyroscopic_tilting=enabled,
                                   gyroscopic_swivelling=enabled, gyroscopic_vertical=enabled)

    def replace(self, **changes: Any) -> 'GearParameters':
        """Return a validated copy with the given fields changed (unknown names raise)."""
        unknown = sorted(set(changes) - set(field_names()))
        if unknown:
            raise ParameterError(f'unknown gear parameter {unknown[0]!r} '
                                 f'(known: {", ".join(field_names())})')
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> Dict[str, Any]:
        """Return the parameters as a plain ``{name: value}`` mapping (SI units)."""
        return dataclasses.asdict(self)


def field_names() -> List[str]:
    """Return the names of all gear parameters, in declaration order."""
    return [f.name for f in dataclasses.fields(GearParameters)]


def field_info(name: str) -> Mapping[str, Any]:
    """Return the metadata (symbol, unit, equations, constraint, ...) of one parameter."""
    for f in dataclasses.fields(GearParameters):
        if f.name == name:
            return f.metadata
    raise ParameterError(f'unknown gear parameter {name!r}')


def is_switch(name: str) -> bool:
    """Return True when the named parameter is a boolean model switch."""
    return field_info(name)['constraint'] == SWITCH


def is_choice(name: str) -> bool:
    """Return True when the named parameter is a name chosen from a list (e.g. tire_law)."""
    return field_info(name)['constraint'] == CHOICE


def is_numeric(name: str) -> bool:
    """Return True when the named parameter is a number (neither a switch nor a choice)."""
    return not (is_switch(name) or is_choice(name))


def _check_value(f: dataclasses.Field, value: Any) -> None:
    constraint = f.metadata['constraint']
    if constraint == CHOICE:
        if not isinstance(value, str) or value not in f.metadata['choices']:
            raise ParameterError(f'gear parameter {f.name!r} must be one of '
                                 f'{", ".join(f.metadata["choices"])}, got '
                                 f'{_shown_value(value, names=True)}')
        return
    if constraint == SWITCH:
        if not isinstance(value, bool):
            raise ParameterError(f'gear parameter {f.name!r} must be true or false, '
                                 f'got {_shown_value(value)}')
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'gear parameter {f.name!r} must be a number '
                             f'({f.metadata["unit"]}), got {_shown_value(value)}')
    if not math.isfinite(value):
        raise ParameterError(f'gear parameter {f.name!r} must be finite, got {value!r}')
    ok = {
        POSITIVE: value > 0.0,
        NON_NEGATIVE: value >= 0.0,
        NON_POSITIVE: value <= 0.0,
        FRACTION: 0.0 < value <= 1.0,
        RAKE: 0.0 <= value < math.pi / 2.0,
        SHAPE: 0.0 < value < 2.0,
        FINITE: True,
    }[constraint]
    if not ok:
        raise ParameterError(f'gear parameter {f.name!r} must be {constraint}, got {value!r} '
                             f'{f.metadata["unit"]}')
    lo, hi = f.metadata['accepted']
    if not lo <= value <= hi:
        raise ParameterError(f'gear parameter {f.name!r} must be in [{lo:g}, {hi:g}] '
                             f'{f.metadata["unit"]} (the range the model is analysed over), '
                             f'got {value!r}')


#: Largest coefficient of the linearised model (an entry of the Jacobian of eqs (8)-(18),
#: 1/s or 1/s^2) the analysis accepts: its eigenvalues then carry an absolute error of about
#: 1e-16 x 1e12 = 1e-4 1/s, so the sign of a growth rate (the critical velocity) is resolved.
MAX_RATE = 1e12
#: The top speed the derived rates are checked at, m/s (the analysis' default range end).
RATE_CHECK_SPEED_M_S = 150.0


def derived_rates(p: 'GearParameters', speed_m_s: float = RATE_CHECK_SPEED_M_S
                  ) -> List[Tuple[str, float, Tuple[str, ...]]]:
    """The magnitudes of the linearised model's coefficients (the Jacobian's entries).

    ``(what, |value|, parameters it comes from)`` for each term of eqs (8), (12), (14), (15)
    and (18) linearised about straight rolling (model.jacobian), at ``speed_m_s`` for the
    speed-dependent (gyroscopic and slip) terms. Pure Python: computed for every parameter
    set before any compiled code sees it.
    """
    tau, r, e, b = p.rake_angle_rad, p.wheel_radius_m, p.caster_length_m, \
        p.attachment_vertical_arm_m
    v = abs(speed_m_s)
    k1 = abs(p.cornering_stiffness_n_per_rad)
    a_tau = p.attachment_lateral_arm_m * tau
    g_tilt = (p.wheel_polar_inertia_kg_m2 / r) * v
    g_vert = (p.tire_polar_inertia_kg_m2 / (b * r)) * v
    strut = max(p.strut_stiffness_n_per_m, p.strut_damping_n_s_per_m)
    tire_v = max(p.tire_vertical_stiffness_n_per_m, p.tire_vertical_damping_n_s_per_m)
    friction = p.torsional_friction_moment_nm / p.torsional_friction_smoothing_rad_s
    iz, ix, mu, ms, sigma = (p.yaw_inertia_kg_m2, p.bending_inertia_kg_m2,
                             p.unsprung_mass_kg, p.sprung_mass_kg, p.relaxation_length_m)
    yaw = ('yaw_inertia_kg_m2',)
    bend = ('bending_inertia_kg_m2',)
    tire = ('tire_c1_n_per_rad', 'tire_c2_per_rad', 'aircraft_mass_kg',
            'nose_gear_load_fraction')
    return [
        ('K_psi / I_z (eq 8)', p.torsional_stiffness_nm_per_rad / iz,
         ('torsional_stiffness_nm_per_rad',) + yaw),
        ('(C_psi + M_f / w_r) / I_z (eq 8)', (p.torsional_damping_nm_s_per_rad + friction) / iz,
         ('torsional_damping_nm_s_per_rad', 'torsional_friction_moment_nm',
          'torsional_friction_smoothing_rad_s') + yaw),
        ('K_1 (R tau + e) / I_z (eq 8)', k1 * (r * tau + e) / iz,
         tire + ('wheel_radius_m', 'rake_angle_rad', 'caster_length_m') + yaw),
        ('A tau (K_t + K_s) / I_z (eq 8)', a_tau * (tire_v + strut) / iz,
         ('attachment_lateral_arm_m', 'rake_angle_rad', 'tire_vertical_stiffness_n_per_m',
          'strut_stiffness_n_per_m') + yaw),
        ('gyroscopic I_pw v / (R I_z) (eq 6, 8)', max(g_tilt, g_vert) / iz,
         ('wheel_polar_inertia_kg_m2', 'tire_polar_inertia_kg_m2', 'wheel_radius_m',
          'attachment_vertical_arm_m') + yaw),
        ('K_delta / I_x (eq 12)', max(p.bending_stiffness_nm_per_rad,
                                      p.bending_damping_nm_s_per_rad) / ix,
         ('bending_stiffness_nm_per_rad', 'bending_damping_nm_s_per_rad') + bend),
        ('l_g K_1 / I_x (eq 12)', p.gear_length_m * k1 / ix, ('gear_length_m',) + tire + bend),
        ('gyroscopic I_pw v / (R I_x) (eq 5, 12)', max(g_tilt, g_vert) / ix,
         ('wheel_polar_inertia_kg_m2', 'tire_polar_inertia_kg_m2', 'wheel_radius_m') + bend),
        ('(K_t + K_s) / M_u (eq 14)', (tire_v + strut) * (1.0 + a_tau) / mu,
         ('tire_vertical_stiffness_n_per_m', 'strut_stiffness_n_per_m', 'unsprung_mass_kg')),
        ('I_pw v / (R B M_u) (eq 14)', g_tilt / (b * mu),
         ('wheel_polar_inertia_kg_m2', 'wheel_radius_m', 'attachment_vertical_arm_m',
          'unsprung_mass_kg')),
        ('K_s / M_s (eq 15)', strut / ms,
         ('strut_stiffness_n_per_m', 'strut_damping_n_s_per_m', 'aircraft_mass_kg',
          'nose_gear_load_fraction')),
        ('(v + a + l_g) / sigma (eq 18)', (v + p.contact_patch_length_m + p.gear_length_m)
         / sigma, ('relaxation_length_m', 'contact_patch_length_m', 'gear_length_m')),
    ]


def check_derived(p: 'GearParameters') -> None:
    """Refuse a parameter set whose linearised model the analysis cannot resolve.

    Every coefficient of :func:`derived_rates` must be finite and at most :data:`MAX_RATE`;
    the error names the coefficient, its value and the parameters it comes from.
    """
    for what, value, names in derived_rates(p):
        if not (math.isfinite(value) and value <= MAX_RATE):
            raise ParameterError(
                f'the gear cannot be analysed: {what} is {value:.3g}, more than {MAX_RATE:g} '
                f'(from {", ".join(names)})', 'parameter_invalid')


def check_value(name: str, value: Any) -> None:
    """Check one value of a gear parameter alone (type, constraint, accepted range).

    An integer is taken for a numeric field, as :func:`from_mapping` does. Raises
    ParameterError (the same line a whole parameter set with this value would give).
    """
    if is_numeric(name) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    for f in dataclasses.fields(GearParameters):
        if f.name == name:
            _check_value(f, value)


def accepted_range(name: str) -> Optional[Tuple[float, float]]:
    """The closed interval of values accepted for a numeric gear parameter (else None)."""
    return field_info(name)['accepted']


def from_mapping(values: Mapping[str, Any], source: str = 'mapping') -> GearParameters:
    """Build parameters from a complete ``{name: value}`` mapping.

    Raises :class:`ParameterError` on an unknown or missing key, naming it and ``source``.
    Integers are accepted for numeric fields and converted to float.
    """
    if not isinstance(values, Mapping):
        raise ParameterError(f'{source}: expected a mapping of gear parameters, '
                             f'got {type(values).__name__}')
    names = field_names()
    unknown = [k for k in values if k not in names]
    if unknown:
        raise ParameterError(f'{source}: unknown gear parameter {shown_key(unknown[0])}'
                             f'{did_you_mean(unknown[0])}')
    missing = [n for n in names if n not in values]
    if missing:
        raise ParameterError(f'{source}: missing gear parameter {missing[0]!r}'
                             + (f' (and {len(missing) - 1} more)' if len(missing) > 1 else ''))
    converted = {}
    for name in names:
        value = values[name]
        if is_numeric(name) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        converted[name] = value
    try:
        return GearParameters(**converted)
    except ParameterError as exc:
        raise ParameterError(capped(f'{source}: {exc}'), exc.kind) from None


def from_recorded(values: Mapping[str, Any], source: str = 'recording') -> GearParameters:
    """Build parameters from a run file's recorded ``gear_parameters``.

    A file written before the tire law and the strut nonlinearities existed lacks all of
    their keys: it was recorded with the paper's cubic law and no freeplay or friction, and
    is read with that meaning (:data:`PRE_TIRE_LAW_MEANING`). A file that has some of those
    keys but not all is not of any version and raises, as :func:`from_mapping` does.
    """
    if isinstance(values, Mapping) and not any(k in values for k in PRE_TIRE_LAW_MEANING):
        values = dict(values, **PRE_TIRE_LAW_MEANING)
    return from_mapping(values, source)


#: The optional key of a gear file naming its plant (shimmy_ros.core.plants), and the name
#: of the plant these parameters belong to: a file may say ``model: dsj2023``.
MODEL_KEY = 'model'
MODEL_NAME = 'dsj2023'

#: Largest gear parameter file accepted, bytes.
MAX_PARAMETER_FILE_BYTES = 1024 * 1024


#: A key that has this form is named in error messages; any other is not quoted (a path that
#: names a file of secrets must not print them: keys of a gear file are snake_case names).
_NAME_FORM = re.compile(r'^[a-z][a-z0-9_]{0,63}$')


def shown_key(key: Any) -> str:
    """A key for an error message: quoted when it has the form of a parameter name."""
    if isinstance(key, str) and _NAME_FORM.match(key):
        return repr(key)
    return f'(a key of {len(key)} characters that is no parameter name)' if \
        isinstance(key, str) else f'(a key of type {type(key).__name__})'


def did_you_mean(name: Any) -> str:
    """`` (did you mean X?)`` for the gear parameter closest to ``name``, or nothing."""
    import difflib
    if not isinstance(name, str):
        return ''
    found = difflib.get_close_matches(name[:128], field_names(), n=1, cutoff=0.6)
    return f' (did you mean {found[0]}?)' if found else ''


def _shown_value(value: Any, names: bool = False) -> str:
    """A value for an error message, never a file's content.

    Numbers, booleans and short number-like strings as they are (and, with ``names``, short
    snake_case names: a mistyped choice), anything else by its kind.
    """
    if names and isinstance(value, str) and re.match(r'^[A-Za-z][A-Za-z0-9_]{0,31}$', value):
        return repr(value)
    if value is None or isinstance(value, (bool, float)) or (
            isinstance(value, int) and value.bit_length() <= 64):
        return repr(value)
    if isinstance(value, str) and re.match(r'^[0-9eE.+-]{1,24}$', value):
        return repr(value)
    return _kind_of(value)


def _kind_of(value: Any) -> str:
    """What a value is, without its content."""
    if isinstance(value, str):
        return f'a string of {len(value)} characters'
    if isinstance(value, (list, dict)):
        return f'a {"list" if isinstance(value, list) else "mapping"} of {len(value)}'
    if isinstance(value, int) and not isinstance(value, bool):
        return f'an integer of {value.bit_length()} bits'
    return 'nothing' if value is None else type(value).__name__


def _plain_values(data: Any, source: str) -> Dict[str, Any]:
    """A parsed parameter file as a flat mapping of short names to scalars (checked)."""
    if not isinstance(data, dict):
        raise ParameterError(f'{source}: expected a mapping of gear parameters, got '
                             f'{_kind_of(data) if data is not None else "nothing"}')
    for index, (key, value) in enumerate(data.items()):
        if not isinstance(key, str) or not _NAME_FORM.match(key):
            raise ParameterError(f'{source}: key {index + 1} of the mapping is not a parameter '
                                 f'name {shown_key(key)}{did_you_mean(key)}')
        if isinstance(value, bool) or isinstance(value, float) or (
                isinstance(value, str) and len(value) <= 64):
            continue
        if isinstance(value, int) and value.bit_length() <= 64:
            continue
        raise ParameterError(f'{source}: {key!r} must be a number, true/false or a short name, '
                             f'got {_kind_of(value)}')
    return data


def load_parameters(path: Optional[Path] = None) -> GearParameters:
    """Load a gear parameter YAML file; ``None`` loads the shipped default set.

    The file must be a regular UTF-8 file (a byte-order mark is accepted) of at most
    MAX_PARAMETER_FILE_BYTES, a flat mapping of names to numbers, booleans or short names;
    an optional ``model:`` key must name this model (:data:`MODEL_NAME`).
    Anything else raises ParameterError with one line naming the file and the key.
    """
    from shimmy_ros.core.formats.text import read_text
    from shimmy_ros.core.formats.yaml_strict import load_strict_yaml
    path = Path(path) if path is not None else default_parameter_file()
    text = read_text(path, MAX_PARAMETER_FILE_BYTES, 'gear parameter file', ParameterError)
    source = capped(str(path), 200)
    data = load_strict_yaml(text, source, ParameterError, max_depth=4)
    values = dict(_plain_values(data if data is not None else {}, source))
    model = values.pop(MODEL_KEY, MODEL_NAME)
    if model != MODEL_NAME:
        raise ParameterError(f'{source}: model {brief(model)} is not the 5-DOF {MODEL_NAME} '
                             f'gear this reads (shimmy_stability --chart reads every model)')
    return from_mapping(values, source=source)


def shipped_file(name: str) -> Path:
    """Return the path of a file shipped in ``config/`` (``share/shimmy_ros/config``).

    Looked up in the source tree, the ament index (colcon install) and the Python prefix
    (pip install), in this order.
    """
    candidates = [PACKAGE_CONFIG_DIR / name]
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory('shimmy_ros')) / 'config' / name)
    except Exception:  # noqa: B902 - ament_index is optional for the core
        pass
    candidates.append(Path(sys.prefix) / 'share' / 'shimmy_ros' / 'config' / name)
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise ParameterError(f'shipped file {name!r} not found '
                         f'(looked in {", ".join(str(c) for c in candidates)})')


def default_parameter_file() -> Path:
    """Return the path of the shipped default parameter set (see :func:`shipped_file`)."""
    return shipped_file(DEFAULT_GEAR_FILE_NAME)


def parse_override(text: str) -> Tuple[str, Any]:
    """Parse one ``name=value`` override as given on a command line.

    Numbers are parsed as float, switches accept true/false/on/off/1/0, choices their name.
    """
    if '=' not in text:
        raise ParameterError(f'override {brief(text)} must have the form name=value')
    name, raw = (part.strip() for part in text.split('=', 1))
    if len(name) > 128:
        raise ParameterError(f'override {brief(text)}: {brief(name)} is not a parameter name')
    field_info(name)  # raises on an unknown name
    return name, convert_value(name, raw)


def convert_value(name: str, raw: Any) -> Any:
    """Convert a raw value (string or number) to the type of the named parameter."""
    if is_choice(name):
        choices = field_info(name)['choices']
        text = raw.strip() if isinstance(raw, str) else raw
        if text not in choices:
            raise ParameterError(f'gear parameter {name!r} must be one of '
                                 f'{", ".join(choices)}, got {brief(raw)}')
        return text
    if is_switch(name):
        if isinstance(raw, bool):
            return raw
        lowered = str(raw).strip().lower()
        if lowered in ('true', 'on', 'yes', '1'):
            return True
        if lowered in ('false', 'off', 'no', '0'):
            return False
        raise ParameterError(f'gear parameter {name!r} must be true or false, got '
                             f'{brief(raw)}')
    if isinstance(raw, bool):
        raise ParameterError(f'gear parameter {name!r} must be a number, got {raw!r}')
    if isinstance(raw, str) and len(raw) > 64:
        raise ParameterError(f'gear parameter {name!r}: {brief(raw)} is not a number of '
                             f'reasonable length')
    try:
        return float(raw)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f'gear parameter {name!r} must be a number '
                             f'({field_info(name)["unit"]}), got {brief(raw)}') from None


def apply_overrides(params: GearParameters, overrides: Iterable[str]) -> GearParameters:
    """Apply ``name=value`` overrides (command-line form) and validate the result."""
    changes = dict(parse_override(text) for text in overrides)
    return params.replace(**changes) if changes else params


def nomenclature_rows() -> List[Tuple[str, str, str, str, str]]:
    """Return (symbol, name, unit, equations, description) rows for the docs/model.md table."""
    return [(f.metadata['symbol'], f.name, f.metadata['unit'], f.metadata['equations'],
             f.metadata['description']) for f in dataclasses.fields(GearParameters)]


def outside_plausible_range(params: GearParameters) -> List[str]:
    """Return the names of parameters outside their plausible light-aircraft range."""
    out = []
    for f in dataclasses.fields(GearParameters):
        bounds = f.metadata['plausible']
        if bounds is not None:
            value = getattr(params, f.name)
            if not bounds[0] * (1 - 1e-12) <= value <= bounds[1] * (1 + 1e-12):
                out.append(f.name)
    return out
