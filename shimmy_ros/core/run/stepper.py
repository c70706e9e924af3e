"""One publish period of the gear model in one compiled call, allocation-free.

:func:`advance_period` runs the period's fixed RK4 steps exactly as
:func:`~shimmy_ros.core.physics.integrate.integrate` does (the same compiled step, the same
divergence check, the same arithmetic in the same order, so the trajectories are bit
identical: a test checks it), then computes the period's outputs and the values of both
published messages, writing everything into arrays the caller owns. A real-time node thus
spends one Python call on the model per period instead of a dozen. It is a kernel of the
core's numba configuration (:mod:`~shimmy_ros.core.physics.compiled`): it allocates nothing.
"""

from shimmy_ros.core.physics import model
from shimmy_ros.core.physics.compiled import kernel
from shimmy_ros.core.physics.integrate import _status, gear_rk4_step, sample_profile
from shimmy_ros.core.physics.model import N_STATES, Output, State

#: Layout of the values array: gear_states positions, velocities, then tire_wrench force
#: (x, y, z) and torque (x, y, z) (see messages.joint_values and messages.tire_wrench), then
#: what the rig's actuator and sensors see at the end of the period: the external moment
#: applied over its last step (N m), and the lateral acceleration of the axle (m/s^2,
#: :func:`~shimmy_ros.core.physics.model.axle_lateral_acceleration`, with the runway input
#: and that moment).
POSITION = slice(0, 6)
VELOCITY = slice(6, 12)
FORCE = slice(12, 15)
TORQUE = slice(15, 18)
APPLIED_MOMENT = 18
AXLE_ACCELERATION = 19
N_VALUES = 20


@kernel
def advance_period(x, s0, speeds, moments, dt, c, prof_s, prof_z, limit_index, limit_value,
                   wheel_radius_m, relaxation_length_m, work, x_new, rates, outputs, values):
    """Advance state ``x`` (in place) one step per entry of ``speeds``, from distance s0.

    ``moments``: the external strut-axis moment over each step, N m (as many as speeds).
    Returns (status, steps done, distance): status 0 with every step done, else the
    divergence status of integrate (``x`` then holds the last good state, and nothing else
    is written). On success ``rates`` holds dx/dt at the end state (with the runway input
    and the last step's moment; its alpha rate, eq 18, depends on neither), ``outputs``
    the model outputs at the end state and contact point, ``values`` the message values
    (see N_VALUES).
    """
    n = N_STATES
    s = s0
    v = 0.0
    m_a = 0.0
    for k in range(speeds.shape[0]):
        v = speeds[k]
        m_a = moments[k]
        gear_rk4_step(x, v, m_a, s, dt, c, prof_s, prof_z, work, x_new)
        status = _status(x_new, limit_index, limit_value)
        if status != 0:
            return status, k, s
        for i in range(n):
            x[i] = x_new[i]
        s = s + v * dt
    q, slope = sample_profile(prof_s, prof_z, s)
    model.outputs_into(outputs, x, q, c)
    y = outputs
    model.rhs_moment_into(rates, x, v, q, v * slope, m_a, c)
    values[0] = x[State.PSI]
    values[1] = x[State.DELTA]
    values[2] = x[State.Z_T]
    values[3] = x[State.Z_S]
    values[4] = relaxation_length_m * x[State.ALPHA]
    values[5] = s / wheel_radius_m
    values[6] = x[State.PSI_DOT]
    values[7] = x[State.DELTA_DOT]
    values[8] = x[State.Z_T_DOT]
    values[9] = x[State.Z_S_DOT]
    values[10] = relaxation_length_m * rates[State.ALPHA]
    values[11] = v / wheel_radius_m
    values[12] = 0.0
    values[13] = y[Output.LATERAL_FORCE]
    values[14] = y[Output.VERTICAL_FORCE]
    values[15] = 0.0
    values[16] = 0.0
    values[17] = y[Output.STRUT_MOMENT]
    values[APPLIED_MOMENT] = m_a
    values[AXLE_ACCELERATION] = model.axle_lateral_acceleration(rates, c)
    return 0, speeds.shape[0], s
