"""The ROS-free run logic: pacing, the session's inputs and verdicts, the health report."""

import pytest

from shimmy_ros.core.errors import InputError
from shimmy_ros.core.physics.parameters import load_parameters
from shimmy_ros.core.run import monitor
from shimmy_ros.core.run.pacing import Pacer, TimingStats
from shimmy_ros.core.run.session import GearSession, SpeedSchedule


MS = 1_000_000


def test_pacer_runs_what_is_due_catches_up_and_skips_beyond_the_limit():
    pacer = Pacer(MS, max_per_tick=4, max_backlog=10)
    pacer.start(0)
    assert pacer.observe(MS // 2) is None and pacer.due() == 0
    assert pacer.observe(MS) is None and pacer.due() == 1
    assert pacer.consume() == 1
    pacer.observe(7 * MS + 300_000)                       # a late tick: 6 periods due
    assert pacer.oldest_due_ns() == 2 * MS
    assert pacer.due() == 4 and pacer.late_ticks == 1     # at most 4 a tick, the rest next
    for _ in range(4):
        pacer.consume()
    assert pacer.due() == 2
    pacer.consume(), pacer.consume()
    shift = pacer.observe(30 * MS)                         # 23 due: beyond the backlog limit
    assert shift.kind == 'skip' and shift.periods == 23 and pacer.skipped == 23
    assert pacer.due() == 0 and pacer.index == 30          # no burst later: stamps move on
    assert pacer.observe(31 * MS) is None and pacer.due() == 1
    pacer.consume()
    pacer.observe(40 * MS)
    assert pacer.hold() == 9 and pacer.held == 9 and pacer.due() == 0   # paused
    back = pacer.observe(20 * MS)                          # the reference went back
    assert back.kind == 'back' and back.jump_ns == -20 * MS
    pacer.reanchor(20 * MS)
    assert pacer.deadline_ns(pacer.index) == 20 * MS
    assert pacer.observe(21 * MS) is None and pacer.due() == 1


def test_timing_stats_measure_lateness_from_the_oldest_deadline_and_gaps():
    stats = TimingStats(MS)
    stats.reference(0, held=False)
    for k in range(1, 11):                                 # on time
        stats.tick(100_000)
        stats.publish(k * MS)
        stats.reference(k * MS, held=False)
    stats.tick(50 * MS)                                    # a 50 ms stall, then catch-up
    for k in range(11, 61):
        stats.publish(60 * MS + k * 1000)
    stats.reference(60 * MS, held=False)
    figures = stats.window(60 * MS, 0, 1)
    assert figures.lateness['max'] == pytest.approx(0.050)
    assert figures.gap_max_s == pytest.approx(0.050011)
    assert figures.published == 60 and figures.real_time_factor == pytest.approx(1.0)
    stats.interrupt()                                      # a pause: no gap counted
    stats.publish(500 * MS)
    assert stats.window(500 * MS, 0, 0).gap_max_s == 0.0


def test_speed_schedules():
    ramp = SpeedSchedule('ramp', 0.0, 2.0, 1.5, 5.0)
    assert list(ramp.speeds(0.0, 1.0, 4)) == [2.0, 3.5, 5.0, 5.0]
    down = SpeedSchedule('ramp', 0.0, 5.0, 1.0, 3.0)
    assert list(down.speeds(1.0, 1.0, 3)) == [4.0, 3.0, 3.0]
    with pytest.raises(InputError, match="'constant' or 'ramp'"):
        SpeedSchedule('rocket', 1.0, 0.0, 0.0, 0.0)
    with pytest.raises(InputError, match='finite and non-negative'):
        SpeedSchedule('constant', -1.0, 0.0, 0.0, 0.0)


def test_session_external_speed_divergence_reset_and_report():
    params = load_parameters().replace(tire_law='paper_cubic')   # diverges above onset
    s = GearSession(params, SpeedSchedule('constant', 10.0, 0, 0, 0), steps_per_period=10)
    assert s.velocity_source == 'constant' and s.verdict() == 'decaying'
    s.run_period()
    s.set_external_speed(60.0)
    assert s.velocity_source == 'external' and s.verdict() == 'growing'
    for _ in range(3000):
        if s.run_period() is None:
            break
    assert s.diverged and s.verdict() == 'diverged' and s.diverged_at_s > 0
    assert s.run_period() is None
    level, text, values = monitor.run_status(s, _report(velocity_age_s=0.7))
    assert level == 'ERROR' and 'reset' in text
    assert values['velocity_stale'] is True
    t = s.sim.time_s
    s.reset()
    level, text, values = monitor.run_status(s, _report())
    assert values['verdict'] == 'unstable_at_rest' and level == 'WARN'    # straight, at 60 m/s
    assert 'at rest but unstable' in text and 'growing' not in text
    s.set_schedule(SpeedSchedule('constant', 10.0, 0, 0, 0))
    assert s.run_period() is not None and s.sim.time_s > t       # time runs on after reset
    level, text, values = monitor.run_status(s, _report(velocity_age_s=0.7))
    assert level == 'OK' and values['velocity_stale'] is False   # own source again: not stale
    assert values['velocity_age_s'] == 0.7


def _report(**changes):
    stats = TimingStats(MS)
    figures = stats.window(0, 0, 0)
    fields = {'mode': 'realtime', 'timing': figures, 'pacer': Pacer(MS), 'cpu_share': 0.1,
              'rtf_tolerance': 0.05, 'velocity_age_s': None, 'velocity_timeout_s': 0.5,
              'profile_source': 'flat', 'recording': 'off'}
    fields.update(changes)
    return monitor.RunReport(**fields)


def test_report_warns_on_skips_and_real_time_factor_not_on_jitter():
    s = GearSession(load_parameters(), SpeedSchedule('constant', 10.0, 0, 0, 0),
                    steps_per_period=1)
    for _ in range(5):
        s.run_period()
    stats = TimingStats(MS)
    stats.reference(0, held=False)
    for k in range(1, 1001):                   # 1 s at 1 kHz, every tick late by 0.9 ms
        stats.tick(900_000)
        stats.publish(k * MS)
    stats.reference(1000 * MS, held=False)
    jitter = stats.window(1000 * MS, 0, 400)
    level, text, values = monitor.run_status(s, _report(timing=jitter))
    assert level == 'OK' and values['late_ticks_window'] == 400, text
    for k in range(1001, 1901):                # the next second: 10 % of the periods missing
        stats.publish(k * MS)
    stats.reference(2000 * MS, held=False)
    slow = stats.window(2000 * MS, 0, 0)
    level, text, _ = monitor.run_status(s, _report(timing=slow))
    assert level == 'WARN' and 'real-time factor 0.900' in text
    stats.reference(3000 * MS, held=False)
    skipped = stats.window(3000 * MS, 7, 0)
    level, text, _ = monitor.run_status(s, _report(timing=skipped))
    assert level == 'WARN' and '7 periods skipped' in text


def test_the_compiled_period_step_gives_the_integrators_bits():
    """GearSession's one-call period step against Simulator.advance_schedule + rhs."""
    import numpy as np
    from shimmy_ros.core.physics import model, runway
    from shimmy_ros.core.physics.integrate import sample_profile, Simulator
    params = load_parameters()
    profile = runway.cosine_bump(0.02, 1.0, 5.0)
    schedule = SpeedSchedule('ramp', 0.0, 5.0, 8.0, 40.0)
    session = GearSession(params, schedule, profile, 1e-3, 5, 1e-3)
    sim = Simulator(params, profile, 1e-3)
    sim.disturb(1e-3)
    for _ in range(1500):
        sample = session.run_period()
        speeds = schedule.speeds(sim.time_s, sim.dt_s, 5)
        sim.advance_schedule(speeds, record_every=5)
        v = float(speeds[-1])
        q, slope = sample_profile(profile.distance_m, profile.elevation_m, sim.distance_m)
        rates = model.rhs(sim.state, v, q, v * slope, sim._coefficients)   # runway included
        assert np.array_equal(sample.state, sim.state) and np.array_equal(sample.rates, rates)
        assert np.array_equal(sample.outputs, sim.last_outputs)
        assert sample.distance_m == sim.distance_m
    assert session.sim.time_s == sim.time_s > 7.0
