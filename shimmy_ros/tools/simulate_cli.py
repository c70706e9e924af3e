"""shimmy_simulate: simulate a scenario offline (no ROS graph) into a run file (MCAP).

The run file has the node's format: gear_states, tire_wrench, /clock and the inputs, with
the metadata a re-simulation needs. Time stamps are simulated time from zero.
"""

import argparse
import functools
from pathlib import Path
import sys

from shimmy_ros.core import plants
from shimmy_ros.core.control.damper import (
    MAX_GAIN_NM_S_PER_RAD, MAX_TORQUE_LIMIT_NM, YawRateDamper)
from shimmy_ros.core.errors import ShimmyError
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.formats.mcap_io import new_run_path, RunWriter
from shimmy_ros.core.live.stream import TeeWriter
from shimmy_ros.core.physics import runway
from shimmy_ros.core.physics.parameters import default_parameter_file
from shimmy_ros.core.progress import Progress
from shimmy_ros.core.run.closed_loop import LockstepLoop
from shimmy_ros.core.run.replay import check_setting, offline_topics, run_metadata, RunEngine
from shimmy_ros.core.run.scenario import load_scenario
from shimmy_ros.core.run.session import SpeedSchedule
from shimmy_ros.core.run.settings import defaults, NODE_PARAMS
from shimmy_ros.core.text import plural
from shimmy_ros.tools import live
from shimmy_ros.tools.common import (
    EXIT_DIVERGED, EXIT_REFUSED, number, numbers, Parser, run_tool, say)

PROG = 'shimmy_simulate'
EPILOG = """examples:
  shimmy_simulate --speed 20 --duration 10 -o run.mcap        # the paper's case above onset
  shimmy_simulate --ramp 0:1:30 --duration 35                 # take-off roll through onset
  shimmy_simulate --ramp 0:1:30 --duration 35 --foxglove      # watch it live in Foxglove
  shimmy_simulate --runway iso8608:C:7 --speed 15 --set aircraft_mass_kg=1300
  shimmy_simulate --runway bump:0.03:1.0:20 --speed 10 --duration 5
  shimmy_simulate --speed 25 --damper-gain 10 --duration 5     # closed loop: gear + damper
  shimmy_simulate --speed 25 --damper-gain 10 --node-param sensors.imu.latency_s=0.005
  shimmy_simulate --speed 25 --damper-gain 10 --scenario config/scenario_sensor_freeze.yaml

--damper-gain runs the lockstep closed loop of gear_sim and shimmy_damper in one process
(the IMU and the actuator on, at the output rate): the file is the one the node pair writes
in lockstep, and shimmy_resimulate replays its commands.

The file's bytes depend only on the arguments: chunks close on simulated time (1 s) or
size, and nothing in it comes from the wall clock.
"""
_LIMITS = {p.name: p.limits for p in NODE_PARAMS}


def _limit(name, option, integer=False):
    lo, hi = _LIMITS[name]
    return functools.partial(_option, option=option, lo=lo, hi=hi, integer=integer)


def _option(text, option, lo, hi, integer=False):
    return number(text, option, lo, hi, integer)


def _ramp(text):
    return tuple(numbers(text, '--ramp', 3, 'START:RATE:END (m/s, m/s^2, m/s)', [
        ('START', *_LIMITS['velocity.ramp_start_m_s'], False),
        ('RATE', *_LIMITS['velocity.ramp_rate_m_s2'], False),
        ('END', *_LIMITS['velocity.ramp_end_m_s'], False)]))


RUNWAY_FORMS = 'flat, bump:HEIGHT:LENGTH:START, iso8608:CLASS:SEED[:LENGTH] or csv:FILE'


def _runway(text):
    kind, _, rest = text.partition(':')
    if kind == 'flat' and not rest:
        return {'runway.kind': 'flat'}
    if kind == 'bump':
        h, length, start = numbers(rest, '--runway bump', 3, 'HEIGHT:LENGTH:START (m)', [
            ('HEIGHT', *_LIMITS['runway.bump_height_m'], False),
            ('LENGTH', *_LIMITS['runway.bump_length_m'], False),
            ('START', *_LIMITS['runway.bump_start_m'], False)])
        return {'runway.kind': 'bump', 'runway.bump_height_m': h,
                'runway.bump_length_m': length, 'runway.bump_start_m': start}
    if kind == 'iso8608':
        parts = rest.split(':')
        if len(parts) in (2, 3) and parts[0].upper() in tuple('ABCDEFGH'):
            out = {'runway.kind': 'iso8608', 'runway.iso_class': parts[0].upper(),
                   'runway.seed': int(number(parts[1], '--runway iso8608 SEED',
                                             *_LIMITS['runway.seed'], integer=True))}
            if len(parts) == 3:
                out['runway.length_m'] = number(parts[2], '--runway iso8608 LENGTH',
                                                *_LIMITS['runway.length_m'])
            return out
    if kind == 'csv' and rest:
        return {'runway.kind': 'csv', 'runway.csv_file': str(Path(rest).resolve())}
    raise argparse.ArgumentTypeError(f'--runway must be {RUNWAY_FORMS}, got {text!r}'[:200])


def build_parser():
    """The command-line interface."""
    parser = Parser(prog=PROG, description=__doc__.split('\n\n')[0], epilog=EPILOG,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--params', type=Path, help='gear parameter YAML (default: shipped set; '
                        'its model: key names the plant)')
    parser.add_argument('--set', dest='overrides', action='append', default=[],
                        metavar='NAME=VALUE', help='override a gear parameter (repeatable)')
    speed = parser.add_mutually_exclusive_group()
    speed.add_argument('--speed', type=_limit('velocity.constant_m_s', '--speed'), default=None,
                       metavar='M_S', help='constant forward speed, m/s (default 15)')
    speed.add_argument('--ramp', type=_ramp, metavar='START:RATE:END',
                       help='take-off roll: start m/s, acceleration m/s^2, final m/s')
    parser.add_argument('--runway', type=_runway, default={'runway.kind': 'flat'},
                        help='flat (default), bump:H:L:START, iso8608:CLASS:SEED[:LENGTH], '
                             'csv:FILE (distance_m,elevation_m)')
    parser.add_argument('--duration', type=_limit('duration_s', '--duration'), default=10.0,
                        help='simulated seconds (up to 1e7)')
    parser.add_argument('--rate', type=_limit('publish_rate_hz', '--rate'), default=1000.0,
                        help='output rate, Hz (1-1000)')
    parser.add_argument('--step', type=_limit('model_step_s', '--step'), default=0.001,
                        help='RK4 step, s (1e-4 to 0.01)')
    parser.add_argument('--disturbance', type=_limit('initial_disturbance_rad', '--disturbance'),
                        default=0.001, help='initial shimmy-angle disturbance, rad (paper: 0.001)')
    out = parser.add_mutually_exclusive_group()
    out.add_argument('-o', '--output', type=Path, help='run file to write (must not exist)')
    out.add_argument('--out-dir', type=Path, default=Path('shimmy_runs'),
                     help='directory for a new timestamped run file (default shimmy_runs)')
    parser.add_argument('--damper-gain', type=functools.partial(
        _option, option='--damper-gain', lo=0.0, hi=MAX_GAIN_NM_S_PER_RAD), metavar='K',
        help='close the loop with the shimmy damper M_a = -K psi_dot (N m s/rad)')
    parser.add_argument('--damper-limit', type=functools.partial(
        _option, option='--damper-limit', lo=1e-6, hi=MAX_TORQUE_LIMIT_NM), default=50.0,
        metavar='N_M',
        help="the damper's torque limit, N m (default 50)")
    live.add_option(parser)
    parser.add_argument('--foxglove-rate', type=live.rate_option('--foxglove-rate'),
                        default=1.0, metavar='FACTOR',
                        help='--foxglove: simulated seconds per wall second (default 1: real '
                             'time; the file is the same)')
    parser.add_argument('--node-param', dest='node_params', action='append', default=[],
                        metavar='NAME=VALUE', help='a gear_sim parameter of the run '
                        '(actuator.*, sensors.*; repeatable)')
    parser.add_argument('--scenario', type=Path, metavar='FILE',
                        help='fault scenario YAML: sensor, actuator and runway events '
                             '(docs/faults.md)')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    return parser


def _node_param(node, text: str) -> None:
    """Apply one --node-param NAME=VALUE (typed by the setting's default)."""
    name, sep, value = text.partition('=')
    if not sep or name not in node:
        raise ShimmyError(f'--node-param must be NAME=VALUE with a gear_sim parameter name, '
                          f'got {text[:100]!r}')
    default = node[name]
    if isinstance(default, bool):
        if value.lower() not in ('true', 'false'):
            raise ShimmyError(f'--node-param {name} must be true or false, got {value!r}')
        node[name] = value.lower() == 'true'
    elif isinstance(default, int):
        node[name] = int(number(value, f'--node-param {name}', -2 ** 63, 2 ** 63, True))
    elif isinstance(default, float):
        node[name] = number(value, f'--node-param {name}', -1e300, 1e300)
    else:
        node[name] = value


def main(argv=None) -> int:
    """Entry point of ``shimmy_simulate``."""
    return run_tool(PROG, lambda: _simulate(build_parser().parse_args(argv)))


def _simulate(args) -> int:
    node = defaults()
    node.update(args.runway)
    node['publish_rate_hz'] = args.rate
    node['model_step_s'] = args.step
    node['initial_disturbance_rad'] = args.disturbance
    node['duration_s'] = args.duration
    if args.ramp:
        node['velocity_source'] = 'ramp'
        (node['velocity.ramp_start_m_s'], node['velocity.ramp_rate_m_s2'],
         node['velocity.ramp_end_m_s']) = args.ramp
    else:
        node['velocity_source'] = 'constant'
        node['velocity.constant_m_s'] = 15.0 if args.speed is None else args.speed
    if args.damper_gain is not None:
        node.update({'actuator.enabled': True, 'sensors.imu.enabled': True,
                     'sensors.imu.rate_hz': args.rate,
                     'actuator.controller_gain_nm_s_per_rad': args.damper_gain})
    for text in args.node_params:
        _node_param(node, text)
    if not args.duration > 0:
        say(PROG, 'error', f'--duration must be positive, got {args.duration!r} s')
        return EXIT_REFUSED
    steps = round(1.0 / (args.rate * args.step))
    if steps < 1 or abs(steps * args.step * args.rate - 1.0) > 1e-6:
        say(PROG, 'error', f'--rate {args.rate:g} Hz: the output period is not a whole '
                           f'number of steps of {args.step:g} s (--step)')
        return EXIT_REFUSED
    for name, value in node.items():
        check_setting(name, value, PROG, ShimmyError)
    gear_file = args.params or default_parameter_file()
    node['gear_file'] = str(gear_file)
    scenario = None
    if args.scenario is not None:
        scenario = load_scenario(args.scenario)
        node['scenario_file'] = str(args.scenario)
    plant, params = plants.load_gear(gear_file, args.overrides)    # (its model: key)
    session = plant.new_session(params, SpeedSchedule.from_settings(node),
                                runway.from_settings(node), args.step, steps, args.disturbance)
    session.configure_rig(node)
    session.set_scenario(scenario)
    loop = None
    if args.damper_gain is not None:
        damper = YawRateDamper(args.damper_gain, args.damper_limit)
        loop = LockstepLoop(session, damper, node['actuator.command_answers'])
    library = MessageLibrary()
    path = args.output or new_run_path(args.out_dir, PROG)
    topics = offline_topics(session, tf=bool(node['tf.enabled']))
    extra = {'gear_file': str(gear_file), 'overrides': list(args.overrides)}
    if loop is not None:
        extra['damper'] = {'gain_nm_s_per_rad': args.damper_gain,
                           'torque_limit_nm': args.damper_limit}
    meta = run_metadata(session, node, 0, topics, 'offline', extra)
    writer = RunWriter(path, meta, library, exclusive_suffix=args.output is None,
                       flush_clock='log')
    n = int(round(args.duration / session.period_s))
    if args.foxglove is not None:
        return _simulate_live(args, session, node, writer, topics, library, loop, n)
    try:
        engine = RunEngine(session, node, 0, writer, topics, library)
        bar = Progress.simulated(args.duration, 'simulating', not args.quiet)
        if loop is None:
            published = engine.run(n, progress=bar)
        else:
            loop.write, loop.clock, loop.tf = engine.write, True, engine.tf
            loop.fault_sink = engine.write_fault_events
            published = 0
            while published < n and not session.diverged:
                published += loop.run(min(n - published, 1000))
                bar.update(session.sim.time_s)
        bar.close(session.sim.time_s)
        if session.diverged:                     # the run ends there, as a batch node's does
            engine.write('events', engine.stamp_ns(), library.codec(msgs.STRING).encode(
                msgs.event('diverged', sim_time_s=session.sim.time_s)))
    finally:
        writer.close()
    return _done(args, session, writer, published)


def _done(args, session, writer, published, status=None) -> int:
    """Print what was written; the exit status."""
    vc = session.linear.open_loop_critical_velocity()
    if status is None:
        status = 'diverged at t = %.3f s' % session.diverged_at_s if session.diverged else 'ok'
    closed = ''
    if session.linear.closed:        # (the loop of the run settings: verdict.loop_from_settings)
        closed = (f'; with the damper (loop delay {session.linear.loop.delay_s * 1e3:g} ms) '
                  f'{session.linear.critical_velocity().describe()}')
    print(f'wrote {writer.path}: {plural(published, "period")} at {args.rate:g} Hz, '
          f'{session.sim.time_s:g} s simulated, {status}; critical velocity {vc.describe()}'
          + closed)
    return EXIT_DIVERGED if session.diverged else 0


def _simulate_live(args, session, node, writer, topics, library, loop, n) -> int:
    """--foxglove: run in blocks of 1 s of simulated time, each streamed as it is written.

    The file is the one written in one go (tested); Ctrl-C ends the run there with status 0,
    the file finalised.
    """
    tee = TeeWriter(writer)
    view = None
    interrupted = False
    published = 0
    try:
        engine = RunEngine(session, node, 0, tee, topics, library)
        if loop is not None:
            loop.write, loop.clock, loop.tf = engine.write, True, engine.tf
            loop.fault_sink = engine.write_fault_events
        view = live.LiveView(PROG, list(tee.specs.values()), args.foxglove, args.foxglove_rate)
        view.wait()
        block = max(1, int(round(1.0 / session.period_s)))
        done = 0
        while done < n and not session.diverged:
            m = min(n - done, block)
            if loop is None:
                published += engine.run(m)
                ran = engine.ran
            else:
                ran = loop.run(m)
                published += ran
            done += ran
            view.send(tee.take(), tee.specs.values())
            if ran == 0:
                break
        if session.diverged:                     # the run ends there, as a batch node's does
            engine.write('events', engine.stamp_ns(), library.codec(msgs.STRING).encode(
                msgs.event('diverged', sim_time_s=session.sim.time_s)))
            view.send(tee.take())
    except KeyboardInterrupt:
        interrupted = True
    finally:
        writer.close()
        if view is not None:
            view.close(linger=not interrupted)
    if interrupted:
        published = int(round(session.sim.time_s / session.period_s))
        return _done(args, session, writer, published,
                     f'ended by Ctrl-C at t = {session.sim.time_s:g} s')
    return _done(args, session, writer, published)


if __name__ == '__main__':
    sys.exit(main())
