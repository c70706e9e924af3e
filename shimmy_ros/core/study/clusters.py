"""Where a study's chunks run: scheduler addresses, scheduler files, batch systems, job arrays.

* :func:`parse_address`: ``tcp://HOST:PORT``, ``tls://HOST:PORT`` or ``HOST:PORT``, checked
  before anything connects (one line naming the bad part).
* :func:`probe`: a Dask scheduler speaks first (a handshake frame naming ``compression``
  and ``pickle-protocol``); anything that does not within :data:`CONNECT_TIMEOUT_S` (an
  HTTP server such as the dashboard on 8787, a closed port, a silent listener) is refused
  with one line instead of a wait of minutes.
* :func:`read_scheduler_file`: the JSON file a scheduler writes with
  ``--scheduler-file`` (``dask scheduler``, ``dask-mpi``, a batch job), read by the
  bounded reader.
* :func:`jobqueue_cluster`: a dask-jobqueue cluster (Slurm, PBS, SGE, LSF) from the spec's
  ``cluster:`` section and the command line; workers have one thread each and the
  environment of the README's cluster commands.
* :func:`array_script`: a job-array script whose task I runs ``shimmy_study SPEC -o DIR
  --chunk I`` (no scheduler at all); ``--resume`` assembles afterwards.
"""

import dataclasses
import json
import re
import shlex
import socket
import sys
from typing import Any, Dict, Mapping, Optional, Tuple

from shimmy_ros.core.errors import brief, ShimmyError
from shimmy_ros.core.formats.text import read_text
from shimmy_ros.core.study import options as opt
from shimmy_ros.core.study.options import SpecError

#: Seconds to wait for a scheduler to connect and answer the handshake.
CONNECT_TIMEOUT_S = 5.0
#: Largest scheduler file accepted, bytes.
MAX_SCHEDULER_FILE_BYTES = 64 << 10
#: Batch systems reached through dask-jobqueue.
BATCH_SYSTEMS = ('slurm', 'pbs', 'sge', 'lsf')
_CLASSES = {'slurm': 'SLURMCluster', 'pbs': 'PBSCluster', 'sge': 'SGECluster',
            'lsf': 'LSFCluster'}
#: The job-array directive and the task-index variable of each batch system.
_ARRAY = {'slurm': ('#SBATCH --array=0-{last}', 'SLURM_ARRAY_TASK_ID'),
          'pbs': ('#PBS -J 0-{last}', 'PBS_ARRAY_INDEX'),
          'sge': ('#$ -t 1-{count}', 'SGE_TASK_ID'),
          'lsf': ('#BSUB -J "shimmy_study[1-{count}]"', 'LSB_JOBINDEX')}
#: The environment of every worker and array task (the README's cluster commands): glibc's
#: adaptive mmap threshold, turned off by a nanny's MALLOC_TRIM_THRESHOLD_, is replaced by a
#: fixed 16 MiB (see execution.local_cluster_config).
WORKER_ENVIRONMENT = {'MALLOC_MMAP_THRESHOLD_': '16777216', 'OMP_NUM_THREADS': '1',
                      'OPENBLAS_NUM_THREADS': '1', 'MKL_NUM_THREADS': '1'}
CLUSTER_KEYS = ('system', 'cores', 'memory', 'walltime', 'queue', 'account', 'jobs',
                'prologue', 'python', 'host', 'shared_dir')

_HOST = re.compile(r'^(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9]([A-Za-z0-9.-]{0,252}))$')


class ClusterError(ShimmyError, ValueError):
    """A scheduler address, scheduler file or cluster option is unusable."""


def parse_address(text: Any, what: str = '--scheduler') -> str:
    """``tcp://HOST:PORT`` (or ``tls://``); a bare ``HOST:PORT`` is tcp."""
    if not isinstance(text, str) or not text or len(text) > 300:
        raise ClusterError(f'{what}: expected tcp://HOST:PORT, got {brief(text)}')
    scheme, sep, rest = text.partition('://')
    if not sep:
        scheme, rest = 'tcp', text
    if scheme not in ('tcp', 'tls'):
        raise ClusterError(f'{what}: {brief(text)} is not a Dask scheduler address '
                           f'(expected tcp://HOST:PORT or tls://HOST:PORT)')
    host, colon, port = rest.rpartition(':')
    if not colon or not host:
        raise ClusterError(f'{what}: {brief(text)} has no port (expected '
                           f'{scheme}://HOST:PORT, e.g. {scheme}://127.0.0.1:8786)')
    if not _HOST.match(host):
        raise ClusterError(f'{what}: {brief(host)} is not a host name or address')
    if not (port.isdigit() and len(port) <= 5 and 1 <= int(port) <= 65535):
        raise ClusterError(f'{what}: port {brief(port)} of {brief(text)} is not a number '
                           f'1-65535')
    return f'{scheme}://{host}:{int(port)}'


def configured_security(address: str):
    """The Dask security of the configuration for ``address`` (tls:// needs credentials)."""
    from distributed.security import Security
    security = Security()
    if address.startswith('tls://') and \
            security.get_connection_args('client').get('ssl_context') is None:
        raise ClusterError(f'{address}: a tls:// scheduler needs TLS credentials in the Dask '
                           f'configuration (distributed.comm.tls.ca-file, .client.cert, '
                           f'.client.key)')
    return security


def _host_port(address: str) -> Tuple[str, int]:
    rest = address.partition('://')[2]
    host, _, port = rest.rpartition(':')
    return host.strip('[]'), int(port)


def probe(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Refuse, within ``timeout_s``, an address where no Dask scheduler answers."""
    host, port = _host_port(address)
    try:
        sock = socket.create_connection((host, port), timeout=timeout_s)
    except socket.timeout:
        raise ClusterError(f'no answer from {address} within {timeout_s:g} s') from None
    except OSError as exc:
        raise ClusterError(f'cannot connect to the Dask scheduler at {address}: '
                           f'{exc.strerror or type(exc).__name__}') from None
    with sock:
        if address.startswith('tls://'):
            return                      # the TLS handshake comes first; Dask's own timeout
        data = b''
        try:
            while len(data) < 256:
                part = sock.recv(256 - len(data))
                if not part:
                    break
                data += part
                if b'pickle-protocol' in data:
                    return
        except socket.timeout:
            pass
        except OSError as exc:
            raise ClusterError(f'{address}: the connection failed: '
                               f'{exc.strerror or type(exc).__name__}') from None
    hint = ' (an HTTP server? 8787 is the dashboard, the scheduler is on 8786)' \
        if data[:4] in (b'', b'HTTP') else ''
    raise ClusterError(f'{address} is not a Dask scheduler: no Dask handshake within '
                       f'{timeout_s:g} s{hint}')


def read_scheduler_file(path) -> str:
    """The scheduler address in a scheduler file (JSON with an ``address``)."""
    text = read_text(path, MAX_SCHEDULER_FILE_BYTES, 'scheduler file', ClusterError)
    shown = brief(str(path), 200)
    try:
        data = json.loads(text)
    except (ValueError, RecursionError):
        raise ClusterError(f'scheduler file {shown} is not JSON') from None
    if not isinstance(data, dict) or 'address' not in data:
        raise ClusterError(f'scheduler file {shown} has no "address"')
    return parse_address(data['address'], f'scheduler file {shown}')


@dataclasses.dataclass(frozen=True)
class ClusterOptions:
    """Options of a batch-system cluster (spec ``cluster:`` overridden by the command line)."""

    system: str = 'slurm'
    cores: int = 1                      # worker processes per job, one thread each
    memory: str = '2GB'                 # per job
    walltime: str = '01:00:00'
    queue: Optional[str] = None
    account: Optional[str] = None
    jobs: int = 1
    prologue: Tuple[str, ...] = ()
    python: str = sys.executable
    host: Optional[str] = None          # where the scheduler listens (default: jobqueue's)
    shared_dir: str = '~'               # the workers' TLS credentials pass through here

    def to_mapping(self) -> Dict[str, Any]:
        """Plain values (for summary.json)."""
        out = dataclasses.asdict(self)
        out['prologue'] = list(self.prologue)
        return out


_MEMORY = re.compile(r'^[0-9]{1,6}(\.[0-9]{1,3})?\s?([KMGT]i?B)$')
_WALLTIME = re.compile(r'^([0-9]{1,3}-)?[0-9]{1,3}(:[0-5][0-9]){0,2}$')
_WORD = re.compile(r'^[A-Za-z0-9_.@+-]{1,64}$')


def cluster_options(section: Any, overrides: Mapping[str, Any]) -> ClusterOptions:
    """Check a spec's ``cluster:`` section and the command-line overrides (None: not given)."""
    section = opt.mapping(section if section is not None else {}, 'cluster', CLUSTER_KEYS)
    values = dict(section)
    values.update({k: v for k, v in overrides.items() if v is not None})
    where = 'cluster'
    out = {}
    if 'system' in values:
        out['system'] = opt.choice(values, 'system', where, BATCH_SYSTEMS)
    for key, lo, hi in (('cores', 1, 1024), ('jobs', 1, 10000)):
        if key in values:
            value = opt.number(values, key, where, integer=True, minimum=lo)
            if value > hi:
                raise SpecError(opt.join(where, key), f'{value} is more than {hi}')
            out[key] = value
    for key, pattern, example in (('memory', _MEMORY, '4GB'),
                                  ('walltime', _WALLTIME, '02:00:00'),
                                  ('queue', _WORD, 'batch'), ('account', _WORD, 'proj42')):
        if key in values:
            value = values[key]
            if not isinstance(value, str) or not pattern.match(value):
                raise SpecError(opt.join(where, key), f'expected a value like {example}, got '
                                                      f'{brief(value)}')
            out[key] = value
    if 'prologue' in values:
        lines = values['prologue']
        lines = [lines] if isinstance(lines, str) else lines
        if not isinstance(lines, list) or len(lines) > 50 or not all(
                isinstance(x, str) and len(x) <= 500 and '\n' not in x for x in lines):
            raise SpecError(opt.join(where, 'prologue'), 'expected a list of at most 50 '
                                                         'shell lines')
        out['prologue'] = tuple(lines)
    if 'host' in values:
        if not isinstance(values['host'], str) or not _HOST.match(values['host']):
            raise SpecError(opt.join(where, 'host'), f'expected a host name or address, got '
                                                     f'{brief(values["host"])}')
        out['host'] = values['host']
    if 'shared_dir' in values:
        if not isinstance(values['shared_dir'], str) or not values['shared_dir'] or \
                len(values['shared_dir']) > 500:
            raise SpecError(opt.join(where, 'shared_dir'), 'expected a directory that the '
                                                           'workers see too')
        out['shared_dir'] = values['shared_dir']
    if 'python' in values:
        if not isinstance(values['python'], str) or not values['python'] or \
                len(values['python']) > 500:
            raise SpecError(opt.join(where, 'python'), f'expected the path of the Python '
                                                       f'of the workers, got '
                                                       f'{brief(values["python"])}')
        out['python'] = values['python']
    return ClusterOptions(**out)


def _environment_lines() -> list:
    return [f'export {k}={v}' for k, v in WORKER_ENVIRONMENT.items()]


def jobqueue_cluster(options: ClusterOptions, security=None):
    """A dask-jobqueue cluster of ``options.jobs`` jobs (not yet scaled)."""
    try:
        import dask_jobqueue
    except ImportError:
        raise ClusterError('--cluster needs dask-jobqueue (pip install '
                           'dask-jobqueue==0.9.0)') from None
    cls = getattr(dask_jobqueue, _CLASSES[options.system])
    kwargs = {'cores': options.cores, 'processes': options.cores, 'memory': options.memory,
              'walltime': options.walltime, 'queue': options.queue,
              'account': options.account, 'python': options.python,
              'job_script_prologue': _environment_lines() + list(options.prologue),
              'protocol': 'tls://' if security else 'tcp://', 'security': security,
              'shared_temp_directory': options.shared_dir,
              'scheduler_options': {'dashboard': False}}
    if options.host is not None:
        kwargs['scheduler_options']['host'] = options.host
        if options.host in ('127.0.0.1', 'localhost'):
            kwargs['worker_extra_args'] = ['--host', '127.0.0.1']
    try:
        return cls(**kwargs)
    except (ValueError, TypeError, OSError) as exc:
        raise ClusterError(f'cannot set up the {options.system} cluster: '
                           f'{type(exc).__name__}: {brief(str(exc), 160)}') from None


def array_script(options: ClusterOptions, spec_path: str, out_dir: str, chunks: int,
                 chunk_size: int) -> str:
    """A job-array script: task I computes chunk I; ``--resume`` assembles afterwards."""
    directive, variable = _ARRAY[options.system]
    directive = directive.format(last=chunks - 1, count=chunks)
    head = {'slurm': ['#SBATCH --job-name=shimmy_study', '#SBATCH --cpus-per-task=1',
                      f'#SBATCH --mem={options.memory}', f'#SBATCH --time={options.walltime}'],
            'pbs': ['#PBS -N shimmy_study', '#PBS -l select=1:ncpus=1',
                    f'#PBS -l walltime={options.walltime}'],
            'sge': ['#$ -N shimmy_study', '#$ -cwd', f'#$ -l h_rt={options.walltime}'],
            'lsf': ['#BSUB -n 1', f'#BSUB -W {options.walltime.rsplit(":", 1)[0]}']}
    lines = ['#!/usr/bin/env bash', directive] + head[options.system]
    if options.queue:
        lines.append({'slurm': f'#SBATCH --partition={options.queue}',
                      'pbs': f'#PBS -q {options.queue}', 'sge': f'#$ -q {options.queue}',
                      'lsf': f'#BSUB -q {options.queue}'}[options.system])
    if options.account:
        lines.append({'slurm': f'#SBATCH --account={options.account}',
                      'pbs': f'#PBS -A {options.account}', 'sge': f'#$ -A {options.account}',
                      'lsf': f'#BSUB -P {options.account}'}[options.system])
    index = f'${{{variable}}}' if options.system in ('slurm', 'pbs') else \
        f'$(( {variable} - 1 ))'
    lines += ['set -euo pipefail'] + _environment_lines() + list(options.prologue) + [
        f'exec {shlex.quote(options.python)} -m shimmy_ros.tools.study_cli '
        f'{shlex.quote(spec_path)} -o {shlex.quote(out_dir)} --chunk-size {chunk_size} '
        f'--chunk {index} --quiet',
        '']
    return '\n'.join(lines)
