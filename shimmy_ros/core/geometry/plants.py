"""The geometry of the other plants (towed_wheel, somieski1997, thota2009 and its variant).

Each plant's tree has the frames of the package's messages (``base_link``, ``nose_gear``,
``nose_gear_strut``, ``nose_gear_imu``, ``nose_gear_contact``) and, as moving joints, exactly
the ``gear_states`` joints of the plant (:meth:`Plant.joint_names
<shimmy_ros.core.plants.base.Plant.joint_names>`), in the dsj2023 tree's conventions
(:mod:`.gear`: REP-103 axes, the strut axis raked aft by tau, the wheel centre the caster
length e aft of it and normal to it, the contact patch R below the wheel centre, so that at
rest the contact lies e_eff = e cos tau + (R + e sin tau) tan tau behind the point where the
strut axis meets the ground). ``base_link``'s origin is the top of the strut, the pivot of
the bending joints; none of these plants has a vertical degree of freedom, so ``nose_gear``
(the frame of ``gear_states``) is fixed to it. The chain:

* ``gear_mount`` (fixed): ``base_link`` -> ``nose_gear``;
* ``delta`` (revolute, x; thota2009 and its variant): lateral bending at the pivot ->
  ``nose_gear_leg``;
* ``beta`` (revolute, -y; thota2009_hopfdata): longitudinal bending at the pivot ->
  ``nose_gear_leg_pitch``, positive beta increasing the rake (the rake seen by the wheel is
  tau + beta, and k_beta beta = F_z L sin(tau + beta) at straight rolling);
* ``strut_rake`` (fixed): pitch by -tau -> ``nose_gear_strut`` (z along the strut, up);
* ``psi`` (revolute, z of the strut) -> ``nose_gear_fork``; ``axle`` and ``imu`` (fixed) ->
  ``nose_gear_axle``, ``nose_gear_imu`` at the wheel centre;
* ``wheel`` (continuous, y; the plants with a wheel radius: s / R) or, without one, the
  fixed ``wheel_hub`` -> ``nose_gear_wheel``;
* ``tire_contact`` (fixed) -> ``nose_gear_contact_patch``; ``lambda`` (prismatic, y), the
  tire's lateral deflection -> ``nose_gear_contact``.

Lengths come from each plant's values where it has them. The Thota gears have a gear length
L (``gear_length_m``, the arm L cos tau of the side force about the lateral-bending axis in
their delta equation): the pivot is drawn L cos tau above the runway, i.e. L along the
strut axis from the pivot to the ground. Where a plant has no length for a body, the
display defaults below are used (they move nothing in the dynamics):

* ``towed_wheel`` has no wheel radius and no swivel height (its values are chosen for the
  analytic check, light nose-wheel order of magnitude): drawn with the shipped dsj2023
  gear's wheel radius, 0.18 m (a 5.00-5 tire), and the swivel axis' top 0.5 m above the
  wheel centre (the dsj2023 gear's attachment arm B);
* ``somieski1997`` has neither (its values are the Dynamical Systems Toolbox's
  ``Matlab/parameterset.m``): drawn with the values the Toolbox's ``Matlab/odefile1.m``
  beside that file uses, R = 0.362 m and a gear length of 2.5 m (as plant
  ``thota2009_hopfdata``), with no rake: the pivot 2.5 m above the runway.

Neither of those two has a wheel joint, so their runs carry no distance: ``runway`` ->
``base_link`` stays at the runway's origin. The tire width (no plant's parameter) is drawn
as 0.7 R, as for dsj2023. Inertias are the plants' own (I_z on the fork, I_x on the leg,
I_y on the pitching leg); the links the plants give no mass get a small one.
"""

import math
from typing import Mapping, Optional, Tuple

from shimmy_ros.core.errors import ParameterError
from shimmy_ros.core.geometry.gear import GearModel, ROOT_FRAME, TIRE_WIDTH_PER_RADIUS
from shimmy_ros.core.geometry.tree import Inertial, Joint, Link, Tree, Visual

#: towed_wheel's display defaults (see the module docstring), m.
TOWED_WHEEL_RADIUS_M = 0.18
TOWED_WHEEL_SWIVEL_ABOVE_AXLE_M = 0.5
#: somieski1997's display defaults (Toolbox Matlab/odefile1.m: R in eeff, hlg), m.
SOMIESKI_WHEEL_RADIUS_M = 0.362
SOMIESKI_GEAR_LENGTH_M = 2.5
_SMALL_MASS = 1e-3


def _inertial(ixx: float = _SMALL_MASS, iyy: float = _SMALL_MASS,
              izz: float = _SMALL_MASS) -> Inertial:
    return Inertial(_SMALL_MASS, (0.0, 0.0, 0.0), ixx, iyy, izz)


def raked_gear(name: str, joint_names: Tuple[str, ...], *, rake_rad: float, caster_m: float,
               wheel_radius_m: float, pivot_height_m: float, contact_half_length_m: float,
               yaw_inertia: float, lateral_inertia: Optional[float] = None,
               longitudinal_inertia: Optional[float] = None,
               height_from: str = 'the display default') -> GearModel:
    """The tree of the module docstring, SI units; ParameterError if the wheel cannot fit.

    ``pivot_height_m``: the pivot (``base_link``) above the runway at rest (``height_from``:
    what it is made of, for the error). The joints ``delta``, ``beta`` and ``wheel`` are
    moving joints when named in ``joint_names``.
    """
    tau, e, radius = rake_rad, caster_m, wheel_radius_m
    above_axle = pivot_height_m - radius            # pivot to wheel centre, vertically
    length = (above_axle - e * math.sin(tau)) / math.cos(tau)   # along the strut axis
    if not length > 0.0:
        raise ParameterError(f'{name}: no geometry: the wheel (radius {radius!r} m, caster '
                             f'{e!r} m) does not fit under the strut pivot '
                             f'{pivot_height_m!r} m above the runway ({height_from})')
    width = TIRE_WIDTH_PER_RADIUS * radius
    strut_r = max(0.08 * radius, 0.01)
    wheel_visuals = (
        Visual('cylinder', (radius, 0.6 * width), rpy=(math.pi / 2, 0.0, 0.0), colour='dark'),
        Visual('cylinder', (radius - 0.15 * width, width), rpy=(math.pi / 2, 0.0, 0.0),
               colour='dark'),
        Visual('cylinder', (0.55 * radius, 0.62 * width), rpy=(math.pi / 2, 0.0, 0.0),
               colour='grey'),
        Visual('box', (0.9 * radius, 0.63 * width, 0.05 * radius), colour='steel'))
    links = [Link(ROOT_FRAME),
             Link('nose_gear', visuals=(Visual('box', (1.6 * radius, 1.6 * radius,
                                                       0.2 * radius),
                                               (0.0, 0.0, 0.1 * radius), colour='blue'),))]
    joints = [Joint('gear_mount', 'fixed', ROOT_FRAME, 'nose_gear')]
    parent = ROOT_FRAME
    quarter = math.pi / 4
    if 'delta' in joint_names:
        links.append(Link('nose_gear_leg', _inertial(ixx=lateral_inertia)))
        joints.append(Joint('delta', 'revolute', parent, 'nose_gear_leg',
                            axis=(1.0, 0.0, 0.0), lower=-quarter, upper=quarter))
        parent = 'nose_gear_leg'
    if 'beta' in joint_names:
        links.append(Link('nose_gear_leg_pitch', _inertial(iyy=longitudinal_inertia)))
        joints.append(Joint('beta', 'revolute', parent, 'nose_gear_leg_pitch',
                            axis=(0.0, -1.0, 0.0), lower=-quarter, upper=quarter))
        parent = 'nose_gear_leg_pitch'
    wheel_kind = 'continuous' if 'wheel' in joint_names else 'fixed'
    links += [
        Link('nose_gear_strut'),
        Link('nose_gear_fork', _inertial(izz=yaw_inertia),
             (Visual('cylinder', (strut_r, length), (0.0, 0.0, -length / 2), colour='steel'),
              Visual('cylinder', (0.7 * strut_r, e + strut_r), (-e / 2, 0.0, -length),
                     (0.0, math.pi / 2, 0.0), 'steel'))),
        Link('nose_gear_axle'),
        Link('nose_gear_imu', visuals=(Visual('box', (0.03, 0.03, 0.02), colour='red'),)),
        Link('nose_gear_wheel', visuals=wheel_visuals),
        Link('nose_gear_contact_patch'),
        Link('nose_gear_contact', visuals=(
            Visual('box', (2 * contact_half_length_m, width, 0.004), colour='red'),)),
    ]
    joints += [
        Joint('strut_rake', 'fixed', parent, 'nose_gear_strut', rpy=(0.0, -tau, 0.0)),
        Joint('psi', 'revolute', 'nose_gear_strut', 'nose_gear_fork', axis=(0.0, 0.0, 1.0),
              lower=-math.pi / 2, upper=math.pi / 2),
        Joint('axle', 'fixed', 'nose_gear_fork', 'nose_gear_axle', (-e, 0.0, -length),
              (0.0, tau, 0.0)),
        Joint('imu', 'fixed', 'nose_gear_fork', 'nose_gear_imu', (-e, 0.0, -length)),
        Joint('wheel' if wheel_kind == 'continuous' else 'wheel_hub', wheel_kind,
              'nose_gear_axle', 'nose_gear_wheel', axis=(0.0, 1.0, 0.0)),
        Joint('tire_contact', 'fixed', 'nose_gear_axle', 'nose_gear_contact_patch',
              (0.0, 0.0, -radius)),
        Joint('lambda', 'prismatic', 'nose_gear_contact_patch', 'nose_gear_contact',
              axis=(0.0, 1.0, 0.0), lower=-radius, upper=radius),
    ]
    tree = Tree(name, links, joints)
    moving = tuple(j.name for j in tree.moving_joints)
    if sorted(moving) != sorted(joint_names):
        raise ValueError(f'{name}: joints {moving} are not the states {joint_names}')
    contact_x = length * math.sin(tau) - e * math.cos(tau)
    return GearModel(tree, tuple(joint_names), pivot_height_m, contact_x)


def towed_wheel_gear(values: Mapping[str, float]) -> GearModel:
    """towed_wheel: a vertical swivel, the caster e, display wheel and height (docstring)."""
    return raked_gear('towed_wheel_gear', ('psi', 'lambda'), rake_rad=0.0,
                      caster_m=values['caster_length_m'], wheel_radius_m=TOWED_WHEEL_RADIUS_M,
                      pivot_height_m=TOWED_WHEEL_RADIUS_M + TOWED_WHEEL_SWIVEL_ABOVE_AXLE_M,
                      contact_half_length_m=values['contact_half_length_m'],
                      yaw_inertia=values['yaw_inertia_kg_m2'])


def somieski1997_gear(values: Mapping[str, float]) -> GearModel:
    """somieski1997: a vertical strut, the caster e, display wheel and length (docstring)."""
    return raked_gear('somieski1997_nose_gear', ('psi', 'lambda'), rake_rad=0.0,
                      caster_m=values['caster_length_m'],
                      wheel_radius_m=SOMIESKI_WHEEL_RADIUS_M,
                      pivot_height_m=SOMIESKI_GEAR_LENGTH_M,
                      contact_half_length_m=values['contact_half_length_m'],
                      yaw_inertia=values['yaw_inertia_kg_m2'])


def _thota_height(values: Mapping[str, float]) -> dict:
    """The pivot above the runway: L cos tau (the side force's arm in the delta equation)."""
    length, tau = values['gear_length_m'], values['rake_angle_rad']
    return {'pivot_height_m': length * math.cos(tau),
            'height_from': f'gear_length_m = {length!r} m times cos(rake_angle_rad = {tau!r})'}


def thota2009_gear(values: Mapping[str, float]) -> GearModel:
    """thota2009: raked strut, lateral bending at its top, wheel radius R (docstring)."""
    return raked_gear('thota2009_nose_gear', ('psi', 'delta', 'lambda', 'wheel'),
                      rake_rad=values['rake_angle_rad'], caster_m=values['caster_length_m'],
                      wheel_radius_m=values['wheel_radius_m'],
                      **_thota_height(values),
                      contact_half_length_m=values['contact_half_length_m'],
                      yaw_inertia=values['yaw_inertia_kg_m2'],
                      lateral_inertia=values['bending_inertia_kg_m2'])


def thota_hopfdata_gear(values: Mapping[str, float]) -> GearModel:
    """thota2009_hopfdata: thota2009's tree with the longitudinal bending beta (docstring)."""
    return raked_gear('thota2009_hopfdata_nose_gear',
                      ('psi', 'delta', 'beta', 'lambda', 'wheel'),
                      rake_rad=values['rake_angle_rad'], caster_m=values['caster_length_m'],
                      wheel_radius_m=values['wheel_radius_m'],
                      **_thota_height(values),
                      contact_half_length_m=values['contact_half_length_m'],
                      yaw_inertia=values['yaw_inertia_kg_m2'],
                      lateral_inertia=values['bending_inertia_kg_m2'],
                      longitudinal_inertia=values['longitudinal_inertia_kg_m2'])
