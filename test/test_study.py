"""shimmy_study end to end: grid against shimmy_stability, Monte Carlo identical everywhere.

The Monte Carlo study is computed once in this process (the reference) and again on a
Dask LocalCluster of two worker processes on 127.0.0.1, after a SIGKILL of the tool
halfway and --resume, and with one worker SIGKILLed mid-study: the Parquet tables must be
identical. Clusters are started by the tests, listen on loopback and have no dashboard.
"""

import json
import logging
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import pytest
import yaml

from conftest import REPO
from shimmy_ros.core.study import results
from shimmy_ros.tools import stability_cli, study_cli

MC_SPEC = {
    'name': 'tolerances',
    'monte_carlo': {'samples': 80, 'seed': 3, 'parameters': {
        'torsional_damping_nm_s_per_rad': {'distribution': 'lognormal', 'tolerance_rel': 0.2},
        'aircraft_mass_kg': {'distribution': 'uniform', 'tolerance': 100.0},
        'yaw_inertia_kg_m2': {'distribution': 'normal', 'tolerance_rel': 0.1}}},
    'quantities': [
        'critical_velocity', 'onset_mode', {'spectral_abscissa': {'speeds_m_s': [15.0, 25.0]}},
        {'time_domain': {'duration_s': 20.0, 'speed': {'constant_m_s': 15.0},
                         'runway': {'kind': 'iso8608', 'class': ['A', 'B']}}}],
    'reference_speed_m_s': 16.67,
    'elasticities': False,
}
CHUNK = 8
CHUNKS = 10
DEADLINE_S = 180.0


def _write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _run(spec: Path, out: Path, *extra: str) -> int:
    return study_cli.main([str(spec), '-o', str(out), '--quiet', '--chunk-size', str(CHUNK),
                           *extra])


def _start(spec: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'shimmy_ros.tools.study_cli', str(spec),
                             '-o', str(out), '--quiet', '--no-figures', '--chunk-size',
                             str(CHUNK), *extra], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _chunk_files(out: Path) -> list:
    """The finished chunks: a chunk file counts once its digest record is written after it."""
    folder = out / results.CHUNKS
    return sorted(p.name for p in folder.glob('chunk-*.parquet')
                  if results.record_path(p).exists()) if folder.is_dir() else []


def _wait_for_first_chunk(proc: subprocess.Popen, out: Path) -> None:
    """Poll the study directory until a chunk is finished (file and record, by rename)."""
    deadline = time.monotonic() + DEADLINE_S
    while not _chunk_files(out):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, 'no chunk written in time'
        time.sleep(0.002)


def _cluster():
    from distributed import LocalCluster
    return LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
                        dashboard_address=None, silence_logs=logging.ERROR)


@pytest.fixture(scope='module')
def mc_spec(tmp_path_factory):
    return _write(tmp_path_factory.mktemp('spec') / 'tolerances.yaml', MC_SPEC)


@pytest.fixture(scope='module')
def reference(mc_spec, tmp_path_factory):
    """The Monte Carlo study computed in this process (also compiles the kernels)."""
    out = tmp_path_factory.mktemp('reference') / 'study'
    assert _run(mc_spec, out, '--workers', '1') == 0
    return out


def _same_table(out: Path, reference: Path) -> None:
    got = results.read_results(out)
    expected = results.read_results(reference)
    assert got.num_rows == 80 and got.column('sample_index').to_pylist() == list(range(80))
    assert got.equals(expected, check_metadata=True)
    assert (out / results.RESULTS).read_bytes() == (reference / results.RESULTS).read_bytes()


def test_monte_carlo_results_file_summary_and_figure(reference):
    table = results.read_results(reference)
    schema = table.schema
    assert schema.field('critical_velocity_m_s').metadata[b'unit'] == b'm/s'
    assert schema.field('rms_lateral_force_n').metadata[b'unit'] == b'N'
    assert 'spectral_abscissa_per_s_at_25_m_s' in table.column_names
    assert set(table.column('runway_class').to_pylist()) == {'A', 'B'}
    assert len(set(table.column('runway_seed').to_pylist())) == 80   # a profile each
    # 15 m/s is above the onset of some samples: those grow into shimmy (a limit cycle with
    # the saturating tire, or a runaway), the well-damped ones stay near the runway's input
    rows = table.to_pylist()
    assert {r['run_status'] for r in rows} <= {'ok', 'runaway'}
    growing = [r for r in rows if r['spectral_abscissa_per_s_at_15_m_s'] > 0.3]
    damped = [r for r in rows if r['spectral_abscissa_per_s_at_15_m_s'] < -0.5]
    assert growing and damped
    for r in growing:
        assert r['critical_velocity_m_s'] < 15.0 and r['settled_amplitude_rad'] > 0.01
    for r in damped:
        assert r['run_status'] == 'ok' and r['settled_amplitude_rad'] < 0.01
        assert r['peak_psi_rad'] >= 1e-3                  # the initial disturbance
    summary = json.loads((reference / results.SUMMARY).read_text())
    assert summary['package_version'] == '0.1.0' and summary['samples'] == 80
    # what byte-identical holds for: this client's code paths (docs/reproducibility.md)
    import numpy
    paths = summary['code_paths']
    assert paths['numpy'] == numpy.__version__ and isinstance(paths['numpy_simd'], list)
    assert paths['machine'] and paths['numba_cpu']
    assert summary['spec']['monte_carlo']['seed'] == 3
    assert summary['chunks'] == {'size': CHUNK, 'total': CHUNKS, 'computed': CHUNKS,
                                 'reused': 0}
    assert summary['timings']['samples_per_s'] > 0
    p = summary['shimmy_below_reference_speed']
    vc = table.column('critical_velocity_m_s').to_pylist()
    assert p['shimmy_samples'] == sum(v < 16.67 for v in vc)
    assert p['confidence_interval'][0] <= p['probability'] <= p['confidence_interval'][1]
    figure = reference / 'critical_velocity_distribution.png'
    assert figure.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert not (reference / results.CHUNKS).exists()          # assembled, then removed


def test_monte_carlo_on_a_local_cluster_equals_the_local_run(mc_spec, reference, tmp_path):
    from distributed import Client
    with _cluster() as cluster, Client(cluster) as client:
        assert all(w.startswith('tcp://127.0.0.1:') for w in client.scheduler_info()['workers'])
        out = tmp_path / 'cluster'
        assert _run(mc_spec, out, '--scheduler', cluster.scheduler_address,
                    '--no-figures') == 0
    _same_table(out, reference)
    summary = json.loads((out / results.SUMMARY).read_text())
    assert summary['executor']['kind'] == 'scheduler' and summary['executor']['workers'] == 2
    assert sum(summary['executor']['chunks_per_worker'].values()) == CHUNKS


def test_killed_halfway_and_resumed_equals_the_local_run(mc_spec, reference, tmp_path):
    out = tmp_path / 'killed'
    proc = _start(mc_spec, out, '--workers', '1')
    try:
        _wait_for_first_chunk(proc, out)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
        proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    done = _chunk_files(out)
    assert 1 <= len(done) < CHUNKS and not (out / results.RESULTS).exists()
    assert _run(mc_spec, out, '--workers', '1', '--resume', '--no-figures') == 0
    _same_table(out, reference)
    summary = json.loads((out / results.SUMMARY).read_text())
    assert summary['chunks']['reused'] == len(done)
    assert summary['chunks']['computed'] == CHUNKS - len(done)


def test_a_worker_killed_mid_study_still_gives_the_complete_identical_result(
        mc_spec, reference, tmp_path):
    from distributed import Client
    out = tmp_path / 'worker_killed'
    with _cluster() as cluster, Client(cluster) as client:
        pids = client.run(os.getpid)
        proc = _start(mc_spec, out, '--scheduler', cluster.scheduler_address)
        try:
            _wait_for_first_chunk(proc, out)
            victim = sorted(pids.values())[0]
            os.kill(victim, signal.SIGKILL)
            at_kill = len(_chunk_files(out))
            stdout, stderr = proc.communicate(timeout=DEADLINE_S)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        assert proc.returncode == 0, stderr
        assert at_kill < CHUNKS                  # the worker died with work left to do
        with pytest.raises(ProcessLookupError):
            os.kill(victim, 0)
    _same_table(out, reference)


def test_grid_study_equals_shimmy_stability_at_the_same_points(tmp_path, capsys):
    spec = _write(tmp_path / 'grid.yaml', {
        'grid': {'parameters': {'aircraft_mass_kg': {'values': [900.0, 1300.0]},
                                'torsional_damping_nm_s_per_rad': {'min': 4.0, 'max': 14.0,
                                                                   'count': 3}}},
        'quantities': ['critical_velocity', 'onset_mode'],
        'reference_speed_m_s': 20.0})
    out = tmp_path / 'grid'
    assert study_cli.main([str(spec), '-o', str(out), '--workers', '1', '--quiet']) == 0
    rows = results.read_results(out).to_pylist()
    assert len(rows) == 6
    capsys.readouterr()
    for row in rows:
        assert stability_cli.main([
            '--json', '--speeds', '10:10:1',
            '--set', f'aircraft_mass_kg={row["aircraft_mass_kg"]!r}',
            '--set', f'torsional_damping_nm_s_per_rad={row["torsional_damping_nm_s_per_rad"]!r}'
        ]) == 0
        single = json.loads(capsys.readouterr().out)['critical_velocity']['as_configured']
        assert row['onset_status'] == 'found' and single['kind'] == row['onset_kind'] == 'hopf'
        assert row['critical_velocity_m_s'] == pytest.approx(single['speed_m_s'], abs=2e-6)
        assert row['onset_frequency_hz'] == pytest.approx(single['frequency_hz'], rel=1e-6)
        assert row['onset_mode'] in ('torsional', 'lateral')
    # heavier gear (lower V_c), more damping (higher V_c), as the elasticities say
    vc = {(r['aircraft_mass_kg'], r['torsional_damping_nm_s_per_rad']):
          r['critical_velocity_m_s'] for r in rows}
    assert vc[1300.0, 4.0] < vc[900.0, 4.0] and vc[900.0, 4.0] < vc[900.0, 14.0]
    for name in ('stability_map.png', 'tornado.png'):
        assert (out / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    summary = json.loads((out / results.SUMMARY).read_text())
    assert summary['elasticities']['elasticities'][0]['name'] == 'torsional_stiffness_nm_per_rad'


def test_resume_refuses_another_spec_and_a_used_directory(mc_spec, reference, tmp_path,
                                                          capsys):
    out = tmp_path / 'copy'
    shutil.copytree(reference, out)
    assert _run(mc_spec, out, '--workers', '1') == 2
    assert 'already holds a study' in capsys.readouterr().err
    other = _write(tmp_path / 'other.yaml', {**MC_SPEC, 'monte_carlo': {
        **MC_SPEC['monte_carlo'], 'seed': 4}})
    assert _run(other, out, '--workers', '1', '--resume') == 2
    assert 'another specification' in capsys.readouterr().err
    assert _run(mc_spec, out, '--workers', '1', '--resume', '--no-figures') == 0
    summary = json.loads((out / results.SUMMARY).read_text())
    assert summary['chunks']['computed'] == 0 and summary['chunks']['reused'] == CHUNKS
    _same_table(out, reference)


def _worker_settings():
    import dask
    return (os.environ.get('MALLOC_TRIM_THRESHOLD_'), os.environ.get('OMP_NUM_THREADS'),
            dask.config.get('distributed.worker.profile.enabled'))


def test_the_tools_own_local_cluster_has_its_worker_settings_and_equal_results(
        mc_spec, monkeypatch):
    """The LocalCluster shimmy_study starts: no malloc trimming, no profiler, same numbers.

    Dask's nannies put MALLOC_TRIM_THRESHOLD_=65536 into their workers' environment by
    default, which cost a 10 s time-domain run 12 % more CPU (bench/bench_study.py). They
    also write it into this process's environment: a cluster another test started leaves
    it there, so it is removed first (a fresh shimmy_study process has none).
    """
    monkeypatch.delenv('MALLOC_TRIM_THRESHOLD_', raising=False)
    import numpy as np
    from shimmy_ros.core.study import execution
    from shimmy_ros.core.study.spec import load_spec
    spec = load_spec(mc_spec)
    payload = {'spec': spec.normalized, 'sha256': spec.sha256()}
    ranges = [(0, 4), (4, 8), (8, 12)]
    with execution.DaskExecutor(workers=2) as executor:
        assert executor.workers == 2
        settings = set(executor.client.run(_worker_settings).values())
        got = {r['start']: r['parquet'] for r in executor.run(payload, ranges)}
    assert settings == {(None, '1', False)}
    assert sorted(got) == [0, 4, 8]
    import pyarrow as pa
    import pyarrow.parquet as pq
    for a, b in ranges:
        expected = execution.compute_chunk(payload, a, b)['columns']
        table = pq.read_table(pa.BufferReader(got[a]))      # the chunk file a worker made
        assert sorted(table.column_names) == sorted(expected)
        for name, values in expected.items():
            np.testing.assert_array_equal(np.asarray(table.column(name).to_pylist(),
                                                     dtype=np.asarray(values).dtype),
                                          np.asarray(values))


@pytest.mark.parametrize('n', [10, 997, 10 ** 6])
def test_clopper_pearson_bounds_equal_the_closed_forms_of_the_binomial_tails(n):
    # Clopper & Pearson (1934): the lower bound p of k successes solves P(X >= k; p) = a/2,
    # the upper one P(X <= k; p) = a/2. For k = 0, 1, n - 1, n these tails are powers of p and
    # 1 - p: P(X >= 1) = 1 - (1 - p)^n, P(X <= 0) = (1 - p)^n, P(X >= n) = p^n and
    # P(X <= n - 1) = 1 - p^n, so the bounds are roots (a = 0.05 here).
    a = 1.0 - results.CONFIDENCE
    assert results.clopper_pearson(0, n) == pytest.approx([0.0, 1.0 - (a / 2) ** (1 / n)],
                                                          rel=1e-9)
    assert results.clopper_pearson(n, n) == pytest.approx([(a / 2) ** (1 / n), 1.0], rel=1e-9)
    lo, _ = results.clopper_pearson(1, n)
    assert lo == pytest.approx(1.0 - (1.0 - a / 2) ** (1 / n), rel=1e-9)
    _, hi = results.clopper_pearson(n - 1, n)
    assert hi == pytest.approx((1.0 - a / 2) ** (1 / n), rel=1e-12)
    # the interval holds the estimate, and a wider confidence gives a wider interval
    lo95, hi95 = results.clopper_pearson(n // 3, n)
    lo99, hi99 = results.clopper_pearson(n // 3, n, 0.99)
    assert lo99 < lo95 < (n // 3) / n < hi95 < hi99


def test_values_reads_number_columns_as_numpy_does_with_nulls_as_nan():
    """results.values reads Arrow buffers itself (to_numpy would import pandas): offsets too."""
    import numpy as np
    import pyarrow as pa
    floats = [1.5, None, -2.0, float('inf'), None, 7.25, 0.0, None, 3.0, -0.5, 11.0]
    table = pa.table({'v': pa.chunked_array([pa.array(floats[:4]),
                                             pa.array(floats[4:]).slice(1)]),
                      'i': pa.chunked_array([pa.array([5, -3, 2**62, 0]),
                                             pa.array([9, 8, 7, 6, 5, 4, 3]).slice(1)])})
    table = table.slice(1, 8)                 # offsets into both chunks
    got = results.values(table, 'v')
    expected = np.array([np.nan if x is None else x for x in floats[:4] + floats[5:]])[1:9]
    assert got.dtype == np.float64 and got.shape == (8,)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(got, table.column('v').to_numpy())
    ints = results.values(table, 'i')
    assert ints.dtype == np.int64 and ints.tolist() == [-3, 2**62, 0, 8, 7, 6, 5, 4]
    with pytest.raises(TypeError, match='not float64 or int64'):
        results.values(pa.table({'s': ['a']}), 's')
    assert results.values(table.slice(0, 0), 'v').shape == (0,)


def test_a_chunk_file_that_is_not_the_studys_is_refused_naming_its_worker(mc_spec, tmp_path):
    """The client writes the Parquet bytes a worker sends only if rows and schema are its own."""
    import pyarrow as pa
    from shimmy_ros.core.study import execution
    from shimmy_ros.core.study.spec import load_spec
    spec = load_spec(mc_spec)
    payload = {'spec': spec.normalized, 'sha256': spec.sha256()}
    good = execution.compute_chunk_file(payload, 0, 3)
    schema = results.schema(spec.columns(), spec.name, spec.sha256())
    other = results.table_bytes(pa.table({'sample_index': [0, 1, 2]}))
    for data, rows in ((b'PAR1 not parquet', 3), (other, 3), (good['parquet'], 4)):
        bad = dict(good, parquet=data, stop=rows, worker='node7:4242')
        with pytest.raises(execution.StudyError, match=r'samples 0-\d: the file worker '
                                                       r'node7:4242 sent is not a chunk'):
            execution._write_chunk(spec, tmp_path, bad, schema)
    assert not (tmp_path / results.CHUNKS).exists()          # nothing written
    execution._write_chunk(spec, tmp_path, good, schema)
    table = results.read_verified(results.chunk_path(tmp_path, 0, 3), spec.sha256(), schema, 3)
    assert table.column('sample_index').to_pylist() == [0, 1, 2]
