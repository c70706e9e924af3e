"""A kinematic tree (links and joints, as URDF has them) and its forward kinematics.

A joint's transform, parent to child, is what robot_state_publisher computes from a URDF:
the joint's origin (``xyz``, then ``rpy`` as fixed-axis roll, pitch, yaw) followed by its
motion, a rotation by q about ``axis`` (revolute, continuous) or a translation by q along it
(prismatic). Rotations are unit quaternions (x, y, z, w), as geometry_msgs carries them.
"""

import dataclasses
import math
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

Vector = Tuple[float, float, float]
Quaternion = Tuple[float, float, float, float]
#: Joint kinds of a URDF this module handles.
KINDS = ('fixed', 'revolute', 'continuous', 'prismatic')


@dataclasses.dataclass(frozen=True)
class Visual:
    """Simple visual geometry, placed at ``xyz``/``rpy`` in its link, with a colour name.

    ``shape``: 'cylinder' (size: radius, length along z), 'box' (x, y, z) or 'sphere'
    (radius,).
    """

    shape: str
    size: Tuple[float, ...]
    xyz: Vector = (0.0, 0.0, 0.0)
    rpy: Vector = (0.0, 0.0, 0.0)
    colour: str = 'grey'


@dataclasses.dataclass(frozen=True)
class Inertial:
    """Mass (kg) at ``com`` (m, in the link), inertia about the centre of mass (kg m^2)."""

    mass: float
    com: Vector
    ixx: float
    iyy: float
    izz: float


@dataclasses.dataclass(frozen=True)
class Link:
    """A link: a frame, with optional inertial and visual geometry."""

    name: str
    inertial: Optional[Inertial] = None
    visuals: Tuple[Visual, ...] = ()


@dataclasses.dataclass(frozen=True)
class Joint:
    """A joint from ``parent`` to ``child`` (see the module docstring); limits in SI."""

    name: str
    kind: str
    parent: str
    child: str
    xyz: Vector = (0.0, 0.0, 0.0)
    rpy: Vector = (0.0, 0.0, 0.0)
    axis: Vector = (1.0, 0.0, 0.0)
    lower: float = 0.0
    upper: float = 0.0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f'joint {self.name!r}: kind {self.kind!r} is not one of {KINDS}')
        if self.kind != 'fixed' and not math.isclose(math.hypot(*self.axis), 1.0):
            raise ValueError(f'joint {self.name!r}: axis {self.axis} is not a unit vector')


def quaternion_from_rpy(roll: float, pitch: float, yaw: float) -> Quaternion:
    """The quaternion of URDF's rpy: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def multiply(a: Quaternion, b: Quaternion) -> Quaternion:
    """The Hamilton product a b (rotation b first, then a)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def rotate(q: Quaternion, v: Sequence[float]) -> Vector:
    """The vector v rotated by the unit quaternion q."""
    x, y, z, w = q
    vx, vy, vz = v
    # t = 2 q_vec x v; v' = v + w t + q_vec x t
    tx, ty, tz = 2 * (y * vz - z * vy), 2 * (z * vx - x * vz), 2 * (x * vy - y * vx)
    return (vx + w * tx + y * tz - z * ty, vy + w * ty + z * tx - x * tz,
            vz + w * tz + x * ty - y * tx)


class Tree:
    """Links and joints of one robot, checked to form a tree from one root."""

    def __init__(self, name: str, links: Sequence[Link], joints: Sequence[Joint]):
        self.name = name
        self.links = tuple(links)
        self.joints = tuple(joints)
        names = [link.name for link in self.links]
        if len(set(names)) != len(names):
            raise ValueError(f'{name}: duplicate link names')
        children = [j.child for j in self.joints]
        if len(set(children)) != len(children):
            raise ValueError(f'{name}: a link has two parent joints')
        for j in self.joints:
            if j.parent not in names or j.child not in names:
                raise ValueError(f'{name}: joint {j.name!r} names an unknown link')
        roots = [n for n in names if n not in children]
        if len(roots) != 1:
            raise ValueError(f'{name}: expected one root link, found {roots}')
        self.root = roots[0]
        self._origins = {j.name: (j.xyz, quaternion_from_rpy(*j.rpy)) for j in self.joints}

    @property
    def moving_joints(self) -> Tuple[Joint, ...]:
        """The joints that are not fixed, in declaration order."""
        return tuple(j for j in self.joints if j.kind != 'fixed')

    @property
    def fixed_joints(self) -> Tuple[Joint, ...]:
        """The fixed joints, in declaration order."""
        return tuple(j for j in self.joints if j.kind == 'fixed')

    def joint_transform(self, joint: Joint, q: float = 0.0) -> Tuple[Vector, Quaternion]:
        """(translation, rotation) of ``joint``'s child in its parent at position q."""
        xyz, rot = self._origins[joint.name]
        if joint.kind in ('revolute', 'continuous'):
            s = math.sin(q / 2)
            rot = multiply(rot, (joint.axis[0] * s, joint.axis[1] * s, joint.axis[2] * s,
                                 math.cos(q / 2)))
        elif joint.kind == 'prismatic':
            d = rotate(rot, joint.axis)
            xyz = (xyz[0] + q * d[0], xyz[1] + q * d[1], xyz[2] + q * d[2])
        return xyz, rot

    def joint_transforms(self, joint: Joint, q: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """(N x 3 translations, N x 4 rotations) of ``joint`` at N positions (vectorised)."""
        q = np.asarray(q, dtype=float)
        xyz, rot = self._origins[joint.name]
        t = np.empty((q.size, 3))
        r = np.empty((q.size, 4))
        t[:] = xyz
        r[:] = rot
        if joint.kind in ('revolute', 'continuous'):
            s, c = np.sin(q / 2), np.cos(q / 2)
            ax, ay, az = joint.axis
            bx, by, bz, bw = ax * s, ay * s, az * s, c
            x, y, z, w = rot
            r[:, 0] = w * bx + x * bw + y * bz - z * by
            r[:, 1] = w * by - x * bz + y * bw + z * bx
            r[:, 2] = w * bz + x * by - y * bx + z * bw
            r[:, 3] = w * bw - x * bx - y * by - z * bz
        elif joint.kind == 'prismatic':
            t += np.outer(q, rotate(rot, joint.axis))
        return t, r

    def forward(self, positions: Mapping[str, float]) -> Dict[str, Tuple[Vector, Quaternion]]:
        """Every link's (translation, rotation) in the root frame at the joint positions.

        A moving joint missing from ``positions`` is at 0.
        """
        by_child = {j.child: j for j in self.joints}
        poses: Dict[str, Tuple[Vector, Quaternion]] = {
            self.root: ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))}

        def pose(link: str):
            if link not in poses:
                joint = by_child[link]
                pt, pr = pose(joint.parent)
                t, r = self.joint_transform(joint, float(positions.get(joint.name, 0.0)))
                d = rotate(pr, t)
                poses[link] = ((pt[0] + d[0], pt[1] + d[1], pt[2] + d[2]), multiply(pr, r))
            return poses[link]
        for link in self.links:
            pose(link.name)
        return poses

    def frames(self) -> List[str]:
        """Every link (frame) name."""
        return [link.name for link in self.links]
