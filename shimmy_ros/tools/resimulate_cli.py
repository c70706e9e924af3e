"""shimmy_resimulate: re-run a recorded run's inputs through the model, into a new run file.

With unchanged parameters the new file's gear_states and tire_wrench (and the rig's actuator
and sensor messages) equal the recording's, byte for byte; with ``--set`` overrides it shows
what another gear would have done under the same velocity, runway, events and actuator
commands: a closed-loop run's recorded commands are replayed open loop.

The recording is data: every metadata value is checked, and no file it names is opened. A
run on a CSV or ``runway_profile`` runway carries the profile points itself; for an older
recording without them, give the profile with ``--runway-csv``.
"""

import argparse
from pathlib import Path
import sys

from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.mcap_io import read_run_reporting
from shimmy_ros.core.run.replay import resimulate
from shimmy_ros.core.text import plural
from shimmy_ros.tools.common import EXIT_DIVERGED, Parser, run_tool, warner

PROG = 'shimmy_resimulate'
EPILOG = """examples:
  shimmy_resimulate shimmy_runs/gear_sim_X.mcap -o same.mcap
  shimmy_resimulate shimmy_runs/gear_sim_X.mcap --set wheel_polar_inertia_kg_m2=0.07 -o light.mcap
  shimmy_resimulate old_csv_run.mcap --runway-csv runway.csv -o again.mcap
"""
#: The recorded channels whose payloads a re-simulation needs: its inputs.
INPUT_TYPES = (msgs.TWIST_STAMPED, msgs.PATH, msgs.STRING)
#: WrenchStamped channels that are the node's outputs (the others are actuator commands).
OUTPUT_WRENCHES = ('/' + msgs.TOPICS['tire_wrench'].name,
                   '/' + msgs.TOPICS['actuator_applied'].name)


def keep_input(channel) -> bool:
    """True for a channel a re-simulation replays: velocity, profile, events, commands."""
    return channel.type_name in INPUT_TYPES or (
        channel.type_name == msgs.WRENCH_STAMPED and not channel.topic.endswith(OUTPUT_WRENCHES))


def build_parser():
    """The command-line interface."""
    parser = Parser(prog=PROG, description=__doc__.split('\n\n')[0], epilog=EPILOG,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('run', type=Path, help='recorded run file (.mcap)')
    parser.add_argument('-o', '--output', type=Path, required=True,
                        help='new run file (must not exist)')
    parser.add_argument('--set', dest='overrides', action='append', default=[],
                        metavar='NAME=VALUE', help='override a gear parameter (repeatable)')
    parser.add_argument('--runway-csv', type=Path, metavar='FILE',
                        help='runway profile CSV (distance_m,elevation_m) to use instead of '
                             'the recorded one')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    return parser


def main(argv=None) -> int:
    """Entry point of ``shimmy_resimulate``."""
    return run_tool(PROG, lambda: _resimulate(build_parser().parse_args(argv)))


def _resimulate(args) -> int:
    run = read_run_reporting(args.run, warner(PROG), keep=keep_input)
    stats = {}
    path, published = resimulate(run, args.output, args.overrides, not args.quiet,
                                 args.runway_csv, stats)
    diverged = stats['diverged_at_s']
    status = 'ok' if diverged is None else f'diverged at t = {diverged:.3f} s'
    print(f'wrote {path}: {plural(published, "period")} re-simulated from {args.run}, {status}')
    return 0 if diverged is None else EXIT_DIVERGED


if __name__ == '__main__':
    sys.exit(main())
