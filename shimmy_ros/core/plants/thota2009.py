"""Plant ``thota2009``: torsion and lateral bending of a raked nose gear, stretched-string tire.

Thota, Krauskopf and Lowenberg, "Interaction of torsion and lateral bending in aircraft nose
landing gear shimmy", Nonlinear Dynamics 57:455-467 (2009). Written here from the authors'
public AUTO equation file ``5d.f`` (Dynamical Systems Toolbox V2, github
ecoetzee/Dynamical-Systems-Toolbox-V2, folder
``dynasys/toolbox/dynasys/dynasysdemos/nlgshimmy/Shimmy-3-DoF-new/Shimmy-3-DoF-new/AUTO``,
commit dfe6182b), read as a reference. States: torsion psi, lateral bending delta (both with
their rates) and the tire's lateral deflection lambda (m); with swivel angle
theta = psi cos(tau), slip angle alpha = atan(lambda / sigma):

    I_z psi''  = -k_psi psi - c psi' - e_eff F_y + M_z - kappa cos(tau) psi' / V
                 + F_z sin(tau) e_eff sin(theta)
    I_x delta'' = -k_delta delta - c_delta delta' - F_y cos(theta) L cos(tau) cos(delta)
                 + F_z e_eff sin(theta)
    lambda' = V sin(theta) + (e_eff - a) psi' cos(theta) cos(tau)
              - (V / sigma) lambda cos(theta) + L cos(delta) delta'

F_y = k_F F_z atan(7 tan alpha) cos(0.95 atan(7 tan alpha)) (a Magic-Formula-like shape),
M_z = -c_M F_z (alpha_g / pi) sin(pi alpha / alpha_g) for |alpha| <= alpha_g, else 0,
e_eff = e cos(tau) + (R + e sin(tau)) tan(tau). The file writes pi as 3.1415926; here it is
math.pi (a relative difference of 2e-8).

Provenance per value: the file's STPNT (PAR(1)-PAR(10)) and its FUNC constants. Known
differences from the paper's printed model, documented in ``docs/plants_and_charts.md``: the
file's side-force factor k_F = 0.01 (a Matlab file beside it uses 3, close to the paper's
c_F = 20 /rad over 7) and a lateral damping c_delta = 1 N m s/rad (0.01E+2).
"""

import math

import numpy as np

from shimmy_ros.core.physics.compiled import njit
from shimmy_ros.core.plants.base import (central_differences, Joint, lateral_wrench, Parameter,
                                         Plant, Quantity)

_F = '5d.f STPNT'
_K = '5d.f FUNC constant'

_PARAMETERS = (
    Parameter('caster_length_m', 'm', 0.16, f'{_F} PAR(1)', 'e: mechanical trail', 0.0, None),
    Parameter('torsional_damping_nm_s_per_rad', 'N m s/rad', 110.0, f'{_F} PAR(3)',
              'c: torsional damping', 0.0, None),
    Parameter('vertical_force_n', 'N', 60000.0, f'{_F} PAR(4)', 'F_z: vertical tire load',
              1e-6, None),
    Parameter('contact_half_length_m', 'm', 0.1, f'{_F} PAR(5)', 'a: half contact length',
              0.0, None),
    Parameter('torsional_stiffness_nm_per_rad', 'N m/rad', 3.0e5, f'{_F} PAR(6)',
              'k_psi: torsional stiffness', 0.0, None),
    Parameter('tread_damping_nm2_per_rad', 'N m^2/rad', 570.0, f'{_F} PAR(7)',
              'kappa: tread-width damping (moment kappa cos(tau) psi_dot / V)', None, None),
    Parameter('rake_angle_rad', 'rad', 0.2571, f'{_F} PAR(8)', 'tau: rake angle', 0.0, 1.5),
    Parameter('bending_stiffness_nm_per_rad', 'N m/rad', 3.24e6, f'{_F} PAR(9)',
              'k_delta: lateral bending stiffness', 0.0, None),
    Parameter('bending_damping_nm_s_per_rad', 'N m s/rad', 1.0, f'{_F} PAR(10) (0.01E+2)',
              'c_delta: lateral bending damping', 0.0, None),
    Parameter('yaw_inertia_kg_m2', 'kg m^2', 100.0, f'{_K} IZ', 'I_z: torsional inertia',
              1e-6, None),
    Parameter('bending_inertia_kg_m2', 'kg m^2', 600.0, f'{_K} IX',
              'I_x: lateral bending inertia', 1e-6, None),
    Parameter('aligning_coefficient_m_per_rad', 'm/rad', 1.0, f'{_K} CMA',
              'c_M: aligning-moment coefficient', None, None),
    Parameter('relaxation_length_m', 'm', 0.3, f'{_K} SIGMA', 'sigma: relaxation length',
              1e-6, None),
    Parameter('aligning_limit_rad', 'rad', math.radians(10.0), f'{_K} ALPHAG (10 deg)',
              'alpha_g: slip angle beyond which M_z vanishes', 1e-6, math.pi / 2),
    Parameter('wheel_radius_m', 'm', 0.362, f'{_K} in EEFF', 'R: wheel radius', 0.0, None),
    Parameter('gear_length_m', 'm', 2.5, f'{_K} HLG', 'L: gear length', 0.0, None),
    Parameter('side_force_factor_per_rad', '1/rad', 0.01, f'{_K} in FY (0.01)',
              'k_F: F_y = k_F F_z atan(7 tan alpha) cos(0.95 atan(7 tan alpha))', 0.0, None),
)


@njit
def effective_trail(e, tau, r):
    """e_eff = e cos(tau) + (R + e sin(tau)) tan(tau), m: the trail seen at rake tau."""
    return e * math.cos(tau) + (r + e * math.sin(tau)) * math.tan(tau)


@njit
def tire_forces(lam, fz, c_m, sigma, alpha_g, k_f):
    """(F_y, M_z) at deflection lam: the Magic-Formula-like side force, the aligning moment."""
    alpha = math.atan(lam / sigma)
    shape = math.atan(7.0 * lam / sigma)             # atan(7 tan alpha)
    f_y = k_f * shape * math.cos(0.95 * shape) * fz
    m_z = 0.0
    if abs(alpha) <= alpha_g:
        m_z = -fz * c_m * (alpha_g / math.pi) * math.sin(alpha * math.pi / alpha_g)
    return f_y, m_z


@njit
def _rhs(x, v, c):
    e, damp, fz, a, k_psi, kappa, tau = c[0], c[1], c[2], c[3], c[4], c[5], c[6]
    k_d, c_d, i_z, i_x, c_m, sigma, alpha_g = c[7], c[8], c[9], c[10], c[11], c[12], c[13]
    r, length, k_f = c[14], c[15], c[16]
    psi, psi_dot, delta, delta_dot, lam = x[0], x[1], x[2], x[3], x[4]
    cos_tau = math.cos(tau)
    e_eff = effective_trail(e, tau, r)
    f_y, m_z = tire_forces(lam, fz, c_m, sigma, alpha_g, k_f)
    theta = psi * cos_tau
    dx = np.empty(5)
    dx[0] = psi_dot
    dx[1] = (-k_psi * psi - damp * psi_dot - e_eff * f_y + m_z
             - psi_dot * kappa * cos_tau / v
             + fz * math.sin(tau) * e_eff * math.sin(theta)) / i_z
    dx[2] = delta_dot
    dx[3] = (-k_d * delta - c_d * delta_dot
             - f_y * math.cos(theta) * length * cos_tau * math.cos(delta)
             + fz * e_eff * math.sin(theta)) / i_x
    dx[4] = (v * math.sin(theta) + (e_eff - a) * psi_dot * math.cos(theta) * cos_tau
             - (v / sigma) * lam * math.cos(theta) + length * math.cos(delta) * delta_dot)
    return dx


@njit
def _jacobian(x, v, c):
    """Central differences of _rhs (:func:`~shimmy_ros.core.plants.base.central_differences`)."""
    return central_differences(_rhs, x, v, c)


@njit
def strut_wrench(lam, tau, c):
    """(F_y, 0, M_z - e_eff F_y): the side force and the tire's moment about the strut axis.

    At tire deflection lam (m) and rake tau (rad); ``c`` packed in this plant's order (that
    of ``thota2009_hopfdata`` begins with the same 17 parameters).
    """
    e, fz, c_m, sigma, alpha_g, r, k_f = c[0], c[2], c[11], c[12], c[13], c[14], c[16]
    f_y, m_z = tire_forces(lam, fz, c_m, sigma, alpha_g, k_f)
    return lateral_wrench(f_y, m_z - effective_trail(e, tau, r) * f_y)


@njit
def _wrench(x, v, c):
    """:func:`strut_wrench` at the state's deflection and the rake tau."""
    return strut_wrench(x[4], c[6], c)


class Thota2009(Plant):
    """Torsion + lateral bending nose gear with rake, stretched-string tire (5 states)."""

    name = 'thota2009'
    title = 'torsion and lateral bending nose gear with rake and a stretched-string tire'
    source = ('Thota, Krauskopf, Lowenberg, Nonlinear Dyn 57:455-467 (2009); equations and '
              'values from their AUTO file 5d.f (Dynamical Systems Toolbox V2)')
    states = (Quantity('psi', 'rad', 'torsion (shimmy) angle'),
              Quantity('psi_dot', 'rad/s', 'torsion rate'),
              Quantity('delta', 'rad', 'lateral bending angle'),
              Quantity('delta_dot', 'rad/s', 'lateral bending rate'),
              Quantity('lambda', 'm', 'tire lateral deflection'))
    joints = (('shimmy', 0), ('lateral_bending', 2))
    amplitude_state = 0
    table = _PARAMETERS
    compiled_rhs = staticmethod(_rhs)
    compiled_jacobian = staticmethod(_jacobian)
    compiled_wrench = staticmethod(_wrench)
    gear_states = (Joint('psi', 0, 1), Joint('delta', 2, 3), Joint('lambda', 4))
    wheel_radius = 'wheel_radius_m'
    runaway_limits = ((0, math.pi / 2.0), (2, math.pi / 4.0), (4, 1.0))

    def mode_weights(self, values):
        """Torsional (psi, sqrt I_z) and lateral (delta, sqrt I_x)."""
        return {'torsional': (0, values['yaw_inertia_kg_m2'] ** 0.5),
                'lateral': (2, values['bending_inertia_kg_m2'] ** 0.5)}

    def geometry(self, values):
        """The gear's kinematic tree (:mod:`shimmy_ros.core.geometry.plants`)."""
        from shimmy_ros.core.geometry.plants import thota2009_gear
        return thota2009_gear(values)
