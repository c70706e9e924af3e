"""The geometry of the 5-DOF nose gear (dsj2023) as a kinematic tree, and the runway frame.

Frames follow REP-103 (x forward, y left, z up) and the package's messages. ``base_link`` is
the airframe at its static position with its origin at the strut attachment. The tree:

* ``z_s`` (prismatic, z): ``base_link`` -> ``nose_gear``, the sprung attachment (the frame
  of ``gear_states``), moved by the strut's vertical displacement z_s;
* ``z_t`` (prismatic, z): ``base_link`` -> ``nose_gear_unsprung``, at the lateral-bending
  pivot, l_g above the wheel centre (B - l_g below the attachment, B being the vertical arm
  from the wheel centre to the attachment, paper section 3), moved by z_t;
* ``delta`` (revolute, x): the lateral bending at the pivot -> ``nose_gear_leg``;
* ``strut_rake`` (fixed): pitch by -tau -> ``nose_gear_strut``, z along the strut axis, up,
  its top aft (the frame of the actuator's moment);
* ``psi`` (revolute, z of the strut): the shimmy angle -> ``nose_gear_fork``;
* ``axle`` (fixed) -> ``nose_gear_axle`` at the wheel centre: e aft of the strut axis
  (perpendicular to it, the caster length), A to the left, l_g vertically below the pivot,
  pitched back by tau so the axle frame is level at rest; ``imu`` (fixed) ->
  ``nose_gear_imu`` at the same point, axes of the fork (z along the strut);
* ``wheel`` (continuous, y): the wheel spin s / R -> ``nose_gear_wheel``;
* ``tire_contact`` (fixed) -> ``nose_gear_contact_patch``, R below the wheel centre in the
  axle frame, then ``lambda`` (prismatic, y): the tire's lateral deflection ->
  ``nose_gear_contact`` (the frame of ``tire_wrench``).

At rest the contact patch lies e_eff = e cos tau + (R + e sin tau) tan tau behind the point
where the strut axis meets the ground (eq 13). ``runway`` -> ``base_link`` (published by the
node with /tf, not a URDF joint) puts the contact patch at rest at x = s, the distance run,
and on the runway surface z = 0. Masses and inertias are the model's: the sprung mass
M_s on ``nose_gear``, the unsprung mass M_u and the wheel's polar inertia I_pw on the wheel,
the yaw inertia I_z about the strut axis on the fork, the bending inertia I_x about the
pivot's x axis on the leg. The tire's width (not a model parameter) is drawn as 0.7 R (a
5.00-5 tire: 0.127 m wide, 0.18 m radius).
"""

import dataclasses
import math
from typing import Mapping, Tuple

from shimmy_ros.core.geometry.tree import Inertial, Joint, Link, Quaternion, Tree, Vector
from shimmy_ros.core.geometry.tree import Visual

#: The joint names of gear_states (messages.JOINT_NAMES), the URDF's moving joints.
GEAR_JOINTS = ('psi', 'delta', 'z_t', 'z_s', 'lambda', 'wheel')
GROUND_FRAME = 'runway'
ROOT_FRAME = 'base_link'
#: Tire width drawn, as a fraction of the wheel radius (see the module docstring).
TIRE_WIDTH_PER_RADIUS = 0.7
#: A small mass for links the model gives no mass of their own (kg).
_SMALL_MASS = 1e-3


@dataclasses.dataclass(frozen=True)
class GearModel:
    """A gear's kinematic tree, its gear_states joints and its place on the runway."""

    tree: Tree
    joint_names: Tuple[str, ...]
    #: Height of the root frame's origin above the runway surface at rest, m.
    root_height_m: float
    #: x of the contact patch at rest in the root frame, m.
    contact_x_m: float
    ground_frame: str = GROUND_FRAME

    def ground_transform(self, distance_m: float) -> Tuple[Vector, Quaternion]:
        """(translation, rotation) of the root frame in the ground frame after s metres."""
        return ((distance_m - self.contact_x_m, 0.0, self.root_height_m), (0.0, 0.0, 0.0, 1.0))


def strut_length_m(values: Mapping[str, float]) -> float:
    """Length along the strut axis from the pivot to the foot of the axle's normal, m."""
    tau, e, lg = values['rake_angle_rad'], values['caster_length_m'], values['gear_length_m']
    return (lg - e * math.sin(tau)) / math.cos(tau)


def dsj2023_gear(values: Mapping[str, float], name: str = 'shimmy_nose_gear') -> GearModel:
    """The :class:`GearModel` of a dsj2023 gear's parameter values (SI, see the docstring)."""
    radius = values['wheel_radius_m']
    e = values['caster_length_m']
    tau = values['rake_angle_rad']
    lg = values['gear_length_m']
    arm_b = values['attachment_vertical_arm_m']
    arm_a = values['attachment_lateral_arm_m']
    length = strut_length_m(values)
    width = TIRE_WIDTH_PER_RADIUS * radius
    sprung = values['nose_gear_load_fraction'] * values['aircraft_mass_kg']
    unsprung = values['unsprung_mass_kg']
    i_pw, i_z, i_x = (values['wheel_polar_inertia_kg_m2'], values['yaw_inertia_kg_m2'],
                      values['bending_inertia_kg_m2'])
    strut_r = max(0.08 * radius, 0.01)
    upper = max(arm_b - lg, 0.0) + 0.3 * length
    pivot_z = -(arm_b - lg)
    small = _SMALL_MASS
    links = [
        Link(ROOT_FRAME),
        Link('nose_gear', Inertial(sprung, (0.0, 0.0, 0.0), small, small, small),
             (Visual('cylinder', (1.3 * strut_r, upper), (0.0, 0.0, -upper / 2), colour='grey'),
              Visual('box', (0.3, 0.3, 0.04), (0.0, 0.0, 0.02), colour='blue'))),
        Link('nose_gear_unsprung'),
        Link('nose_gear_leg', Inertial(small, (0.0, 0.0, 0.0), i_x, small, small)),
        Link('nose_gear_strut'),
        Link('nose_gear_fork', Inertial(small, (0.0, 0.0, 0.0), small, small, i_z),
             (Visual('cylinder', (strut_r, length), (0.0, 0.0, -length / 2), colour='steel'),
              Visual('cylinder', (0.7 * strut_r, e + strut_r), (-e / 2, arm_a / 2, -length),
                     (0.0, math.pi / 2, 0.0), 'steel'))),
        Link('nose_gear_axle'),
        Link('nose_gear_imu', visuals=(Visual('box', (0.03, 0.03, 0.02), colour='red'),)),
        Link('nose_gear_wheel', Inertial(unsprung, (0.0, 0.0, 0.0), i_pw / 2, i_pw, i_pw / 2),
             (Visual('cylinder', (radius, 0.6 * width), rpy=(math.pi / 2, 0.0, 0.0),
                     colour='dark'),
              Visual('cylinder', (radius - 0.15 * width, width), rpy=(math.pi / 2, 0.0, 0.0),
                     colour='dark'),
              Visual('cylinder', (0.55 * radius, 0.62 * width), rpy=(math.pi / 2, 0.0, 0.0),
                     colour='grey'),
              Visual('box', (0.9 * radius, 0.63 * width, 0.05 * radius), colour='steel'))),
        Link('nose_gear_contact_patch'),
        Link('nose_gear_contact', visuals=(
            Visual('box', (values['contact_patch_length_m'] * 2, width, 0.004),
                   colour='red'),)),
    ]
    big = math.pi / 2
    joints = [
        Joint('z_s', 'prismatic', ROOT_FRAME, 'nose_gear', axis=(0.0, 0.0, 1.0),
              lower=-arm_b, upper=arm_b),
        Joint('z_t', 'prismatic', ROOT_FRAME, 'nose_gear_unsprung', (0.0, 0.0, pivot_z),
              axis=(0.0, 0.0, 1.0), lower=-arm_b, upper=arm_b),
        Joint('delta', 'revolute', 'nose_gear_unsprung', 'nose_gear_leg',
              axis=(1.0, 0.0, 0.0), lower=-big / 3, upper=big / 3),
        Joint('strut_rake', 'fixed', 'nose_gear_leg', 'nose_gear_strut', rpy=(0.0, -tau, 0.0)),
        Joint('psi', 'revolute', 'nose_gear_strut', 'nose_gear_fork', axis=(0.0, 0.0, 1.0),
              lower=-big, upper=big),
        Joint('axle', 'fixed', 'nose_gear_fork', 'nose_gear_axle', (-e, arm_a, -length),
              (0.0, tau, 0.0)),
        Joint('imu', 'fixed', 'nose_gear_fork', 'nose_gear_imu', (-e, arm_a, -length)),
        Joint('wheel', 'continuous', 'nose_gear_axle', 'nose_gear_wheel',
              axis=(0.0, 1.0, 0.0)),
        Joint('tire_contact', 'fixed', 'nose_gear_axle', 'nose_gear_contact_patch',
              (0.0, 0.0, -radius)),
        Joint('lambda', 'prismatic', 'nose_gear_contact_patch', 'nose_gear_contact',
              axis=(0.0, 1.0, 0.0), lower=-radius, upper=radius),
    ]
    tree = Tree(name, links, joints)
    contact_x = length * math.sin(tau) - e * math.cos(tau)
    return GearModel(tree, GEAR_JOINTS, arm_b + radius, contact_x)
