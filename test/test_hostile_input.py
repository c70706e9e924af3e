"""Hostile values and files, offline (issue 18, items 1, 6 and 8).

A property test draws gear values across the whole float range (zeros, denormals, 1e-308,
1e308, the largest double, infinities, NaN, each accepted range's ends and a step beyond,
and log-uniform magnitudes of either sign) for every numeric gear parameter through every
offline entry point: a mapping (what the node's ``gear.*`` parameters and a recorded run give),
a YAML file, ``--set`` of the tools and a one-value study grid. Each value is either refused
with one line (at most the message limit) naming the parameter, or accepted, and then the
analysis gives a finite critical velocity (or none) and the integrator finite states. Random
sets of all parameters inside their accepted ranges are analysed the same way. The node's
parameters over DDS are in test_hostile_node.py.

The tool runs without its limit-cycle continuation (``--no-limit-cycles``: the continuation's
own bounds are the study tool's work). Size: about 800 values and 60 sets in 10-15 s. A big
run, by hand (about 50 times as many, the node's 1 m/s search grid):
``SHIMMY_HOSTILE_SCALE=50 SHIMMY_HOSTILE_SEED=7 python -m pytest test/test_hostile_input.py``.
"""

import contextlib
import io
import math
import os
import random
import signal
import sys

import numpy as np
import pytest

from shimmy_ros import entry
from shimmy_ros.core.analysis import stability
from shimmy_ros.core.errors import MAX_MESSAGE_CHARS, ParameterError, ShimmyError
from shimmy_ros.core.formats.yaml_strict import load_strict_yaml
from shimmy_ros.core.physics import parameters as gear
from shimmy_ros.core.physics import runway
from shimmy_ros.core.physics.integrate import Simulator
from shimmy_ros.core.study import spec as study_spec
from shimmy_ros.tools import common, repair_cli, stability_cli

SCALE = int(os.environ.get('SHIMMY_HOSTILE_SCALE', '1'))
SEED = int(os.environ.get('SHIMMY_HOSTILE_SEED', '20261220'))
NUMERIC = [n for n in gear.field_names() if gear.is_numeric(n)]
SPECIAL = [0.0, -0.0, 5e-324, -5e-324, 1e-308, -1e-308, 1e-30, 1e30, 1e308, -1e308,
           sys.float_info.max, -sys.float_info.max, math.inf, -math.inf, math.nan]


def _draws(name, rng, n):
    lo, hi = gear.accepted_range(name)
    edges = [lo, hi, math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)]
    magnitudes = [10.0 ** rng.uniform(-323, 308) for _ in range(n)]
    return SPECIAL + edges + [m * rng.choice((-1.0, 1.0)) for m in magnitudes]


@pytest.fixture(scope='module')
def base():
    return gear.load_parameters()


#: The bracketing grid of the critical-velocity search, m/s: the node's (1 m/s) in a big run.
GRID_STEP_M_S = 5.0 if SCALE == 1 else 1.0


def _analysed(params):
    """The analysis and the integrator on an accepted set: finite, or no onset / diverged."""
    critical = stability.critical_velocity(params, grid_step_m_s=GRID_STEP_M_S)
    assert critical.speed_m_s is None or math.isfinite(critical.speed_m_s), critical
    assert critical.frequency_hz is None or math.isfinite(critical.frequency_hz), critical
    sim = Simulator(params)
    sim.advance(100, 20.0)
    assert np.all(np.isfinite(sim.state)) and np.all(np.isfinite(sim.outputs()))


def _one_line(exc, name):
    text = str(exc)
    assert '\n' not in text and len(text) <= MAX_MESSAGE_CHARS, text
    assert name in text, (name, text)


def test_every_gear_value_across_the_float_range_is_refused_in_one_line_or_analysed(base):
    rng = random.Random(SEED)
    accepted = refused = 0
    values = base.to_dict()
    for name in NUMERIC:
        for value in _draws(name, rng, 6 * SCALE):
            try:
                params = gear.from_mapping(dict(values, **{name: value}), source='test')
            except ParameterError as exc:
                _one_line(exc, name)
                refused += 1
                continue
            lo, hi = gear.accepted_range(name)
            assert lo <= value <= hi, (name, value)
            _analysed(params)
            accepted += 1
    assert accepted > 3 * len(NUMERIC) and refused > len(SPECIAL) * len(NUMERIC) // 2


def test_random_sets_inside_the_accepted_ranges_are_analysed_or_named(base):
    rng = random.Random(SEED + 1)
    analysed = 0
    for _ in range(60 * SCALE):
        changes = {}
        for name in rng.sample(NUMERIC, rng.randint(1, len(NUMERIC))):
            lo, hi = gear.accepted_range(name)
            if lo > 0.0:
                changes[name] = math.exp(rng.uniform(math.log(lo), math.log(hi)))
            else:
                changes[name] = rng.choice((lo, hi, rng.uniform(lo, hi)))
        try:
            params = base.replace(**changes)
        except ParameterError as exc:
            assert 'cannot be analysed' in str(exc) and len(str(exc)) <= MAX_MESSAGE_CHARS
            assert any(name in str(exc) for name in changes)
            continue
        _analysed(params)
        analysed += 1
    assert analysed > 10 * SCALE


def test_yaml_files_and_set_overrides_give_the_same_answer(base, tmp_path):
    rng = random.Random(SEED + 2)
    shipped = gear.default_parameter_file().read_text()
    for k, name in enumerate(NUMERIC):
        drawn = _draws(name, rng, 3 * SCALE)
        for value in rng.sample(drawn, min(len(drawn), 3 * SCALE)):
            text = repr(value).replace('inf', '.inf').replace('nan', '.nan')
            path = tmp_path / f'g{k}.yaml'
            path.write_text('\n'.join(line for line in shipped.splitlines()
                                      if not line.startswith(name + ':'))
                            + f'\n{name}: {text}\n')
            outcomes = []
            for read in (lambda: gear.load_parameters(path),
                         lambda: gear.apply_overrides(base, [f'{name}={value!r}'])):
                try:
                    outcomes.append(getattr(read(), name))
                except ParameterError as exc:
                    _one_line(exc, name)
                    outcomes.append('refused')
            same = outcomes[0] == outcomes[1] or all(
                isinstance(o, float) and math.isnan(o) for o in outcomes)
            assert same, (name, value, outcomes)


def test_the_stability_tool_refuses_or_answers_every_set_value(capsys):
    rng = random.Random(SEED + 3)
    for name in rng.sample(NUMERIC, min(len(NUMERIC), 8 * SCALE)):
        value = rng.choice(SPECIAL + _draws(name, rng, 1)[-5:])
        with contextlib.redirect_stdout(io.StringIO()):
            code = stability_cli.main(['--set', f'{name}={value!r}', '--no-limit-cycles'])
        err = capsys.readouterr().err
        assert code in (0, 2), (name, value, code, err)
        if code == 2:
            assert len(err.splitlines()) == 1 and name in err, err
        assert 'Traceback' not in err and 'nan' not in err.split('error:')[0]


def test_a_one_value_study_grid_is_refused_or_computed():
    rng = random.Random(SEED + 4)
    for name in rng.sample(NUMERIC, min(len(NUMERIC), 6 * SCALE)):
        value = rng.choice(_draws(name, rng, 3))
        if not math.isfinite(value):
            continue
        try:
            spec = study_spec.from_mapping({'name': 'hostile', 'grid': {'parameters': {
                name: {'values': [value]}}}, 'quantities': ['critical_velocity']})
            chunk = spec.chunk(0, 1)
        except ShimmyError as exc:
            assert len(str(exc)) <= MAX_MESSAGE_CHARS and '\n' not in str(exc)
            continue
        for q in spec.quantities:
            for column in q.compute(chunk).values():
                column = np.asarray(column)
                if column.dtype.kind == 'f':
                    assert not np.isinf(column).any(), (name, value)


# --- the strict YAML profile (item 8) ------------------------------------------------------

@pytest.mark.parametrize('text, expected', [
    ('a: 0x10', {'a': '0x10'}),                  # YAML 1.1: 16
    ('a: 1:30', {'a': '1:30'}),                  # YAML 1.1: 90 (sexagesimal)
    ('a: 0o17', {'a': '0o17'}),
    ('a: 1_000', {'a': '1_000'}),
    ('a: yes', {'a': 'yes'}),                    # YAML 1.1: True
    ('a: off', {'a': 'off'}),
    ('a: 2024-01-02', {'a': '2024-01-02'}),      # YAML 1.1: a date
    ('a: 1e-308', {'a': 1e-308}),                # YAML 1.1: a string (no dot)
    ('a: 12', {'a': 12}),
    ('a: -1.5e3', {'a': -1500.0}),
    ('a: .5', {'a': 0.5}),
    ('a: -.inf', {'a': -math.inf}),
    ('a: True', {'a': True}),
    ('a: ~', {'a': None}),
])
def test_strict_yaml_reads_yaml_1_2_decimal_scalars(text, expected):
    assert load_strict_yaml(text, 'f.yaml', ValueError) == expected


@pytest.mark.parametrize('text, fragment', [
    ('a: 1\nb: 2\na: 3\n', 'line 3, column 1: a key given twice'),
    ('a: &x [1]\nb: *x\n', 'line 1, column 4: an anchor'),
    ('a: !!binary aGVsbG8=\n', 'an explicit tag'),
    ('a: !!python/object:os.system x\n', 'an explicit tag'),
    ('a: ' + '7' * 4300 + '\n', 'an integer of 4300 digits'),
    ('[' * 100 + ']' * 100, 'nesting deeper than'),
    ('a: [1, 2\n', 'line 2, column 1'),
])
def test_strict_yaml_refuses_in_one_line_with_the_position(text, fragment):
    with pytest.raises(ValueError) as err:
        load_strict_yaml(text, 'f.yaml', ValueError)
    assert str(err.value).startswith('f.yaml: ') and fragment in str(err.value)
    assert '\n' not in str(err.value) and len(str(err.value)) <= MAX_MESSAGE_CHARS


def test_a_duplicate_key_in_a_gear_file_is_refused(tmp_path):
    path = tmp_path / 'twice.yaml'
    path.write_text(gear.default_parameter_file().read_text() + '\naircraft_mass_kg: 900.0\n')
    with pytest.raises(ParameterError, match='a key given twice in one mapping'):
        gear.load_parameters(path)


# --- error lines name the file and the position, never its content (item 6) -----------------

SECRET = 'hunter2-s3cr3t-t0ken'


@pytest.mark.parametrize('content', [
    f'TOKEN={SECRET}\nHOME=/root\n',                     # like /proc/self/environ, one line
    f'TOKEN={SECRET}\0HOME=/root\0',                     # ... as it is, NUL-separated
    f'root:{SECRET}:20228:0:99999:7:::\n',               # like /etc/shadow
    f'{SECRET}: 1.0\n',
    f'aircraft_mass_kg: {SECRET}\n',
    f'Some_Key_{SECRET}: [1, 2]\n',
    f'a: [{SECRET}\n',
    f'distance_m,elevation_m\n0,0\n1,{SECRET}\n',
    f'distance_m,elevation_m\n0,0\n"{SECRET}\n',
])
def test_errors_about_a_file_never_quote_its_content(tmp_path, content):
    path = tmp_path / 'secret.txt'
    path.write_text(content)
    for read in (gear.load_parameters, runway.from_csv):
        with pytest.raises(ShimmyError) as err:
            read(path)
        text = str(err.value)
        assert str(path) in text and SECRET not in text and 's3cr' not in text, text
        assert len(text) <= MAX_MESSAGE_CHARS


# --- shimmy_repair never reports success for nothing, never leaves a partial file -----------

@pytest.mark.parametrize('content', [b'', b'\x89MCAP0\r\n', b'not a run at all\n' * 10])
def test_repair_refuses_a_file_without_a_run_and_leaves_no_output(tmp_path, capsys, content):
    source = tmp_path / 'nothing.mcap'
    source.write_bytes(content)
    target = tmp_path / 'out.mcap'
    assert repair_cli.main([str(source), '-o', str(target)]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith('shimmy_repair: error: '), err
    assert not target.exists()


# --- Ctrl-C while a tool starts ---------------------------------------------------------------

@pytest.mark.parametrize('body', [
    'raise KeyboardInterrupt\n',                               # Ctrl-C during the imports
    'import os, signal, time\n'                                # ... swallowed by a library
    'try:\n    os.kill(os.getpid(), signal.SIGINT)\n    time.sleep(1)\n'
    'except BaseException:\n    pass\n'
    'def main():\n    raise AssertionError("ran on after the Ctrl-C")\n',
])
def test_ctrl_c_while_a_tool_imports_ends_it_in_one_line(tmp_path, capsys, monkeypatch, body):
    (tmp_path / 'slow_tool.py').write_text(body)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert entry.run('slow_tool', 'shimmy_x') == entry.EXIT_INTERRUPTED
    assert capsys.readouterr().err == 'shimmy_x: error: interrupted while starting\n'
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_numpy_warning_in_a_tool_is_one_line_of_the_tool(capsys):
    def body():
        with np.errstate(over='warn'):
            np.float64(1e308) * np.float64(10.0)
        return 0
    assert common.run_tool('shimmy_x', body) == 0
    err = capsys.readouterr().err
    assert err == 'shimmy_x: warning: overflow encountered in scalar multiply (RuntimeWarning)\n'


def test_a_python_warning_in_a_node_is_one_capped_line_of_its_logger():
    import warnings

    from shimmy_ros.ros.process import log_warning
    lines = []

    class Logger:
        def warning(self, text):
            lines.append(text)
    with warnings.catch_warnings():
        warnings.simplefilter('always')
        warnings.showwarning = lambda *a, **k: log_warning(Logger(), *a, **k)
        import numpy as np
        with np.errstate(divide='warn'):
            np.float64(1.0) / np.float64(0.0)
        warnings.warn('x' * 5000, DeprecationWarning)
    assert len(lines) == 2
    assert 'divide by zero' in lines[0] and '(RuntimeWarning)' in lines[0]
    assert '\n' not in lines[1] and len(lines[1]) <= 300 and lines[1].endswith('...')
