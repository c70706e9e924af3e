"""shimmy_study beyond one machine: local cluster, scheduler file, Slurm, job array.

The local cluster is authenticated; Slurm runs through dask-jobqueue with a fake sbatch that
runs the job script here; a job array computes chunks as separate processes.

Every route must give the serial run's results file byte for byte (one machine, one
process per chunk: the same arithmetic). Everything listens on 127.0.0.1.
"""

import json
import os
import subprocess
import sys
import textwrap

import pytest

from conftest import REPO
from shimmy_ros.core.study import clusters, execution, results
from shimmy_ros.core.study.spec import load_spec
from shimmy_ros.tools import study_cli

SPEC = textwrap.dedent("""\
    name: cluster_check
    grid: {parameters: {aircraft_mass_kg: {min: 900, max: 1300, count: 16}}}
    quantities: [critical_velocity, {spectral_abscissa: {speeds_m_s: [20.0]}}]
    elasticities: false
    """)
QUIET = ['--quiet', '--no-figures', '--chunk-size', '4']


def _env():
    return dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(REPO)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))


@pytest.fixture(scope='module')
def serial(tmp_path_factory):
    """The spec and the results file of the serial run (this process)."""
    root = tmp_path_factory.mktemp('serial')
    spec = root / 'cluster_check.yaml'
    spec.write_text(SPEC)
    assert study_cli.main([str(spec), '-o', str(root / 'out'), '--workers', '1'] + QUIET) == 0
    return spec, (root / 'out' / results.RESULTS).read_bytes()


def test_local_cluster_refuses_a_process_without_its_credentials(tmp_path):
    """A local process cannot use the study's scheduler: plain TCP and foreign TLS fail."""
    marker = tmp_path / 'ran'
    attack = textwrap.dedent(f"""\
        import sys
        from distributed import Client
        from distributed.security import Security
        address = sys.argv[1]
        outcomes = []
        for security, where in ((None, address.replace('tls://', 'tcp://')),
                                (Security.temporary(), address)):
            try:
                client = Client(where, security=security, timeout=4)
                client.run(lambda: open({str(marker)!r}, 'w').write('x'))
                outcomes.append('ran')
            except Exception as exc:
                outcomes.append(type(exc).__name__)
        print(' '.join(outcomes))
        """)
    with execution.DaskExecutor(workers=1) as executor:
        assert executor.address.startswith('tls://127.0.0.1:')
        proc = subprocess.run([sys.executable, '-c', attack, executor.address],
                              capture_output=True, text=True, timeout=120, env=_env())
        assert executor.client.run(lambda: 1)           # the study's own client works
    outcomes = proc.stdout.split()
    assert len(outcomes) == 2 and 'ran' not in outcomes, proc.stdout + proc.stderr[-2000:]
    assert not marker.exists()


def test_scheduler_file_gives_the_serial_results(serial, tmp_path):
    spec, expected = serial
    scheduler_file = tmp_path / 'scheduler.json'
    procs = [subprocess.Popen([sys.executable, '-m', 'distributed.cli.dask_scheduler',
                               '--scheduler-file', str(scheduler_file), '--host', '127.0.0.1',
                               '--port', '0', '--no-dashboard'], env=_env(),
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        from distributed import Client
        import time
        for _ in range(600):
            if scheduler_file.exists() and scheduler_file.stat().st_size:
                break
            time.sleep(0.1)
        procs.append(subprocess.Popen(
            [sys.executable, '-m', 'distributed.cli.dask_worker', '--scheduler-file',
             str(scheduler_file), '--nthreads', '1', '--nworkers', '2', '--host', '127.0.0.1',
             '--no-dashboard'], env=_env(), stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL))
        with Client(scheduler_file=str(scheduler_file), timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
        out = tmp_path / 'out'
        assert study_cli.main([str(spec), '-o', str(out), '--scheduler-file',
                               str(scheduler_file)] + QUIET) == 0
    finally:
        for proc in reversed(procs):
            proc.terminate()
            proc.wait(timeout=60)
    assert (out / results.RESULTS).read_bytes() == expected
    summary = json.loads((out / results.SUMMARY).read_text())
    assert summary['executor']['kind'] == 'scheduler'
    assert summary['executor']['workers'] == 2


FAKE_SBATCH = """#!/bin/bash
# a stand-in for Slurm's sbatch: run the job script here, in its own process group
set -e
id=$(( $(ls {jobs} | grep -c '\\.sh$' || true) + 100 ))
cp "$1" {jobs}/$id.sh
setsid bash {jobs}/$id.sh > {jobs}/$id.log 2>&1 < /dev/null &
echo $! > {jobs}/$id.pid
echo "Submitted batch job $id"
"""
FAKE_SCANCEL = """#!/bin/bash
for id in "$@"; do kill -TERM -- -$(cat {jobs}/$id.pid) 2>/dev/null || true; done
"""
FAKE_SQUEUE = """#!/bin/bash
echo "JOBID STATE"
"""


def test_slurm_cluster_through_dask_jobqueue_gives_the_serial_results(serial, tmp_path,
                                                                      monkeypatch):
    spec, expected = serial
    jobs = tmp_path / 'jobs'
    jobs.mkdir()
    bin_dir = tmp_path / 'bin'
    bin_dir.mkdir()
    for name, text in (('sbatch', FAKE_SBATCH), ('scancel', FAKE_SCANCEL),
                       ('squeue', FAKE_SQUEUE)):
        (bin_dir / name).write_text(text.format(jobs=jobs))
        (bin_dir / name).chmod(0o755)
    spec_text = SPEC + textwrap.dedent(f"""\
        cluster:
          system: slurm
          memory: 2GB
          walltime: '00:10:00'
          host: 127.0.0.1
          shared_dir: {tmp_path}
          prologue: ['export PYTHONPATH={REPO}']
        """)
    slurm_spec = tmp_path / 'cluster_check.yaml'
    slurm_spec.write_text(spec_text)
    monkeypatch.setenv('PATH', f'{bin_dir}{os.pathsep}{os.environ["PATH"]}')
    out = tmp_path / 'out'
    code = study_cli.main([str(slurm_spec), '-o', str(out), '--cluster', 'slurm', '--jobs', '1',
                           '--cores', '2'] + QUIET)
    logs = ''.join(p.read_text()[-1500:] for p in jobs.glob('*.log'))
    assert code == 0, logs
    assert (out / results.RESULTS).read_bytes() == expected
    script = next(jobs.glob('*.sh')).read_text()
    assert '#SBATCH' in script and 'export MALLOC_MMAP_THRESHOLD_=16777216' in script
    assert '--tls-key' in script                       # the workers are authenticated too
    summary = json.loads((out / results.SUMMARY).read_text())
    assert summary['executor']['kind'] == 'slurm_cluster'
    assert summary['executor']['workers'] in (1, 2)     # the study starts with the first
    assert not list(tmp_path.glob('.dask-jobqueue.worker.*'))   # credentials removed


def test_job_array_of_four_chunks_then_resume_gives_the_serial_results(serial, tmp_path):
    spec, expected = serial
    out = tmp_path / 'out'
    script = subprocess.run([sys.executable, '-m', 'shimmy_ros.tools.study_cli', str(spec),
                             '-o', str(out), '--array'] + QUIET, capture_output=True,
                            text=True, env=_env(), timeout=120, check=True).stdout
    assert '#SBATCH --array=0-3' in script
    command = script.strip().splitlines()[-1]
    assert command.startswith('exec ') and '--chunk ${SLURM_ARRAY_TASK_ID}' in command
    tasks = [subprocess.Popen(['bash', '-c', script], env=dict(
        _env(), SLURM_ARRAY_TASK_ID=str(k)), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True) for k in range(4)]
    for k, task in enumerate(tasks):
        stdout, stderr = task.communicate(timeout=300)
        assert task.returncode == 0, stderr[-2000:]
        assert stdout.startswith(f'chunk {k}: samples {4 * k}-{4 * k + 3} computed')
    assert not (out / results.RESULTS).exists()
    assert study_cli.main([str(spec), '-o', str(out), '--resume', '--workers', '1'] +
                          QUIET) == 0
    assert (out / results.RESULTS).read_bytes() == expected
    summary = json.loads((out / results.SUMMARY).read_text())
    assert summary['chunks']['reused'] == 4 and summary['chunks']['computed'] == 0


def test_array_script_of_each_batch_system():
    options = clusters.cluster_options({'system': 'pbs', 'queue': 'long'}, {})
    text = clusters.array_script(options, '/s/spec.yaml', '/s/out', 10, 100)
    assert '#PBS -J 0-9' in text and '#PBS -q long' in text
    assert '--chunk ${PBS_ARRAY_INDEX}' in text
    sge = clusters.array_script(clusters.cluster_options({'system': 'sge'}, {}), 'a', 'b', 3, 1)
    assert '#$ -t 1-3' in sge and '--chunk $(( SGE_TASK_ID - 1 ))' in sge
    lsf = clusters.array_script(clusters.cluster_options({'system': 'lsf'}, {}), 'a', 'b', 3, 1)
    assert '#BSUB -J "shimmy_study[1-3]"' in lsf and 'LSB_JOBINDEX - 1' in lsf


def test_cluster_section_is_not_part_of_the_study_digest(serial, tmp_path):
    spec, _ = serial
    other = tmp_path / 'cluster_check.yaml'
    other.write_text(SPEC + 'cluster: {system: pbs, cores: 4}\n')
    assert load_spec(other).sha256() == load_spec(spec).sha256()
