"""How gear_sim drives its periods: the three modes' ticks, the time base, clock jumps.

:class:`Drive` is the part of :class:`~shimmy_ros.ros.gear_sim.GearSimNode` that turns a
reference clock into periods: the steady clock (real time, :meth:`Drive.paced_loop`),
``/clock`` messages (lockstep) or slices of wall time (as fast as possible) make periods
due on the grid of :class:`~shimmy_ros.core.run.pacing.Pacer`; each due period is run (one
compiled call), published and recorded, or held (paused, diverged); backlogs beyond
``max_catch_up_s`` and ``/clock`` jumps are handled, logged and told to a replay as
events. What each mode does on pause, reset, divergence and clock jumps is in
docs/node.md ("Modes and clocks").

The mixin reads the node's ``session``, ``pacer``, ``timing``, ``outputs``, ``recorder``,
``p`` (parameters), ``log`` and calls its ``_event`` and ``_poll_inputs``.
"""

import os
import struct
import time
from typing import Optional

from rclpy.duration import Duration

from shimmy_ros.core.errors import InputError
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.mcap_io import TIMEBASE_METADATA
from shimmy_ros.ros.process import EXIT_OK

#: Wall time one as-fast-as-possible callback may run before yielding to the executor, s.
AFAP_SLICE_S = 0.005
#: Wait after the subscribers matched before an as-fast-as-possible run starts, s.
MATCH_SETTLE_S = 0.5
#: Lockstep: how often the node looks for inputs and unfinished catch-up between /clock
#: messages, s.
LOCKSTEP_TICK_S = 0.01
#: Most periods one tick runs (a longer backlog is caught up over the next ticks), and
#: the largest drift of the system clock against the steady clock tolerated before the
#: real-time stamps are re-based on it, ns.
MAX_PERIODS_PER_TICK = 100
SYSTEM_CLOCK_STEP_NS = 100_000_000
#: Real time: how often the paced loop lets the executor run one waiting event (a service
#: call, a parameter change, the 1 s diagnostics timer), ns. Each look costs about 90 us,
#: waiting or not (rclpy 7.1.6's EventsExecutor arms its timeout through its own thread).
SERVE_PERIOD_NS = 10_000_000
#: Exit status of a batch run that diverged (the others: ros/process.py).
EXIT_DIVERGED = 1
_CLOCK = struct.Struct('<iI')
_IMPORTED = time.monotonic()


def process_age_s() -> float:
    """Seconds since this process started (Linux: from /proc; else since this import)."""
    try:
        with open('/proc/self/stat') as stat, open('/proc/uptime') as uptime:
            start_ticks = int(stat.read().rsplit(')', 1)[1].split()[19])
            return float(uptime.read().split()[0]) - start_ticks / os.sysconf('SC_CLK_TCK')
    except (OSError, ValueError, IndexError):
        return time.monotonic() - _IMPORTED


class Drive:
    """The period-driving part of the node (a mixin; see the module docstring)."""

    def stamp_ns(self, index: Optional[int] = None) -> int:
        """Stamp of grid period ``index`` (default: the last one run or held), ns."""
        return (self.epoch_ns or 0) + (self.pacer.index if index is None else index) \
            * self.period_ns

    def now_ns(self) -> Optional[int]:
        """The run's current time (stamps, recording log times), ns.

        None before the first /clock in lockstep (records are then kept until it comes).
        """
        return None if self.epoch_ns is None else self.stamp_ns()

    def paced_loop(self, executor, done) -> bool:
        """Real time: run the periods from this thread, sleeping to each period's deadline.

        An rclpy timer at the publish rate costs more than the period itself: rclpy's
        EventsExecutor runs its timers through a thread of its own, which wakes two or three
        times a period and hands each expiry to this thread through its queue (about 6000
        futex calls a second at 1 kHz, and that thread's 0.035 of a core). Here this thread
        sleeps to the next deadline of the period grid (``time.sleep`` waits on
        CLOCK_MONOTONIC, the steady clock of the grid) and ticks; every SERVE_PERIOD_NS the
        executor runs one event that is waiting, if any (a service answers within about
        10 ms). Returns False (nothing run) in the other modes, which the executor drives;
        returns True when ``done`` completes.
        """
        if self.mode != 'realtime':
            return False
        serve_at = 0
        while not done.done():
            now = time.monotonic_ns()
            if now >= serve_at:
                executor.spin_once(timeout_sec=0)
                now = time.monotonic_ns()
                serve_at = now + SERVE_PERIOD_NS
            due = self.pacer.oldest_due_ns()
            wait = min(due, serve_at) - now
            if wait > 0:
                time.sleep(wait * 1e-9)
                now = time.monotonic_ns()
            if now >= due:
                self._on_tick()
        return True

    def _on_tick(self) -> None:
        """Real time: run the periods due on the steady clock."""
        cpu = time.thread_time_ns()
        wall = time.monotonic_ns()
        if self.pacer.index == 0 and not self._anchored:
            self._anchor_at_first_tick(wall)
        self._poll_inputs(wall)
        shift = self.pacer.observe(wall)
        if shift is not None:
            self._on_shift(shift, wall)
        self._advance(wall, wall, self.pacer.oldest_due_ns(), cpu)

    def _anchor_at_first_tick(self, wall_ns: int) -> None:
        """Real time: period 0 is the first tick (start-up is not lateness)."""
        self._anchored = True
        delta = wall_ns - self.start_steady_ns - self.period_ns
        if delta <= 0:
            return
        self.start_steady_ns += delta
        self.epoch_ns += delta
        self._announced_epoch = self.epoch_ns
        self.pacer.start(self.start_steady_ns)
        self.timing.rebase_reference(self.start_steady_ns)
        self.recorder.add_metadata(TIMEBASE_METADATA, {'epoch_ns': str(self.epoch_ns)})

    def _on_clock(self, data: bytes) -> None:
        """Lockstep: each /clock message makes the periods up to its time due."""
        cpu = time.thread_time_ns()
        wall = time.monotonic_ns()
        if len(data) != 12:
            self.session.reject(InputError('malformed /clock message', 'clock_malformed'))
            return
        sec, nanosec = _CLOCK.unpack_from(data, 4)
        clock_ns = sec * 1_000_000_000 + nanosec
        if not self.pacer.started:
            self.epoch_ns = self._announced_epoch = clock_ns
            self.pacer.start(clock_ns)
            self.timing.reference(clock_ns, False)
            self.recorder.add_metadata(TIMEBASE_METADATA, {'epoch_ns': str(clock_ns)})
            self.recorder.set_time_origin(clock_ns)
            self.log.info(f'lockstep: the first /clock ({clock_ns * 1e-9:.6f} s) starts the '
                          f'run; stamps follow /clock')
        self.recorder.write('/clock', clock_ns, data)
        previous, self._last_clock_ns = self._last_clock_ns, clock_ns
        self._poll_inputs(wall)
        before = self.pacer.backlog
        shift = self.pacer.observe(clock_ns)
        if shift is not None:
            self._on_shift(shift, wall, clock_ns, clock_ns - (previous or clock_ns))
        if before == 0 and self.pacer.backlog:
            self._backlog_since_ns = wall
        self._advance(wall, clock_ns, self._backlog_since_ns, cpu)

    def _on_tick_lockstep(self) -> None:
        """Lockstep between /clock messages: inputs, and a backlog left by a long catch-up."""
        if not self.pacer.started:
            return
        wall = time.monotonic_ns()
        self._poll_inputs(wall)
        if self.pacer.backlog or self.session.paused:
            self._advance(wall, None, self._backlog_since_ns)

    def _on_tick_fast(self) -> None:
        """As fast as possible: run periods for a slice of wall time, then yield."""
        if self.finished or not self._subscribers_ready():
            return
        if self.lockstep:
            self._lockstep_slice()
            return
        wall = time.monotonic_ns()
        self._poll_inputs(wall)
        if self.session.paused:
            return                       # the node is the clock: time stands still
        if self.p['wait_for_subscribers']:
            # back-pressure: never more periods than the publishers keep, then wait until
            # the reliable subscribers acknowledged them
            for _ in range(msgs.STREAM.depth):
                if self.finished or not self._run_period(time.monotonic_ns()):
                    break
            self.outputs.wait_acked(Duration(seconds=1.0))
        else:
            stop_at = wall + int(AFAP_SLICE_S * 1e9)
            now = wall
            while now < stop_at and not self.finished:
                if not self._run_period(now):
                    break
                now = time.monotonic_ns()
        self.timing.reference(time.monotonic_ns(), False)

    def _lockstep_slice(self) -> None:
        """Lockstep co-simulation: each period waits for the command answering the last.

        Runs periods for a slice of wall time; a wait that outlasts the slice goes on in
        the next tick (the executor serves services and diagnostics in between).
        """
        wall = time.monotonic_ns()
        stop_at = wall + int(AFAP_SLICE_S * 1e9)
        link = self.rig_link
        while not self.finished:
            if link.wait(stop_at) == 'pending':
                break
            now = time.monotonic_ns()
            self._poll_inputs(now)
            if self.session.paused or not self._run_period(now) or now >= stop_at:
                break
        self.timing.reference(time.monotonic_ns(), False)

    def _subscribers_ready(self) -> bool:
        """As fast as possible: True once ``wait_for_subscribers`` matched MATCH_SETTLE_S ago.

        Discovery is not symmetric: the publisher sees a subscriber before that subscriber
        accepts its data, so the start waits a little after the match.
        """
        if self._ready_since is None:
            wanted = self.p['wait_for_subscribers']
            if self.outputs.subscriber_count() < wanted:
                return False
            if self.lockstep and not self.rig_link.ready(self.outputs):
                return False
            self._ready_since = time.monotonic()
            self.timing.reference(time.monotonic_ns(), False)
        return (self.p['wait_for_subscribers'] == 0 and not self.lockstep) or \
            time.monotonic() - self._ready_since >= MATCH_SETTLE_S

    def _advance(self, wall_ns: int, reference_ns: Optional[int], oldest_due_wall_ns: int,
                 cpu_ns: Optional[int] = None) -> None:
        """Run (or hold) what is due; at most MAX_PERIODS_PER_TICK periods.

        ``cpu_ns``: the thread's CPU time at the start of the tick (for its work figure).
        """
        holding = self.session.paused or self.session.diverged
        if holding:
            if self.pacer.hold():
                self._timebase_dirty = True
                self.timing.interrupt()
                if self.outputs.has_clock:       # time goes on while the model is held
                    self.outputs.clock(self.stamp_ns())
        else:
            n = self.pacer.due()
            if n:
                self.timing.tick(wall_ns - oldest_due_wall_ns)
                for _ in range(n):
                    if not self._run_period(wall_ns) or self.finished:
                        break
        self.timing.end_tick(wall_ns, reference_ns, holding,
                             0 if cpu_ns is None else time.thread_time_ns() - cpu_ns)

    def _run_period(self, wall_ns: int) -> bool:
        """Run the next grid period; publish and record it. False when it diverged."""
        if self._timebase_dirty:
            self._announce_timebase()
        before = self.stamp_ns()
        values = self.session.step_period()
        stamp = self.stamp_ns(self.pacer.consume())
        if self.session.fault_events:
            self.publish_fault_events(before)
        if values is None:
            self._on_divergence()
            return False
        rig = self.session.rig_messages(stamp) if self.session.rig is not None else ()
        self.outputs.period(stamp, values, rig)
        if self.rig_link is not None:
            self.rig_link.published(rig, stamp)
        self.timing.publish(time.monotonic_ns())
        if self._first_publish_s is None:
            self._first_publish_s = process_age_s()
            self.log.debug(f'first state published {self._first_publish_s:.2f} s after the '
                           f'process started')
        if self.duration_steps and self.session.sim.steps >= self.duration_steps:
            self.finish(EXIT_OK)
        return True

    def _on_shift(self, shift, wall_ns: int, clock_ns: Optional[int] = None,
                  clock_step_ns: int = 0) -> None:
        """A backlog skipped, or /clock jumped: log, count, tell a replay, re-anchor.

        ``clock_step_ns``: lockstep, how far /clock moved from its previous message.
        """
        jump_s = (clock_step_ns if self.mode == 'external' else shift.jump_ns) * 1e-9
        self._timebase_dirty = True
        if shift.kind == 'back':
            self.clock_jumps['back'] += 1
            self.session.reset()
            self.pacer.reanchor(clock_ns)
            self.epoch_ns = self.pacer.start_ns       # lockstep: the grid is the clock's
            self.timing.rebase_reference(clock_ns)
            self.timing.interrupt()
            self._divergence_logged = False
            self.log.warning(f'/clock jumped back by {-jump_s:.6f} s to {clock_ns * 1e-9:.6f} s:'
                             f' the gear was reset to straight rolling and the stamps follow '
                             f'/clock from there (as ROS timers and tf do on a backward jump)')
            self._event('clock_jump', direction='back', jump_s=jump_s)
            self._event('reset')
            return
        limit = self.p['max_catch_up_s']
        if self.mode == 'external':
            self.clock_jumps['forward'] += 1
            self.log.warning(f'/clock jumped forward by {jump_s:.6f} s (more than '
                             f'max_catch_up_s = {limit:g} s): skipped {shift.periods} periods;'
                             f' the model goes on from its state at the new time')
        else:
            self.log.warning(f'the node fell {jump_s:.3f} s behind the clock (more than '
                             f'max_catch_up_s = {limit:g} s): skipped {shift.periods} '
                             f'periods; stamps keep following the clock')
        self._event('clock_jump', direction='forward', jump_s=jump_s,
                    skipped_periods=shift.periods)

    def _announce_timebase(self) -> None:
        """Tell a replay that stamps moved against simulated time (held or skipped periods).

        The event is logged at the stamp it describes: that of the period about to run, the
        first in the new time base (a replay applies it at the simulated time it records,
        see replay.recorded_inputs).
        """
        self._timebase_dirty = False
        sim_ns = int(round(self.session.sim.time_s * 1e9))
        first = self.stamp_ns(self.pacer.index + 1)
        epoch = first - (sim_ns + self.period_ns)
        if epoch == self._announced_epoch:
            return
        self._announced_epoch = epoch
        self._event('timebase', log_ns=first, epoch_ns=epoch)

    def _on_divergence(self) -> None:
        if self._divergence_logged:
            return
        self._divergence_logged = True
        s = self.session
        self._event('diverged')
        if self.batch:
            self.log.error(f'the state diverged at t = {s.diverged_at_s:.3f} s (speed '
                           f'{s.speed_now():.2f} m/s): the batch run ends (exit status '
                           f'{EXIT_DIVERGED})')
            self.finish(EXIT_DIVERGED)
            return
        self.log.error(f'the state diverged at t = {s.diverged_at_s:.3f} s (speed '
                       f'{s.speed_now():.2f} m/s): states are no longer published; call '
                       f'~/reset')

    def finish(self, code: int) -> None:
        """End the run (the main loop stops; the recording is finalised)."""
        self.finished = True
        self.exit_code = code
        self.on_finish()

    def _check_system_clock(self) -> None:
        """Real time: re-base the stamps when the system clock was stepped (NTP, by hand)."""
        if self.mode != 'realtime':
            return
        system = self.get_clock().now().nanoseconds
        drift = system - (self.epoch_ns + (time.monotonic_ns() - self.start_steady_ns))
        if abs(drift) > SYSTEM_CLOCK_STEP_NS:
            self.epoch_ns += drift
            self._timebase_dirty = True
            self.log.warning(f'the system clock was stepped by {drift * 1e-9:+.3f} s: the '
                             f'stamps follow it from now on')
            self._event('clock_jump', direction='system', jump_s=drift * 1e-9)
