"""The identification script reruns its check on the shipped set and reports all findings."""

import subprocess
import sys

from conftest import REPO


def test_identification_check_prints_six_passing_findings():
    result = subprocess.run([sys.executable, 'scripts/identify_parameters.py', '--check'],
                            cwd=REPO, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.count('[PASS]') == 6 and '[FAIL]' not in result.stdout
    assert '61.00 km/h' in result.stdout
    assert 'every value inside its plausible range' in result.stdout
