"""gear_sim's clocks over DDS: stamps equal the clock they claim, runs end, honest reports.

Lockstep runs are driven by the test's own /clock messages, one period at a time, so their
checks are exact. Real-time checks compare stamps with durations the test measured on its
side of a service call, in the one direction load cannot break (a pause seen by the node
is at least as long as the test's).
"""

import json
import time
import warnings

from std_srvs.srv import SetBool, Trigger

from rosutil import values
from shimmy_ros.core.formats import mcap_io
from shimmy_ros.core.formats import messages as msgs

PERIOD_NS = 5_000_000
S = 1_000_000_000
BIG = msgs.Qos('reliable', 'volatile', 1000)


def _stamps(states):
    return [msgs.stamp_to_ns(m['header']['stamp']) for _, m in states]


class _Clock:
    """Drives a lockstep node: publish /clock, wait for the state it makes due."""

    def __init__(self, probe, states):
        self.probe, self.states = probe, states

    def start(self, t_ns):
        """Step from t_ns until states arrive (discovery); returns the clock reached."""
        self.probe.wait_matched('clock')
        end = time.monotonic() + 30.0
        while not self.states:
            assert time.monotonic() < end, 'no state for the first /clock messages'
            t_ns += PERIOD_NS
            self.probe.publish('clock', msgs.clock(t_ns))
            self.probe.spin_for(0.02)
        return _stamps(self.states)[-1]

    def step(self, t_ns, expect=True):
        """Publish /clock = t_ns; with ``expect``, wait for the state stamped t_ns."""
        self.probe.publish('clock', msgs.clock(t_ns))
        if expect:
            self.probe.spin_until(lambda: self.states and _stamps(self.states)[-1] == t_ns,
                                  10.0, f'the state stamped {t_ns}')
        else:
            self.probe.spin_for(0.05)


def test_lockstep_stamps_equal_clock_through_jumps_pause_and_reset(run):
    node, probe = run('use_sim_time:=true', 'publish_rate_hz:=200.0', 'record:=false',
                      'velocity.constant_m_s:=5.0')
    states = probe.subscribe('gear_states', BIG)
    events = probe.subscribe('events', BIG)
    probe.subscribe('diagnostics')
    clock = _Clock(probe, states)
    t = t0 = clock.start(1000 * S)
    start = time.monotonic()
    while time.monotonic() - start < 1.3 or len(states) < 20:   # a report window of steps
        t += PERIOD_NS
        clock.step(t)
    ok = probe.wait_diagnostics(lambda v: float(v['sim_time_s']) > 0.1, 'a lockstep report')
    lockstep_ok = [s for s in probe.statuses() if values(s)['published_periods'] != '0']
    assert lockstep_ok and all(s['level'] == 0 for s in lockstep_ok), \
        [s['message'] for s in lockstep_ok]
    assert float(ok['real_time_factor']) == 1.0 or ok['real_time_factor'] == 'nan'
    assert _stamps(states) == list(range(t0, t + 1, PERIOD_NS))
    wheel = states[-1][1]['position'][5]

    t += 78 * S                                       # forward jump beyond max_catch_up_s
    clock.step(t, expect=False)
    t += PERIOD_NS
    clock.step(t)
    assert _stamps(states)[-1] == t
    # the model went on from where it was: one period further along the runway
    step = states[-1][1]['position'][5] - wheel
    assert 0.0 < step < 2 * 5.0 * 0.005 / 0.18

    back_s = (500 * S - t) / S
    t = 500 * S                                       # backward jump: reset, as ROS does
    clock.step(t, expect=False)
    for _ in range(3):
        t += PERIOD_NS
        clock.step(t)
    assert states[-1][1]['position'][0] == 0.0         # straight rolling again

    assert probe.call(SetBool, 'pause', SetBool.Request(data=True)).success
    count = len(states)
    for _ in range(4):
        t += PERIOD_NS
        clock.step(t, expect=False)
    assert len(states) == count                        # paused: no states, clock runs on
    assert probe.call(SetBool, 'pause', SetBool.Request(data=False)).success
    t += PERIOD_NS
    clock.step(t)                                      # the stamp is the clock's again

    assert probe.call(Trigger, 'reset', Trigger.Request()).success
    t += PERIOD_NS
    clock.step(t)
    last = probe.wait_diagnostics(lambda v: v['clock_jumps_back'] == '1', 'jump counts')
    assert last['clock_jumps_forward'] == '1'
    node.stop()
    kinds = [json.loads(m['data'])['event'] for _, m in events]
    for kind in ('clock_jump', 'reset', 'pause', 'resume', 'timebase'):
        assert kind in kinds, kinds
    jumps = [json.loads(m['data']) for _, m in events
             if json.loads(m['data'])['event'] == 'clock_jump']
    assert [j['direction'] for j in jumps] == ['forward', 'back']
    assert '/clock jumped forward by 78.000000 s' in node.log()
    assert f'/clock jumped back by {-back_s:.6f} s to 500.000000 s' in node.log()


def test_realtime_stamps_follow_the_clock_through_pause_and_divergence(run):
    node, probe = run('publish_rate_hz:=200.0', 'record:=false',
                      'velocity.constant_m_s:=10.0', 'gear.tire_law:=paper_cubic')
    states = probe.subscribe('gear_states', BIG)
    probe.subscribe('diagnostics')
    probe.spin_until(lambda: len(states) > 20, what='first states')

    assert probe.call(SetBool, 'pause', SetBool.Request(data=True)).success
    paused_at = time.monotonic()
    probe.spin_for(1.0)
    count, before = len(states), _stamps(states)[-1]
    held = time.monotonic() - paused_at
    assert probe.call(SetBool, 'pause', SetBool.Request(data=False)).success
    probe.spin_until(lambda: len(states) > count + 5, what='states after the pause')
    after = _stamps(states)[count]
    assert after - before >= (held - 0.010) * S        # the stamps kept the clock's time
    later = _stamps(states)[count:]
    assert {b - a for a, b in zip(later, later[1:])} == {PERIOD_NS}

    probe.publish_until('velocity', msgs.twist(0, 60.0),
                        lambda: states[-1][1]['velocity'][5] == 60.0 / 0.18, 'speed 60')
    probe.call(Trigger, 'disturb', Trigger.Request())
    probe.wait_diagnostics(lambda v: v['verdict'] == 'diverged', 'divergence', timeout=30.0)
    diverged_at = time.monotonic()
    count, before = len(states), _stamps(states)[-1]
    probe.spin_for(0.5)
    probe.publish_until('velocity', msgs.twist(0, 10.0),
                        lambda: values(probe.diagnostics())['speed_m_s'] == '10', 'speed 10')
    held = time.monotonic() - diverged_at
    assert probe.call(Trigger, 'reset', Trigger.Request()).success
    probe.spin_until(lambda: len(states) > count + 5, what='states after the reset')
    assert _stamps(states)[count] - before >= (held - 0.010) * S
    node.stop()


def test_a_diverged_batch_run_ends_by_itself_with_its_error_status(run, tmp_path):
    # the paper's cubic tire law: its force reverses at large slip, so the run diverges
    node, probe = run('as_fast_as_possible:=true', 'duration_s:=600.0',
                      'velocity.constant_m_s:=60.0', 'publish_rate_hz:=200.0',
                      'gear.tire_law:=paper_cubic')
    assert node.proc.wait(60) == 1
    log = node.log()
    assert 'the batch run ends (exit status 1)' in log and 'recording finalised' in log
    (path,) = sorted((tmp_path / 'runs').glob('*.mcap'))
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        rec = mcap_io.read_run(path)
    assert rec.complete
    clocks = rec.channels['/clock'].messages
    states = rec.channels[probe.topic('gear_states')].messages
    # /clock advanced once per period run, never stuck at one stamp
    assert len(clocks) == len(states) == len({t for t, _ in clocks}) > 100
    events = [json.loads(m['data'])['event'] for _, m in rec.decoded(probe.topic('events'))]
    assert events == ['diverged']


def test_diagnostics_at_1_khz_count_late_ticks_and_warn_only_on_skips_or_real_time(run):
    node, probe = run('publish_rate_hz:=1000.0', 'record:=false')
    probe.subscribe('diagnostics')
    probe.spin_until(lambda: len(probe.statuses()) >= 4, 30.0, 'four reports')
    node.stop()
    reports = probe.statuses()[1:]                    # the first window has the start in it
    for status in reports:
        v = values(status)
        assert 'late' not in status['message'], status['message']
        if status['level'] != 0:                      # on a loaded machine: justified WARNs
            skipped = int(v['skipped_periods_window']) > 0
            rtf = abs(float(v['real_time_factor']) - 1.0) > 0.05
            assert status['level'] == 1 and (skipped or rtf), status['message']
        assert float(v['tick_lateness_max_ms']) >= float(v['tick_lateness_p99_ms']) >= 0.0
        assert float(v['publication_gap_max_ms']) >= 0.5
    assert int(values(reports[-1])['ticks']) > 1000
