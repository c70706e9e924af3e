"""The 5-DOF nose-landing-gear shimmy model of the seed paper, as a pure right-hand side.

Generalised coordinates (paper, section 3): shimmy angle psi, lateral bending angle delta,
tire (unsprung) vertical displacement z_t, strut (sprung) vertical displacement z_s, and the
tire lateral deflection lambda, carried as the slip angle alpha = lambda / sigma (eq 17).
As a first-order system this is the 9-element state :class:`State`.

Inputs per evaluation: forward speed v (m/s, also the wheel rolling speed), runway
elevation under the tire q (m) and its time rate q_dot (m/s), and an external moment about
the strut (swivel) axis M_a (N m, in the sense of psi: an actuator or a shimmy damper), the
right-hand side of eq (8). The paper's z_g is q.

Equations, as resolved in ``docs/model.md`` (written out there in LaTeX):

* torsion, eq (8), with n = e (the caster length) and the external moment M_a on its
  right-hand side (zero in the paper);
* lateral bending, eq (12), with the fourth term's ``(. z)`` read as z_t_dot;
* tire vertical, eq (14);
* strut vertical, eq (15), with the spring sign from eq (3): ``+ K_s (z_s - z_t)``;
* slip, eq (18), without the trailing ``= 0``;
* lateral force, eq (10) (the paper's expansion of (9)) with x_t read as z_t, or the
  saturating Magic Formula law with the same slope at zero slip (:mod:`tire`, ``tire_law``);
* vertical force, eq (11), the dynamic load about static equilibrium;
* effective caster, eq (13); swivel angle theta = psi cos(tau);
* beyond the paper, in eq (8): optional torsional freeplay (a smoothed dead band in the
  torsional spring) and dry friction (a regularised Coulomb moment), both off at zero.

The gyroscopic couples (5)-(7) are the v/R terms. They are switched separately:

* tilting, eq (5), ``I_pw v/R psi_dot``: in (12), and over the arm B in (14);
* swivelling, eq (6), ``I_pw v/R delta_dot``: in (8), and over the arm B in (14);
* vertical tire deformation, eq (7), ``I_pt/B v/R z_t_dot``: in (8) and (12).

All functions here are compiled with numba and are pure: they read their arguments and
return new values, never mutating state (:func:`rhs_into` writes only its output buffer).
"""

import enum
import math

import numpy as np

from shimmy_ros.core.physics import tire
from shimmy_ros.core.physics.compiled import kernel, njit
from shimmy_ros.core.physics.parameters import GearParameters


class State(enum.IntEnum):
    """Index of each state in the 9-element state vector."""

    PSI = 0          #: shimmy (yaw) angle about the strut axis, rad
    PSI_DOT = 1      #: shimmy rate, rad/s
    DELTA = 2        #: lateral bending angle, rad
    DELTA_DOT = 3    #: lateral bending rate, rad/s
    Z_T = 4          #: tire (unsprung mass) vertical displacement, m
    Z_T_DOT = 5      #: tire vertical velocity, m/s
    Z_S = 6          #: strut (sprung mass) vertical displacement, m
    Z_S_DOT = 7      #: strut vertical velocity, m/s
    ALPHA = 8        #: tire slip (deformation) angle lambda / sigma, rad


N_STATES = len(State)

#: Unit of each state, in State order.
STATE_UNITS = ('rad', 'rad/s', 'rad', 'rad/s', 'm', 'm/s', 'm', 'm/s', 'rad')

#: The five generalised coordinates with their rate states, in the paper's order (section 3).
COORDINATES = (
    ('psi', State.PSI, State.PSI_DOT),
    ('delta', State.DELTA, State.DELTA_DOT),
    ('z_t', State.Z_T, State.Z_T_DOT),
    ('z_s', State.Z_S, State.Z_S_DOT),
    ('lambda', State.ALPHA, None),
)


class Output(enum.IntEnum):
    """Index of each computed output in the output vector of :func:`outputs`."""

    LATERAL_FORCE = 0     #: F_R, eq (10), N
    VERTICAL_FORCE = 1    #: F_v, eq (11), dynamic part about static equilibrium, N
    STRUT_MOMENT = 2      #: tire moment about the strut axis F_v A tau - F_R (R tau + e), N m
    SLIP_ANGLE = 3        #: alpha, rad


N_OUTPUTS = len(Output)


class Coef(enum.IntEnum):
    """Index of each model coefficient in the packed coefficient vector."""

    I_Z = 0
    I_X = 1
    M_U = 2
    M_S = 3
    C_PSI = 4
    K_PSI = 5
    C_DELTA = 6
    K_DELTA = 7
    C_S = 8
    K_S = 9
    C_T = 10
    K_T = 11
    R = 12
    E = 13
    A_LAT = 14
    B_VERT = 15
    TAU = 16
    L_G = 17
    SIGMA = 18
    A_PATCH = 19
    K1 = 20
    K2 = 21
    K3 = 22
    E_EFF = 23
    G_TILT = 24      #: I_pw / R when the tilting couple (5) is on, else 0
    G_SWIVEL = 25    #: I_pw / R when the swivelling couple (6) is on, else 0
    G_VERT = 26      #: I_pt / (B R) when the vertical-deformation couple (7) is on, else 0
    COS_TAU = 27     #: cos(tau), precomputed: it enters every evaluation
    TIRE_LAW = 28    #: tire.TireLaw code of the lateral-force law
    FZ0 = 29         #: F_z0, the static tire load, N
    C1 = 30          #: c_1 of eq (10), N/rad
    C2 = 31          #: c_2 of eq (10), 1/rad
    MU = 32          #: friction coefficient mu (magic_formula)
    SHAPE = 33       #: Magic Formula shape factor C
    FREEPLAY = 34    #: torsional freeplay half-angle, rad (0: off)
    FREEPLAY_W = 35  #: freeplay smoothing width, rad
    FRICTION = 36    #: dry friction moment about the strut axis, N m (0: off)
    FRICTION_W = 37  #: dry friction regularisation rate, rad/s


N_COEFS = len(Coef)

#: The packed code of the paper's cubic law (a float: the coefficient vector is float).
_PAPER_CUBIC = float(tire.TireLaw.PAPER_CUBIC)

#: Beyond these magnitudes the small-deflection gear model is meaningless: a state that
#: leaves them is a runaway (diverged) state. Angles in rad, displacements in m.
RUNAWAY_LIMITS = {
    State.PSI: math.pi / 2.0,
    State.DELTA: math.pi / 4.0,
    State.Z_T: 1.0,
    State.Z_S: 1.0,
    State.ALPHA: math.pi / 2.0,
}


def pack(params: GearParameters) -> np.ndarray:
    """Pack validated parameters into the coefficient vector used by the compiled model."""
    p = params
    c = np.zeros(N_COEFS)
    c[Coef.I_Z] = p.yaw_inertia_kg_m2
    c[Coef.I_X] = p.bending_inertia_kg_m2
    c[Coef.M_U] = p.unsprung_mass_kg
    c[Coef.M_S] = p.sprung_mass_kg
    c[Coef.C_PSI] = p.torsional_damping_nm_s_per_rad
    c[Coef.K_PSI] = p.torsional_stiffness_nm_per_rad
    c[Coef.C_DELTA] = p.bending_damping_nm_s_per_rad
    c[Coef.K_DELTA] = p.bending_stiffness_nm_per_rad
    c[Coef.C_S] = p.strut_damping_n_s_per_m
    c[Coef.K_S] = p.strut_stiffness_n_per_m
    c[Coef.C_T] = p.tire_vertical_damping_n_s_per_m
    c[Coef.K_T] = p.tire_vertical_stiffness_n_per_m
    c[Coef.R] = p.wheel_radius_m
    c[Coef.E] = p.caster_length_m
    c[Coef.A_LAT] = p.attachment_lateral_arm_m
    c[Coef.B_VERT] = p.attachment_vertical_arm_m
    c[Coef.TAU] = p.rake_angle_rad
    c[Coef.L_G] = p.gear_length_m
    c[Coef.SIGMA] = p.relaxation_length_m
    c[Coef.A_PATCH] = p.contact_patch_length_m
    c[Coef.K1] = p.cornering_stiffness_n_per_rad                        # eq (10)
    c[Coef.K2] = p.tire_c2_per_rad * p.tire_vertical_stiffness_n_per_m  # eq (10)
    c[Coef.K3] = p.tire_c3_n_per_rad3                                   # eq (10)
    c[Coef.E_EFF] = p.effective_caster_m                                # eq (13)
    c[Coef.COS_TAU] = math.cos(p.rake_angle_rad)
    r = p.wheel_radius_m
    c[Coef.G_TILT] = p.wheel_polar_inertia_kg_m2 / r if p.gyroscopic_tilting else 0.0
    c[Coef.G_SWIVEL] = p.wheel_polar_inertia_kg_m2 / r if p.gyroscopic_swivelling else 0.0
    c[Coef.G_VERT] = (p.tire_polar_inertia_kg_m2 / (p.attachment_vertical_arm_m * r)
                      if p.gyroscopic_vertical else 0.0)
    c[Coef.TIRE_LAW] = float(tire.tire_law_code(p.tire_law))
    c[Coef.FZ0] = p.nominal_tire_load_n
    c[Coef.C1] = p.tire_c1_n_per_rad
    c[Coef.C2] = p.tire_c2_per_rad
    c[Coef.MU] = p.tire_friction_coefficient
    c[Coef.SHAPE] = p.tire_shape_factor
    c[Coef.FREEPLAY] = p.torsional_freeplay_rad
    c[Coef.FREEPLAY_W] = p.torsional_freeplay_smoothing_rad
    c[Coef.FRICTION] = p.torsional_friction_moment_nm
    c[Coef.FRICTION_W] = p.torsional_friction_smoothing_rad_s
    return c


@njit(inline='always')
def lateral_force(x, q, c):
    """F_R, the tire lateral force, N: eq (10), or the saturating law (see :mod:`tire`)."""
    alpha = x[State.ALPHA]
    tau = c[Coef.TAU]
    load_term = c[Coef.A_LAT] * tau * x[State.PSI] + x[State.Z_T] - q   # eq (10)
    if c[Coef.TIRE_LAW] == _PAPER_CUBIC:
        return tire.paper_cubic_force(alpha, load_term, c[Coef.K1], c[Coef.K2], c[Coef.K3])
    fz = tire.tire_load(load_term, c[Coef.FZ0], c[Coef.K_T])       # load of eqs (9)-(10)
    return tire.magic_formula_force(alpha, fz, c[Coef.C1], c[Coef.C2], c[Coef.MU],
                                    c[Coef.SHAPE])


@njit(inline='always')
def torsional_spring_moment(psi, c):
    """K_psi psi of eq (8), through the freeplay dead band when there is one, N m."""
    if c[Coef.FREEPLAY] > 0.0:
        return c[Coef.K_PSI] * tire.freeplay_deflection(psi, c[Coef.FREEPLAY],
                                                        c[Coef.FREEPLAY_W])
    return c[Coef.K_PSI] * psi


@njit(inline='always')
def strut_force(x, c):
    """F_s, the suspension part of the vertical force, eq (11), N."""
    return (c[Coef.C_S] * (x[State.Z_S_DOT] - x[State.Z_T_DOT])
            + c[Coef.K_S] * (x[State.Z_S] - x[State.Z_T]))


@njit(inline='always')
def vertical_force(x, q, c):
    """F_v = K_t (q - A tau psi - z_t) + F_s, eq (11), N."""
    return (c[Coef.K_T] * (q - c[Coef.A_LAT] * c[Coef.TAU] * x[State.PSI] - x[State.Z_T])
            + strut_force(x, c))


@njit
def rhs(x, v, q, q_dot, c, m_a=0.0):
    """Return dx/dt of the 9-state model at state x, speed v, elevation q and its rate q_dot.

    x: state (State order); v: forward speed, m/s; q: runway elevation, m; q_dot: dq/dt, m/s;
    c: coefficient vector from :func:`pack`; m_a: external moment about the strut axis, N m
    (eq 8's right-hand side, positive in the sense of psi).
    """
    dx = np.empty(9)
    rhs_moment_into(dx, x, v, q, q_dot, m_a, c)
    return dx


@kernel(inline='always')
def rhs_into(dx, x, v, q, q_dot, c):
    """Write dx/dt into ``dx`` without external moment (see :func:`rhs_moment_into`).

    The zero moment folds away when compiled: the same instructions as before it existed.
    """
    rhs_moment_into(dx, x, v, q, q_dot, 0.0, c)


@kernel     # not inline='always': five inlined copies in the period step doubled its compile
def rhs_moment_into(dx, x, v, q, q_dot, m_a, c):    # time (4.5 -> 2.2 s) for 12 % of a step
    """Write dx/dt into ``dx`` (see :func:`rhs`); reads nothing else, keeps no state.

    The allocation-free form used by the integrator's inner loop. ``m_a`` is the external
    moment about the strut axis, N m. It is subtracted last inside eq (8)'s sum, so a zero
    moment gives the same bits as the paper's equation without it (x - 0.0 == x, for -0.0
    too).
    """
    psi = x[State.PSI]
    psi_dot = x[State.PSI_DOT]
    delta = x[State.DELTA]
    delta_dot = x[State.DELTA_DOT]
    z_t = x[State.Z_T]
    z_t_dot = x[State.Z_T_DOT]
    z_s_dot = x[State.Z_S_DOT]
    alpha = x[State.ALPHA]

    tau = c[Coef.TAU]
    a_tau = c[Coef.A_LAT] * tau
    cos_tau = c[Coef.COS_TAU]
    theta = psi * cos_tau                         # swivel angle, below eq (13)
    f_r = lateral_force(x, q, c)                  # eq (10)
    f_s = strut_force(x, c)                       # eq (11), suspension part
    f_v = vertical_force(x, q, c)                 # eq (11)

    gyro_tilt = c[Coef.G_TILT] * v * psi_dot      # eq (5): I_pw v/R psi_dot
    gyro_swivel = c[Coef.G_SWIVEL] * v * delta_dot  # eq (6): I_pw v/R delta_dot
    gyro_vert = c[Coef.G_VERT] * v * z_t_dot      # eq (7): I_pt/B v/R z_t_dot

    dx[State.PSI] = psi_dot
    dx[State.DELTA] = delta_dot
    dx[State.Z_T] = z_t_dot
    dx[State.Z_S] = z_s_dot
    # eq (8): I_z psi'' + C_psi psi' + K_psi psi + (I_pt/B)(v/R) z_t' + (v/R) I_pw delta'
    #         + F_R (R tau + e) - F_v A tau = M_a, K_psi psi through the freeplay
    spring = torsional_spring_moment(psi, c)
    if c[Coef.FRICTION] > 0.0:                    # beyond the paper: + M_f tanh(psi'/w_r)
        spring += tire.friction_moment(psi_dot, c[Coef.FRICTION], c[Coef.FRICTION_W])
    dx[State.PSI_DOT] = -(c[Coef.C_PSI] * psi_dot + spring + gyro_vert
                          + gyro_swivel + f_r * (c[Coef.R] * tau + c[Coef.E])
                          - f_v * a_tau - m_a) / c[Coef.I_Z]
    # eq (12): I_x delta'' + C_delta delta' + K_delta delta - (I_pt/B)(v/R) z_t'
    #          - (v/R) I_pw psi' - F_v e_eff sin(theta) + l_g F_R cos(theta) cos(tau) = 0
    dx[State.DELTA_DOT] = -(c[Coef.C_DELTA] * delta_dot + c[Coef.K_DELTA] * delta - gyro_vert
                            - gyro_tilt - f_v * c[Coef.E_EFF] * math.sin(theta)
                            + c[Coef.L_G] * f_r * math.cos(theta) * cos_tau) / c[Coef.I_X]
    # eq (14): M_u z_t'' - C_s(z_s' - z_t') + C_t(z_t' - q') - K_s(z_s - z_t) + K_t(z_t - q)
    #          - (I_pw/B)(v/R) psi' - (I_pw/B)(v/R) delta' + K_t A tau psi = 0
    dx[State.Z_T_DOT] = -(-f_s + c[Coef.C_T] * (z_t_dot - q_dot) + c[Coef.K_T] * (z_t - q)
                          - (gyro_tilt + gyro_swivel) / c[Coef.B_VERT]
                          + c[Coef.K_T] * a_tau * psi) / c[Coef.M_U]
    # eq (15), spring sign from eq (3): M_s z_s'' + C_s(z_s' - z_t') + K_s(z_s - z_t) = 0
    dx[State.Z_S_DOT] = -f_s / c[Coef.M_S]
    # eq (18): alpha' = -(v/sigma) alpha + (v/sigma) psi + (a/sigma) psi' + (l_g/sigma) delta'
    sigma = c[Coef.SIGMA]
    dx[State.ALPHA] = (v * (psi - alpha) + c[Coef.A_PATCH] * psi_dot
                       + c[Coef.L_G] * delta_dot) / sigma


@njit
def outputs(x, q, c):
    """Return the output vector (Output order): F_R, F_v, strut-axis moment, slip angle."""
    y = np.empty(N_OUTPUTS)
    outputs_into(y, x, q, c)
    return y


@kernel(inline='always')
def outputs_into(y, x, q, c):
    """Write the outputs (see :func:`outputs`) into ``y``; allocation-free."""
    f_r = lateral_force(x, q, c)
    f_v = vertical_force(x, q, c)
    tau = c[Coef.TAU]
    y[Output.LATERAL_FORCE] = f_r
    y[Output.VERTICAL_FORCE] = f_v
    # the moment the tire forces put on the gear about the strut axis (sign of psi): eq (8)
    y[Output.STRUT_MOMENT] = f_v * c[Coef.A_LAT] * tau - f_r * (c[Coef.R] * tau + c[Coef.E])
    y[Output.SLIP_ANGLE] = x[State.ALPHA]


@njit(inline='always')
def axle_lateral_acceleration(dx, c):
    """Lateral acceleration of the axle, m/s^2 (y left, REP-103), from dx/dt of :func:`rhs`.

    Small-angle kinematics of the wheel centre: it sits the gear length l_g below the
    lateral-bending pivot and the caster length e behind the strut axis, so its lateral
    displacement is l_g delta - e psi and its acceleration l_g delta'' - e psi''. What an
    accelerometer on the axle measures along y, gravity excluded (a rig zeroes the channel
    on the static gear).
    """
    return c[Coef.L_G] * dx[State.DELTA_DOT] - c[Coef.E] * dx[State.PSI_DOT]


def moment_input_vector(c: np.ndarray) -> np.ndarray:
    """B = d(rhs)/d(M_a): how the external strut-axis moment enters, 1/(kg m^2) in psi''.

    With :func:`jacobian` it makes the linear model x' = A x + B M_a about straight rolling
    (eq 8: M_a / I_z in the psi_dot row, nothing else).
    """
    b = np.zeros(N_STATES)
    b[State.PSI_DOT] = 1.0 / c[Coef.I_Z]
    return b


@njit
def jacobian(v, c):
    """Return the analytic Jacobian d(rhs)/dx about straight rolling (x = 0, flat runway).

    Linearising eqs (8), (10)-(15), (18): F_R -> K_1 alpha (both tire laws have this slope),
    sin(theta) F_v -> 0, cos(theta) -> 1; the torsional spring through a freeplay dead band
    has the slope dz/dpsi(0), dry friction the slope M_f / w_r. Velocity enters linearly,
    through v/R and v/sigma.
    """
    jac = np.zeros((9, 9))
    tau = c[Coef.TAU]
    a_tau = c[Coef.A_LAT] * tau
    k_t = c[Coef.K_T]
    c_s = c[Coef.C_S]
    k_s = c[Coef.K_S]
    k1 = c[Coef.K1]
    g_tilt = c[Coef.G_TILT] * v
    g_swivel = c[Coef.G_SWIVEL] * v
    g_vert = c[Coef.G_VERT] * v
    # dF_v/dx (eq 11) and dF_s/dx
    dfs = np.zeros(9)
    dfs[State.Z_S_DOT] = c_s
    dfs[State.Z_T_DOT] = -c_s
    dfs[State.Z_S] = k_s
    dfs[State.Z_T] = -k_s
    dfv = dfs.copy()
    dfv[State.PSI] += -k_t * a_tau
    dfv[State.Z_T] += -k_t

    jac[State.PSI, State.PSI_DOT] = 1.0
    jac[State.DELTA, State.DELTA_DOT] = 1.0
    jac[State.Z_T, State.Z_T_DOT] = 1.0
    jac[State.Z_S, State.Z_S_DOT] = 1.0

    row = -a_tau * dfv                              # eq (8): - F_v A tau
    row[State.PSI_DOT] += c[Coef.C_PSI]
    if c[Coef.FREEPLAY] > 0.0:
        row[State.PSI] += c[Coef.K_PSI] * tire.freeplay_slope(0.0, c[Coef.FREEPLAY],
                                                              c[Coef.FREEPLAY_W])
    else:
        row[State.PSI] += c[Coef.K_PSI]
    if c[Coef.FRICTION] > 0.0:
        row[State.PSI_DOT] += c[Coef.FRICTION] / c[Coef.FRICTION_W]
    row[State.Z_T_DOT] += g_vert
    row[State.DELTA_DOT] += g_swivel
    row[State.ALPHA] += k1 * (c[Coef.R] * tau + c[Coef.E])
    jac[State.PSI_DOT, :] = -row / c[Coef.I_Z]

    row = np.zeros(9)                               # eq (12)
    row[State.DELTA_DOT] = c[Coef.C_DELTA]
    row[State.DELTA] = c[Coef.K_DELTA]
    row[State.Z_T_DOT] = -g_vert
    row[State.PSI_DOT] = -g_tilt
    row[State.ALPHA] = c[Coef.L_G] * k1 * c[Coef.COS_TAU]
    jac[State.DELTA_DOT, :] = -row / c[Coef.I_X]

    row = -dfs                                      # eq (14)
    row[State.Z_T_DOT] += c[Coef.C_T]
    row[State.Z_T] += k_t
    row[State.PSI_DOT] += -g_tilt / c[Coef.B_VERT]
    row[State.DELTA_DOT] += -g_swivel / c[Coef.B_VERT]
    row[State.PSI] += k_t * a_tau
    jac[State.Z_T_DOT, :] = -row / c[Coef.M_U]

    jac[State.Z_S_DOT, :] = -dfs / c[Coef.M_S]     # eq (15)

    sigma = c[Coef.SIGMA]                           # eq (18)
    jac[State.ALPHA, State.ALPHA] = -v / sigma
    jac[State.ALPHA, State.PSI] = v / sigma
    jac[State.ALPHA, State.PSI_DOT] = c[Coef.A_PATCH] / sigma
    jac[State.ALPHA, State.DELTA_DOT] = c[Coef.L_G] / sigma
    return jac
