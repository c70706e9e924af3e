"""/tf, /tf_static and /robot_description of a gear run, as CDR bytes (no ROS here).

What robot_state_publisher would publish from the gear's URDF and ``gear_states``: one
``tf2_msgs/TFMessage`` on /tf_static with every fixed joint, and one on /tf per period
(or at a chosen rate) with every moving joint at the period's joint positions, all stamped
with the states' stamp; gear_sim adds ``runway`` -> ``base_link`` (the distance run) to the
/tf message. The /tf message always has the same layout: :class:`TfEncoder` encodes it
into a buffer made once, writing only the stamps and the numbers (the bytes equal the
general codec's, checked when it is built), with the same scalar arithmetic in the node
and in offline runs, so a re-simulation reproduces /tf byte for byte.
"""

import struct
from typing import List, Optional, Sequence, Tuple

from shimmy_ros.core.errors import ParameterError
from shimmy_ros.core.formats.cdr import CdrError, DefinitionError, MessageLibrary
from shimmy_ros.core.geometry.gear import GearModel
from shimmy_ros.core.geometry.tree import Joint
from shimmy_ros.core.geometry.urdf import urdf_text

TF_MESSAGE = 'tf2_msgs/msg/TFMessage'
NS_PER_S = 1_000_000_000


def _transform(stamp_ns: int, parent: str, child: str, xyz, quat) -> dict:
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return {'header': {'stamp': {'sec': sec, 'nanosec': nanosec}, 'frame_id': parent},
            'child_frame_id': child,
            'transform': {'translation': dict(zip('xyz', map(float, xyz))),
                          'rotation': dict(zip('xyzw', map(float, quat)))}}


def robot_description(gear: GearModel, comment: str = '') -> dict:
    """The std_msgs/String of /robot_description: the gear's URDF."""
    return {'data': urdf_text(gear.tree, comment)}


def static_message(gear: GearModel, stamp_ns: int) -> dict:
    """The /tf_static TFMessage: every fixed joint of the gear's tree."""
    tree = gear.tree
    return {'transforms': [_transform(stamp_ns, j.parent, j.child, *tree.joint_transform(j))
                           for j in tree.fixed_joints]}


class TfEncoder:
    """The gear's /tf message at given joint positions, encoded into a reusable buffer.

    ``positions`` are gear_states' positions, in ``gear.joint_names`` order; the first
    transform is ``runway`` -> ``base_link``, from the wheel joint (s = wheel R).
    """

    def __init__(self, gear: GearModel, library: Optional[MessageLibrary] = None,
                 wheel_radius_m: float = 1.0):
        self.gear = gear
        tree = gear.tree
        by_name = {j.name: j for j in tree.joints}
        missing = [n for n in gear.joint_names if n not in by_name]
        if missing:
            raise DefinitionError(f'{tree.name}: no joint named {missing[0]!r}')
        self._joints: List[Joint] = [by_name[n] for n in gear.joint_names]
        self._wheel = list(gear.joint_names).index('wheel') if 'wheel' in gear.joint_names \
            else None
        self.wheel_radius_m = float(wheel_radius_m)
        self.codec = (library or MessageLibrary()).codec(TF_MESSAGE)
        self.frames = [(gear.ground_frame, tree.root)] + [(j.parent, j.child)
                                                          for j in self._joints]
        self._offsets = self._find_offsets()
        self.buffer = bytearray(self.codec.encode(self._message(0, self._probe(0.0))))
        self._stamp = struct.Struct('<iI')
        self._numbers = struct.Struct('<7d')
        check = self._probe(1.0)
        expected = self.codec.encode(self._message(7 * NS_PER_S + 11, check))
        if self._encode_numbers(7 * NS_PER_S + 11, check) != expected:
            raise DefinitionError(f'{TF_MESSAGE}: the installed definition does not have the '
                                  f'layout this package encodes')

    @property
    def size(self) -> int:
        """Bytes of one /tf message."""
        return len(self.buffer)

    def _probe(self, base: float) -> List[Tuple[float, ...]]:
        return [tuple(base + 1000.0 * (k + 1) + i for i in range(7))
                for k in range(len(self.frames))]

    def _message(self, stamp_ns: int, numbers) -> dict:
        return {'transforms': [_transform(stamp_ns, parent, child, n[:3], n[3:])
                               for (parent, child), n in zip(self.frames, numbers)]}

    def _find_offsets(self) -> List[Tuple[int, int]]:
        """(stamp offset, numbers offset) of each transform, located with marker values."""
        numbers = self._probe(0.5)
        data = self.codec.encode(self._message(0, numbers))
        offsets = []
        start = 0
        for n in numbers:
            at = data.find(struct.pack('<7d', *n), start)
            if at < 0:
                raise DefinitionError(f'{TF_MESSAGE}: transform numbers not found in the CDR')
            # the header stamp: the 8 bytes after the previous transform's end (aligned 4)
            offsets.append(at)
            start = at + 56
        stamps = []
        for k, at in enumerate(offsets):
            stamp_at = 8 if k == 0 else offsets[k - 1] + 56
            stamps.append(stamp_at + (-(stamp_at - 4) % 4))
        return list(zip(stamps, offsets))

    def _encode_numbers(self, stamp_ns: int, numbers: Sequence[Sequence[float]]) -> bytes:
        sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
        buf = self.buffer
        try:
            for (stamp_at, at), n in zip(self._offsets, numbers):
                self._stamp.pack_into(buf, stamp_at, sec, nanosec)
                self._numbers.pack_into(buf, at, *n)
        except struct.error:
            raise CdrError(f'stamp {stamp_ns} ns does not fit builtin_interfaces/Time '
                           f'(int32 seconds)') from None
        return bytes(buf)

    def numbers(self, positions: Sequence[float]) -> List[Tuple[float, ...]]:
        """(x, y, z, qx, qy, qz, qw) of each transform at these joint positions."""
        tree = self.gear.tree
        wheel = 0.0 if self._wheel is None else positions[self._wheel]
        xyz, rot = self.gear.ground_transform(wheel * self.wheel_radius_m)
        out = [xyz + rot]
        for joint, q in zip(self._joints, positions):
            xyz, rot = tree.joint_transform(joint, q)
            out.append(tuple(xyz) + tuple(rot))
        return out

    def encode(self, stamp_ns: int, positions: Sequence[float]) -> bytes:
        """The /tf message at ``stamp_ns`` with these gear_states positions."""
        return self._encode_numbers(stamp_ns, self.numbers(positions))

    def message(self, stamp_ns: int, positions: Sequence[float]) -> dict:
        """The same message as a dict (for tests and tools)."""
        return self._message(stamp_ns, self.numbers(positions))


def every_periods(rate_hz: float, period_s: float) -> int:
    """Periods between two messages at ``rate_hz`` (0: every period), at least 1."""
    if rate_hz <= 0.0:
        return 1
    return max(1, int(round(1.0 / (rate_hz * period_s))))


def geometry_or_reason(params):
    """(kinematic tree of a run's gear, None) or (None, why it has none).

    ``params``: dsj2023 values or a PlantGear. None when the plant declares no geometry
    (:meth:`Plant.geometry`) or its values draw none (a wheel that does not fit under the
    strut): the run carries no /robot_description or /tf, and the simulation runs on.
    """
    from shimmy_ros.core import plants
    plant = plants.plant_of(params)
    values = params.values if isinstance(params, plants.PlantGear) else params.to_dict()
    try:
        gear = plant.geometry(values)
    except ParameterError as exc:
        return None, str(exc)
    return gear, (None if gear is not None else f'plant {plant.name!r} declares no geometry')


def geometry_of(params):
    """The kinematic tree of a run's gear, or None (:func:`geometry_or_reason`)."""
    return geometry_or_reason(params)[0]


def wheel_radius_of(params) -> Optional[float]:
    """The wheel radius (m) that turns a run's ``wheel`` joint into distance, or None.

    None for a plant without a wheel radius (:attr:`Plant.wheel_radius`): no ``wheel``
    joint, and ``runway`` -> ``base_link`` stays at the runway's origin.
    """
    from shimmy_ros.core import plants
    name = plants.plant_of(params).wheel_radius
    values = params.values if isinstance(params, plants.PlantGear) else params.to_dict()
    return None if name is None else float(values[name])


class RunTf:
    """A run's /robot_description, /tf_static and /tf bytes: the node's and offline runs'.

    Built from the gear parameters the run starts with (a later parameter change does not
    move the model); :meth:`messages` gives each published period's messages, /tf at
    ``tf.rate_hz``. ``extra_frames``: (parent, child) for frames the run's messages name
    that the tree has not (a renamed IMU frame), attached to the frame they replace by an
    identity transform on /tf_static.
    """

    def __init__(self, params, period_s: float, rate_hz: float,
                 library: Optional[MessageLibrary] = None, extra_frames=()):
        gear, reason = geometry_or_reason(params)
        if gear is None:
            raise DefinitionError(f'{reason}: no URDF or /tf for its runs')
        self.gear = gear
        #: the wheel radius of the ``wheel`` joint (None: the plant has none), m
        self.wheel_radius_m = wheel_radius_of(params)
        library = library or MessageLibrary()
        self.encoder = TfEncoder(gear, library, self.wheel_radius_m or 1.0)
        self.every = every_periods(rate_hz, period_s)
        self.description = library.codec('std_msgs/msg/String').encode(
            robot_description(gear, f'{gear.tree.name}: the URDF gear_sim publishes'))
        self._static_codec = library.codec(TF_MESSAGE)
        frames = set(gear.tree.frames()) | {gear.ground_frame}
        self.extra = [(parent, child) for parent, child in extra_frames
                      if child and child not in frames]
        self.static: Optional[bytes] = None
        self.index = 0

    def static_bytes(self, stamp_ns: int) -> bytes:
        """The /tf_static message, stamped ``stamp_ns`` (made once: the first call's)."""
        if self.static is None:
            message = static_message(self.gear, stamp_ns)
            message['transforms'] += [_transform(stamp_ns, parent, child, (0.0, 0.0, 0.0),
                                                 (0.0, 0.0, 0.0, 1.0))
                                      for parent, child in self.extra]
            self.static = self._static_codec.encode(message)
        return self.static

    def messages(self, stamp_ns: int, positions: Sequence[float]) -> List[Tuple[str, bytes]]:
        """(topic key, bytes) of the next period: the statics with the first, /tf when due.

        Periods are counted from 1 by the calls (every published period calls it once).
        """
        self.index += 1
        out = []
        if self.static is None:
            out += [('robot_description', self.description),
                    ('tf_static', self.static_bytes(stamp_ns))]
        if (self.index - 1) % self.every == 0:
            out.append(('tf', self.encoder.encode(stamp_ns, positions)))
        return out
