"""shimmy_fmu: the gear plant as an FMI 2.0 co-simulation FMU with its C sources.

Writes one .fmu file: modelDescription.xml (inputs: forward speed, the moment about the strut
axis, runway elevation and its rate; outputs: the 9 states, the tire forces, the IMU's gyro
and lateral acceleration, the yaw encoder; the gear's parameters with units, the gear file's
values as start values), the C sources (the same model and RK4 step as the Python model) and
the shared library for this platform, built here with the C compiler. Simulink, Dymola,
OpenModelica, TwinCAT and fmpy load it; tools that compile FMUs themselves use the sources.
"""

import argparse
from pathlib import Path
import sys

from shimmy_ros.core.fmu import build
from shimmy_ros.core.physics.parameters import (
    apply_overrides, default_parameter_file, load_parameters)
from shimmy_ros.tools.common import Parser, run_tool

PROG = 'shimmy_fmu'
EPILOG = """examples:
  shimmy_fmu -o gear.fmu                                  # the shipped light-aircraft gear
  shimmy_fmu my_gear.yaml -o my_gear.fmu --set tire_law=magic_formula
  python -m fmpy simulate gear.fmu --stop-time 10 --output-interval 0.001   # try it (fmpy)
"""


def build_parser():
    """The command-line interface."""
    parser = Parser(prog=PROG, description=__doc__.split('\n\n')[0], epilog=EPILOG,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('params', nargs='?', type=Path, default=None,
                        help='gear parameter YAML (default: the shipped light-aircraft set)')
    parser.add_argument('-o', '--output', type=Path, required=True,
                        help='the FMU to write (.fmu; replaced if it exists)')
    parser.add_argument('--set', dest='overrides', action='append', default=[],
                        metavar='NAME=VALUE', help='override one parameter (repeatable)')
    parser.add_argument('--compiler', default='cc', help='C compiler (default cc)')
    return parser


def _main(args) -> int:
    path = args.params if args.params is not None else default_parameter_file()
    params = apply_overrides(load_parameters(path), args.overrides)
    out = build.build_fmu(params, args.output, path.stem, args.compiler)
    table = build.variables(params)
    counts = {c: sum(v.causality == c for v in table) for c in ('input', 'output', 'parameter')}
    print(f'wrote {out}: FMI 2.0 co-simulation, {counts["input"]} inputs, '
          f'{counts["output"]} outputs, {counts["parameter"]} parameters (start values from '
          f'{path.name}), C sources and binaries/linux64/{build.MODEL_IDENTIFIER}.so')
    return 0


def main(argv=None) -> int:
    """Entry point of ``shimmy_fmu``."""
    return run_tool(PROG, lambda: _main(build_parser().parse_args(argv)))


if __name__ == '__main__':
    sys.exit(main())
