"""shimmy_report --animation: the gear drawn from its parameters and the recorded states.

The run file is read here by the independent mcap / mcap_ros2 decoder; the drawn heading is
checked against psi with the swivel about the raked strut axis worked out by hand.
"""

import math
import shutil

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
from PIL import Image
import pytest

from shimmy_ros.core.analysis import animation
from shimmy_ros.core.physics.parameters import load_parameters
from shimmy_ros.tools import report_cli, simulate_cli


@pytest.fixture(scope='module')
def run_file(tmp_path_factory):
    """1 s at 20 m/s (above the critical velocity) over a bump at 100 Hz: psi swings."""
    path = tmp_path_factory.mktemp('anim') / 'run.mcap'
    assert simulate_cli.main(['--speed', '20', '--duration', '1', '--rate', '100', '--runway',
                              'bump:0.03:1:2', '-o', str(path), '--quiet']) == 0
    return path


def _states(path):
    """(time from the first state s, psi rad) of gear_states, decoded by mcap_ros2."""
    t, psi = [], []
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = reader.iter_decoded_messages(topics=['/gear_states'], log_time_order=True)
        for _, _, _, m in decoded:
            t.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)
            psi.append(m.position[list(m.name).index('psi')])
    t = np.array(t)
    return t - t[0], np.array(psi)


def test_the_gif_has_the_stated_frames_and_the_wheel_heading_follows_psi(
        run_file, tmp_path, capsys):
    out = tmp_path / 'gear.gif'
    assert report_cli.main([str(run_file), '--animation', str(out), '--window', '0.3:0.5',
                            '--fps', '10', '--slow-motion', '2']) == 0
    line = capsys.readouterr().out
    # frames every 1 / (10 fps x 2) = 0.05 s of the 0.2 s window: 0.3, 0.35, ..., 0.5
    assert 'wrote' in line and ' 5 frames ' in line, line
    with Image.open(out) as gif:
        assert gif.n_frames == 5

    # the same frames, drawn: the top view's wheel heading against psi from the file
    t, psi = _states(run_file)
    params = load_parameters()
    geometry = animation.GearGeometry.from_parameters(params.to_dict())
    frames = animation.prepare(t, psi, np.zeros_like(psi), np.ones_like(psi), np.full_like(
        psi, 20.0), (0.3, 0.7), fps=5, slow_motion=2, angle_scale=20.0)
    drawn = animation.write_animation(frames, geometry, tmp_path / 'again.gif', fps=5)
    assert len(drawn) == 5
    tau = params.rake_angle_rad
    swings = []
    for k, frame in enumerate(drawn):
        (x0, x1), (y0, y1) = frame['wheel_top']
        heading = math.atan2(y1 - y0, x1 - x0)
        a = 20.0 * np.interp(0.3 + 0.1 * k, t, psi)
        # swivel by a about the strut axis (-sin tau, 0, cos tau) of the unit heading x:
        # x component cos a + (1 - cos a) sin^2 tau, y component sin a cos tau
        expected = math.atan2(math.sin(a) * math.cos(tau),
                              math.cos(a) + (1 - math.cos(a)) * math.sin(tau) ** 2)
        assert heading == pytest.approx(expected, abs=1e-9)
        assert math.hypot(x1 - x0, y1 - y0) <= 2 * params.wheel_radius_m + 1e-12
        swings.append(heading)
    assert max(swings) - min(swings) > 0.01                # the wheel is seen to move
    # the force arrow starts at the contact patch and points along the axle (here +F_R)
    (bx, tx), (by, ty) = drawn[0]['arrow_top']
    assert ty - by > 0


def test_the_side_view_shows_rake_and_caster():
    params = load_parameters()
    g = animation.GearGeometry.from_parameters(params.to_dict())
    p = animation.pose(g, 0.0, 0.0)
    tau, lg, e = params.rake_angle_rad, params.gear_length_m, params.caster_length_m
    # the pivot is l_g down the raked axis (forward of the attachment), the axle e aft of it
    assert p['pivot'] == pytest.approx([lg * math.sin(tau), 0.0, -lg * math.cos(tau)])
    assert np.linalg.norm(p['axle'] - p['pivot']) == pytest.approx(e)
    assert np.dot(p['axle'] - p['pivot'], g.strut_up) == pytest.approx(0.0, abs=1e-12)
    assert p['contact'] == pytest.approx(p['axle'] - [0.0, 0.0, params.wheel_radius_m])
    bent = animation.pose(g, 0.0, 0.1)                     # bending tilts the gear sideways
    assert bent['axle'][1] == pytest.approx(-p['axle'][2] * math.sin(0.1))   # +y: left


def test_bad_animation_requests_are_refused_with_one_line(run_file, tmp_path, capsys):
    mp4 = tmp_path / 'gear.mp4'
    code = report_cli.main([str(run_file), '--animation', str(mp4), '--window', '0.5:0.6',
                            '--fps', '5', '--slow-motion', '2'])
    err = capsys.readouterr().err
    if shutil.which('ffmpeg') is None:
        assert code == 2 and 'ffmpeg' in err and not mp4.exists()
    else:
        assert code == 0 and mp4.stat().st_size > 0
    for args, words in ((['--animation', str(tmp_path / 'g.png')], '.gif or an .mp4'),
                        (['--animation', str(tmp_path / 'g.gif'), '--window', '5:6'],
                         'outside the run'),
                        (['--animation', str(tmp_path / 'g.gif'), '--window', '0:1',
                          '--slow-motion', '1000'], 'frames: at most'),
                        (['--animation', str(tmp_path / 'g.gif'), '--window', '0.6:0.5'],
                         'T1 > T0')):
        assert report_cli.main([str(run_file)] + args) == 2
        err = capsys.readouterr().err
        assert words in err and len(err.strip().splitlines()) == 1, err
