"""The gear's URDF and forward kinematics (shimmy_ros.core.geometry), offline.

The URDF is read by an independent parser (yourdfpy); the expected contact point is built
here from the gear file's numbers by Rodrigues' rotation formula, not by the package's code.
"""

import io
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
import yourdfpy

from conftest import REPO
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.geometry.gear import dsj2023_gear
from shimmy_ros.core.geometry.urdf import gear_urdf
from shimmy_ros.core.plants import get
from shimmy_ros.tools import urdf_cli

GEAR_FILE = REPO / 'config' / 'light_aircraft_nose_gear.yaml'


def _parsed(text: str) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True,
                              load_meshes=False)


def _gear_values(path: Path = GEAR_FILE) -> dict:
    return yaml.safe_load(path.read_text())


def _rodrigues(v, axis, angle):
    v, k = np.asarray(v, float), np.asarray(axis, float) / np.linalg.norm(axis)
    return (v * math.cos(angle) + np.cross(k, v) * math.sin(angle)
            + k * np.dot(k, v) * (1 - math.cos(angle)))


def _expected_contact(values: dict, psi: float, delta: float) -> np.ndarray:
    """The contact patch in base_link from the gear's geometry (gear.py's docstring).

    The bending pivot is B - l_g below the attachment (base_link's origin) and l_g above
    the wheel centre; the strut axis through it leans aft by tau; the wheel centre is the
    caster length e aft of the axis, normal to it; the contact patch is R below the wheel
    centre at rest. psi turns the fork about the strut axis, delta the whole leg about x.
    """
    tau, e, lg = values['rake_angle_rad'], values['caster_length_m'], values['gear_length_m']
    b, a, r = (values['attachment_vertical_arm_m'], values['attachment_lateral_arm_m'],
               values['wheel_radius_m'])
    pivot = np.array([0.0, 0.0, -(b - lg)])
    axis = np.array([-math.sin(tau), 0.0, math.cos(tau)])
    normal_aft = np.array([-math.cos(tau), 0.0, -math.sin(tau)])
    # the point of the axis whose normal reaches the wheel centre, l_g below the pivot
    along = (lg + e * normal_aft[2]) / axis[2]
    wheel = pivot - along * axis + e * normal_aft + np.array([0.0, a, 0.0])
    assert wheel[2] == pytest.approx(pivot[2] - lg, abs=1e-12)
    contact = wheel - np.array([0.0, 0.0, r])
    turned = pivot + _rodrigues(contact - pivot, axis, psi)
    return pivot + _rodrigues(turned - pivot, [1.0, 0.0, 0.0], delta)


def test_urdf_parses_and_its_joints_are_the_gear_states_names():
    robot = _parsed(gear_urdf(GEAR_FILE))
    moving = [name for name, j in robot.joint_map.items() if j.type != 'fixed']
    assert sorted(moving) == sorted(msgs.JOINT_NAMES)
    assert robot.actuated_joint_names and set(robot.actuated_joint_names) == set(msgs.JOINT_NAMES)
    frames = set(robot.link_map)
    for frame in (msgs.GEAR_FRAME, msgs.CONTACT_FRAME, msgs.STRUT_FRAME, msgs.IMU_FRAME,
                  'base_link'):
        assert frame in frames
    assert robot.base_link == 'base_link'
    kinds = {name: robot.joint_map[name].type for name in msgs.JOINT_NAMES}
    assert kinds == {'psi': 'revolute', 'delta': 'revolute', 'z_t': 'prismatic',
                     'z_s': 'prismatic', 'lambda': 'prismatic', 'wheel': 'continuous'}
    values = _gear_values()
    wheel = robot.link_map['nose_gear_wheel']
    assert wheel.inertial.mass == values['unsprung_mass_kg']
    assert wheel.inertial.inertia[1, 1] == values['wheel_polar_inertia_kg_m2']
    assert max(v.geometry.cylinder.radius for v in wheel.visuals
               if v.geometry.cylinder) == values['wheel_radius_m']
    fork = robot.link_map['nose_gear_fork']
    assert fork.inertial.inertia[2, 2] == values['yaw_inertia_kg_m2']


@pytest.mark.parametrize('psi_deg, delta_deg', [(10.0, 1.0), (0.0, 0.0), (-25.0, -3.0)])
def test_forward_kinematics_put_the_contact_where_the_geometry_says(psi_deg, delta_deg):
    values = _gear_values()
    robot = _parsed(gear_urdf(GEAR_FILE))
    psi, delta = math.radians(psi_deg), math.radians(delta_deg)
    robot.update_cfg({'psi': psi, 'delta': delta})
    got = robot.get_transform(msgs.CONTACT_FRAME, 'base_link')[:3, 3]
    expected = _expected_contact(values, psi, delta)
    assert np.max(np.abs(got - expected)) < 1e-3            # the 1 mm
    assert np.max(np.abs(got - expected)) < 1e-12           # (in fact, to rounding)
    # the package's own forward kinematics (what /tf carries) agree with yourdfpy's
    poses = dsj2023_gear(values).tree.forward({'psi': psi, 'delta': delta})
    assert np.max(np.abs(np.array(poses[msgs.CONTACT_FRAME][0]) - got)) < 1e-12


def test_at_rest_the_trail_is_the_papers_effective_caster():
    """The trail at rest is eq (13)'s e_eff, and the contact is on the runway.

    e_eff = e cos tau + (R + e sin tau) tan tau, between the strut axis' ground point and
    the contact patch.
    """
    values = _gear_values()
    tau, e, r = values['rake_angle_rad'], values['caster_length_m'], values['wheel_radius_m']
    gear = dsj2023_gear(values)
    robot = _parsed(gear_urdf(GEAR_FILE))
    robot.update_cfg({})
    contact = robot.get_transform(msgs.CONTACT_FRAME, 'base_link')
    pivot = robot.get_transform('nose_gear_strut', 'base_link')
    axis = pivot[:3, 2]                                     # the strut frame's z
    ground_z = contact[2, 3]
    t = (ground_z - pivot[2, 3]) / axis[2]
    ground_x = pivot[0, 3] + t * axis[0]
    e_eff = e * math.cos(tau) + (r + e * math.sin(tau)) * math.tan(tau)
    assert ground_x - contact[0, 3] == pytest.approx(e_eff, abs=1e-12)
    assert np.allclose(contact[:3, 2], [0.0, 0.0, 1.0], atol=1e-12)   # z up at rest
    (x, _, z), _ = gear.ground_transform(12.5)
    assert x + contact[0, 3] == pytest.approx(12.5) and z + contact[2, 3] == pytest.approx(0.0)


def test_joint_motions_move_their_frames_as_named():
    robot = _parsed(gear_urdf(GEAR_FILE))
    robot.update_cfg({})
    rest = {f: robot.get_transform(f, 'base_link') for f in
            (msgs.GEAR_FRAME, msgs.CONTACT_FRAME, 'nose_gear_wheel')}
    robot.update_cfg({'z_s': 0.01, 'z_t': 0.003, 'lambda': 0.002, 'wheel': 0.5})
    assert robot.get_transform(msgs.GEAR_FRAME, 'base_link')[2, 3] - \
        rest[msgs.GEAR_FRAME][2, 3] == pytest.approx(0.01)
    moved = robot.get_transform(msgs.CONTACT_FRAME, 'base_link')[:3, 3] - \
        rest[msgs.CONTACT_FRAME][:3, 3]
    assert moved == pytest.approx([0.0, 0.002, 0.003], abs=1e-12)
    wheel = robot.get_transform('nose_gear_wheel', 'base_link')[:3, :3]
    assert wheel[0, 2] == pytest.approx(math.sin(0.5))      # rolling forward: top goes +x


def test_shimmy_urdf_prints_the_shipped_resource(tmp_path, capsys):
    assert urdf_cli.main([str(GEAR_FILE)]) == 0
    printed = capsys.readouterr().out
    installed = REPO / 'urdf' / 'light_aircraft_nose_gear.urdf'
    assert printed == installed.read_text(), 'regenerate urdf/ with shimmy_urdf'
    out = tmp_path / 'g.urdf'
    assert urdf_cli.main([str(GEAR_FILE), '-o', str(out)]) == 0
    assert out.read_text() == printed
    # another gear gets its own: a longer gear puts the contact lower
    longer = tmp_path / 'long.yaml'
    data = _gear_values()
    data['gear_length_m'] = 0.8
    longer.write_text(yaml.safe_dump(data))
    robot = _parsed(gear_urdf(longer))
    robot.update_cfg({})
    assert robot.get_transform(msgs.CONTACT_FRAME, 'base_link')[2, 3] == pytest.approx(
        -(data['attachment_vertical_arm_m'] + data['wheel_radius_m']))
    assert _expected_contact(data, 0.2, 0.01) == pytest.approx(
        dsj2023_gear(data).tree.forward({'psi': 0.2, 'delta': 0.01})[msgs.CONTACT_FRAME][0],
        abs=1e-12)


def test_another_plants_gear_is_drawn_and_a_bad_file_gets_one_line(tmp_path, capsys):
    towed = tmp_path / 'towed.yaml'              # (every plant has one: test_plant_geometry)
    towed.write_text('model: towed_wheel\n' + '\n'.join(
        f'{k}: {v!r}' for k, v in get('towed_wheel').defaults().items()) + '\n')
    assert urdf_cli.main([str(towed)]) == 0
    robot = _parsed(capsys.readouterr().out)
    assert sorted(robot.actuated_joint_names) == ['lambda', 'psi']
    assert urdf_cli.main(['--model', 'towed_wheel']) == 0
    assert '<robot name="towed_wheel_gear">' in capsys.readouterr().out
    bad = tmp_path / 'bad.yaml'
    bad.write_text(GEAR_FILE.read_text().replace('wheel_radius_m: 0.18', 'wheel_radius_m: -1.0'))
    assert urdf_cli.main([str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'wheel_radius_m' in err[0]


def _matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_tf_messages_are_the_urdf_joints_at_the_states_positions():
    """/tf and /tf_static against yourdfpy's transforms of the same URDF (what rsp does)."""
    from shimmy_ros.core.geometry.tf import RunTf, static_message, TfEncoder
    from shimmy_ros.core.physics.parameters import load_parameters
    values = _gear_values()
    gear = dsj2023_gear(values)
    robot = _parsed(gear_urdf(GEAR_FILE))
    encoder = TfEncoder(gear, wheel_radius_m=values['wheel_radius_m'])
    rng = np.random.default_rng(7)
    for _ in range(5):
        positions = rng.uniform(-0.3, 0.3, 6) * [1, 0.1, 0.05, 0.05, 0.05, 100]
        named = dict(zip(msgs.JOINT_NAMES, positions))
        robot.update_cfg(named)
        data = encoder.encode(1_234_567_890_123, positions.tolist())
        message = encoder.codec.decode(data)
        assert message == encoder.message(1_234_567_890_123, positions.tolist())
        transforms = message['transforms']
        ground = transforms[0]
        parent, child = ground['header']['frame_id'], ground['child_frame_id']
        assert (parent, child) == ('runway', 'base_link')
        assert ground['transform']['translation']['x'] == pytest.approx(
            named['wheel'] * values['wheel_radius_m'] - gear.contact_x_m)
        for t in transforms[1:]:
            assert t['header']['stamp'] == {'sec': 1234, 'nanosec': 567_890_123}
            want = robot.get_transform(t['child_frame_id'], t['header']['frame_id'])
            tr, rot = t['transform']['translation'], t['transform']['rotation']
            assert np.allclose([tr['x'], tr['y'], tr['z']], want[:3, 3], atol=1e-12)
            assert np.allclose(_matrix([rot[k] for k in 'xyzw']), want[:3, :3], atol=1e-12)
        assert {t['child_frame_id'] for t in transforms[1:]} == {
            robot.joint_map[j].child for j in msgs.JOINT_NAMES}
    static = static_message(gear, 5)['transforms']
    assert {t['child_frame_id'] for t in static} == {
        j.child for j in robot.joint_map.values() if j.type == 'fixed'}
    # the rate: at 100 Hz of 1 ms periods, one /tf in 10; the statics with the first
    run = RunTf(load_parameters(GEAR_FILE), 0.001, 100.0)
    keys = [[k for k, _ in run.messages(i, [0.0] * 6)] for i in range(1, 22)]
    assert keys[0] == ['robot_description', 'tf_static', 'tf']
    assert [i for i, k in enumerate(keys) if k == ['tf']] == [10, 20]
