"""shimmy_urdf: print the URDF of a gear file's gear (for robot_state_publisher, RViz2, Foxglove).

The URDF is generated from the gear's parameters (:mod:`shimmy_ros.core.geometry`): strut
axis with its rake, the gear_states joints of the gear file's plant (its ``model:`` key;
dsj2023: psi, delta, z_t, z_s, lambda and wheel), link lengths, caster and wheel radius,
masses and inertias. Without a gear file: the shipped default gear, or with ``--model`` that
plant's shipped values. The shipped gear's URDF is also installed as share/shimmy_ros/urdf/.
"""

import argparse
from pathlib import Path
import sys

from shimmy_ros.core import plants
from shimmy_ros.core.errors import RecordingError
from shimmy_ros.tools.common import Parser, run_tool

PROG = 'shimmy_urdf'
EPILOG = """examples:
  shimmy_urdf                                   # the shipped default gear
  shimmy_urdf my_gear.yaml > my_gear.urdf
  shimmy_urdf my_gear.yaml -o my_gear.urdf
  shimmy_urdf config/plant_thota2009.yaml      # another plant's gear (its model: key)
  shimmy_urdf --model towed_wheel              # a plant's shipped values
"""


def build_parser():
    """The command-line interface."""
    parser = Parser(prog=PROG, description=__doc__.split('\n\n')[0], epilog=EPILOG,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('gear_file', type=Path, nargs='?', default=None,
                        help='gear parameter file (YAML); default: the shipped gear')
    parser.add_argument('--model', choices=plants.names(), default=None,
                        help='the plant when the gear file names none (default '
                        f'{plants.DEFAULT_PLANT}; its shipped values without a file)')
    parser.add_argument('-o', '--output', type=Path, default=None,
                        help='write the URDF to this file instead of standard output')
    return parser


def _main(args) -> int:
    from shimmy_ros.core.geometry.urdf import gear_urdf
    text = gear_urdf(args.gear_file, args.model)
    if args.output is None:
        sys.stdout.write(text)
        return 0
    try:
        args.output.write_text(text, encoding='utf-8')
    except OSError as exc:
        raise RecordingError(f'cannot write {args.output}: {exc.strerror}') from None
    return 0


def main(argv=None) -> int:
    """Entry point of ``shimmy_urdf``."""
    return run_tool(PROG, lambda: _main(build_parser().parse_args(argv)))


if __name__ == '__main__':
    sys.exit(main())
