"""Packaging: package.xml and rosdep.yaml against the imports; rosbag2's record offline.

package.xml declares what the package imports at run time, and nothing more; offline run
files carry rosbag2's metadata record as node recordings do.
"""

import ast
import xml.etree.ElementTree as ElementTree

import yaml

from conftest import REPO
from runfiles import check_rosbag2_record
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.tools import resimulate_cli, simulate_cli

#: Third-party modules -> their rosdep key (rosdistro's, or this package's rosdep.yaml).
ROSDEP_KEYS = {
    'rclpy': 'rclpy', 'rcl_interfaces': 'rcl_interfaces', 'std_srvs': 'std_srvs',
    'ament_index_python': 'ament_index_python', 'launch': 'launch', 'launch_ros': 'launch_ros',
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib', 'numba': 'python3-numba-pip',
    'llvmlite': 'python3-numba-pip',             # (numba's own; a study records its version)
    'dask': 'python3-dask-distributed-pip', 'distributed': 'python3-dask-distributed-pip',
    'pyarrow': 'python3-pyarrow-pip', 'zstandard': 'python3-zstandard',
    'foxglove': 'python3-foxglove-sdk-pip',
    'SALib': 'python3-salib-pip',
}
#: Modules imported only under ``except ImportError`` (optional: lz4-compressed chunks;
#: dask-jobqueue for ``shimmy_study --cluster``, installed by the dask key's pip packages).
OPTIONAL = {'lz4', 'dask_jobqueue'}


def _imported(paths):
    """Top-level names of the modules imported by these files (optional ones apart)."""
    names, optional = set(), set()
    for path in paths:
        tree = ast.parse(path.read_text())
        guarded = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Try) and any(
                    isinstance(h.type, ast.Name) and h.type.id == 'ImportError'
                    for h in node.handlers):
                guarded.update(id(n) for stmt in node.body for n in ast.walk(stmt))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                found = [node.module]
            else:
                continue
            (optional if id(node) in guarded else names).update(n.split('.')[0] for n in found)
    return names, optional


def _third_party(names):
    import sys
    return {n for n in names if n not in sys.stdlib_module_names and n != 'shimmy_ros'}


def test_package_xml_declares_exactly_what_is_imported_at_run_time():
    files = sorted((REPO / 'shimmy_ros').rglob('*.py')) + sorted((REPO / 'launch').glob('*.py'))
    names, optional = _imported(files)
    third = _third_party(names)
    assert _third_party(optional - names) == OPTIONAL    # (numpy is guarded once, imported often)
    unknown = third - set(ROSDEP_KEYS)
    assert not unknown, f'imported, with no rosdep key in this test: {sorted(unknown)}'
    # message packages are loaded by type name (messages.py), not imported by name
    message_packages = {name.split('/')[0] for name in vars(msgs).values()
                        if isinstance(name, str) and name.count('/') == 2
                        and '/msg/' in name}
    wanted = {ROSDEP_KEYS[n] for n in third} | message_packages | {'builtin_interfaces'}
    root = ElementTree.parse(REPO / 'package.xml').getroot()
    declared = {e.text for e in root.findall('exec_depend')}
    assert declared == wanted, (f'declared, not imported: {sorted(declared - wanted)}; '
                                f'imported, not declared: {sorted(wanted - declared)}')
    # every -pip key (exec or test) is defined in the package's rosdep.yaml
    keys = yaml.safe_load((REPO / 'rosdep.yaml').read_text())
    used = {e.text for e in root if e.tag.endswith('depend')}
    assert {k for k in used if k.endswith('-pip')} <= set(keys)
    assert set(keys) <= used | {'python3-zstandard'}, 'rosdep.yaml defines keys nothing uses'


def test_offline_run_files_carry_thecheck_rosbag2_record(tmp_path):
    simulated = tmp_path / 'sim.mcap'
    assert simulate_cli.main(['--speed', '12', '--duration', '1', '--disturbance', '1e-3',
                              '-o', str(simulated), '--quiet']) == 0
    check_rosbag2_record(simulated)
    again = tmp_path / 'resim.mcap'
    assert resimulate_cli.main([str(simulated), '-o', str(again), '--quiet']) == 0
    check_rosbag2_record(again)
