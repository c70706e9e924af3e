"""The lockstep closed loop of gear_sim and shimmy_damper, in one process and without DDS.

:class:`LockstepLoop` runs the protocol of the node pair period by period: the plant runs
a period and publishes its messages; when they include the sample the damper answers
(``answer``: 'imu', 'yaw_encoder' or 'gear_states'), the damper decodes it from its bytes
and computes its command, and the plant takes that command before the next period, as the
node takes it in lockstep (logged at the stamp of the period just run). So it gives the
same trajectory, messages and commands as the two processes in lockstep over DDS: a
reference for tests and benchmarks, and the way to run a closed loop offline.
"""

import dataclasses
from typing import Callable, List, Optional, Tuple

import numpy as np

from shimmy_ros.core.control.damper import YawRateDamper
from shimmy_ros.core.errors import InputError
from shimmy_ros.core.formats import fixed_layout as fl
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.inputs import (
    command_from_cdr, joint_velocity_from_cdr, yaw_rate_from_imu_cdr)
from shimmy_ros.core.physics.model import State
from shimmy_ros.core.run import stepper
from shimmy_ros.core.run.session import GearSession

#: What each answerable sample is, and how its yaw rate is read from its bytes.
ANSWERS = ('imu', 'yaw_encoder', 'gear_states')


def measured_rate(key: str, data: bytes) -> Tuple[int, float]:
    """(stamp, yaw rate) a damper reads from a message of topic ``key`` (its bytes)."""
    if key == 'imu':
        return yaw_rate_from_imu_cdr(data)
    if key in ('yaw_encoder', 'gear_states'):
        return joint_velocity_from_cdr(data, 'psi')
    raise InputError(f'a damper cannot read {key!r}', 'measurement_unknown')


def command_message(stamp_ns: int, torque_nm: float) -> bytes:
    """An actuator command as the damper publishes it (WrenchStamped in the strut frame)."""
    return fl.WrenchEncoder(msgs.STRUT_FRAME).encode(stamp_ns, (0.0, 0.0, 0.0),
                                                     (0.0, 0.0, float(torque_nm)))


@dataclasses.dataclass
class LoopHistory:
    """What a closed-loop run did, one row per period."""

    time_s: List[float] = dataclasses.field(default_factory=list)
    speed_m_s: List[float] = dataclasses.field(default_factory=list)
    psi_rad: List[float] = dataclasses.field(default_factory=list)
    applied_nm: List[float] = dataclasses.field(default_factory=list)
    commands: List[Tuple[int, bytes]] = dataclasses.field(default_factory=list)

    def arrays(self):
        """(time, speed, psi, applied moment) as arrays."""
        return (np.array(self.time_s), np.array(self.speed_m_s), np.array(self.psi_rad),
                np.array(self.applied_nm))


class LockstepLoop:
    """A session with an actuator, and a damper answering one of its samples."""

    def __init__(self, session: GearSession, damper: YawRateDamper, answer: str = 'imu',
                 epoch_ns: int = 0,
                 write: Optional[Callable[[str, int, bytes], None]] = None):
        if session.actuator is None:
            raise InputError('a closed loop needs the actuator (actuator.enabled)',
                             'parameter')
        if answer not in ANSWERS:
            raise InputError(f'answer must be one of {", ".join(ANSWERS)}, got {answer!r}',
                             'parameter')
        if answer != 'gear_states' and answer not in session.rig.keys():
            raise InputError(f'the damper answers {answer}, which the run does not publish',
                             'parameter')
        self.session = session
        self.damper = damper
        self.answer = answer
        self.epoch_ns = int(epoch_ns)
        self.write = write
        self.history = LoopHistory()
        self._states = fl.JointStateEncoder()
        self._wrench = fl.WrenchEncoder()
        self._clock = fl.ClockEncoder()
        self.clock = False              # also write /clock each period (as the node does)
        #: Called with the stamp before each period when the scenario started or ended
        #: events in it (RunEngine.write_fault_events); None: they are dropped.
        self.fault_sink: Optional[Callable[[int], None]] = None
        self.tf = None                  # a RunTf: also write /tf (as the node does)
        self._max_command = session.actuator.limits.max_command_nm

    def stamp_ns(self) -> int:
        """Stamp of the period just run."""
        return self.epoch_ns + int(round(self.session.sim.time_s * 1e9))

    def run(self, n_periods: int) -> int:
        """Run up to n periods (fewer if the gear diverges); returns the periods run."""
        s = self.session
        h = self.history
        for done in range(n_periods):
            before = self.stamp_ns()
            values = s.step_period()
            if s.fault_events:
                if self.fault_sink is not None:
                    self.fault_sink(before)
                else:
                    s.take_fault_events()
            if values is None:
                return done
            stamp = self.stamp_ns()
            v = values.tolist()
            out = [('gear_states', self._states.encode(stamp, v[stepper.POSITION],
                                                       v[stepper.VELOCITY])),
                   ('tire_wrench', self._wrench.encode(stamp, v[stepper.FORCE],
                                                       v[stepper.TORQUE]))]
            if self.clock:
                out.append(('clock', self._clock.encode(stamp)))
            out.extend(s.rig_messages(stamp))
            if self.tf is not None:
                out.extend(self.tf.messages(stamp, v[stepper.POSITION]))
            if self.write is not None:
                for key, data in out:
                    self.write(key, stamp, data)
            h.time_s.append(s.sim.time_s)
            h.speed_m_s.append(float(s._speeds[-1]))
            h.psi_rad.append(float(s.sim.state[State.PSI]))
            h.applied_nm.append(v[stepper.APPLIED_MOMENT])
            for key, data in out:
                if key != self.answer:
                    continue
                sample_stamp, rate = measured_rate(key, data)
                try:
                    torque = self.damper.command(rate)
                except InputError:          # the damper node answers no such sample either
                    continue
                command = command_message(sample_stamp, torque)
                h.commands.append((stamp, command))
                if self.write is not None:
                    self.write('actuator_command', stamp, command)
                s.command(command_from_cdr(command, self._max_command)[1])
        return n_periods
