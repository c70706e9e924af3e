"""Stability of straight rolling with an active shimmy damper in the loop, delay included.

The gear linearised about straight rolling is x' = A(v) x + B M_a (:func:`model.jacobian`,
:func:`model.moment_input_vector`: M_a enters eq (8) over I_z). The damper of
:mod:`~shimmy_ros.core.control.damper` measures the yaw rate y = C x = psi_dot and
commands M_a = -K y(t - T): velocity feedback through the loop's delay T (saturation, a
nonlinear limit, is left out of the linear analysis). The delay e^{-sT} is replaced by its
Pade approximant of order n, a linear system (A_d, B_d, C_d, D_d) of n states, so the
closed loop is the linear system of the 9 + n states

    [x' ]   [ A - K B D_d C    -K B C_d ] [x]
    [xd'] = [ B_d C             A_d     ] [xd]

whose eigenvalues against speed give the closed-loop critical velocity exactly as
:mod:`stability` does for the open loop. With T = 0 the damper is an added torsional
damping K (the closed loop is the open loop with C_psi + K): a test checks it.

:func:`pipeline_delay_s` is the delay of the node pair of this package: the sample waits
``latency`` for its message, the command acts from the start of the next period (plus
the actuator's transport delay) and is held until the next sample's command, a
zero-order hold over the sample interval h, which at frequencies well below 1/h acts as a
delay of h/2.
"""

import dataclasses
import math
from typing import Callable, Optional, Tuple

import numpy as np

from shimmy_ros.core.analysis.stability import (
    CriticalVelocity, DEFAULT_GRID_STEP_M_S, DEFAULT_SPEED_RANGE_M_S)
from shimmy_ros.core.errors import InputError
from shimmy_ros.core.physics import model
from shimmy_ros.core.physics.model import State
from shimmy_ros.core.physics.parameters import GearParameters

#: Default order of the Pade approximant of the loop delay.
DEFAULT_PADE_ORDER = 3


@dataclasses.dataclass(frozen=True)
class DamperLoop:
    """The damper's loop as the analysis sees it: gain, delay, Pade order."""

    gain_nm_s_per_rad: float
    delay_s: float = 0.0
    pade_order: int = DEFAULT_PADE_ORDER

    def __post_init__(self):
        if not (math.isfinite(self.gain_nm_s_per_rad) and self.gain_nm_s_per_rad >= 0.0):
            raise InputError(f'damper gain must be finite and non-negative, got '
                             f'{self.gain_nm_s_per_rad!r} N m s/rad')
        if not (math.isfinite(self.delay_s) and 0.0 <= self.delay_s <= 1.0):
            raise InputError(f'loop delay must be in [0, 1] s, got {self.delay_s!r} s')
        if isinstance(self.pade_order, bool) or not isinstance(self.pade_order, int) or \
                not 1 <= self.pade_order <= 10:
            raise InputError(f'Pade order must be an integer in [1, 10], got '
                             f'{self.pade_order!r}')

    def describe(self) -> str:
        """One line for humans."""
        return (f'damper K = {self.gain_nm_s_per_rad:g} N m s/rad, loop delay '
                f'{self.delay_s * 1e3:g} ms (Pade order {self.pade_order})')


def pade(delay_s: float, order: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(A, B, C, D) of the order-n Pade approximant of e^{-s T}, T = ``delay_s``.

    Numerator and denominator are sum_k (+-1)^k c_k (s T)^k with
    c_k = (2n - k)! n! / ((2n)! k! (n - k)!); T = 0 gives the identity (no states).
    """
    if delay_s == 0.0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), 1.0
    n = order
    c = [math.factorial(2 * n - k) * math.factorial(n)
         / (math.factorial(2 * n) * math.factorial(k) * math.factorial(n - k))
         for k in range(n + 1)]
    # polynomials in s, highest power first, made monic by the denominator's leading term
    den = np.array([c[k] * delay_s ** k for k in range(n, -1, -1)])
    num = np.array([(-1) ** k * c[k] * delay_s ** k for k in range(n, -1, -1)])
    num, den = num / den[0], den / den[0]
    d = num[0]                               # proper part: num = d den + remainder
    rem = num[1:] - d * den[1:]
    a = np.zeros((n, n))                     # controllable canonical form
    a[0, :] = -den[1:]
    a[1:, :-1] = np.eye(n - 1)
    b = np.zeros((n, 1))
    b[0, 0] = 1.0
    cm = rem.reshape(1, n)
    return a, b, cm, float(d)


def closed_loop_matrix(coefficients: np.ndarray, speed_m_s: float,
                       loop: DamperLoop) -> np.ndarray:
    """The (9 + n) x (9 + n) matrix of gear, delay and damper (see the module docstring)."""
    a = model.jacobian(float(speed_m_s), coefficients)
    b = model.moment_input_vector(coefficients).reshape(-1, 1)
    c = np.zeros((1, model.N_STATES))
    c[0, State.PSI_DOT] = 1.0
    ad, bd, cd, dd = pade(loop.delay_s, loop.pade_order)
    k = loop.gain_nm_s_per_rad
    n = ad.shape[0]
    m = np.zeros((model.N_STATES + n, model.N_STATES + n))
    m[:model.N_STATES, :model.N_STATES] = a - k * dd * (b @ c)
    m[:model.N_STATES, model.N_STATES:] = -k * (b @ cd)
    m[model.N_STATES:, :model.N_STATES] = bd @ c
    m[model.N_STATES:, model.N_STATES:] = ad
    return m


def eigenvalues(params: GearParameters, speed_m_s: float, loop: DamperLoop) -> np.ndarray:
    """Closed-loop eigenvalues at a speed, 1/s, least stable first."""
    ev = np.linalg.eigvals(closed_loop_matrix(model.pack(params), speed_m_s, loop))
    return ev[np.argsort(-ev.real, kind='stable')]


def spectral_abscissa(params: GearParameters, speeds_m_s, loop: DamperLoop) -> np.ndarray:
    """Largest closed-loop eigenvalue real part at each speed, 1/s."""
    c = model.pack(params)
    return np.array([np.linalg.eigvals(closed_loop_matrix(c, v, loop)).real.max()
                     for v in np.asarray(speeds_m_s, dtype=float)])


def first_crossing(abscissa: Callable[[float], float], frequency: Callable[[float], float],
                   speed_range_m_s: tuple, grid_step_m_s: float,
                   xtol_m_s: float = 1e-6) -> CriticalVelocity:
    """The lowest speed of the range where ``abscissa`` crosses zero from below.

    Bracketed on a grid of ``grid_step_m_s`` and refined with Brent's method;
    ``frequency(v)`` gives the onset frequency, Hz.
    """
    from scipy.optimize import brentq      # (imported when needed: it takes a while)
    lo, hi = (float(v) for v in speed_range_m_s)
    if not (0.0 < lo < hi and math.isfinite(hi)):
        raise ValueError(f'speed range must satisfy 0 < lo < hi, got {speed_range_m_s!r}')
    n = max(int(math.ceil((hi - lo) / grid_step_m_s)) + 1, 2)
    grid = np.linspace(lo, hi, n)
    previous = None
    for i, v in enumerate(grid):
        value = abscissa(float(v))
        if value > 0.0:
            if i == 0:
                return CriticalVelocity(lo, frequency(lo), (lo, hi), unstable_from_start=True)
            v_c = brentq(abscissa, float(previous), float(v), xtol=xtol_m_s)
            return CriticalVelocity(float(v_c), frequency(float(v_c)), (lo, hi))
        previous = v
    return CriticalVelocity(None, None, (lo, hi))


def critical_velocity(params: GearParameters, loop: DamperLoop,
                      speed_range_m_s: tuple = DEFAULT_SPEED_RANGE_M_S,
                      grid_step_m_s: float = DEFAULT_GRID_STEP_M_S) -> CriticalVelocity:
    """The closed-loop critical velocity: gear, damper and loop delay together."""
    c = model.pack(params)

    def least(v):
        ev = np.linalg.eigvals(closed_loop_matrix(c, v, loop))
        return ev[int(np.argmax(ev.real))]
    return first_crossing(lambda v: float(least(v).real),
                          lambda v: abs(float(least(v).imag)) / (2.0 * math.pi),
                          speed_range_m_s, grid_step_m_s)


def pipeline_delay_s(period_s: float, sample_every_periods: int = 1,
                     sensor_latency_s: float = 0.0, actuator_delay_steps: int = 0,
                     model_step_s: float = 1e-3) -> float:
    """The loop delay of gear_sim and shimmy_damper (see the module docstring), s.

    ``period_s``: the publish period; the sensor samples every ``sample_every_periods``
    periods with ``sensor_latency_s``; the actuator adds ``actuator_delay_steps`` model
    steps of ``model_step_s``. The damper's own computing time is not a delay in lockstep
    (the plant waits for it) and well under a period in real time.
    """
    hold = sample_every_periods * period_s
    return sensor_latency_s + actuator_delay_steps * model_step_s + 0.5 * hold


def settings_delay_s(settings: dict, sensor: str = 'imu') -> float:
    """:func:`pipeline_delay_s` of a gear_sim's run settings.

    ``sensor``: what the damper reads ('imu', 'yaw_encoder' or 'gear_states').
    """
    period = 1.0 / settings['publish_rate_hz']
    if sensor == 'gear_states':
        every, latency = 1, 0.0
    else:
        prefix = 'sensors.imu' if sensor == 'imu' else 'sensors.encoder'
        every = max(1, round(settings['publish_rate_hz'] / settings[f'{prefix}.rate_hz']))
        latency = settings[f'{prefix}.latency_s']
    delay_steps = settings['actuator.delay_steps'] if settings.get('actuator.enabled') else 0
    return pipeline_delay_s(period, every, latency, delay_steps, settings['model_step_s'])


def describe(open_loop: CriticalVelocity, closed: CriticalVelocity,
             loop: Optional[DamperLoop] = None) -> str:
    """One line: how far the damper moves the onset."""
    head = f'with the {loop.describe()}: ' if loop is not None else ''
    text = head + 'critical velocity ' + closed.describe()
    if open_loop.found and closed.found:
        text += f' (open loop {open_loop.speed_m_s:.3f} m/s: ' \
                f'{closed.speed_m_s - open_loop.speed_m_s:+.3f} m/s)'
    return text
