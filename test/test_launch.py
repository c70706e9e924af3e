"""launch/closed_loop.launch.py names only what exists (launch is not installable here).

The file is parsed, not run: every Node's package and executable must be this package's
console script, every parameter one its node declares (with a value of the declared type,
an allowed choice), every launch argument used declared (its default of the parameter's
type), and every topic the damper is told to use one that gear_sim publishes or takes.
"""

import ast

from conftest import console_scripts, REPO
from shimmy_ros.core.control.damper import DAMPER_PARAMS
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.physics.parameters import field_names
from shimmy_ros.core.run.settings import NODE_PARAMS

LAUNCH = REPO / 'launch' / 'closed_loop.launch.py'


def _call_name(node: ast.Call) -> str:
    return node.func.id if isinstance(node.func, ast.Name) else getattr(node.func, 'attr', '')


def _keywords(call: ast.Call) -> dict:
    return {k.arg: k.value for k in call.keywords}


def _launch_file():
    tree = ast.parse(LAUNCH.read_text())
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)]
    arguments = {}
    for call in calls:
        if _call_name(call) == 'DeclareLaunchArgument':
            arguments[ast.literal_eval(call.args[0])] = ast.literal_eval(
                _keywords(call)['default_value'])
    nodes = [_keywords(call) for call in calls if _call_name(call) == 'Node']
    return arguments, nodes


def _typed(text: str, default):
    """A launch argument's string as launch_ros gives it to a parameter (YAML-like)."""
    if isinstance(default, bool):
        assert text in ('true', 'false'), text
        return text == 'true'
    if isinstance(default, float):
        return float(text)
    if isinstance(default, int):
        return int(text)
    return text


def test_every_node_parameter_and_topic_of_the_launch_file_exists():
    arguments, nodes = _launch_file()
    scripts = console_scripts()
    tables = {'gear_sim': {p.name: p for p in NODE_PARAMS},
              'shimmy_damper': {p.name: p for p in DAMPER_PARAMS}}
    gear_names = {f'gear.{name}' for name in field_names()}
    used_arguments = set()
    seen = {}
    for node in nodes:
        assert ast.literal_eval(node['package']) == 'shimmy_ros'
        executable = ast.literal_eval(node['executable'])
        assert executable in scripts and executable in tables, executable
        seen[executable] = node
        (parameters,) = node['parameters'].elts
        for key, value in zip(parameters.keys, parameters.values):
            name = ast.literal_eval(key)
            declared = tables[executable].get(name)
            assert declared is not None or (executable == 'gear_sim' and name in gear_names), \
                f'{executable} declares no parameter {name}'
            if isinstance(value, ast.Call):               # LaunchConfiguration('arg')
                assert _call_name(value) == 'LaunchConfiguration'
                argument = ast.literal_eval(value.args[0])
                assert argument in arguments, f'launch argument {argument} is not declared'
                used_arguments.add(argument)
                value = _typed(arguments[argument], declared.default)
            else:
                value = ast.literal_eval(value)
            assert type(value) is type(declared.default), (name, value)
            if declared.choices:
                assert value in declared.choices, (name, value)
            if declared.limits and not isinstance(value, (bool, str)):
                assert declared.limits[0] <= value <= declared.limits[1], (name, value)
    assert set(seen) == {'gear_sim', 'shimmy_damper'}
    assert used_arguments == set(arguments)                # no argument declared for nothing
    assert ast.literal_eval(seen['gear_sim']['namespace']) == \
        ast.literal_eval(seen['shimmy_damper']['namespace'])
    damper = {ast.literal_eval(k): v for k, v in zip(
        seen['shimmy_damper']['parameters'].elts[0].keys,
        seen['shimmy_damper']['parameters'].elts[0].values)}
    # the damper reads what gear_sim publishes and commands what gear_sim takes
    assert ast.literal_eval(damper['input_topic']) == msgs.TOPICS['imu'].name
    assert msgs.TOPICS['imu'].direction == 'out' and msgs.TOPICS['imu'].type_name == msgs.IMU
    assert ast.literal_eval(damper['input_type']) == 'imu'
    assert ast.literal_eval(damper['command_topic']) == msgs.TOPICS['actuator_command'].name
    assert msgs.TOPICS['actuator_command'].direction == 'in'


def test_the_launch_file_is_installed():
    setup = (REPO / 'setup.py').read_text()
    assert "glob('launch/*.launch.py')" in setup and 'share/{PACKAGE}/launch' in setup
    assert 'launch_ros' in (REPO / 'package.xml').read_text()


def test_the_pair_ends_with_the_plants_run():
    """The plant's exit shuts the launch down, and the damper leaves with the plant.

    (OnProcessExit on the plant's Node action emitting Shutdown; the damper's
    exit_with_plant, whose behaviour test_hil_node checks with the two real processes.)
    """
    tree = ast.parse(LAUNCH.read_text())
    assigned = {node.targets[0].id: node.value for node in ast.walk(tree)
                if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name)}
    plant = next(name for name, value in assigned.items() if isinstance(value, ast.Call)
                 and _call_name(value) == 'Node'
                 and ast.literal_eval(_keywords(value)['executable']) == 'gear_sim')
    handlers = [c for c in ast.walk(tree) if isinstance(c, ast.Call)
                and _call_name(c) == 'OnProcessExit']
    assert len(handlers) == 1
    keywords = _keywords(handlers[0])
    assert isinstance(keywords['target_action'], ast.Name) and \
        keywords['target_action'].id == plant
    (emit,) = keywords['on_exit'].elts
    assert _call_name(emit) == 'EmitEvent'
    assert _call_name(_keywords(emit)['event']) == 'Shutdown'
    # the handler is registered in the description returned
    returned = next(n for n in ast.walk(tree) if isinstance(n, ast.Return))
    names = {n.id for n in ast.walk(returned) if isinstance(n, ast.Name)}
    registered = next(name for name, value in assigned.items() if isinstance(value, ast.Call)
                      and _call_name(value) == 'RegisterEventHandler')
    assert registered in names and plant in names
    # the imports name launch's real modules
    imports = {(n.module, a.name) for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
               for a in n.names}
    assert {('launch.actions', 'EmitEvent'), ('launch.actions', 'RegisterEventHandler'),
            ('launch.event_handlers', 'OnProcessExit'), ('launch.events', 'Shutdown')} <= imports
    _, nodes = _launch_file()
    damper = next(n for n in nodes if ast.literal_eval(n['executable']) == 'shimmy_damper')
    (parameters,) = damper['parameters'].elts
    params = {ast.literal_eval(k): v for k, v in zip(parameters.keys, parameters.values)}
    assert ast.literal_eval(params['exit_with_plant']) is True
