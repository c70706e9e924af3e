"""Running a study: chunks of samples, in this process or on a Dask cluster, resumable.

* Chunks: consecutive sample ranges, sized so that a chunk computes for about
  :data:`TARGET_CHUNK_S` (the scheduler's overhead per task, a few ms, is then well under
  1 % of it) and a study has at least :data:`MIN_CHUNKS` of them (progress, balance,
  resumption). The size does not depend on the number of workers, so a study has the same
  chunk files wherever it runs.
* Executors: :class:`SerialExecutor` (this process), :class:`DaskExecutor` on a
  ``LocalCluster`` that it starts on 127.0.0.1 and stops again (worker processes, one
  thread each, no dashboard), or on an existing cluster given by its scheduler address.
  Tasks carry the normalised specification (the base gear as values: workers need no
  files) and are retried by Dask (:data:`RETRIES`); a task whose worker dies is
  rescheduled by the scheduler.
* :func:`run_study` writes each chunk file as its result arrives, and with ``resume``
  computes only the chunks that are missing; then assembles the results file.
"""

import contextlib
import dataclasses
import logging
import math
import os
from pathlib import Path
import socket
import time
from typing import Callable, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

from shimmy_ros import __version__
from shimmy_ros.core.errors import brief, ShimmyError
from shimmy_ros.core.progress import Progress
from shimmy_ros.core.study import clusters
from shimmy_ros.core.study import results
from shimmy_ros.core.study import spec as study_spec
from shimmy_ros.core.study.spec import StudySpec

#: Computing time aimed at per chunk, s.
TARGET_CHUNK_S = 2.0
#: A study is cut into at least this many chunks, unless they would compute for less
#: than MIN_CHUNK_S each (then overhead would dominate).
MIN_CHUNKS = 16
MIN_CHUNK_S = 0.25
#: Dask retries of a chunk whose task raised.
RETRIES = 3
#: Studies estimated to compute for less than this on one core run in this process by
#: default: starting a LocalCluster takes about 3 s.
LOCAL_CLUSTER_MIN_S = 5.0


class StudyError(ShimmyError, RuntimeError):
    """A study could not be run or completed (its directory, its workers, a chunk)."""


def auto_chunk_size(spec: StudySpec) -> int:
    """Samples per chunk: about TARGET_CHUNK_S of work, at least MIN_CHUNKS chunks.

    Never less than MIN_CHUNK_S of work per chunk; independent of the number of workers.
    """
    cost = spec.cost_s()
    by_time = int(TARGET_CHUNK_S / cost)
    by_count = math.ceil(spec.samples / MIN_CHUNKS)
    floor = int(MIN_CHUNK_S / cost)
    return max(1, min(spec.samples, max(floor, min(by_time, by_count))))


def chunk_ranges(samples: int, size: int) -> List[Tuple[int, int]]:
    """Consecutive (start, stop) ranges of ``size`` samples covering 0..samples-1."""
    return [(a, min(a + size, samples)) for a in range(0, samples, size)]


# --- the task ---------------------------------------------------------------------------

_SPECS: Dict[str, StudySpec] = {}


def _spec_of(payload: dict) -> StudySpec:
    sha = payload['sha256']
    spec = _SPECS.get(sha)
    if spec is None:
        spec = study_spec.from_mapping(payload['spec'])
        if spec.sha256() != sha:
            raise StudyError(f'this process (shimmy_ros {__version__}) reads the study '
                             f'specification differently from the client: digest '
                             f'{spec.sha256()[:12]} != {sha[:12]}')
        _SPECS.clear()
        _SPECS[sha] = spec
    return spec


def compute_chunk(payload: dict, start: int, stop: int) -> dict:
    """Compute samples ``start..stop-1`` of a study: a task, run on a worker or locally.

    Returns the columns (name -> values) with the computing time (wall and CPU of this
    process), the process and the number of critical-velocity fallbacks.
    """
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    spec = _spec_of(payload)
    chunk = spec.chunk(start, stop)
    columns = {'sample_index': chunk.indices}
    for j, name in enumerate(spec.varied):
        columns[name] = chunk.values[:, j]
    try:
        with np.errstate(all='ignore'):
            for q in spec.quantities:
                columns.update(q.compute(chunk))
    except ShimmyError:
        raise
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        raise StudyError(f'samples {start}-{stop - 1}: the analysis failed '
                         f'({type(exc).__name__}: {brief(str(exc), 80)}): a varied value the '
                         f'model cannot take?') from None
    fallbacks = chunk.critical().fallbacks if chunk.computed_critical else 0
    return {'start': start, 'stop': stop, 'columns': columns, 'fallbacks': fallbacks,
            'seconds': time.perf_counter() - t0, 'cpu_s': time.process_time() - cpu0,
            'worker': f'{socket.gethostname()}:{os.getpid()}'}


def _table_schema(spec: StudySpec):
    return results.schema(spec.columns(), spec.name, spec.sha256())


def compute_chunk_file(payload: dict, start: int, stop: int) -> dict:
    """A chunk as the bytes of its Parquet file: the task the executors run.

    :func:`compute_chunk`'s result with ``parquet`` (the file's bytes, made where the chunk
    was computed) in place of its columns: the client writes them as they come and never
    builds a table of its own (building one from numpy makes pyarrow import pandas, about
    55 MB of the client's memory), and a chunk travels compressed.
    """
    result = compute_chunk(payload, start, stop)
    spec = _spec_of(payload)
    table = results.to_table(result.pop('columns'), _table_schema(spec))
    result['parquet'] = results.table_bytes(table)
    return result


# --- executors --------------------------------------------------------------------------

class SerialExecutor:
    """Runs the chunks one after the other in this process."""

    kind = 'serial'

    def __init__(self):
        self.workers = 1
        self.address = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def run(self, payload: dict, ranges: Sequence[Tuple[int, int]]) -> Iterator[dict]:
        """Yield each chunk's result (:func:`compute_chunk_file`)."""
        for start, stop in ranges:
            yield compute_chunk_file(payload, start, stop)


def _temporary_security():
    """Dask TLS security with a key and certificate made for this run (in memory only)."""
    from distributed.security import Security
    try:
        return Security.temporary()
    except ImportError:
        raise StudyError('the local cluster is authenticated by TLS, which needs the '
                         'cryptography package (pip install cryptography)') from None


def _worker_version() -> str:
    import shimmy_ros
    return shimmy_ros.__version__


def local_cluster_config() -> dict:
    """Dask settings for the LocalCluster a study starts (its nannies read them when made).

    * No ``MALLOC_TRIM_THRESHOLD_`` in the workers' environment (a None in
      ``distributed.nanny.pre-spawn-environ`` is Dask's way to leave a variable out). Dask's
      default (64 KiB) hands freed memory back to the system at once, and setting it at all
      turns off glibc's adaptive mmap threshold: every array over 128 KiB is then a fresh
      mmap whose pages fault in again. 1000 samples of a 10 s time-domain run took 3.87 s
      of one core that way against 3.45 s without; a worker of a study has no memory to
      give back. (A nanny also writes its variables into its own process's environment,
      which later workers inherit: a process that started a default LocalCluster before
      passes the setting on.)
    * No statistical profiler in the workers: it samples the task thread's stack every
      10 ms for a dashboard these clusters do not have. The event-loop tick (20 ms), the
      system monitor (500 ms, dashboard figures) and the nannies' memory check (100 ms)
      run less often: on 2 cores each worker's own threads took 0.04 s of CPU in a 2 s
      study instead of 0.07-0.11 s, CPU taken from the samples.
    """
    return {'distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_': None,
            'distributed.worker.profile.enabled': False,
            'distributed.admin.tick.interval': '500ms',
            'distributed.admin.system-monitor.interval': '2s',
            'distributed.worker.memory.monitor-interval': '500ms'}


class DaskExecutor:
    """Runs the chunks as Dask tasks: on a LocalCluster, an existing scheduler or a batch system.

    * ``scheduler=None, cluster=None``: a LocalCluster of ``workers`` processes with one
      thread each, on 127.0.0.1 only, no dashboard, stopped on exit, and authenticated:
      TLS with temporary credentials (``Security.temporary()``, a key and certificate
      made for this run and held in memory), so another local process cannot connect to
      its scheduler or workers and run code in them. Its log is silenced (workers log a
      failed heartbeat when the cluster stops): task errors reach the client through
      their futures.
    * ``scheduler``: the address of a running scheduler (checked by :func:`clusters.probe`
      first: a non-Dask peer is refused within :data:`clusters.CONNECT_TIMEOUT_S`).
    * ``cluster``: :class:`clusters.ClusterOptions` of a batch system (dask-jobqueue, its
      jobs submitted on enter and cancelled on exit); TLS with temporary credentials too.
    """

    def __init__(self, scheduler: Optional[str] = None, workers: Optional[int] = None,
                 connect_timeout_s: float = clusters.CONNECT_TIMEOUT_S, cluster=None,
                 wait_workers_s: float = 600.0):
        self.scheduler = scheduler
        self.requested_workers = workers
        self.connect_timeout_s = connect_timeout_s
        self.batch = cluster
        self.wait_workers_s = wait_workers_s
        self.kind = 'scheduler' if scheduler else (
            f'{cluster.system}_cluster' if cluster is not None else 'local_cluster')
        self.client = None
        self.cluster = None
        self.workers = 0
        self.address = scheduler

    def __enter__(self):
        import dask
        from distributed import Client
        timeouts = {'distributed.comm.timeouts.connect': f'{self.connect_timeout_s}s'}
        try:
            if self.scheduler:
                security = clusters.configured_security(self.scheduler)
                clusters.probe(self.scheduler, self.connect_timeout_s)
                with dask.config.set(timeouts):
                    self.client = Client(self.scheduler, timeout=self.connect_timeout_s,
                                         security=security)
            elif self.batch is not None:
                security = _temporary_security()
                with dask.config.set(local_cluster_config()):
                    self.cluster = clusters.jobqueue_cluster(self.batch, security)
                self.cluster.scale(jobs=self.batch.jobs)
                self.client = Client(self.cluster, security=security)
                self.address = self.cluster.scheduler_address
                self.client.wait_for_workers(1, timeout=self.wait_workers_s)
            else:
                from distributed import LocalCluster
                security = _temporary_security()
                n = self.requested_workers or os.cpu_count() or 1
                with dask.config.set(local_cluster_config()):
                    self.cluster = LocalCluster(n_workers=n, threads_per_worker=1,
                                                processes=True, host='127.0.0.1',
                                                protocol='tls', security=security,
                                                dashboard_address=None,
                                                silence_logs=logging.CRITICAL)
                self.client = Client(self.cluster, security=security)
                self.address = self.cluster.scheduler_address
        except ShimmyError:
            self.__exit__(None, None, None)
            raise
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            self.__exit__(None, None, None)
            where = self.scheduler or self.kind.replace('_', ' ')
            raise StudyError(f'cannot reach the Dask scheduler ({where}): '
                             f'{type(exc).__name__}: {brief(str(exc), 160)}') from None
        versions = self.client.run(_worker_version)
        wrong = {w: v for w, v in versions.items() if v != __version__}
        if wrong:
            worker, version = next(iter(wrong.items()))
            self.__exit__(None, None, None)
            raise StudyError(f'worker {worker} has shimmy_ros {version}, this client '
                             f'{__version__}: install the same version on every worker')
        self.workers = len(versions)
        if self.workers == 0:
            self.__exit__(None, None, None)
            raise StudyError(f'the Dask cluster at {self.address} has no workers')
        return self

    def __exit__(self, *exc):
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            for name, value in list(vars(self.cluster).items()):
                if name.startswith('_job_') and hasattr(value, 'close'):
                    value.close()       # dask-jobqueue's files of the workers' credentials
            self.cluster = None
        return False

    def run(self, payload: dict, ranges: Sequence[Tuple[int, int]]) -> Iterator[dict]:
        """Submit every chunk; yield results (:func:`compute_chunk_file`) as they finish.

        Results come in any order.

        A chunk that fails for good (its task raised RETRIES + 1 times, or its workers kept
        dying) is reported after the others have finished.
        """
        from distributed import as_completed
        futures = [self.client.submit(compute_chunk_file, payload, a, b, retries=RETRIES,
                                      pure=False, key=f'shimmy-study-{payload["sha256"][:12]}'
                                                      f'-{a:09d}-{b:09d}')
                   for a, b in ranges]
        failed = []
        try:
            for future in as_completed(futures):
                try:
                    result = future.result()
                except Exception as exc:  # noqa: B902 - a task's error, reported below
                    failed.append((future.key, exc))
                    continue
                finally:
                    future.release()
                yield result
        finally:
            for future in futures:
                future.cancel()
        if failed:
            key, exc = failed[0]
            raise StudyError(f'{len(failed)} chunk(s) failed, first {key}: '
                             f'{type(exc).__name__}: {exc} (the finished chunks are kept: '
                             f'run again with --resume)')


# --- progress ---------------------------------------------------------------------------

# --- the driver -------------------------------------------------------------------------

@dataclasses.dataclass
class RunReport:
    """What :func:`run_study` did: chunks computed and reused, times, workers."""

    directory: Path
    chunk_size: int
    chunks_total: int
    chunks_computed: int
    chunks_reused: int
    samples_computed: int
    fallbacks: int
    compute_wall_s: float
    chunk_seconds: List[float]
    workers: Dict[str, int]
    executor: str
    executor_workers: int
    address: Optional[str]
    setup_s: float
    assemble_s: float


MANIFEST_FORMAT = 'shimmy_ros.study/1'
#: Largest manifest accepted, bytes (it holds the normalised specification).
MAX_MANIFEST_BYTES = 64 << 20


def _manifest(spec: StudySpec, chunk_size: int) -> dict:
    return {'format': MANIFEST_FORMAT, 'name': spec.name, 'spec_sha256': spec.sha256(),
            'samples': spec.samples, 'chunk_size': chunk_size,
            'package_version': __version__, 'spec': spec.normalized}


def read_manifest(directory: Path, spec: StudySpec) -> int:
    """Verify the manifest of a study directory against ``spec``; return its chunk size.

    The manifest must be a regular file (no link), JSON of this format, its own
    specification must have the digest it records, and that digest must be ``spec``'s.
    """
    import json
    path = Path(directory) / results.MANIFEST
    try:
        manifest = json.loads(results.read_regular(path, MAX_MANIFEST_BYTES))
    except results.Unusable as exc:
        raise StudyError(f'{path}: unusable study manifest: {exc}') from None
    except (ValueError, RecursionError):
        raise StudyError(f'{path}: the study manifest is not JSON (damaged?)') from None
    if not isinstance(manifest, dict) or manifest.get('format') != MANIFEST_FORMAT:
        raise StudyError(f'{path}: not a study manifest of format {MANIFEST_FORMAT}')
    sha = manifest.get('spec_sha256')
    size = manifest.get('chunk_size')
    if not isinstance(sha, str) or not isinstance(size, int) or isinstance(size, bool) or \
            not 1 <= size <= study_spec.MAX_SAMPLES:
        raise StudyError(f'{path}: damaged study manifest (spec_sha256 or chunk_size)')
    if sha != spec.sha256():
        raise StudyError(f'{directory} holds a study of another specification (digest '
                         f'{brief(sha, 16)}, this one {spec.sha256()[:12]}): it cannot be '
                         f'resumed with this one')
    text = json.dumps(manifest.get('spec'), sort_keys=True, separators=(',', ':'))
    import hashlib
    if hashlib.sha256(text.encode()).hexdigest() != sha or \
            manifest.get('samples') != spec.samples:
        raise StudyError(f'{path}: the manifest was changed after it was written (its '
                         f'specification does not have the digest it records)')
    return size


def _exists(path: Path) -> bool:
    try:
        os.lstat(path)
        return True
    except FileNotFoundError:
        return False


def prepare_directory(spec: StudySpec, directory: Path, resume: bool,
                      chunk_size: Optional[int]) -> Tuple[int, bool]:
    """Check the study directory; return the chunk size to use and whether it is new.

    A directory that holds another study (or this one, without ``resume``) is refused.
    Nothing is written: :func:`start_directory` does that once the executor is up.
    """
    directory = Path(directory)
    manifest_path = directory / results.MANIFEST
    if _exists(manifest_path):
        if not resume:
            raise StudyError(f'{directory} already holds a study: pass --resume to complete '
                             f'it, or choose another directory')
        stored = read_manifest(directory, spec)
        if chunk_size is not None and chunk_size != stored:
            raise StudyError(f'--chunk-size {chunk_size} differs from the {stored} the study in '
                             f'{directory} was started with')
        try:
            results.chunk_folder(directory)
        except results.Unusable as exc:
            raise StudyError(str(exc)) from None
        return stored, False
    if directory.exists() and (not directory.is_dir() or any(directory.iterdir())):
        raise StudyError(f'{directory} exists, is not an empty directory and holds no study: '
                         f'choose a new directory')
    size = chunk_size if chunk_size is not None else auto_chunk_size(spec)
    if size < 1:
        raise StudyError(f'chunk size must be at least 1, got {size}')
    return size, True


def start_directory(spec: StudySpec, directory: Path, chunk_size: int) -> None:
    """Create the study directory with its manifest (before the first chunk is written)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    results.write_json_atomic(_manifest(spec, chunk_size), directory / results.MANIFEST)


def _write_chunk(spec: StudySpec, directory: Path, result: dict, table_schema) -> None:
    """Write a chunk's Parquet bytes (checked first: its rows and schema) and digest record."""
    a, b = result['start'], result['stop']
    try:
        results.check_table_bytes(result['parquet'], table_schema, b - a)
    except results.Unusable as exc:
        raise StudyError(f'samples {a}-{b - 1}: the file worker {result["worker"]} sent is '
                         f'not a chunk of this study ({exc}): has it the same pyarrow?') from None
    try:
        results.chunk_folder(directory, create=True)
    except results.Unusable as exc:
        raise StudyError(str(exc)) from None
    results.write_verified_bytes(result['parquet'], b - a, results.chunk_path(directory, a, b),
                                 spec.sha256())


def _results_complete(directory: Path, spec: StudySpec, table_schema) -> bool:
    try:
        results.read_verified(directory / results.RESULTS, spec.sha256(), table_schema,
                              spec.samples)
        return True
    except results.Unusable:
        return False


def run_study(spec: StudySpec, directory: Path, executor_factory: Callable[[], object],
              resume: bool = False, chunk_size: Optional[int] = None,
              progress: bool = True, keep_chunks: bool = False,
              on_chunk: Optional[Callable[[dict], None]] = None) -> RunReport:
    """Compute every missing chunk of ``spec`` into ``directory`` and assemble the results.

    ``executor_factory`` makes the executor (a context manager with ``run``) only when
    there is something to compute. Chunk files are written as results arrive, each with
    the digest of its bytes; after an interruption ``resume=True`` verifies the manifest
    against the specification and each chunk against its digest, and computes what is
    missing or does not verify.
    """
    directory = Path(directory)
    size, new = prepare_directory(spec, directory, resume, chunk_size)
    ranges = chunk_ranges(spec.samples, size)
    table_schema = _table_schema(spec)
    have = results.valid_chunks(directory, ranges, table_schema, spec.sha256()) \
        if resume and not new else {}
    complete = resume and not new and not have and \
        _results_complete(directory, spec, table_schema)
    todo = [] if complete else [(a, b) for a, b in ranges if have.get(a) != b]
    payload = {'spec': spec.normalized, 'sha256': spec.sha256()}
    bar = Progress(spec.samples, 'study', 'samples', lambda n: f'{n:.0f}', lambda r: f'{r:.1f}/s',
                   progress, done=spec.samples - sum(b - a for a, b in todo))
    report = RunReport(directory, size, len(ranges), 0, len(ranges) - len(todo), 0, 0, 0.0,
                       [], {}, 'none', 0, None, 0.0, 0.0)
    if new and not todo:
        start_directory(spec, directory, size)
    if todo:
        t_setup = time.perf_counter()
        with executor_factory() as executor:
            if new:
                start_directory(spec, directory, size)
            report.setup_s = time.perf_counter() - t_setup
            report.executor = executor.kind
            report.executor_workers = executor.workers
            report.address = executor.address
            t0 = time.perf_counter()
            bar.restart_clock()
            for result in executor.run(payload, todo):
                _write_chunk(spec, directory, result, table_schema)
                n = result['stop'] - result['start']
                report.chunks_computed += 1
                report.samples_computed += n
                report.fallbacks += result['fallbacks']
                report.chunk_seconds.append(result['seconds'])
                report.workers[result['worker']] = report.workers.get(result['worker'], 0) + 1
                bar.add(n)
                if on_chunk is not None:
                    on_chunk(result)
            report.compute_wall_s = time.perf_counter() - t0
    bar.close()
    if not complete:
        t0 = time.perf_counter()
        results.assemble(directory, ranges, table_schema, spec.sha256())
        report.assemble_s = time.perf_counter() - t0
        if not keep_chunks:
            for a, b in ranges:
                path = results.chunk_path(directory, a, b)
                results.remove_entry(path)
                results.remove_entry(results.record_path(path))
            with contextlib.suppress(OSError):
                os.rmdir(directory / results.CHUNKS)
    return report


def run_one_chunk(spec: StudySpec, directory: Path, index: int,
                  chunk_size: Optional[int] = None) -> Tuple[int, int, bool]:
    """Compute chunk ``index`` of a study in this process (a job-array task).

    Creates the study directory and its manifest if they are not there (tasks of one array
    write the same manifest, by rename); a chunk that is already there and verifies is not
    computed again. Returns (start, stop, computed).
    """
    directory = Path(directory)
    if _exists(directory / results.MANIFEST):
        size = read_manifest(directory, spec)
        if chunk_size is not None and chunk_size != size:
            raise StudyError(f'--chunk-size {chunk_size} differs from the {size} the study in '
                             f'{directory} was started with')
    else:
        size = chunk_size if chunk_size is not None else auto_chunk_size(spec)
        start_directory(spec, directory, size)
    ranges = chunk_ranges(spec.samples, size)
    if not 0 <= index < len(ranges):
        raise StudyError(f'--chunk {index}: the study has chunks 0-{len(ranges) - 1}')
    a, b = ranges[index]
    table_schema = _table_schema(spec)
    try:
        results.read_verified(results.chunk_path(directory, a, b), spec.sha256(),
                              table_schema, b - a)
        return a, b, False
    except results.Unusable:
        pass
    result = compute_chunk_file({'spec': spec.normalized, 'sha256': spec.sha256()}, a, b)
    _write_chunk(spec, directory, result, table_schema)
    return a, b, True


def timing_summary(report: RunReport) -> dict:
    """The timing part of the summary JSON."""
    secs = np.asarray(report.chunk_seconds, dtype=float)
    out = {'setup_s': report.setup_s, 'compute_wall_s': report.compute_wall_s,
           'assemble_s': report.assemble_s,
           'samples_computed': report.samples_computed,
           'samples_per_s': (report.samples_computed / report.compute_wall_s
                             if report.compute_wall_s > 0 else None),
           'chunk_compute_s': ({'min': float(secs.min()), 'median': float(np.median(secs)),
                                'max': float(secs.max()), 'sum': float(secs.sum())}
                               if secs.size else None)}
    if secs.size and report.compute_wall_s > 0 and report.executor_workers:
        busy = secs.sum() / (report.compute_wall_s * report.executor_workers)
        out['worker_utilisation'] = float(busy)
    return out


def executor_factory(scheduler: Optional[str] = None, workers: Optional[int] = None,
                     estimated_s: float = math.inf, cluster=None,
                     connect_timeout_s: float = clusters.CONNECT_TIMEOUT_S
                     ) -> Callable[[], object]:
    """The executor of the command line.

    An existing cluster when ``scheduler`` is given; a batch-system cluster for
    ``cluster`` (:class:`clusters.ClusterOptions`); in this process for one worker, or
    when no count is given and the study is estimated to compute for less than
    LOCAL_CLUSTER_MIN_S (starting a cluster costs more); else a LocalCluster of
    ``workers`` (default: all cores) processes.
    """
    if scheduler:
        return lambda: DaskExecutor(scheduler=scheduler, connect_timeout_s=connect_timeout_s)
    if cluster is not None:
        return lambda: DaskExecutor(cluster=cluster)
    if workers is None and estimated_s < LOCAL_CLUSTER_MIN_S:
        return SerialExecutor
    n = workers if workers is not None else (os.cpu_count() or 1)
    if n <= 1:
        return SerialExecutor
    return lambda: DaskExecutor(workers=n)
