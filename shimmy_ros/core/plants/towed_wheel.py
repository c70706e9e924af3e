"""Plant ``towed_wheel``: a castered wheel on a torsionally elastic king-pin, the analytic check.

The classic towed-wheel shimmy problem (Pacejka, Tyre and Vehicle Dynamics, ch. 5; the form
of the wheel-shimmy benchmarks of Schwab and Meijaard and of Takacs and Stepan): a wheel of
yaw inertia I about a vertical swivel axis with torsional stiffness k and damping c, the
contact point a caster (trail) length e behind the axis, and a stretched-string tire in its
straight-tangent (first-order relaxation) form. States psi, psi_dot and the slip angle
alpha = lambda / sigma:

    I psi'' = -k psi - c psi' - e F_y(alpha) - M_z(alpha)
    sigma alpha' = V sin(psi) + (e - a) psi' cos(psi) - V alpha

with F_y = F_max tanh(C_F alpha / F_max) and the aligning moment M_z = (C_M / C_F) F_y (a
constant pneumatic trail). Linearised, the characteristic polynomial is the cubic

    I sigma s^3 + (I V + c sigma) s^2 + (c V + k sigma + D (e - a)) s + (k + D) V,

D = e C_F + C_M, and by Routh-Hurwitz the stability boundary (a Hopf point) is where
a1 a2 = a0 a3, a quadratic in V (:func:`hopf_speeds`) and linear in k
(:func:`boundary_stiffness`): the closed form the generic continuation must reproduce.
The values are chosen for the check (order of magnitude of a light nose wheel), not taken
from a publication.
"""

import math
from typing import Mapping, Tuple

import numpy as np

from shimmy_ros.core.physics.compiled import njit
from shimmy_ros.core.plants.base import (Joint, lateral_wrench, Parameter, Quantity,
                                         TorsionOnlyPlant)

_CHOSEN = 'chosen for the analytic check (light nose-wheel order of magnitude)'

_PARAMETERS = (
    Parameter('yaw_inertia_kg_m2', 'kg m^2', 1.0, _CHOSEN, 'I: yaw inertia about the swivel '
              'axis', 1e-6, None),
    Parameter('torsional_stiffness_nm_per_rad', 'N m/rad', 1.0e4, _CHOSEN,
              'k: torsional stiffness of the swivel', 0.0, None),
    Parameter('torsional_damping_nm_s_per_rad', 'N m s/rad', 10.0, _CHOSEN,
              'c: torsional damping of the swivel', 0.0, None),
    Parameter('caster_length_m', 'm', 0.1, _CHOSEN, 'e: mechanical trail', 0.0, None),
    Parameter('contact_half_length_m', 'm', 0.05, _CHOSEN,
              'a: half the contact length (straight-tangent tire)', 0.0, None),
    Parameter('relaxation_length_m', 'm', 0.3, _CHOSEN, 'sigma: tire relaxation length',
              1e-6, None),
    Parameter('cornering_stiffness_n_per_rad', 'N/rad', 1.0e5, _CHOSEN,
              'C_F: cornering stiffness', 1e-6, None),
    Parameter('aligning_stiffness_nm_per_rad', 'N m/rad', 0.0, _CHOSEN,
              'C_M: aligning-moment stiffness (pneumatic trail C_M / C_F)', 0.0, None),
    Parameter('peak_side_force_n', 'N', 5000.0, _CHOSEN,
              'F_max: the side force saturates at F_max (tanh); no effect on the linear '
              'boundary', 1e-6, None),
)


@njit
def _rhs(x, v, c):
    inertia, k, damp, e, a, sigma, c_f, c_m, f_max = c[0], c[1], c[2], c[3], c[4], c[5], \
        c[6], c[7], c[8]
    psi, psi_dot, alpha = x[0], x[1], x[2]
    f_y = f_max * math.tanh(c_f * alpha / f_max)
    dx = np.empty(3)
    dx[0] = psi_dot
    dx[1] = (-k * psi - damp * psi_dot - (e + c_m / c_f) * f_y) / inertia
    dx[2] = (v * math.sin(psi) + (e - a) * psi_dot * math.cos(psi) - v * alpha) / sigma
    return dx


@njit
def _jacobian(x, v, c):
    inertia, k, damp, e, a, sigma, c_f, c_m, f_max = c[0], c[1], c[2], c[3], c[4], c[5], \
        c[6], c[7], c[8]
    psi, psi_dot, alpha = x[0], x[1], x[2]
    slope = c_f / math.cosh(c_f * alpha / f_max) ** 2
    jac = np.zeros((3, 3))
    jac[0, 1] = 1.0
    jac[1, 0] = -k / inertia
    jac[1, 1] = -damp / inertia
    jac[1, 2] = -(e + c_m / c_f) * slope / inertia
    jac[2, 0] = (v * math.cos(psi) - (e - a) * psi_dot * math.sin(psi)) / sigma
    jac[2, 1] = (e - a) * math.cos(psi) / sigma
    jac[2, 2] = -v / sigma
    return jac


@njit
def _wrench(x, v, c):
    """(F_y, 0, -(e + C_M / C_F) F_y): side force, moment about the swivel axis."""
    e, c_f, c_m, f_max = c[3], c[6], c[7], c[8]
    f_y = f_max * math.tanh(c_f * x[2] / f_max)
    return lateral_wrench(f_y, -(e + c_m / c_f) * f_y)


class TowedWheel(TorsionOnlyPlant):
    """Castered wheel, elastic king-pin, straight-tangent tire (3 states)."""

    name = 'towed_wheel'
    title = 'towed (castered) wheel with torsional elasticity and a relaxation-length tire'
    source = ('classic towed-wheel shimmy problem (Pacejka 2006, ch. 5); closed-form '
              'Routh-Hurwitz boundary; values chosen for the check')
    states = (Quantity('psi', 'rad', 'swivel (shimmy) angle'),
              Quantity('psi_dot', 'rad/s', 'swivel rate'),
              Quantity('alpha', 'rad', 'tire slip angle lambda / sigma'))
    table = _PARAMETERS
    compiled_rhs = staticmethod(_rhs)
    compiled_jacobian = staticmethod(_jacobian)
    compiled_wrench = staticmethod(_wrench)
    gear_states = (Joint('psi', 0, 1), Joint('lambda', 2, None, 'relaxation_length_m'))
    runaway_limits = ((0, math.pi / 2.0), (2, math.pi / 2.0))

    def geometry(self, values):
        """The gear's kinematic tree (:mod:`shimmy_ros.core.geometry.plants`)."""
        from shimmy_ros.core.geometry.plants import towed_wheel_gear
        return towed_wheel_gear(values)


def _linear_coefficients(values: Mapping[str, float]) -> Tuple[float, ...]:
    """(I, k, c, e, a, sigma, D) of the linearised model, D = e C_F + C_M (module docstring)."""
    e = values['caster_length_m']
    return (values['yaw_inertia_kg_m2'], values['torsional_stiffness_nm_per_rad'],
            values['torsional_damping_nm_s_per_rad'], e, values['contact_half_length_m'],
            values['relaxation_length_m'],
            e * values['cornering_stiffness_n_per_rad'] + values['aligning_stiffness_nm_per_rad'])


def characteristic_polynomial(values: Mapping[str, float], v: float) -> Tuple[float, ...]:
    """(a0, a1, a2, a3) of a0 s^3 + a1 s^2 + a2 s + a3 at speed v (module docstring)."""
    inertia, k, c, e, a, sigma, d = _linear_coefficients(values)
    return (inertia * sigma, inertia * v + c * sigma, c * v + k * sigma + d * (e - a),
            (k + d) * v)


def hopf_speeds(values: Mapping[str, float]) -> Tuple[float, ...]:
    """Positive speeds where a1 a2 = a0 a3 (ascending), m/s.

    The quadratic I c V^2 + (I D (e - a - sigma) + c^2 sigma) V + c sigma (k sigma + D (e - a))
    = 0.
    """
    inertia, k, c, e, a, sigma, d = _linear_coefficients(values)
    qa = inertia * c
    qb = inertia * d * (e - a - sigma) + c * c * sigma
    qc = c * sigma * (k * sigma + d * (e - a))
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0.0:
        return ()
    root = math.sqrt(disc)
    return tuple(sorted(v for v in ((-qb - root) / (2 * qa), (-qb + root) / (2 * qa)) if v > 0))


def boundary_stiffness(values: Mapping[str, float], v: float) -> float:
    """The torsional stiffness k on the stability boundary at speed v, N m/rad."""
    inertia, _, c, e, a, sigma, d = _linear_coefficients(values)
    return -(inertia * c * v * v + (inertia * d * (e - a - sigma) + c * c * sigma) * v
             + c * sigma * d * (e - a)) / (c * sigma * sigma)


def hopf_frequency_rad_s(values: Mapping[str, float], v: float) -> float:
    """omega on the boundary: omega^2 = a3 / a1 (= a2 / a0), rad/s."""
    a0, a1, a2, a3 = characteristic_polynomial(values, v)
    return math.sqrt(a3 / a1)
