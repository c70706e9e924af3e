"""Lint in the ament_flake8 style (configuration in setup.cfg)."""

import subprocess
import sys

from conftest import REPO


def test_flake8_finds_nothing():
    result = subprocess.run([sys.executable, '-m', 'flake8', 'shimmy_ros', 'test', 'bench',
                             'launch', 'scripts', 'docs', 'setup.py'], cwd=REPO,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
