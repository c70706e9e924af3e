"""The gear's visualisation markers (visualization_msgs/MarkerArray as a dict; no ROS here).

Three markers, all stamped with the states' stamp:

* ``tire_force`` (ARROW, frame ``nose_gear_contact``): the lateral tire force F_R from the
  contact patch, along y, ``force_scale_m_per_n`` metres per newton;
* ``contact_trace`` (LINE_STRIP, frame ``runway``): the last ``trace_points`` positions of
  the contact patch on the runway (forward kinematics of gear_states);
* ``runway_profile`` (LINE_STRIP, frame ``runway``): the runway elevation q(s) at y = 0
  from PROFILE_BEHIND_M behind the gear to PROFILE_AHEAD_M ahead, at most PROFILE_POINTS.
"""

import collections
from typing import Any, Dict, Optional, Sequence

import numpy as np

from shimmy_ros.core.formats.cdr import Codec, MessageLibrary
from shimmy_ros.core.geometry.gear import GearModel

MARKER_ARRAY = 'visualization_msgs/msg/MarkerArray'
ARROW, LINE_STRIP = 0, 4
PROFILE_BEHIND_M = 10.0
PROFILE_AHEAD_M = 30.0
PROFILE_POINTS = 400
_CONTACT = 'nose_gear_contact'


def empty_message(codec: Codec) -> Dict[str, Any]:
    """A message of ``codec``'s type with every field zero, empty or False."""
    out = {}
    for name, kind, char, _, count in codec.fields:
        if count == -1:                              # a sequence
            out[name] = []
            continue
        if isinstance(kind, Codec):
            one = empty_message(kind)
        elif kind == 'string':
            one = ''
        else:
            one = False if char == '?' else 0
        out[name] = one if count is None else [one] * count
    return out


class MarkerMaker:
    """The MarkerArray of one period (see the module docstring)."""

    def __init__(self, gear: GearModel, wheel_radius_m: Optional[float],
                 force_scale_m_per_n: float, trace_points: int,
                 library: MessageLibrary = None):
        self.gear = gear
        # (None: a plant without a wheel radius; no wheel joint, the distance stays 0)
        self.wheel_radius_m = 0.0 if wheel_radius_m is None else float(wheel_radius_m)
        self.scale = float(force_scale_m_per_n)
        self.trace = collections.deque(maxlen=int(trace_points))
        self.codec = (library or MessageLibrary()).codec(MARKER_ARRAY)
        marker_codec = {f[0]: f[1] for f in self.codec.fields}['markers']
        self._blank = empty_message(marker_codec)

    def _marker(self, stamp_ns: int, frame: str, ns: str, kind: int, colour, width: float,
                points) -> dict:
        m = dict(self._blank)
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
        m['header'] = {'stamp': {'sec': sec, 'nanosec': nanosec}, 'frame_id': frame}
        m['ns'], m['id'], m['type'] = ns, 0, kind
        m['pose'] = {'position': {'x': 0.0, 'y': 0.0, 'z': 0.0},
                     'orientation': {'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}}
        m['scale'] = ({'x': width, 'y': 2 * width, 'z': 2 * width} if kind == ARROW
                      else {'x': width, 'y': 0.0, 'z': 0.0})
        m['color'] = dict(zip(('r', 'g', 'b', 'a'), colour))
        m['points'] = [{'x': float(x), 'y': float(y), 'z': float(z)} for x, y, z in points]
        return m

    def contact_on_runway(self, positions: Sequence[float]):
        """(x, y, z) of the contact frame in the runway frame at these joint positions."""
        named = dict(zip(self.gear.joint_names, positions))
        (cx, cy, cz), _ = self.gear.tree.forward(named)[_CONTACT]
        (gx, gy, gz), _ = self.gear.ground_transform(named.get('wheel', 0.0)
                                                     * self.wheel_radius_m)
        return cx + gx, cy + gy, cz + gz

    def message(self, stamp_ns: int, positions: Sequence[float], lateral_force_n: float,
                profile_s: np.ndarray, profile_z: np.ndarray) -> dict:
        """The MarkerArray at this period (the trace grows by this period's contact point)."""
        contact = self.contact_on_runway(positions)
        self.trace.append(contact)
        named = dict(zip(self.gear.joint_names, positions))
        s = float(named.get('wheel', 0.0)) * self.wheel_radius_m
        lo, hi = s - PROFILE_BEHIND_M, s + PROFILE_AHEAD_M
        grid = np.linspace(lo, hi, PROFILE_POINTS)
        z = np.interp(grid, profile_s, profile_z)
        force = float(lateral_force_n) * self.scale if np.isfinite(lateral_force_n) else 0.0
        return {'markers': [
            self._marker(stamp_ns, _CONTACT, 'tire_force', ARROW, (0.9, 0.1, 0.1, 1.0), 0.01,
                         [(0.0, 0.0, 0.0), (0.0, force, 0.0)]),
            self._marker(stamp_ns, self.gear.ground_frame, 'contact_trace', LINE_STRIP,
                         (0.1, 0.3, 0.9, 1.0), 0.004, list(self.trace)),
            self._marker(stamp_ns, self.gear.ground_frame, 'runway_profile', LINE_STRIP,
                         (0.3, 0.3, 0.3, 1.0), 0.01, zip(grid, np.zeros_like(grid), z)),
        ]}

    def encode(self, *args) -> bytes:
        """:meth:`message`, as CDR bytes."""
        return self.codec.encode(self.message(*args))
