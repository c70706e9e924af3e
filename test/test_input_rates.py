"""Input-rate accounting (issue 18 item 7, issue 21 item 4).

Rates over real intervals, per publisher, and a flood is more than the queue holds per tick,
not a lost message.

The streams are scripted: sequence numbers and publishers as a middleware reports them, polls
at a tick period, windows at given steady times (ns). Expected figures are counted by hand.
"""

import pytest

from shimmy_ros.core.physics.parameters import load_parameters
from shimmy_ros.core.run.inputs import InputCounter, RejectionLog
from shimmy_ros.core.run.monitor import run_status, RunReport
from shimmy_ros.core.run.pacing import Pacer, TimingStats
from shimmy_ros.core.run.session import GearSession, SpeedSchedule

MS = 1_000_000
A, B = b'\x01' * 16, b'\x02' * 16


def _poll(counter, messages):
    for sequence, publisher in messages:
        counter.took(sequence, publisher)
    counter.tick(len(messages))


def test_two_100_hz_publishers_are_200_messages_a_second_and_no_flood():
    counter = InputCounter('velocity', budget=10, start_ns=0)
    seq = {A: 500, B: 7}                      # both started long before we subscribed
    for k in range(200):                     # 1 s of 200 Hz ticks, one message of each per 2
        if k % 2 == 0:
            seq[A] += 1
            seq[B] += 1
            _poll(counter, [(seq[A], A), (seq[B], B)])
        else:
            _poll(counter, [])
    w = counter.window(1000 * MS)
    assert w['offered_hz'] == pytest.approx(200.0) and w['taken_hz'] == pytest.approx(200.0)
    assert w['dropped'] == 0 and w['publishers'] == 2 and not w['flood']


def test_the_first_window_is_measured_from_the_start_not_over_nothing():
    counter = InputCounter('actuator_command', budget=10, start_ns=5000 * MS)
    for k in range(1, 201):                  # 200 commands in the first 0.5 s
        _poll(counter, [(k, A)])
    w = counter.window(5500 * MS)
    assert w['offered_hz'] == pytest.approx(400.0) and not w['flood']
    # without a known start the rates of the first window are not invented
    blind = InputCounter('velocity', budget=10)
    _poll(blind, [(1, A)])
    assert blind.window(1000 * MS)['offered_hz'] == 0.0


def test_one_lost_message_of_a_20_hz_publisher_is_dropped_not_a_flood():
    counter = InputCounter('velocity', budget=10, start_ns=0)
    for k in range(1, 21):
        _poll(counter, [] if k == 7 else [(k, A)])
        for _ in range(9):
            _poll(counter, [])
    w = counter.window(1000 * MS)
    assert w['offered_hz'] == pytest.approx(20.0) and w['taken_hz'] == pytest.approx(19.0)
    assert w['dropped'] == 1 and not w['flood']


def test_a_1_khz_stream_with_a_late_tick_is_no_flood_and_20_khz_is():
    counter = InputCounter('actuator_command', budget=10, start_ns=0)
    seq = 0
    for tick in range(200):                  # 1 kHz into 200 Hz ticks; one tick 30 ms late
        arrived = 30 if tick == 100 else 5
        kept = min(arrived, 10)               # the keep-last queue holds the newest 10
        seq += arrived
        _poll(counter, [(seq - kept + i + 1, A) for i in range(kept)])
    w = counter.window(1000 * MS)
    assert w['dropped'] == 20 and not w['flood']
    # a stall that cost 150 of the 200 ticks: dropped, but no flood at the nominal rate
    for tick in range(50):
        seq += 20
        _poll(counter, [(seq - 10 + i + 1, A) for i in range(10)])
    stalled = counter.window(2000 * MS, tick_hz=200.0)
    assert stalled['dropped'] == 500 and not stalled['flood']
    assert counter.window(2000 * MS + 1, tick_hz=200.0)['offered_hz'] == 0.0
    for tick in range(200):                  # 20 kHz: 100 a tick, 10 kept
        seq += 100
        _poll(counter, [(seq - 10 + i + 1, A) for i in range(10)])
    w = counter.window(3000 * MS, tick_hz=200.0)
    assert w['offered_hz'] == pytest.approx(20000.0) and w['flood']
    assert w['full_ticks'] == 200


def test_publishers_that_interleave_are_followed_each_by_its_own_numbers():
    counter = InputCounter('velocity', budget=10, start_ns=0)
    _poll(counter, [(100, A), (3, B), (101, A), (4, B), (103, A)])   # A's 102 was lost
    w = counter.window(1000 * MS)
    assert w['offered_hz'] == pytest.approx(6.0) and w['dropped'] == 1


def test_the_status_calls_a_flood_only_when_the_window_says_so():
    session = GearSession(load_parameters(), SpeedSchedule('constant', 10.0, 0.0, 0.0, 0.0),
                          dt_s=1e-3, steps_per_period=5)
    for _ in range(20):
        session.run_period()
    period_ns = int(round(session.period_s * 1e9))
    quiet = {'taken_hz': 19.0, 'offered_hz': 20.0, 'dropped': 1, 'full_ticks': 0,
             'publishers': 1, 'polls': 200, 'flood': False}
    flood = dict(quiet, offered_hz=20000.0, dropped=19000, flood=True)
    for figures, expected in ((quiet, False), (flood, True)):
        report = RunReport(
            mode='realtime', timing=TimingStats(period_ns).window(0, 0, 0),
            pacer=Pacer(period_ns), cpu_share=0.1, rtf_tolerance=0.05, velocity_age_s=None,
            velocity_timeout_s=0.5, profile_source='flat', recording='off',
            inputs={'velocity': figures})
        _, text, values = run_status(session, report)
        assert ('velocity flood' in text) is expected, text
        assert values['input.velocity.dropped'] == figures['dropped']
        assert values['input.velocity.publishers'] == 1


def test_a_rejection_line_is_one_capped_line_whatever_the_reason():
    lines = []
    log = RejectionLog(lines.append)
    log.rejected('velocity message', 'velocity_malformed', 'x' * 100_000 + '\nsecond line')
    log.rejected('velocity message', 'velocity_malformed', 'y' * 100_000)
    log.flush()
    assert len(lines) == 2 and all('\n' not in line and len(line) < 500 for line in lines)
