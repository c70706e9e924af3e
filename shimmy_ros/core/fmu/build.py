"""The gear plant as an FMI 2.0 co-simulation FMU that carries its C sources.

:func:`build_fmu` writes ``modelDescription.xml`` (the variables with their units: inputs,
outputs, the gear's parameters with the values of a gear file as start values), the C
sources (``c/gear_model.h``: the model and its RK4 step, the same code and order as the
compiled Python model; ``c/fmu_gear.c``: the FMI 2.0 functions; ``layout.h`` and
``variables.h``, written here from :mod:`model` and the variable table) and the binary for
this platform (``binaries/linux64``, built with the C compiler here) into one zip file.

The FMU steps the model with fixed RK4 steps of ``model_step_s`` (a communication step
must be a whole number of them), holding its inputs over a communication step: forward
speed, the moment about the strut axis (an actuator's, eq 8's M_a), the runway elevation
under the tire and its rate. A step that diverges (a non-finite or runaway state, as the
Python model's ``Status``) returns fmi2Discard, keeps the last good state and sets
``diverged``; no output is ever NaN.
"""

import dataclasses
import math
from pathlib import Path
import shutil
import subprocess
import tempfile
from typing import List, Optional
import uuid
from xml.sax.saxutils import quoteattr
import zipfile

from shimmy_ros import __version__
from shimmy_ros.core.errors import InputError
from shimmy_ros.core.physics import integrate, model, parameters
from shimmy_ros.core.physics.parameters import GearParameters
from shimmy_ros.core.physics.tire import tire_law_code, TIRE_LAW_NAMES

#: The C sources shipped in the package (copied into every FMU).
C_DIR = Path(__file__).resolve().parent / 'c'
#: The FMU's model identifier: the name of its shared library and of its functions' prefix.
MODEL_IDENTIFIER = 'shimmy_gear'
#: The default fixed model step, s (the node's).
DEFAULT_MODEL_STEP_S = 1e-3

#: Constraint codes of the C range checks (fmu_gear.c, check_parameters).
_CONSTRAINT_CODES = {parameters.FINITE: 0, parameters.POSITIVE: 1,
                     parameters.NON_NEGATIVE: 2, parameters.FRACTION: 3, parameters.RAKE: 4,
                     parameters.SHAPE: 5, parameters.NON_POSITIVE: 6}


@dataclasses.dataclass(frozen=True)
class Variable:
    """One scalar variable of the FMU."""

    name: str
    kind: str                  # 'Real', 'Integer' or 'Boolean'
    causality: str             # 'parameter', 'input' or 'output'
    unit: str
    description: str
    start: Optional[float] = None
    constraint: int = 0        # Real parameters: _CONSTRAINT_CODES
    c_name: str = ''           # the macro of its index in variables.h

    @property
    def variability(self) -> str:
        return 'fixed' if self.causality == 'parameter' else 'continuous' \
            if self.kind == 'Real' else 'discrete'


#: Outputs beyond the states, in order (name, unit, description).
EXTRA_OUTPUTS = (
    ('lateral_force', 'N', 'F_R, the lateral tire force (eq 10; REP-103 y left)'),
    ('vertical_force', 'N', 'F_v, the dynamic vertical tire force about the static load '
     '(eq 11)'),
    ('strut_axis_moment', 'N.m', 'the moment of the tire forces about the strut axis '
     '(sign of psi): F_v A tau - F_R (R tau + e)'),
    ('gyro_yaw_rate', 'rad/s', 'the IMU gyro: psi_dot + gyro_bias (noise-free)'),
    ('axle_lateral_acceleration', 'm/s2', "the IMU accelerometer: l_g delta'' - e psi'' "
     '+ accel_bias (noise-free)'),
    ('encoder_psi', 'rad', 'the yaw encoder: psi rounded to encoder_resolution (0: exact)'),
    ('wheel_angle', 'rad', 'wheel spin angle: distance / R'),
    ('distance', 'm', 'distance rolled'),
)
#: Inputs, in order (name, unit, start, description).
INPUTS = (
    ('forward_speed', 'm/s', 15.0, 'aircraft forward speed (held over a communication step)'),
    ('actuator_moment', 'N.m', 0.0, 'external moment about the strut axis, eq (8) M_a '
     '(sign of psi)'),
    ('runway_elevation', 'm', 0.0, 'runway elevation q under the tire'),
    ('runway_elevation_rate', 'm/s', 0.0, 'dq/dt'),
)
#: Parameters of the FMU beyond the gear's (name, unit, start, constraint, description).
EXTRA_PARAMETERS = (
    ('model_step_s', 's', DEFAULT_MODEL_STEP_S, parameters.POSITIVE,
     'fixed RK4 step; a communication step is a whole number of them'),
    ('initial_psi_rad', 'rad', 1e-3, parameters.FINITE,
     "initial shimmy angle (the paper's disturbance, 0.001 rad)"),
    ('gyro_bias_rad_s', 'rad/s', 0.0, parameters.FINITE, 'bias of gyro_yaw_rate'),
    ('accel_bias_m_s2', 'm/s2', 0.0, parameters.FINITE, 'bias of axle_lateral_acceleration'),
    ('encoder_resolution_rad', 'rad', 0.0, parameters.NON_NEGATIVE,
     'resolution of encoder_psi (0: not quantised)'),
)

_UNITS = {'rad': 'rad', 'rad/s': 'rad/s', 'm': 'm', 'm/s': 'm/s', 'kg': 'kg', 'N': 'N',
          'N/m': 'N/m', 'N s/m': 'N.s/m', 'N m': 'N.m', 'N m/rad': 'N.m/rad',
          'N m s/rad': 'N.m.s/rad', 'kg m^2': 'kg.m2', 'N/rad': 'N/rad', '1/rad': '1/rad',
          'N/rad^3': 'N/rad3', 'rad/s^2': 'rad/s2', '1': '1', 'm/s2': 'm/s2', 's': 's',
          'N.m': 'N.m'}


def _unit(text: str) -> str:
    return _UNITS.get(text, text.replace(' ', '.').replace('^', ''))


def _macro(name: str) -> str:
    return 'V_' + ''.join(ch if ch.isalnum() else '_' for ch in name).upper()


def variables(params: GearParameters) -> List[Variable]:
    """The FMU's variables in value-reference order per type (states and outputs first)."""
    out = []
    for state, unit in zip(model.State, model.STATE_UNITS):
        out.append(Variable(state.name.lower(), 'Real', 'output', _unit(unit),
                            f'state {state.name.lower()} of the 5-DOF model'))
    for name, unit, text in EXTRA_OUTPUTS:
        out.append(Variable(name, 'Real', 'output', _unit(unit), text))
    for name, unit, start, text in INPUTS:
        out.append(Variable(name, 'Real', 'input', _unit(unit), text, start))
    for f in dataclasses.fields(GearParameters):
        meta = f.metadata
        value = getattr(params, f.name)
        text = f'{meta["description"]} ({meta["symbol"]}, eqs {meta["equations"]})'
        if isinstance(value, bool):
            out.append(Variable(f.name, 'Boolean', 'parameter', '', text, float(value)))
        elif isinstance(value, str):
            names = ', '.join(f'{int(k)} = {v}' for k, v in TIRE_LAW_NAMES.items())
            out.append(Variable(f.name, 'Integer', 'parameter', '', f'{text}: {names}',
                                float(int(tire_law_code(value)))))
        else:
            out.append(Variable(f.name, 'Real', 'parameter', _unit(meta['unit']), text,
                                float(value), _CONSTRAINT_CODES[meta['constraint']]))
    for name, unit, start, constraint, text in EXTRA_PARAMETERS:
        out.append(Variable(name, 'Real', 'parameter', _unit(unit), text, start,
                            _CONSTRAINT_CODES[constraint]))
    out.append(Variable('diverged', 'Boolean', 'output', '',
                        'the model left its range (a non-finite or runaway state): the FMU '
                        'holds the last good state'))
    return [dataclasses.replace(v, c_name=_macro(v.name)) for v in out]


def _by_kind(table: List[Variable]):
    kinds = {'Real': [], 'Integer': [], 'Boolean': []}
    for v in table:
        kinds[v.kind].append(v)
    return kinds


def _number(x: float) -> str:
    return repr(float(x))


def layout_header(flush_below: float = integrate.FLUSH_BELOW) -> str:
    """``layout.h``: the state and coefficient indices of :mod:`model`, the flush, limits."""
    lines = ['/* written by shimmy_ros.core.fmu.build from model.State and model.Coef */',
             f'#define N_STATES {model.N_STATES}', f'#define N_COEFS {model.N_COEFS}',
             f'#define FLUSH_BELOW {flush_below!r}']
    lines += [f'#define S_{s.name} {int(s)}' for s in model.State]
    lines += [f'#define C_{c.name} {int(c)}' for c in model.Coef]
    limits = sorted(model.RUNAWAY_LIMITS.items())
    lines.append(f'#define N_LIMITS {len(limits)}')
    lines.append('static const int LIMIT_INDEX[N_LIMITS] = {'
                 + ', '.join(str(int(k)) for k, _ in limits) + '};')
    lines.append('static const double LIMIT_VALUE[N_LIMITS] = {'
                 + ', '.join(_number(v) for _, v in limits) + '};')
    return '\n'.join(lines) + '\n'


def variables_header(table: List[Variable]) -> str:
    """``variables.h``: value references, start values and range checks for fmu_gear.c."""
    kinds = _by_kind(table)
    lines = ["/* written by shimmy_ros.core.fmu.build: the FMU's variables */"]
    for kind, items in kinds.items():
        lines.append(f'#define N_{kind.upper()}S {len(items)}')
        for i, v in enumerate(items):
            lines.append(f'#define {v.c_name} {i}')
    reals = kinds['Real']
    lines.append('static const double REAL_START[N_REALS] = {'
                 + ', '.join(_number(v.start or 0.0) for v in reals) + '};')
    lines.append('static const int REAL_CAUSALITY[N_REALS] = {'
                 + ', '.join(str({'parameter': 0, 'input': 1, 'output': 2}[v.causality])
                             for v in reals) + '};')
    lines.append('static const int REAL_CONSTRAINT[N_REALS] = {'
                 + ', '.join(str(v.constraint) for v in reals) + '};')
    lines.append('static const char *const REAL_NAME[N_REALS] = {'
                 + ', '.join(f'"{v.name}"' for v in reals) + '};')
    for kind in ('Integer', 'Boolean'):
        items = kinds[kind]
        lines.append(f'static const int {kind.upper()}_START[N_{kind.upper()}S] = {{'
                     + ', '.join(str(int(v.start or 0)) for v in items) + '};')
        lines.append(f'static const int {kind.upper()}_IS_PARAMETER[N_{kind.upper()}S] = {{'
                     + ', '.join('1' if v.causality == 'parameter' else '0' for v in items)
                     + '};')
    lines.append(f'#define N_TIRE_LAWS {len(TIRE_LAW_NAMES)}')
    lines.append(f'#define STANDARD_GRAVITY {parameters.STANDARD_GRAVITY_M_S2!r}')
    return '\n'.join(lines) + '\n'


SOURCES = ('fmu_gear.c',)
HEADERS = ('gear_model.h', 'fmi2_types.h', 'layout.h', 'variables.h')


def model_description(table: List[Variable], guid: str, gear_name: str) -> str:
    """``modelDescription.xml`` (FMI 2.0, co-simulation, with its source files)."""
    units = sorted({v.unit for v in table if v.unit})
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           '<fmiModelDescription fmiVersion="2.0" modelName="shimmy_gear" '
           f'guid="{guid}" '
           f'description={quoteattr("5-DOF nose-landing-gear shimmy plant " + gear_name)} '
           f'generationTool="shimmy_ros {__version__}" variableNamingConvention="flat" '
           f'numberOfEventIndicators="0">',
           f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" '
           'canHandleVariableCommunicationStepSize="true" canBeInstantiatedOnlyOncePerProcess='
           '"false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false" '
           'canSerializeFMUstate="false" providesDirectionalDerivative="false">',
           '    <SourceFiles>']
    out += [f'      <File name="{name}"/>' for name in SOURCES]
    out += ['    </SourceFiles>', '  </CoSimulation>', '  <UnitDefinitions>']
    out += [f'    <Unit name={quoteattr(u)}/>' for u in units]
    out += ['  </UnitDefinitions>', '  <DefaultExperiment startTime="0" stopTime="10" '
            f'stepSize="{DEFAULT_MODEL_STEP_S!r}"/>', '  <ModelVariables>']
    refs = {'Real': 0, 'Integer': 0, 'Boolean': 0}
    outputs = []
    for index, v in enumerate(table, start=1):
        ref = refs[v.kind]
        refs[v.kind] += 1
        if v.causality == 'output':
            outputs.append(index)
        head = (f'    <ScalarVariable name={quoteattr(v.name)} valueReference="{ref}" '
                f'causality="{v.causality}" variability="{v.variability}" '
                f'description={quoteattr(v.description)}')
        if v.causality == 'parameter':
            head += ' initial="exact"'
        attrs = ''
        if v.kind == 'Real' and v.unit:
            attrs += f' unit={quoteattr(v.unit)}'
        if v.start is not None and v.causality in ('parameter', 'input'):
            start = ('true' if v.start else 'false') if v.kind == 'Boolean' else \
                str(int(v.start)) if v.kind == 'Integer' else _number(v.start)
            attrs += f' start="{start}"'
        out.append(head + '>')
        out.append(f'      <{v.kind}{attrs}/>')
        out.append('    </ScalarVariable>')
    out += ['  </ModelVariables>', '  <ModelStructure>', '    <Outputs>']
    out += [f'      <Unknown index="{i}"/>' for i in outputs]
    out += ['    </Outputs>', '    <InitialUnknowns>']
    out += [f'      <Unknown index="{i}"/>' for i in outputs]
    out += ['    </InitialUnknowns>', '  </ModelStructure>', '</fmiModelDescription>']
    return '\n'.join(out) + '\n'


def compile_library(source_dir: Path, output: Path, compiler: str = 'cc') -> None:
    """Build the FMU's shared library from its sources (-O3 -ffp-contract=off: same bits)."""
    command = [compiler, '-O3', '-ffp-contract=off', '-fPIC', '-shared', '-std=c99',
               '-fvisibility=hidden', '-I', str(source_dir), '-o', str(output)]
    command += [str(source_dir / name) for name in SOURCES] + ['-lm']
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    except FileNotFoundError:
        raise InputError(f'no C compiler {compiler!r} found: the FMU is built from its C '
                         'sources (install gcc, or name one with --compiler)') from None
    if done.returncode != 0:
        errors = [line for line in done.stderr.splitlines() if 'error' in line] or \
            done.stderr.strip().splitlines() or ['(no message)']
        raise InputError(f'the C compiler failed on the FMU sources: {errors[0][:200]}')


def build_fmu(params: GearParameters, path: Path, gear_name: str = '',
              compiler: str = 'cc') -> Path:
    """Write the FMU of the plant with ``params`` as start values to ``path`` (``.fmu``)."""
    path = Path(path)
    table = variables(params)
    guid = '{' + str(uuid.uuid5(uuid.NAMESPACE_URL, 'shimmy_ros:' + model_description(
        table, '', gear_name))) + '}'
    with tempfile.TemporaryDirectory(prefix='shimmy_fmu_') as tmp:
        root = Path(tmp)
        sources = root / 'sources'
        sources.mkdir()
        for name in SOURCES + ('gear_model.h', 'fmi2_types.h'):
            shutil.copyfile(C_DIR / name, sources / name)
        (sources / 'layout.h').write_text(layout_header())
        (sources / 'variables.h').write_text(variables_header(table))
        (root / 'modelDescription.xml').write_text(model_description(table, guid, gear_name))
        binaries = root / 'binaries' / 'linux64'
        binaries.mkdir(parents=True)
        compile_library(sources, binaries / f'{MODEL_IDENTIFIER}.so', compiler)
        partial = path.with_name(path.name + '.partial')
        try:
            with zipfile.ZipFile(partial, 'w', zipfile.ZIP_DEFLATED) as z:
                for item in sorted(root.rglob('*')):
                    if item.is_file():
                        z.write(item, item.relative_to(root).as_posix())
            partial.replace(path)
        finally:
            partial.unlink(missing_ok=True)
    return path


def steps_per_interval(interval_s: float, model_step_s: float) -> int:
    """Model steps in a communication interval (the C check, for callers that plan ahead)."""
    n = round(interval_s / model_step_s)
    if n < 1 or not math.isclose(n * model_step_s, interval_s, rel_tol=1e-9):
        raise InputError(f'communication step {interval_s!r} s is not a whole number of '
                         f'model steps of {model_step_s!r} s')
    return n
