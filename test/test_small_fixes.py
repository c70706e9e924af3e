"""Small things a user hits (issue 17, item 3): what the tools and the node say.

shimmy_play says what it waits for and starts with one subscriber of one topic; a second
``~/record true`` says the old file was closed; counts, runways and modes read as English
(and as the README names the modes); report plots name their runs and draw the critical
speed.
"""

import math
import subprocess
import sys

import numpy as np
import pytest
from std_srvs.srv import SetBool

from conftest import REPO
from rosutil import node_env, Probe, wait_for_output
from shimmy_ros.core.analysis import plots, run_report, stability
from shimmy_ros.core.formats import mcap_io
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.formats.mcap_io import RunWriter
from shimmy_ros.core.physics.parameters import load_parameters
from shimmy_ros.core.text import MODE_NAMES, plural, runway_phrase
from shimmy_ros.tools import simulate_cli


def test_counts_runways_and_modes_read_as_english():
    assert plural(1, 'topic') == '1 topic'
    assert plural(0, 'topic') == '0 topics'
    assert plural(2, 'played topic') == '2 played topics'
    assert plural(3, 'axis', 'axes') == '3 axes'
    assert runway_phrase({'kind': 'iso8608', 'class': 'C', 'seed': 7}) == \
        'an ISO 8608 runway of class C'
    assert runway_phrase({'kind': 'flat'}) == 'a flat runway'
    assert runway_phrase({'kind': 'bump', 'height_m': 0.02}) == \
        'a runway with a 2 cm cosine bump'
    # the README's names of the modes: real time, lockstep, as fast as possible
    assert MODE_NAMES['external'].startswith('lockstep')
    assert MODE_NAMES['realtime'] == 'real time'


def test_a_second_record_true_says_the_old_file_was_closed(run, tmp_path):
    node, probe = run('publish_rate_hz:=200.0')
    states = probe.subscribe('gear_states')
    probe.spin_until(lambda: len(states) > 20, what='states')
    (first,) = sorted((tmp_path / 'runs').glob('*.mcap'))
    answer = probe.call(SetBool, 'record', SetBool.Request(data=True))
    assert answer.success
    assert answer.message.startswith(f'closed {first}; recording ')
    assert mcap_io.read_run(first).complete              # closed before the new one opened
    assert f'recording finalised: {first} (a new file follows)' in node.log()
    assert node.stop() == 0
    files = sorted((tmp_path / 'runs').glob('*.mcap'))
    assert len(files) == 2 and all(mcap_io.read_run(f).complete for f in files)


def test_play_waits_for_one_subscriber_of_one_of_its_topics_and_says_so(tmp_path):
    library = MessageLibrary()
    path = tmp_path / 'two_topics.mcap'
    ns = f'/playwait{tmp_path.name[-6:]}'
    writer = RunWriter(path, {}, library, exclusive_suffix=False)
    states_ch = writer.channel(f'{ns}/gear_states', msgs.JOINT_STATE, msgs.STREAM)
    other_ch = writer.channel(f'{ns}/other_states', msgs.JOINT_STATE, msgs.STREAM)
    codec = library.codec(msgs.JOINT_STATE)
    for k in range(1, 51):
        data = codec.encode(msgs.joint_state(k * 5_000_000, np.full(9, k * 1e-3), np.zeros(9),
                                             10.0, k * 0.05, 0.18, 0.15))
        writer.write(states_ch, k * 5_000_000, data)
        writer.write(other_ch, k * 5_000_000, data)
    writer.close()
    probe = Probe(ns)
    player = subprocess.Popen([sys.executable, '-m', 'shimmy_ros.ros.play', str(path),
                               '--wait-for-subscribers', '1'], cwd=REPO, env=node_env(),
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        # subscribe only once it waits (a subscriber there before it starts is matched at once)
        early = wait_for_output(player, 'waiting for 1 subscriber', timeout=120.0)
        got = probe.subscribe('gear_states', msgs.Qos('reliable', 'volatile', 100))
        probe.spin_until(lambda: len(got) == 50, timeout=60.0, what='all 50 states')
        out = early + player.communicate(timeout=30)[0].decode()
    finally:
        probe.close()
        if player.poll() is None:
            player.kill()
            player.wait()
    assert player.returncode == 0
    assert ('waiting for 1 subscriber on any of the 2 played topics '
            f'({ns}/gear_states, {ns}/other_states); 0 so far') in out, out
    assert f'1 subscriber on {ns}/gear_states; playing in 0.5 s' in out, out
    assert 'playing 100 messages on 2 topics' in out and 'published 100 messages' in out


def test_report_plots_name_their_runs_and_draw_the_critical_speed(tmp_path, monkeypatch):
    path = tmp_path / 'flat12.mcap'
    assert simulate_cli.main(['--speed', '12', '--duration', '1', '--disturbance', '1e-3',
                              '-o', str(path), '--quiet']) == 0
    series = run_report.load_series(path)
    label = plots.run_label(series)
    assert label == 'flat12.mcap (light_aircraft_nose_gear, flat runway, offline)', label
    speed, loop = plots.run_critical_speed(series)
    params = load_parameters()
    assert loop == 'open loop'
    # the critical speed is where the least stable mode crosses zero (test_stability)
    assert abs(stability.least_stable(params, speed).real) < 1e-5
    assert stability.least_stable(params, speed - 0.05).real < 0.0
    figures = []
    monkeypatch.setattr(plots, '_save', lambda fig, p, dpi=120: figures.append(fig) or p)
    plots.write_run_plots([series], tmp_path / 'plots')
    time_histories, envelope = figures[0], figures[1]
    kmh = f'critical speed, open loop: {speed * 3.6:.1f} km/h'
    speed_axis = time_histories.axes[-1]
    legend = [t.get_text() for t in speed_axis.get_legend().get_texts()]
    assert kmh in legend and label in legend
    line = next(ln for ln in speed_axis.get_lines() if ln.get_label() == kmh)
    assert line.get_ydata()[0] == pytest.approx(speed * 3.6)
    vline = next(ln for ln in envelope.axes[0].get_lines() if ln.get_label() == kmh)
    assert vline.get_xdata()[0] == pytest.approx(speed * 3.6)
    assert math.isfinite(speed)


def test_a_timebase_event_is_logged_at_the_stamp_it_describes_and_replayed(tmp_path):
    """A hold of 3 s after 0.5 s of a 200 Hz run, as the node records it.

    The timebase event is logged at the stamp of the first period after the hold; a replay
    still applies it at 0.5 s of simulated time and repeats the recording.
    """
    from runfiles import EPOCH_NS, LIBRARY, make_run
    from shimmy_ros.core.formats.mcap_io import read_run
    from shimmy_ros.core.run import replay
    shift = 3_000_000_000
    after = EPOCH_NS + shift + 505_000_000          # the first period stamped after the hold
    event = LIBRARY.codec(msgs.STRING).encode(msgs.event(
        'timebase', epoch_ns=EPOCH_NS + shift, sim_time_s=0.5))
    inputs = [replay.TimedInput(EPOCH_NS + 500_000_000, 1, 'events', event, written_ns=after)]
    path = make_run(tmp_path / 'held.mcap', seconds=2.0, inputs=inputs)
    run = read_run(path)
    stamps = [t for t, _ in run.channels['/gear_states'].messages]
    assert stamps[99] == EPOCH_NS + 500_000_000 and stamps[100] == after
    events = run.channels['/gear_sim/events'].messages
    assert [t for t, data in events if data == event] == [after]
    due = replay.recorded_inputs(run, run.run_metadata['topics'], run.run_metadata['epoch_ns'])
    held = next(item for item in due if item.data == event)
    assert (held.log_ns, held.write_ns) == (EPOCH_NS + 500_000_000, after)
    out, _ = replay.resimulate(run, tmp_path / 'again.mcap', progress=False)
    again = read_run(out)
    for topic in ('/gear_states', '/tire_wrench', '/gear_sim/events'):
        assert again.channels[topic].messages == run.channels[topic].messages
