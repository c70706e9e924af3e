"""The shipped views (config/foxglove_layout.json, config/shimmy.rviz) name what exists.

Every topic a view subscribes to is one gear_sim publishes (its names in the root namespace)
or one of the model's (/tf, /tf_static, /robot_description, the markers); every plotted
message path resolves, field by field, to a number in the type's definition as the
independent rosbags type store has it; the layout's panels and its mosaic agree; both
files are installed by setup.py.
"""

import ast
import json
import re

from rosbags.typesys import get_typestore, Stores
import yaml

from conftest import REPO
from shimmy_ros.core.formats import messages as msgs

LAYOUT = REPO / 'config' / 'foxglove_layout.json'
RVIZ = REPO / 'config' / 'shimmy.rviz'
#: The model's topics (robot_state_publisher's names) and the markers (docs/live_view.md).
MODEL_TOPICS = {'/tf': 'tf2_msgs/msg/TFMessage', '/tf_static': 'tf2_msgs/msg/TFMessage',
                '/robot_description': 'std_msgs/msg/String',
                '/gear_sim/markers': 'visualization_msgs/msg/MarkerArray'}
NUMBERS = {'float64', 'float32', 'int8', 'int16', 'int32', 'int64', 'uint8', 'uint16',
           'uint32', 'uint64'}


def _node_topics():
    """{name: type} of gear_sim's topics, started in the root namespace as node 'gear_sim'."""
    out = {}
    for topic in msgs.TOPICS.values():
        name = topic.name
        name = '/gear_sim/' + name[2:] if name.startswith('~/') else (
            name if name.startswith('/') else '/' + name)
        out[name] = topic.type_name
    return out


def _mosaic_ids(node):
    if isinstance(node, str):
        return [node]
    return _mosaic_ids(node['first']) + _mosaic_ids(node['second'])


def _resolve(store, type_name, path):
    """The base type at ``path`` (``.a.b[0].c``) of ``type_name``, or raise KeyError."""
    for part in re.findall(r'\.(\w+)(?:\[\d+\])?', path):
        fields = dict(store.fielddefs[type_name][1])
        kind, detail = fields[part]
        if kind.name == 'SEQUENCE' or kind.name == 'ARRAY':
            kind, detail = detail[0]
        type_name = detail if kind.name == 'NAME' else detail[0]
    return type_name


def test_the_foxglove_layout_shows_topics_that_exist_with_paths_that_resolve():
    layout = json.loads(LAYOUT.read_text())
    panels = layout['configById']
    assert sorted(_mosaic_ids(layout['layout'])) == sorted(panels)
    kinds = {pid.split('!')[0] for pid in panels}
    assert {'3D', 'Plot', 'DiagnosticSummary'} <= kinds
    topics = dict(_node_topics(), **MODEL_TOPICS)
    scripts = {}
    for node in layout['userNodes'].values():
        source = node['sourceCode']
        (output,) = re.findall(r'export const output = "([^"]+)"', source)
        inputs = json.loads(re.search(r'export const inputs = (\[[^\]]*\])', source).group(1))
        assert set(inputs) <= set(topics), inputs
        scripts[output] = set(re.findall(r'(\w+): number', source))
    store = get_typestore(Stores.ROS2_JAZZY)
    plotted = []
    for pid, config in panels.items():
        if pid.startswith('3D!'):
            assert set(config['topics']) <= set(topics), config['topics']
            assert '/robot_description' in config['topics'] and config['followTf']
            assert '/gear_sim/markers' in config['topics']
        elif pid.startswith('DiagnosticSummary!'):
            assert config['topicToRender'] == '/diagnostics'
        elif pid.startswith('Plot!'):
            for series in config['paths']:
                topic, path = re.match(r'(/[\w/]+)(.*)', series['value']).groups()
                plotted.append(series['value'])
                if topic in scripts:
                    assert path.lstrip('.') in scripts[topic], series
                    continue
                assert _resolve(store, topics[topic], path) in NUMBERS, series
    # psi is the first joint of gear_states, F_R the wrench's lateral force (docs/node.md)
    assert msgs.JOINT_NAMES[0] == 'psi' and '/gear_states.position[0]' in plotted
    assert '/tire_wrench.wrench.force.y' in plotted
    assert '/studio_script/shimmy_speed.critical_velocity_m_s' in plotted


def test_the_speed_script_reads_keys_the_diagnostics_have():
    layout = json.loads(LAYOUT.read_text())
    (node,) = layout['userNodes'].values()
    wanted = set(re.findall(r'value\("(\w+)"\)', node['sourceCode']))
    assert wanted == {'speed_m_s', 'critical_velocity_m_s', 'shimmy_amplitude_rad'}
    tree = ast.parse((REPO / 'shimmy_ros' / 'core' / 'run' / 'monitor.py').read_text())
    (status,) = [n for n in tree.body if isinstance(n, ast.FunctionDef)
                 and n.name == 'run_status']
    keys = {k.value for d in ast.walk(status) if isinstance(d, ast.Dict) for k in d.keys
            if isinstance(k, ast.Constant)}
    assert wanted <= keys
    assert '": simulation"' in node['sourceCode'].replace("'", '"')


def test_the_rviz_config_shows_topics_that_exist_in_frames_that_exist():
    config = yaml.safe_load(RVIZ.read_text())
    manager = config['Visualization Manager']
    topics = dict(_node_topics(), **MODEL_TOPICS)
    shown = {}
    for display in manager['Displays']:
        topic = display.get('Topic') or display.get('Description Topic')
        if topic:
            shown[display['Class']] = topic['Value']
            assert topic['Value'] in topics, display
    assert shown['rviz_default_plugins/RobotModel'] == '/robot_description'
    assert shown['rviz_default_plugins/MarkerArray'] == '/gear_sim/markers'
    assert shown['rviz_default_plugins/Wrench'] == '/tire_wrench'
    frames = {msgs.RUNWAY_FRAME, msgs.GEAR_FRAME, msgs.CONTACT_FRAME, msgs.STRUT_FRAME}
    assert manager['Global Options']['Fixed Frame'] in frames
    assert manager['Views']['Current']['Target Frame'] in frames
    # latched topics are subscribed transient_local, as they are offered
    for display in manager['Displays']:
        topic = display.get('Topic') or display.get('Description Topic')
        if topic and topic['Value'] in ('/robot_description', '/runway_profile'):
            assert topic['Durability Policy'] == 'Transient Local'


def test_setup_installs_both_views():
    tree = ast.parse((REPO / 'setup.py').read_text())
    globs = {n.args[0].value for n in ast.walk(tree) if isinstance(n, ast.Call)
             and getattr(n.func, 'id', None) == 'glob'}
    assert {'config/*.json', 'config/*.rviz'} <= globs
