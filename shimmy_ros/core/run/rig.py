"""The rig around a gear run: its actuator and its sensors, as a session uses them.

:class:`Rig` joins the actuator (commands -> the moment over each model step) and the
sensors (states -> encoded sensor messages) of :mod:`~shimmy_ros.core.control` with the
run's settings, and encodes what the rig publishes each period: ``actuator/applied`` (the
moment applied over the period's last step) and the sensor messages that are due. The node,
an offline run and a replay call the same methods, so their messages are the same bytes.
"""

from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from shimmy_ros.core.control.actuator import Actuator, ActuatorLimits
from shimmy_ros.core.control.sensors import SensorSuite
from shimmy_ros.core.errors import InputError
from shimmy_ros.core.formats import fixed_layout as fl
from shimmy_ros.core.formats import messages as msgs


class Rig:
    """Actuator and sensors of one run (either may be None; see the module docstring)."""

    def __init__(self, actuator: Optional[Actuator], sensors: Optional[SensorSuite]):
        self.actuator = actuator
        self.sensors = sensors
        self._applied = fl.wrench_layout(msgs.STRUT_FRAME) if actuator is not None else None

    @classmethod
    def from_settings(cls, settings: Dict[str, Any], dt_s: float,
                      period_s: float) -> Optional['Rig']:
        """The rig the run settings enable (``actuator.*``, ``sensors.*``), or None."""
        actuator = (Actuator(ActuatorLimits.from_settings(settings), dt_s)
                    if settings['actuator.enabled'] else None)
        sensors = SensorSuite.from_settings(settings, period_s)
        if not sensors.enabled:
            sensors = None
        if actuator is None and sensors is None:
            return None
        return cls(actuator, sensors)

    def keys(self) -> Tuple[str, ...]:
        """Topic keys of what the rig publishes."""
        return (('actuator_applied',) if self.actuator is not None else ()) + (
            self.sensors.keys() if self.sensors is not None else ())

    def messages(self, periods: np.ndarray, stamps_ns: np.ndarray, psi: np.ndarray,
                 psi_dot: np.ndarray, axle_acceleration: np.ndarray, applied_nm: np.ndarray
                 ) -> List[Tuple[str, int, bytes]]:
        """The rig's messages of these completed periods: (key, i, data).

        data goes out at the end of periods[i]; per period the applied moment comes first,
        then the sensors.
        """
        out: List[Tuple[str, int, bytes]] = []
        if self.actuator is not None:
            n = len(periods)
            torque = np.zeros((n, 3))
            torque[:, 2] = applied_nm
            rows = self._applied.encode_many(stamp_ns=np.asarray(stamps_ns, dtype=np.int64),
                                             force=np.zeros((n, 3)), torque=torque)
            out.extend(('actuator_applied', i, data)
                       for i, data in enumerate(self._applied.messages(rows)))
        if self.sensors is not None:
            out.extend(self.sensors.after_periods(periods, stamps_ns, psi, psi_dot,
                                                  axle_acceleration))
            out.sort(key=lambda item: item[1])        # stable: applied first in its period
        return out

    def snapshot(self) -> Dict[str, Any]:
        """What a replay needs to continue from here (JSON-ready)."""
        snap: Dict[str, Any] = {}
        if self.actuator is not None:
            snap['actuator'] = self.actuator.snapshot()
        if self.sensors is not None:
            snap['sensors'] = self.sensors.snapshot()
        return snap

    def restore(self, snapshot: Dict[str, Any]) -> None:
        """Continue from a :meth:`snapshot` (checked: a bad one raises InputError)."""
        if not isinstance(snapshot, dict):
            raise InputError('rig snapshot must be a mapping', 'snapshot')
        for key, part in (('actuator', self.actuator), ('sensors', self.sensors)):
            if part is None:
                continue
            value = snapshot.get(key)
            if not isinstance(value, dict):
                raise InputError(f'rig snapshot has no {key} mapping', 'snapshot')
            part.restore(value)
