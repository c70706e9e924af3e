"""The strut-axis actuator of a rig: commands in, the moment M_a of eq (8) out, step by step.

A command (a moment about the strut axis, N m, positive in the sense of psi) is applied as
a real actuator would apply it:

* it takes effect at the first model step after it arrives (the step that starts the next
  publish period), plus an optional transport delay of ``delay_steps`` whole model steps;
* the moment is saturated at +/- ``max_torque_nm`` and slews at most ``max_rate_nm_s``;
* a command is good for ``timeout_s`` of simulated time from the step it took effect: after
  that, without a newer one, the actuator drops to zero moment at once (the safe state of a
  rig: the drive is disabled, not ramped), and stays there until a command arrives;
* a command that is not finite, or larger in magnitude than ``max_command_nm`` (a unit or
  sign error, not a request), is rejected with a ``kind`` and changes nothing.

Everything is counted in model steps, so the same commands at the same steps give the same
moments whatever the wall clock does (real time, as fast as possible, lockstep). The
per-step moments are written by a compiled kernel into an array the caller owns.
"""

import collections
import dataclasses
import math
from typing import Any, Deque, Dict, Optional, Tuple

import numpy as np

from shimmy_ros.core.errors import brief, InputError
from shimmy_ros.core.physics.compiled import kernel


@dataclasses.dataclass(frozen=True)
class ActuatorLimits:
    """What the actuator can do; every value validated (a bad one raises InputError)."""

    max_torque_nm: float          #: saturation magnitude, N m
    max_rate_nm_s: float          #: slew-rate limit, N m/s
    timeout_s: float              #: a command older than this drops to zero moment, s
    delay_steps: int              #: transport delay, whole model steps
    max_command_nm: float         #: commands larger than this are rejected, N m

    def __post_init__(self):
        for name in ('max_torque_nm', 'max_rate_nm_s', 'timeout_s', 'max_command_nm'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value) or value <= 0.0:
                raise InputError(f'actuator {name} must be a positive finite number, got '
                                 f'{brief(value)}', 'parameter')
        if isinstance(self.delay_steps, bool) or not isinstance(self.delay_steps, int) or \
                not 0 <= self.delay_steps <= 100_000:
            raise InputError(f'actuator delay_steps must be an integer in [0, 100000], got '
                             f'{brief(self.delay_steps)}', 'parameter')
        if self.max_command_nm < self.max_torque_nm:
            raise InputError(f'actuator max_command_nm ({self.max_command_nm!r} N m) must be '
                             f'at least max_torque_nm ({self.max_torque_nm!r} N m): commands '
                             f'between them are saturated, above them rejected', 'parameter')

    @classmethod
    def from_settings(cls, settings: Dict[str, Any]) -> 'ActuatorLimits':
        """The limits named by run settings (the node's ``actuator.*`` parameters)."""
        return cls(settings['actuator.max_torque_nm'], settings['actuator.max_rate_nm_s'],
                   settings['actuator.timeout_s'], settings['actuator.delay_steps'],
                   settings['actuator.max_command_nm'])


def check_command(value: float, max_command_nm: float) -> float:
    """A received moment command, N m, validated; raises InputError with a ``kind``."""
    if not math.isfinite(value):
        raise InputError(f'actuator command torque.z is not finite: {brief(value)}',
                         'command_non_finite')
    if abs(value) > max_command_nm:
        raise InputError(f'actuator command torque.z = {value!r} N m is beyond the limit '
                         f'{max_command_nm:g} N m', 'command_absurd')
    return float(value)


@kernel
def _fill(out, first_step, start, stop, previous, target, active_from, stale_from,
          max_delta, max_torque):
    """Moments of steps first_step + [start, stop) under one command; returns the last.

    The command (``target``, N m) acts on steps in [active_from, stale_from); elsewhere the
    moment is zero at once. Inside, the target is saturated at +/- max_torque and approached
    by at most max_delta per step.
    """
    value = previous
    for j in range(start, stop):
        step = first_step + j
        if step < active_from or step >= stale_from:
            value = 0.0
        else:
            goal = min(max(target, -max_torque), max_torque)
            change = min(max(goal - value, -max_delta), max_delta)
            value = value + change
        out[j] = value
    return value


class Actuator:
    """The actuator's state between periods (see the module docstring).

    ``command(value, step)`` takes a command that arrived when ``step`` model steps were
    done; ``fill(first_step, out)`` writes the moment of each of the next ``len(out)`` steps.
    """

    def __init__(self, limits: ActuatorLimits, dt_s: float):
        self.limits = limits
        self.dt_s = float(dt_s)
        self.timeout_steps = max(1, int(round(limits.timeout_s / self.dt_s)))
        self._max_delta = limits.max_rate_nm_s * self.dt_s
        self.reset()

    def reset(self) -> None:
        """No command, zero moment."""
        self.applied_nm = 0.0
        self._current: Optional[Tuple[int, float]] = None     # (active from step, value)
        self._pending: Deque[Tuple[int, float]] = collections.deque()
        self.accepted = 0
        self.stale_drops = 0          # times a command timed out to zero moment
        self._stale_counted = True    # (nothing to time out before the first command)

    # commands ------------------------------------------------------------------------------

    def command(self, value: float, step: int) -> float:
        """Take a command received after ``step`` model steps; returns it (validated).

        It acts from step ``step + delay_steps``. Raises InputError (with a kind) for a bad
        value, which then changes nothing.
        """
        torque = check_command(value, self.limits.max_command_nm)
        self._pending.append((int(step) + self.limits.delay_steps, torque))
        self.accepted += 1
        return torque

    @property
    def command_nm(self) -> Optional[float]:
        """The command in effect (or the last one, timed out), N m; None before any."""
        return None if self._current is None else self._current[1]

    def command_age_s(self, step: int) -> Optional[float]:
        """Simulated time since the command in effect took effect, s (None before any)."""
        if self._current is None:
            return None
        return max(0, step - self._current[0]) * self.dt_s

    def stale(self, step: int) -> bool:
        """True when no command is in effect at ``step`` (none yet, or timed out)."""
        if self._current is None:
            return True
        return step >= self._current[0] + self.timeout_steps

    # stepping ------------------------------------------------------------------------------

    def fill(self, first_step: int, out: np.ndarray) -> None:
        """Write the moment over each step first_step, first_step + 1, ... into ``out``."""
        n = out.shape[0]
        j = 0
        limits = self.limits
        while j < n:
            end = n
            pending = self._pending
            while pending and pending[0][0] <= first_step + j:
                self._current = pending.popleft()      # took effect (a delayed one: now)
                self._stale_counted = False
            if pending:
                end = min(n, pending[0][0] - first_step)
            if self._current is None:
                out[j:end] = 0.0
                self.applied_nm = 0.0
            else:
                since, target = self._current
                stale_from = since + self.timeout_steps
                if not self._stale_counted and first_step + end > stale_from:
                    self.stale_drops += 1
                    self._stale_counted = True
                self.applied_nm = float(_fill(out, first_step, j, end, self.applied_nm,
                                              target, since, stale_from, self._max_delta,
                                              limits.max_torque_nm))
            j = end

    # replay --------------------------------------------------------------------------------

    def snapshot(self) -> Dict[str, Any]:
        """The state a replay needs to continue from here (JSON-ready)."""
        return {'applied_nm': self.applied_nm,
                'current': None if self._current is None else list(self._current),
                'pending': [list(item) for item in self._pending],
                'stale_counted': self._stale_counted}

    def restore(self, snapshot: Dict[str, Any]) -> None:
        """Continue from a :meth:`snapshot` (values checked: a bad one raises InputError)."""
        def item(value, where):
            if not (isinstance(value, list) and len(value) == 2
                    and isinstance(value[0], int) and not isinstance(value[0], bool)
                    and isinstance(value[1], (int, float)) and not isinstance(value[1], bool)
                    and math.isfinite(value[1])
                    and abs(value[1]) <= self.limits.max_command_nm):
                raise InputError(f'actuator snapshot {where} must be [step, command], got '
                                 f'{brief(value)}', 'snapshot')
            return int(value[0]), float(value[1])
        applied = snapshot.get('applied_nm')
        if isinstance(applied, bool) or not isinstance(applied, (int, float)) or \
                not math.isfinite(applied) or abs(applied) > self.limits.max_torque_nm:
            raise InputError(f'actuator snapshot applied_nm must be a moment within the '
                             f'limits, got {brief(applied)}', 'snapshot')
        pending = snapshot.get('pending')
        if not isinstance(pending, list) or len(pending) > 10_000:
            raise InputError(f'actuator snapshot pending must be a list, got {brief(pending)}',
                             'snapshot')
        current = snapshot.get('current')
        self.reset()
        self.applied_nm = float(applied)
        self._current = None if current is None else item(current, 'current')
        self._pending.extend(item(p, 'pending') for p in pending)
        self._stale_counted = bool(snapshot.get('stale_counted', True))
