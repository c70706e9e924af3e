"""Plant ``somieski1997``: a torsional nose gear with a stretched-string tire (Somieski type).

The model of Somieski, "Shimmy analysis of a simple aircraft nose landing gear model using
different mathematical methods", Aerosp. Sci. Technol. 1(8):545-555 (1997), as Thota et al.
use it: torsion psi about a vertical strut (no rake, no lateral bending) and the tire's lateral
deflection lambda (straight-tangent stretched string), alpha = atan(lambda / sigma):

    I_z psi'' = -c psi - k psi' + M_z(alpha) - e F_y(alpha) - kappa psi' / V
    lambda' = V sin(psi) + (e - a) psi' cos(psi) - (V / sigma) lambda cos(psi)

with F_y = c_F F_z alpha for |alpha| <= delta, c_F F_z delta sign(alpha) beyond (the
bilinear law), M_z = c_M F_z (alpha_g / pi) sin(pi alpha / alpha_g) for |alpha| <= alpha_g,
else 0, and kappa psi' / V the tread-width damping.

The paper itself was not available to this project: the values are those of the Matlab
parameter file of the 'somieski-modelling' in the Dynamical Systems Toolbox V2
(``nlgshimmy/Shimmy-3-DoF-new/Shimmy-3-DoF-new/Matlab/parameterset.m``, commit dfe6182b),
whose equations write the moments as ``c psi + k psi'`` and ``kappa psi' / V`` with negative
c, k, kappa; here the same values are positive coefficients with the signs in the equations.
No figure of the paper is pinned (see ``docs/plants_and_charts.md``).
"""

import math

import numpy as np

from shimmy_ros.core.physics.compiled import njit
from shimmy_ros.core.plants.base import (central_differences, Joint, lateral_wrench, Parameter,
                                         Quantity, TorsionOnlyPlant)

_M = 'DST Matlab/parameterset.m'

_PARAMETERS = (
    Parameter('contact_half_length_m', 'm', 0.1, f'{_M} parameters(1) a', 'a: half contact '
              'length', 0.0, None),
    Parameter('caster_length_m', 'm', 0.12, f'{_M} parameters(2) e', 'e: mechanical trail',
              0.0, None),
    Parameter('yaw_inertia_kg_m2', 'kg m^2', 1.0, f'{_M} parameters(3) Iz', 'I_z: inertia '
              'about the strut axis', 1e-9, None),
    Parameter('vertical_force_n', 'N', 5.49853e4, f'{_M} parameters(4) Fz',
              'F_z: vertical tire load', 1e-6, None),
    Parameter('torsional_stiffness_nm_per_rad', 'N m/rad', 1.0e5,
              f'{_M} parameters(5) c = -1e5 (moment +c psi)', 'c: torsional stiffness', 0.0,
              None),
    Parameter('cornering_coefficient_per_rad', '1/rad', 20.0, f'{_M} parameters(6) cFa',
              'c_F: side force c_F F_z alpha', 0.0, None),
    Parameter('aligning_coefficient_m_per_rad', 'm/rad', -2.0, f'{_M} parameters(7) cMa',
              'c_M: aligning moment c_M F_z (alpha_g / pi) sin(pi alpha / alpha_g)', None,
              None),
    Parameter('torsional_damping_nm_s_per_rad', 'N m s/rad', 45.0,
              f'{_M} parameters(8) k = -45 (moment +k psi_dot)', 'k: torsional damping', 0.0,
              None),
    Parameter('tread_damping_nm2_per_rad', 'N m^2/rad', 270.0,
              f'{_M} parameters(9) kappa = -270 (moment +kappa psi_dot / V)',
              'kappa: tread-width damping', None, None),
    Parameter('relaxation_length_m', 'm', 0.3, f'{_M} parameters(10) sigma',
              'sigma: relaxation length', 1e-6, None),
    Parameter('aligning_limit_rad', 'rad', math.radians(10.0), f'{_M} parameters(11) alphag',
              'alpha_g: slip angle beyond which M_z vanishes', 1e-6, math.pi / 2),
    Parameter('side_force_limit_rad', 'rad', math.radians(5.0), f'{_M} parameters(12) delta',
              'delta: slip angle at which the side force saturates', 1e-6, math.pi / 2),
)


@njit
def _tire(lam, fz, c_f, c_m, sigma, alpha_g, delta):
    """(F_y, M_z) at deflection lam: the bilinear side force and the sine aligning moment."""
    alpha = math.atan(lam / sigma)
    if abs(alpha) <= delta:
        f_y = c_f * fz * alpha
    else:
        f_y = c_f * fz * delta * math.copysign(1.0, alpha)
    m_z = 0.0
    if abs(alpha) <= alpha_g:
        m_z = c_m * fz * (alpha_g / math.pi) * math.sin(math.pi * alpha / alpha_g)
    return f_y, m_z


@njit
def _rhs(x, v, c):
    a, e, i_z, fz, k_psi, c_f, c_m, damp, kappa, sigma, alpha_g, delta = (
        c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11])
    psi, psi_dot, lam = x[0], x[1], x[2]
    f_y, m_z = _tire(lam, fz, c_f, c_m, sigma, alpha_g, delta)
    dx = np.empty(3)
    dx[0] = psi_dot
    dx[1] = (-k_psi * psi - damp * psi_dot + m_z - e * f_y - kappa * psi_dot / v) / i_z
    dx[2] = (v * math.sin(psi) + (e - a) * psi_dot * math.cos(psi)
             - (v / sigma) * lam * math.cos(psi))
    return dx


@njit
def _jacobian(x, v, c):
    """Central differences of _rhs (:func:`~shimmy_ros.core.plants.base.central_differences`)."""
    return central_differences(_rhs, x, v, c)


@njit
def _wrench(x, v, c):
    """(F_y, 0, M_z - e F_y): the side force and the tire's moment about the strut axis."""
    e, fz, c_f, c_m, sigma, alpha_g, delta = c[1], c[3], c[5], c[6], c[9], c[10], c[11]
    f_y, m_z = _tire(x[2], fz, c_f, c_m, sigma, alpha_g, delta)
    return lateral_wrench(f_y, m_z - e * f_y)


class Somieski1997(TorsionOnlyPlant):
    """Torsion-only nose gear, stretched-string tire, bilinear side force (3 states)."""

    name = 'somieski1997'
    title = 'torsional nose gear with a stretched-string tire (Somieski type)'
    source = ('Somieski, Aerosp. Sci. Technol. 1(8):545-555 (1997), equations as Thota et al. '
              'use them; values from the DST Matlab parameterset.m (paper not read)')
    states = (Quantity('psi', 'rad', 'torsion (shimmy) angle'),
              Quantity('psi_dot', 'rad/s', 'torsion rate'),
              Quantity('lambda', 'm', 'tire lateral deflection'))
    table = _PARAMETERS
    compiled_rhs = staticmethod(_rhs)
    compiled_jacobian = staticmethod(_jacobian)
    compiled_wrench = staticmethod(_wrench)
    gear_states = (Joint('psi', 0, 1), Joint('lambda', 2))
    runaway_limits = ((0, math.pi / 2.0), (2, 1.0))

    def geometry(self, values):
        """The gear's kinematic tree (:mod:`shimmy_ros.core.geometry.plants`)."""
        from shimmy_ros.core.geometry.plants import somieski1997_gear
        return somieski1997_gear(values)
