"""shimmy_study's bounds: compiled searches that end and can be interrupted, no big allocations.

The hostile specifications themselves (and their one-line refusals) are in the fuzz suite
(test/study_fuzz.py); these are the properties that need this process or a signal.
"""

import os
import resource
import signal
import subprocess
import sys
import time

import numpy as np

from conftest import REPO
from shimmy_ros.core.analysis import fast_stability
from shimmy_ros.core.study.spec_file import load_yaml
from shimmy_ros.tools import study_cli


def test_balancing_ends_on_matrices_at_the_ends_of_the_float_range():
    """The sweep that hung for ever on a gear of mass 1e-308 or 1.7e308 is bounded."""
    rng = np.random.default_rng(3)
    for scale in (1e-308, 5e-324, 1e308, 1.7e308):
        a = rng.standard_normal((10, 10))
        with np.errstate(over='ignore'):
            a[0, :] *= scale
            a[:, 3] /= scale if scale > 1.0 else 1.0 / scale
        fast_stability._balance(a)                # returns (the test would hang otherwise)
    for bad in (np.inf, np.nan):
        a = rng.standard_normal((10, 10))
        a[2, 5] = bad
        fast_stability._balance(a)


def test_balancing_is_a_similarity():
    a = np.random.default_rng(5).standard_normal((10, 10))
    a[0, :] *= 1e6
    a[:, 0] /= 1e6
    before = np.sort_complex(np.linalg.eigvals(a))
    b = a.copy()
    fast_stability._balance(b)
    assert not np.array_equal(a, b)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(b)), before, rtol=1e-9,
                               atol=1e-9)


def test_strict_yaml_profile():
    assert load_yaml('a: 1e5\nb: 25\nc: .inf\nd: true\ne: null\n', 's') == {
        'a': 1e5, 'b': 25, 'c': float('inf'), 'd': True, 'e': None}
    assert load_yaml('a: 0x10\nb: 1:30\nc: 1_000\nd: yes\ne: 2001-12-14\n', 's') == {
        'a': '0x10', 'b': '1:30', 'c': '1_000', 'd': 'yes', 'e': '2001-12-14'}


def test_check_of_the_largest_time_domain_run_allocates_little(tmp_path, capsys):
    spec = tmp_path / 'long.yaml'
    spec.write_text('monte_carlo: {samples: 1000000, seed: 1, parameters: {aircraft_mass_kg: '
                    '{distribution: uniform, tolerance: 10}}}\n'
                    'quantities: [{time_domain: {duration_s: 1000, '
                    'speed: {constant_m_s: 20}}}, {spectral_abscissa: {speeds_m_s: [' +
                    ', '.join(str(1 + k) for k in range(256)) + ']}}]\n')
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    assert study_cli.main([str(spec), '--check']) == 0
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 100_000   # KB
    assert '1000000 samples' in capsys.readouterr().out


def test_ctrl_c_stops_a_running_study_with_one_line(tmp_path):
    spec = tmp_path / 'long.yaml'
    spec.write_text('monte_carlo: {samples: 2000000, seed: 1, parameters: {aircraft_mass_kg: '
                    '{distribution: uniform, tolerance: 100}}}\n'
                    'quantities: [critical_velocity]\nelasticities: false\n')
    out = tmp_path / 'out'
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, '-m', 'shimmy_ros.tools.study_cli', str(spec),
                             '-o', str(out), '--workers', '1', '--quiet', '--no-figures'],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(3000):                    # computing once the manifest is written
            if (out / 'manifest.json').exists() or proc.poll() is not None:
                break
            time.sleep(0.1)
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, stderr[-2000:]
    assert stderr.strip().splitlines() == [
        'shimmy_study: error: interrupted; the finished chunks are kept: run again with '
        '--resume']


def test_results_are_the_same_bytes_however_the_study_is_cut(tmp_path, monkeypatch):
    """Assembly streams chunks into fixed row groups: chunk sizes leave no trace."""
    import pyarrow.parquet as pq
    from shimmy_ros.core.study import results
    monkeypatch.setattr(results, 'ROW_GROUP_ROWS', 5)
    spec = tmp_path / 'cut.yaml'
    spec.write_text('grid: {parameters: {aircraft_mass_kg: {min: 900, max: 1300, count: 16}}}\n'
                    'quantities: [critical_velocity]\nelasticities: false\n')
    files = []
    for size in ('3', '4', '16'):
        out = tmp_path / f'out{size}'
        assert study_cli.main([str(spec), '-o', str(out), '--workers', '1', '--quiet',
                               '--no-figures', '--chunk-size', size]) == 0
        files.append((out / results.RESULTS).read_bytes())
    assert files[0] == files[1] == files[2]
    meta = pq.read_metadata(tmp_path / 'out3' / results.RESULTS)
    assert [meta.row_group(k).num_rows for k in range(meta.num_row_groups)] == [5, 5, 5, 1]
