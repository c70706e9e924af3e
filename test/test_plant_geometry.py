"""Every plant's gear as a robot: its URDF, its rest geometry and the /tf of its run files.

The URDF is read by an independent parser (yourdfpy), the run files by the mcap project's
reader and ROS 2 decoder. Joint names are written out from docs/plants_and_charts.md; the
rest geometry is built here from each plant's published values (written out with their
source) by Rodrigues' rotation formula, not by the package's code.
"""

import io
import math

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
import yaml
import yourdfpy

from conftest import REPO
from shimmy_ros.core import plants
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.geometry.markers import MarkerMaker
from shimmy_ros.core.geometry.urdf import gear_urdf
from shimmy_ros.tools import simulate_cli, urdf_cli

#: gear_states joints per plant (docs/plants_and_charts.md) and their URDF joint types.
JOINTS = {'towed_wheel': ['psi', 'lambda'],
          'somieski1997': ['psi', 'lambda'],
          'thota2009': ['psi', 'delta', 'lambda', 'wheel'],
          'thota2009_hopfdata': ['psi', 'delta', 'beta', 'lambda', 'wheel']}
KINDS = {'psi': 'revolute', 'delta': 'revolute', 'beta': 'revolute', 'lambda': 'prismatic',
         'wheel': 'continuous'}

#: (rake tau rad, caster e m, wheel radius R m, pivot height above the runway m) by hand:
#: towed_wheel: e = 0.1 (config/plant_towed_wheel.yaml, chosen for the closed-form check);
#:   no rake (a vertical swivel); R and the height are the stated display defaults
#:   (docs/visualisation.md): R = 0.18 m, the swivel top 0.5 m above the wheel centre;
#: somieski1997: e = 0.12 (DST Matlab/parameterset.m parameters(2)); no rake; display
#:   defaults R = 0.362 m and L = 2.5 m (Matlab/odefile1.m beside it);
#: thota2009: 5d.f PAR(1) e = 0.16, PAR(8) tau = 0.2571, R = 0.362 (EEFF), HLG L = 2.5: the
#:   pivot L cos tau high (the arm of F_y in the delta equation);
#: thota2009_hopfdata: parameterset.m e = 0.12, odefile1.m rake 0.1571, R 0.362, hlg 2.5.
HAND = {'towed_wheel': (0.0, 0.1, 0.18, 0.68),
        'somieski1997': (0.0, 0.12, 0.362, 2.5),
        'thota2009': (0.2571, 0.16, 0.362, 2.5 * math.cos(0.2571)),
        'thota2009_hopfdata': (0.1571, 0.12, 0.362, 2.5 * math.cos(0.1571))}

#: The trail at rest, m: e_eff of HAND's values (worked by hand to 6 digits).
TRAIL_M = {'towed_wheel': 0.1, 'somieski1997': 0.12, 'thota2009': 0.260614,
           'thota2009_hopfdata': 0.178839}


def _gear_file(name):
    return REPO / 'config' / f'plant_{name}.yaml'


def _parsed(text: str) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True, load_meshes=False)


def _rodrigues(v, axis, angle):
    v, k = np.asarray(v, float), np.asarray(axis, float) / np.linalg.norm(axis)
    return (v * math.cos(angle) + np.cross(k, v) * math.sin(angle)
            + k * np.dot(k, v) * (1 - math.cos(angle)))


def _expected_contact(name, psi=0.0, delta=0.0, beta=0.0):
    """The contact patch in base_link (the strut's pivot) from HAND.

    The strut axis leans aft by tau through the pivot; the wheel centre is e aft of it
    (normal to it) and R above the runway; the contact R below it. psi turns it about the
    strut axis, beta (longitudinal bending) adds to the rake, delta turns all about x.
    """
    tau, e, r, height = HAND[name]
    axis = np.array([-math.sin(tau), 0.0, math.cos(tau)])
    normal_aft = np.array([-math.cos(tau), 0.0, -math.sin(tau)])
    along = (height - r - e * math.sin(tau)) / math.cos(tau)
    wheel = -along * axis + e * normal_aft
    assert wheel[2] == pytest.approx(-(height - r), abs=1e-12)
    contact = _rodrigues(wheel - [0.0, 0.0, r], axis, psi)
    return _rodrigues(_rodrigues(contact, [0.0, -1.0, 0.0], beta), [1.0, 0.0, 0.0], delta)


@pytest.mark.parametrize('name', sorted(JOINTS))
def test_each_plants_urdf_parses_with_its_states_as_joints(name):
    robot = _parsed(gear_urdf(_gear_file(name)))
    moving = {n: j.type for n, j in robot.joint_map.items() if j.type != 'fixed'}
    assert moving == {j: KINDS[j] for j in JOINTS[name]}
    assert sorted(robot.actuated_joint_names) == sorted(JOINTS[name])
    assert plants.get(name).joint_names() == tuple(JOINTS[name])
    assert robot.base_link == 'base_link'
    for frame in (msgs.GEAR_FRAME, msgs.CONTACT_FRAME, msgs.STRUT_FRAME, msgs.IMU_FRAME):
        assert frame in robot.link_map
    values = yaml.safe_load(_gear_file(name).read_text())
    fork = robot.link_map['nose_gear_fork']
    assert fork.inertial.inertia[2, 2] == values['yaw_inertia_kg_m2']
    if 'delta' in JOINTS[name]:
        leg = robot.link_map['nose_gear_leg']
        assert leg.inertial.inertia[0, 0] == values['bending_inertia_kg_m2']
    contact = robot.link_map[msgs.CONTACT_FRAME].visuals[0].geometry.box.size
    assert contact[0] == pytest.approx(2 * values['contact_half_length_m'])
    # the command-line tool prints the same for the plant's shipped values
    assert gear_urdf(None, name).split('\n', 2)[2] == gear_urdf(_gear_file(name)).split(
        '\n', 2)[2]


@pytest.mark.parametrize('name', sorted(JOINTS))
def test_at_rest_the_trail_and_height_are_the_plants_own(name):
    """Trail e_eff = e cos tau + (R + e sin tau) tan tau (5d.f's EEFF; e without rake)."""
    tau, e, r, height = HAND[name]
    robot = _parsed(gear_urdf(_gear_file(name)))
    robot.update_cfg({})
    contact = robot.get_transform(msgs.CONTACT_FRAME, 'base_link')
    strut = robot.get_transform(msgs.STRUT_FRAME, 'base_link')
    axis = strut[:3, 2]
    assert axis == pytest.approx([-math.sin(tau), 0.0, math.cos(tau)], abs=1e-12)
    assert contact[2, 3] == pytest.approx(-height, abs=1e-12)
    t = (contact[2, 3] - strut[2, 3]) / axis[2]
    ground_x = strut[0, 3] + t * axis[0]                  # the strut axis meets the runway
    e_eff = e * math.cos(tau) + (r + e * math.sin(tau)) * math.tan(tau)
    assert ground_x - contact[0, 3] == pytest.approx(e_eff, abs=1e-12)
    assert e_eff == pytest.approx(TRAIL_M[name], abs=5e-7)
    if tau == 0.0:
        assert e_eff == e                                  # the towed wheel's trail
    assert contact[:3, 3] == pytest.approx(_expected_contact(name), abs=1e-12)
    gear = plants.get(name).geometry(plants.load_file(_gear_file(name))[1])
    (x, _, z), _ = gear.ground_transform(7.5)
    assert (x + contact[0, 3], z + contact[2, 3]) == pytest.approx((7.5, 0.0), abs=1e-12)
    wheel = [robot.get_transform('nose_gear_wheel', 'base_link')[:3, 3]]
    assert wheel[0][2] == pytest.approx(r - height, abs=1e-12)   # R above the runway


@pytest.mark.parametrize('name, cfg', [
    ('towed_wheel', {'psi': 0.3}),
    ('somieski1997', {'psi': -0.2}),
    ('thota2009', {'psi': 0.25, 'delta': 0.02}),
    ('thota2009_hopfdata', {'psi': -0.15, 'delta': 0.01, 'beta': 0.05}),
])
def test_the_joints_turn_the_contact_about_the_axes_of_the_model(name, cfg):
    robot = _parsed(gear_urdf(_gear_file(name)))
    robot.update_cfg(cfg)
    got = robot.get_transform(msgs.CONTACT_FRAME, 'base_link')[:3, 3]
    assert got == pytest.approx(_expected_contact(name, **cfg), abs=1e-12)
    if 'beta' in cfg:                              # the rake seen by the wheel: tau + beta
        axis = robot.get_transform(msgs.STRUT_FRAME, 'nose_gear_leg')[:3, 2]   # (no delta)
        assert math.atan2(-axis[0], axis[2]) == pytest.approx(
            HAND[name][0] + cfg['beta'], abs=1e-12)


def test_a_gear_too_short_for_its_wheel_gets_one_line(tmp_path, capsys):
    values = yaml.safe_load(_gear_file('thota2009').read_text())
    values['gear_length_m'] = 0.3            # L cos tau < R + e sin tau: no room for it
    short = tmp_path / 'short.yaml'
    short.write_text(yaml.safe_dump(values))
    assert urdf_cli.main([str(short)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'gear_length_m = 0.3' in err[0]
    # ... and its run still runs, without tf
    out = tmp_path / 'short.mcap'
    assert simulate_cli.main(['--params', str(short), '--speed', '12', '--duration', '0.05',
                              '--rate', '100', '-o', str(out), '--quiet']) == 0
    with open(out, 'rb') as handle:
        topics = {c.topic for c in make_reader(handle).get_summary().channels.values()}
    assert '/gear_states' in topics and '/tf' not in topics


def _angle(transform, joint):
    """The joint position a tf transform carries: about / along the URDF joint's axis."""
    axis = np.asarray(joint.axis, float)
    if joint.type == 'prismatic':
        t = transform.translation
        return float(np.dot([t.x, t.y, t.z], axis) - np.dot(joint.origin[:3, 3], axis))
    q = transform.rotation
    return 2.0 * math.atan2(float(np.dot([q.x, q.y, q.z], axis)), q.w)


@pytest.mark.parametrize('name, speed, extra', [
    ('towed_wheel', 6.0, ()),                              # above its 4.33 m/s: psi grows
    ('somieski1997', 14.0, ()),
    ('thota2009', 20.0, ()),
    ('thota2009_hopfdata', 20.0, ('--step', '1e-4')),     # (its 790 Hz lateral mode)
])
def test_a_plants_run_file_carries_tf_with_its_recorded_joints(tmp_path, name, speed, extra):
    out = tmp_path / f'{name}.mcap'
    assert simulate_cli.main(['--params', str(_gear_file(name)), '--speed', str(speed),
                              '--duration', '0.1', '--rate', '200', '-o', str(out),
                              '--quiet', *extra]) == 0
    got = {}
    with open(out, 'rb') as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        for _, channel, message, value in reader.iter_decoded_messages(
                topics=['/gear_states', '/tf', '/tf_static', '/robot_description']):
            got.setdefault(channel.topic, []).append((message.log_time, value))
    assert len(got['/tf_static']) == len(got['/robot_description']) == 1
    robot = _parsed(got['/robot_description'][0][1].data)
    assert sorted(robot.actuated_joint_names) == sorted(JOINTS[name])
    static = {t.child_frame_id for t in got['/tf_static'][0][1].transforms}
    assert {msgs.STRUT_FRAME, msgs.IMU_FRAME, msgs.GEAR_FRAME} <= static
    states = dict(got['/gear_states'])
    assert [t for t, _ in got['/tf']] == list(states) and len(states) == 20
    by_child = {j.child: j for j in robot.joint_map.values()}
    radius = HAND[name][2] if 'wheel' in JOINTS[name] else 0.0
    moved = 0.0
    for stamp, tf in got['/tf']:
        state = states[stamp]
        assert list(state.name) == JOINTS[name]
        recorded = dict(zip(state.name, state.position))
        ground, *joints = tf.transforms
        assert (ground.header.frame_id, ground.child_frame_id) == ('runway', 'base_link')
        assert ground.transform.translation.z == pytest.approx(HAND[name][3], abs=1e-12)
        for t in joints:
            joint = by_child[t.child_frame_id]
            assert t.header.frame_id == joint.parent
            assert t.header.stamp.sec * 10 ** 9 + t.header.stamp.nanosec == stamp
            angle = _angle(t.transform, joint)
            if joint.name == 'wheel':                       # (a quaternion wraps at 2 pi)
                assert (math.cos(angle), math.sin(angle)) == pytest.approx(
                    (math.cos(recorded['wheel']), math.sin(recorded['wheel'])), abs=1e-12)
            else:
                assert angle == pytest.approx(recorded[joint.name], rel=1e-12, abs=1e-15)
        assert sorted(by_child[t.child_frame_id].name for t in joints) == sorted(JOINTS[name])
        # the contact at rest would be at x = s (the distance run): wheel R; none: 0
        contact_x = ground.transform.translation.x + _expected_contact(name)[0]
        assert contact_x == pytest.approx(recorded.get('wheel', 0.0) * radius, abs=1e-9)
        moved = max(moved, abs(recorded['psi']))
    assert moved > 0.0                                      # the disturbance shows


@pytest.mark.parametrize('name', sorted(JOINTS))
def test_markers_put_the_contact_on_the_runway(name):
    plant, values = plants.load_file(_gear_file(name))
    gear = plant.geometry(values)
    radius = values.get('wheel_radius_m')
    maker = MarkerMaker(gear, radius, 1e-4, 10)
    positions = [3.0 if j == 'wheel' else 0.0 for j in JOINTS[name]]
    x, y, z = maker.contact_on_runway(positions)
    assert (x, y, z) == pytest.approx((3.0 * radius if radius else 0.0, 0.0, 0.0), abs=1e-12)
    message = maker.message(5, positions, 100.0, np.array([0.0, 100.0]), np.zeros(2))
    arrow, trace, _ = message['markers']
    assert arrow['points'][1]['y'] == pytest.approx(0.01) and len(trace['points']) == 1
