"""Plant ``thota2009_hopfdata``: the variant of the Thota gear that produced ``hopfdata.m``.

The Dynamical Systems Toolbox V2 (github ecoetzee/Dynamical-Systems-Toolbox-V2, commit
dfe6182b, folder ``dynasys/toolbox/dynasys/dynasysdemos/nlgshimmy``) stores, beside the AUTO
equation files of Thota, Krauskopf and Lowenberg (Nonlinear Dynamics 57:455-467, 2009), a
Hopf-curve data file ``AUTO/hopfdata.m`` (byte-identical in ``Shimmy-3-DoF-new`` and
``Shimmy-4-DoF-new``) that is not output of ``5d.f`` (plant ``thota2009``). Its fifth state
column is a non-zero equilibrium growing with the load: the longitudinal bending angle beta of
the 7-state file ``7d.f``. This plant is the model that reproduces the file: ``7d.f``'s
equations (torsion psi, lateral bending delta, longitudinal bending beta, tire deflection
lambda; the rake seen by the wheel is tau + beta) with the values of the Toolbox's Matlab
``Matlab/parameterset.m`` and ``Matlab/odefile1.m`` of the 3-DoF folder, which write every
moment per unit inertia (``parameters(3) = Iz = 1``, no division by an inertia) and the tire
side force's moment on the lateral bending with a plus sign:

    I_z psi''  = -k_psi psi - c psi' - e_eff F_y + M_z - kappa cos(tau_b) psi' / V
                 + F_z sin(tau_b) e_eff sin(theta)
    I_x delta'' = -k_delta delta - c_delta delta' + F_y cos(theta) L cos(tau_b)
                 + F_z e_eff sin(theta)
    I_y beta''  = -k_beta beta - c_beta beta' - F_y sin(theta) L cos(tau_b) + F_z L sin(tau_b)
    lambda' = V sin(theta) + (e_eff - a) psi' cos(theta) cos(tau_b)
              - (V / sigma) lambda cos(theta) + L cos(delta) delta'

tau_b = tau + beta, theta = psi cos(tau_b), e_eff = e cos(tau_b) + (R + e sin(tau_b))
tan(tau_b), alpha = atan(lambda / sigma), F_y = k_F F_z atan(7 tan alpha) cos(0.95 atan(7 tan
alpha)), M_z = -c_M F_z (alpha_g / pi) sin(pi alpha / alpha_g) for |alpha| <= alpha_g, else 0.
The tire law, e_eff and the wrench are those of ``thota2009``
(:mod:`~shimmy_ros.core.plants.thota2009`), whose 17 parameters begin this plant's packing in
the same order.

Two values are in no file and are deduced from ``hopfdata.m`` itself (docs/plants_and_charts.md,
"Why hopfdata.m is reproduced by this variant"): k_beta = 4e7 (its equilibrium column,
beta = F_z L sin(tau + beta) / k_beta, fitted over its 550 points with tau = 0.1571 to 8e-6)
and c_delta = 40 (the one value that differs from ``parameterset.m``'s 150; a least-squares
fit over the file's Hopf points gives 39.99999). I_y and c_beta do not enter the Hopf curves
(beta is decoupled from the other states to first order at straight rolling): ``7d.f``'s
IY = 300 and CSBETA = 10.
"""

import math

import numpy as np

from shimmy_ros.core.physics.compiled import njit
from shimmy_ros.core.plants.base import central_differences, Joint, Parameter, Plant, Quantity
from shimmy_ros.core.plants.thota2009 import effective_trail, strut_wrench, tire_forces

_P = 'Matlab/parameterset.m'         # of Shimmy-3-DoF-new (the 4-DoF folder's is the same)
_O = 'Matlab/odefile1.m'
_D = 'deduced from AUTO/hopfdata.m'

_PARAMETERS = (
    Parameter('caster_length_m', 'm', 0.12, f'{_P} parameters(2) = e', 'e: mechanical trail',
              0.0, None),
    Parameter('torsional_damping_nm_s_per_rad', 'N m s/rad', 45.0,
              f'{_P} parameters(8) = k = -45 (sign: the file adds k psi_dot)',
              'c: torsional damping (per unit inertia)', 0.0, None),
    Parameter('vertical_force_n', 'N', 20000.0, 'AUTO/hopfdata.m first point (20 kN)',
              'F_z: vertical tire load', 1e-6, None),
    Parameter('contact_half_length_m', 'm', 0.1, f'{_P} parameters(1) = a',
              'a: half contact length', 0.0, None),
    Parameter('torsional_stiffness_nm_per_rad', 'N m/rad', 1.0e5,
              f'{_P} parameters(5) = c = -100000 (sign: the file adds c psi)',
              'k_psi: torsional stiffness (per unit inertia)', 0.0, None),
    Parameter('tread_damping_nm2_per_rad', 'N m^2/rad', 270.0,
              f'{_P} parameters(9) = kappa = -270 (sign: the file adds kappa psi_dot / V)',
              'kappa: tread-width damping (moment kappa cos(tau_b) psi_dot / V)', None, None),
    Parameter('rake_angle_rad', 'rad', 0.1571, f'{_O} rake = 0.1571',
              'tau: rake angle', 0.0, 1.5),
    Parameter('bending_stiffness_nm_per_rad', 'N m/rad', 3.35343e7,
              f'{_P} parameters(14) = ksdelta = -3.35343E+07',
              'k_delta: lateral bending stiffness (per unit inertia)', 0.0, None),
    Parameter('bending_damping_nm_s_per_rad', 'N m s/rad', 40.0,
              f'{_D} (least squares over its Hopf points: 39.99999; parameterset.m: 150)',
              'c_delta: lateral bending damping (per unit inertia)', 0.0, None),
    Parameter('yaw_inertia_kg_m2', 'kg m^2', 1.0, f'{_P} parameters(3) = Iz = 1',
              'I_z: torsional inertia (1: moments per unit inertia)', 1e-6, None),
    Parameter('bending_inertia_kg_m2', 'kg m^2', 1.0, f'{_O} (no inertia divides the lateral '
              'equation)', 'I_x: lateral bending inertia', 1e-6, None),
    Parameter('aligning_coefficient_m_per_rad', 'm/rad', 2.0,
              f'{_P} parameters(7) = cMa = -2 (sign: the file adds F_z cMa ...)',
              'c_M: aligning-moment coefficient', None, None),
    Parameter('relaxation_length_m', 'm', 0.3, f'{_P} parameters(10) = sigma',
              'sigma: relaxation length', 1e-6, None),
    Parameter('aligning_limit_rad', 'rad', math.radians(10.0),
              f'{_P} parameters(11) = alphag = 10 deg',
              'alpha_g: slip angle beyond which M_z vanishes', 1e-6, math.pi / 2),
    Parameter('wheel_radius_m', 'm', 0.362, f'{_O} in eeff', 'R: wheel radius', 0.0, None),
    Parameter('gear_length_m', 'm', 2.5, f'{_O} hlg = 2.5', 'L: gear length', 0.0, None),
    Parameter('side_force_factor_per_rad', '1/rad', 3.0, f'{_O} Fy = 3*atan(7 tan alpha)...',
              'k_F: F_y = k_F F_z atan(7 tan alpha) cos(0.95 atan(7 tan alpha))', 0.0, None),
    Parameter('longitudinal_stiffness_nm_per_rad', 'N m/rad', 4.0e7,
              f'{_D} (its equilibrium column: k_beta / L = 1.60006e7 N, L = 2.5 m)',
              'k_beta: longitudinal bending stiffness (per unit inertia)', 1e-6, None),
    Parameter('longitudinal_damping_nm_s_per_rad', 'N m s/rad', 10.0,
              '7d.f CSBETA (Shimmy-4-DoF-new); not in the Hopf curves',
              'c_beta: longitudinal bending damping', 0.0, None),
    Parameter('longitudinal_inertia_kg_m2', 'kg m^2', 300.0,
              '7d.f IY (Shimmy-4-DoF-new); not in the Hopf curves',
              'I_y: longitudinal bending inertia', 1e-6, None),
)


@njit
def _rhs(x, v, c):
    e, damp, fz, a, k_psi, kappa, tau = c[0], c[1], c[2], c[3], c[4], c[5], c[6]
    k_d, c_d, i_z, i_x, c_m, sigma, alpha_g = c[7], c[8], c[9], c[10], c[11], c[12], c[13]
    r, length, k_f, k_b, c_b, i_y = c[14], c[15], c[16], c[17], c[18], c[19]
    psi, psi_dot, delta, delta_dot = x[0], x[1], x[2], x[3]
    beta, beta_dot, lam = x[4], x[5], x[6]
    tau_b = tau + beta
    cos_t = math.cos(tau_b)
    e_eff = effective_trail(e, tau_b, r)
    f_y, m_z = tire_forces(lam, fz, c_m, sigma, alpha_g, k_f)
    theta = psi * cos_t
    dx = np.empty(7)
    dx[0] = psi_dot
    dx[1] = (-k_psi * psi - damp * psi_dot - e_eff * f_y + m_z - psi_dot * kappa * cos_t / v
             + fz * math.sin(tau_b) * e_eff * math.sin(theta)) / i_z
    dx[2] = delta_dot
    dx[3] = (-k_d * delta - c_d * delta_dot + f_y * math.cos(theta) * length * cos_t
             + fz * e_eff * math.sin(theta)) / i_x
    dx[4] = beta_dot
    dx[5] = (-k_b * beta - c_b * beta_dot - f_y * math.sin(theta) * length * cos_t
             + fz * length * math.sin(tau_b)) / i_y
    dx[6] = (v * math.sin(theta) + (e_eff - a) * psi_dot * math.cos(theta) * cos_t
             - (v / sigma) * lam * math.cos(theta) + length * math.cos(delta) * delta_dot)
    return dx


@njit
def _jacobian(x, v, c):
    """Central differences of _rhs (:func:`~shimmy_ros.core.plants.base.central_differences`)."""
    return central_differences(_rhs, x, v, c)


@njit
def _wrench(x, v, c):
    """thota2009's :func:`~shimmy_ros.core.plants.thota2009.strut_wrench` at rake tau + beta."""
    return strut_wrench(x[6], c[6] + x[4], c)


def static_bending(c) -> float:
    """beta of straight rolling: k_beta beta = F_z L sin(tau + beta) (Newton, to 1e-15)."""
    fz, tau, length, k_b = float(c[2]), float(c[6]), float(c[15]), float(c[17])
    beta = fz * length * math.sin(tau) / k_b
    for _ in range(50):
        g = k_b * beta - fz * length * math.sin(tau + beta)
        step = g / (k_b - fz * length * math.cos(tau + beta))
        beta -= step
        if abs(step) <= 1e-15 * max(abs(beta), 1e-300):
            break
    return beta


class ThotaHopfdata(Plant):
    """Torsion, lateral and longitudinal bending, stretched-string tire (7 states)."""

    name = 'thota2009_hopfdata'
    title = ('torsion, lateral and longitudinal bending nose gear: the variant that produced '
             'the Toolbox file hopfdata.m')
    source = ('Thota, Krauskopf, Lowenberg (Dynamical Systems Toolbox V2, nlgshimmy): 7d.f '
              'equations, Matlab parameterset.m / odefile1.m values, AUTO/hopfdata.m')
    states = (Quantity('psi', 'rad', 'torsion (shimmy) angle'),
              Quantity('psi_dot', 'rad/s', 'torsion rate'),
              Quantity('delta', 'rad', 'lateral bending angle'),
              Quantity('delta_dot', 'rad/s', 'lateral bending rate'),
              Quantity('beta', 'rad', 'longitudinal bending angle'),
              Quantity('beta_dot', 'rad/s', 'longitudinal bending rate'),
              Quantity('lambda', 'm', 'tire lateral deflection'))
    joints = (('shimmy', 0), ('lateral_bending', 2), ('longitudinal_bending', 4))
    amplitude_state = 0
    table = _PARAMETERS
    compiled_rhs = staticmethod(_rhs)
    compiled_jacobian = staticmethod(_jacobian)
    compiled_wrench = staticmethod(_wrench)
    gear_states = (Joint('psi', 0, 1), Joint('delta', 2, 3), Joint('beta', 4, 5),
                   Joint('lambda', 6))
    wheel_radius = 'wheel_radius_m'
    runaway_limits = ((0, math.pi / 2.0), (2, math.pi / 4.0), (4, math.pi / 4.0), (6, 1.0))

    def equilibrium_guess(self, v, c):
        """Straight rolling: zeros but the static longitudinal bending beta."""
        x = np.zeros(self.n_states)
        x[4] = static_bending(c)
        return x

    def mode_weights(self, values):
        """Torsional (psi), lateral (delta), longitudinal (beta): sqrt of the inertias."""
        return {'torsional': (0, values['yaw_inertia_kg_m2'] ** 0.5),
                'lateral': (2, values['bending_inertia_kg_m2'] ** 0.5),
                'longitudinal': (4, values['longitudinal_inertia_kg_m2'] ** 0.5)}

    def geometry(self, values):
        """The gear's kinematic tree (:mod:`shimmy_ros.core.geometry.plants`)."""
        from shimmy_ros.core.geometry.plants import thota_hopfdata_gear
        return thota_hopfdata_gear(values)
