"""The run's health report (published as /diagnostics by the node), computed without ROS.

What raises the level, and what does not:

* ERROR: the state diverged (until ``~/reset``).
* WARN: periods were skipped (the node fell more than ``max_catch_up_s`` behind, or /clock
  jumped), the real-time factor of the window is off by more than its tolerance, an input
  flood (more messages offered than the queue holds per tick), an external velocity
  older than ``velocity_timeout_s`` while it is the source, a failed recording, a shimmy
  verdict of :data:`verdict.WARNINGS` (self-excited growth, a limit cycle, a gear at rest
  in an unstable equilibrium: :mod:`~shimmy_ros.core.analysis.verdict`), an actuator
  command that timed out (zero moment applied) and lockstep waits for a command that
  timed out.
* Not a shimmy warning: a forced response to the runway or a transient below the
  (closed-loop) critical velocity (verdict ``forced_response`` or ``decaying``).
* Not raised: late ticks that caught up (normal jitter: counted and shown, with the
  lateness percentiles and the largest publication gap), a stale velocity once the node's
  own source is back, a pause.
"""

import dataclasses
import math
from typing import Any, Dict, List, Optional, Tuple

from shimmy_ros.core.analysis import verdict as verdicts
from shimmy_ros.core.run.pacing import Pacer, rtf_tolerance, WindowFigures
from shimmy_ros.core.run.session import GearSession

STATUS_SUFFIX = ': simulation'
#: Below this shimmy amplitude a gear is at rest (exactly straight after a reset), rad.
AT_REST_RAD = verdicts.AT_REST_RAD


@dataclasses.dataclass
class RunReport:
    """What the node knows about one report window, besides the session itself."""

    mode: str                                   # realtime | as_fast_as_possible | external
    timing: WindowFigures
    pacer: Pacer
    cpu_share: float
    rtf_tolerance: float
    velocity_age_s: Optional[float]
    velocity_timeout_s: float
    profile_source: str
    recording: str
    profile_age_s: Optional[float] = None
    inputs: Dict[str, Dict[str, float]] = dataclasses.field(default_factory=dict)
    clock_jumps: Dict[str, int] = dataclasses.field(default_factory=dict)
    first_state_s: Optional[float] = None
    started: bool = True
    analysis_ready: bool = True     # False while the stability analysis is being compiled
    rig_values: Dict[str, Any] = dataclasses.field(default_factory=dict)
    rig_problems: List[str] = dataclasses.field(default_factory=list)


def _ms(seconds: float) -> float:
    return 1e3 * seconds


def run_status(session: GearSession, report: RunReport) -> Tuple[str, str, Dict[str, Any]]:
    """(level, message, values) of the simulation status."""
    t = report.timing
    pacer = report.pacer
    speed = session.speed_now()
    amplitude = session.shimmy_amplitude_rad
    measured = session.oscillation()
    linear = session.analysis
    loop = linear.describe_loop()
    if linear is not session.linear:
        loop = f'open: no controller command in effect ({session.linear.describe_loop()})'
    if report.analysis_ready:
        critical = session.critical
        verdict = session.verdict()
        growth = session.growth_rate_per_s()
        open_loop = linear.open_loop_critical_velocity()
    else:       # without the linear rate nothing tells self-excited growth from forcing
        critical, growth, open_loop = None, 'pending', None
        verdict = 'diverged' if session.diverged else 'pending'
    found = critical is not None and critical.found
    pending = 'pending' if critical is None else 'none'
    external = session.velocity_source == 'external'
    stale = external and report.velocity_age_s is not None and \
        report.velocity_age_s > report.velocity_timeout_s
    rejections = dict(session.rejections)
    values: Dict[str, Any] = {
        'mode': report.mode,
        'sim_time_s': session.sim.time_s,
        'real_time_factor': t.real_time_factor,
        'real_time_factor_short_min': t.rtf_short_min,
        'real_time_factor_short_max': t.rtf_short_max,
        'real_time_factor_run': t.real_time_factor_run,
        'cpu_share_of_one_core': report.cpu_share,
        'published_periods': t.published,
        'ticks': pacer.ticks,
        'late_ticks': pacer.late_ticks,
        'late_ticks_window': t.late_ticks,
        'skipped_periods': pacer.skipped,
        'skipped_periods_window': t.skipped,
        'held_periods': pacer.held,
        'tick_lateness_p50_ms': _ms(t.lateness['p50']),
        'tick_lateness_p99_ms': _ms(t.lateness['p99']),
        'tick_lateness_max_ms': _ms(t.lateness['max']),
        'tick_lateness_max_run_ms': _ms(t.lateness_run_max_s),
        'publication_gap_max_ms': _ms(t.gap_max_s),
        'publication_gap_max_run_ms': _ms(t.gap_max_run_s),
        'tick_work_max_ms': _ms(t.work_max_s),
        'tick_work_max_run_ms': _ms(t.work_max_run_s),
        'velocity_source': session.velocity_source,
        'speed_m_s': speed,
        'velocity_age_s': 'never' if report.velocity_age_s is None else report.velocity_age_s,
        'velocity_stale': stale,
        'runway_profile': report.profile_source,
        'runway_profile_age_s': ('never' if report.profile_age_s is None
                                 else report.profile_age_s),
        'critical_velocity_m_s': critical.speed_m_s if found else pending,
        'critical_velocity_km_h': critical.speed_km_h if found else pending,
        'critical_velocity_loop': loop,
        'critical_velocity_open_loop_m_s': (open_loop.speed_m_s if open_loop is not None
                                            and open_loop.found else pending),
        'speed_over_critical': (speed / critical.speed_m_s) if found else 0.0,
        'verdict': verdict,
        'growth_rate_per_s': growth,
        'measured_growth_rate_per_s': (measured.growth_rate_per_s if measured is not None
                                       else 'none'),
        'shimmy_amplitude_rad': amplitude,
        # the shimmy measured over the last VERDICT_WINDOW_S: half peak-to-peak and frequency
        'shimmy_oscillation_amplitude_rad': (measured.amplitude_rad if measured is not None
                                             else 'none'),
        'shimmy_frequency_hz': measured.frequency_hz if measured is not None else 'none',
        'paused': session.paused,
        'recording': report.recording,
        'clock_jumps_forward': report.clock_jumps.get('forward', 0),
        'clock_jumps_back': report.clock_jumps.get('back', 0),
        'first_state_after_start_s': ('not yet' if report.first_state_s is None
                                      else report.first_state_s),
        'rejected_total': sum(rejections.values()),
    }
    for kind, count in sorted(rejections.items()):
        values[f'rejected.{kind}'] = count
    values.update(report.rig_values)
    floods = []
    for name, figures in report.inputs.items():
        for key in ('taken_hz', 'offered_hz', 'dropped', 'full_ticks', 'publishers'):
            if key in figures:
                values[f'input.{name}.{key}'] = figures[key]
        if figures.get('flood'):
            floods.append(f'{name} flood: about {figures["offered_hz"]:.0f} messages/s '
                          f'offered, {figures["taken_hz"]:.0f}/s taken (the newest of each '
                          f'tick; {figures["dropped"]:.0f} dropped)')
    if verdict == 'diverged':
        return ('ERROR', f'diverged at t = {session.diverged_at_s:.3f} s: call ~/reset',
                values)
    problems = []
    if t.skipped:
        problems.append(f'{t.skipped} periods skipped')
    tolerance = rtf_tolerance(report.rtf_tolerance, session.period_s, t.span_s)
    keeps_time = report.mode != 'as_fast_as_possible' and report.started and \
        not session.paused and t.published > 0
    if keeps_time and math.isfinite(t.real_time_factor) and \
            abs(t.real_time_factor - 1.0) > tolerance:
        problems.append(f'real-time factor {t.real_time_factor:.3f} (tolerance '
                        f'{tolerance:.3f})')
    problems.extend(floods)
    problems.extend(report.rig_problems)
    if stale:
        problems.append(f'velocity stale ({report.velocity_age_s:.2f} s old, held)')
    if report.recording.startswith('failed'):
        problems.append('recording ' + report.recording)
    critical_text = (f'{"closed-loop " if linear.closed else ""}critical '
                     + (f'{critical.speed_m_s:.1f} m/s' if found else pending))
    if verdict == 'growing':
        seen = ('' if measured is None else
                f', measured {measured.growth_rate_per_s:+.3f} 1/s')
        problems.append(f'shimmy growing at {speed:.1f} m/s ({critical_text}): self-excited, '
                        f'growth rate {growth:+.3f} 1/s{seen}')
    if verdict == 'unstable_at_rest':
        problems.append(f'at rest but unstable at {speed:.1f} m/s ({critical_text}): any '
                        f'disturbance will grow')
    if verdict == 'limit_cycle':
        problems.append(f'sustained shimmy (limit cycle) at {speed:.1f} m/s: '
                        f'{math.degrees(measured.amplitude_rad):.2f} deg at '
                        f'{measured.frequency_hz:.2f} Hz ({critical_text})')
    if problems:
        return 'WARN', '; '.join(problems), values
    text = f'{verdict} at {speed:.1f} m/s'
    if verdict == 'forced_response':
        text = (f'forced response to the runway at {speed:.1f} m/s (stable: growth rate '
                f'{growth:+.3f} 1/s, {critical_text})')
    return 'OK', text + (' (paused)' if session.paused else ''), values
