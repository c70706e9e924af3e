"""Test configuration: keep DDS on loopback and give each test run its own domain.

Set before any test imports rclpy, and inherited by every process a test starts.
"""

import ast
import importlib.util
import os
from pathlib import Path
import sys

# Nothing may leave loopback: DDS discovery stays on localhost.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# A domain of its own for this run (1-232), unless the caller chose one.
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 232))
# ament_index lookups (message definitions, the installed package) find the environment.
_prefix = sys.prefix
_ament = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
if _prefix not in _ament:
    os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join(_ament + [_prefix])

REPO = Path(__file__).resolve().parents[1]


def console_scripts() -> dict:
    """setup.py's console scripts: name -> ``module:function``."""
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    entries = [ast.literal_eval(e) for e in value.elts]
                    return dict(tuple(p.strip() for p in e.split('=')) for e in entries)
    raise AssertionError('no console_scripts in setup.py')


def load_script(relative: str):
    """A script of the repository (``scripts/run_auto.py``) imported as the module of its stem."""
    path = REPO / relative
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


#: Fixtures for tests with real nodes (``run``) live in rosutil.
pytest_plugins = ['rosutil']
