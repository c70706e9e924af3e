"""Study results on disk: Parquet chunks and the results file, statistics for the summary.

Layout of a study directory::

    manifest.json        the normalised specification, its digest, the chunk size
    chunks/              chunk-<start>-<stop>.parquet, written as chunks finish
    results.parquet      one row per sample, in sample order (assembled at the end)
    summary.json         spec, package version, timings, statistics, elasticities
    *.png                figures

Every column name carries its unit (``critical_velocity_m_s``); the Arrow schema also
keeps unit and description per field, and the study name, digest and package version in
the file metadata. Nothing that differs between runs (times, hosts) goes into a Parquet
file, so the same study gives the same table wherever it ran.
"""

import contextlib
import hashlib
import json
import math
import os
from pathlib import Path
import stat
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from shimmy_ros import __version__
from shimmy_ros.core.study.quantities import Column

MANIFEST = 'manifest.json'
SUMMARY = 'summary.json'
RESULTS = 'results.parquet'
CHUNKS = 'chunks'
DIGEST_SUFFIX = '.sha256'
#: Rows per row group of results.parquet (small studies have one). The assembler holds up to
#: a row group (and a chunk) in memory, with the writer's copies of it: 2^16 rows of ~11
#: columns are a few MB; a row group of 2^20 rows held a whole 10^6-sample study (the client
#: peaked 177 MB higher at 10^6 samples than at 10^4, bench/bench_study_memory.py).
ROW_GROUP_ROWS = 64 * 1024
DIGEST_FORMAT = 'shimmy_ros.study.digest/1'
#: Confidence level of the interval on the probability of shimmy.
CONFIDENCE = 0.95


def _pa():
    import pyarrow
    return pyarrow


def schema(columns: Sequence[Column], spec_name: str, spec_sha256: str):
    """The Arrow schema of a study's results (units and descriptions as field metadata)."""
    pa = _pa()
    types = {'float64': pa.float64(), 'int64': pa.int64(), 'string': pa.string(),
             'bool': pa.bool_()}
    fields = [pa.field(c.name, types[c.kind],
                       metadata={'unit': c.unit, 'description': c.description})
              for c in columns]
    meta = {'shimmy_ros.study': json.dumps({'name': spec_name, 'spec_sha256': spec_sha256,
                                            'package_version': __version__})}
    return pa.schema(fields, metadata=meta)


def to_table(values: Dict[str, Any], table_schema):
    """Columns (name -> values; NaN in float columns is a null) as an Arrow table."""
    pa = _pa()
    arrays = []
    for field in table_schema:
        data = values[field.name]
        if pa.types.is_floating(field.type):
            arrays.append(pa.array(np.asarray(data, dtype=float), type=field.type,
                                   from_pandas=True))
        else:
            if isinstance(data, np.ndarray):
                data = data.tolist()
            arrays.append(pa.array(data, type=field.type))
    return pa.Table.from_arrays(arrays, schema=table_schema)


def chunk_path(directory: Path, start: int, stop: int) -> Path:
    """Where the chunk of samples ``start..stop-1`` is written."""
    return Path(directory) / CHUNKS / f'chunk-{start:09d}-{stop:09d}.parquet'


def record_path(path: Path) -> Path:
    """The digest record of a chunk or results file (``<name>.sha256``, JSON)."""
    path = Path(path)
    return path.with_name(path.name + DIGEST_SUFFIX)


class Unusable(Exception):
    """A file on disk is not what it should be (not regular, a link, the wrong digest)."""


def read_regular(path: Path, limit: int) -> bytes:
    """The bytes of a regular file, never following a link nor opening a special file."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW)
    except OSError as exc:
        raise Unusable(exc.strerror or 'cannot open') from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise Unusable('not a regular file')
        if info.st_size > limit:
            raise Unusable(f'{info.st_size} bytes, more than {limit}')
        chunks = []
        left = limit + 1
        while left > 0:
            part = os.read(fd, min(left, 1 << 20))
            if not part:
                break
            chunks.append(part)
            left -= len(part)
        data = b''.join(chunks)
        if len(data) > limit:
            raise Unusable(f'more than {limit} bytes')
        return data
    except OSError as exc:
        raise Unusable(exc.strerror or 'cannot read') from None
    finally:
        os.close(fd)


def write_bytes_atomic(data: bytes, path: Path) -> None:
    """Write ``data`` so that a reader sees all of it or nothing (a per-process temporary)."""
    path = Path(path)
    tmp = path.with_name(f'{path.name}.{os.getpid()}.tmp')
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o644)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)


def writer_options(table_schema) -> Dict[str, Any]:
    """How study tables are written: zstd, dictionary encoding for the text columns only.

    A Monte Carlo study's numbers are all different, so a dictionary of them only fills up
    to its page limit before the writer falls back to plain encoding; building it per
    column of each row group made the client of a 10^6-sample study peak 44 MB higher
    while it assembled results.parquet (bench/bench_study_memory.py).
    """
    pa = _pa()
    return {'compression': 'zstd',
            'use_dictionary': [f.name for f in table_schema if pa.types.is_string(f.type)]}


def table_bytes(table) -> bytes:
    """A table as the bytes of a Parquet file (:func:`writer_options`)."""
    import pyarrow.parquet as pq
    sink = _pa().BufferOutputStream()
    pq.write_table(table, sink, **writer_options(table.schema))
    return sink.getvalue().to_pybytes()


def write_verified_bytes(data: bytes, rows: int, path: Path, spec_sha256: str) -> None:
    """Write the bytes of a Parquet file of ``rows`` rows, then its digest record.

    The file first: a crash between the two leaves a file without a record, recomputed.
    """
    write_bytes_atomic(data, path)
    record = {'format': DIGEST_FORMAT, 'file': Path(path).name, 'bytes': len(data),
              'sha256': hashlib.sha256(data).hexdigest(), 'spec_sha256': spec_sha256,
              'rows': rows}
    write_bytes_atomic((json.dumps(record) + '\n').encode(), record_path(path))


def check_table_bytes(data: bytes, table_schema, rows: int) -> None:
    """Raise Unusable unless ``data`` is a Parquet file of ``rows`` rows and this schema.

    Reads the file's footer only (a chunk a worker sent, before it is written).
    """
    import pyarrow.parquet as pq
    try:
        meta = pq.ParquetFile(_pa().BufferReader(data))
        if meta.metadata.num_rows != rows or \
                not meta.schema_arrow.equals(table_schema, check_metadata=True):
            raise Unusable('wrong rows or columns')
    except (OSError, ValueError) as exc:
        raise Unusable(f'not readable ({type(exc).__name__})') from None


def read_parquet(source, columns: Optional[Sequence[str]] = None, dictionary: bool = False):
    """The table of a Parquet file (a path or a pyarrow buffer reader), ``columns`` only.

    Read a row group at a time on this thread, through ``ParquetFile``: ``pq.read_table``
    goes through pyarrow.dataset, which imports pandas, and its threads decode every row
    group at once (the two cost a 10^6-sample study's client about 90 MB, reading two
    columns of 23 MB: bench/bench_study_memory.py). ``dictionary``: text columns as
    dictionary arrays (a few distinct values: 4 bytes a row instead of their text).
    """
    import pyarrow.parquet as pq
    pa = _pa()
    names = list(columns) if columns is not None else None
    text = []
    if dictionary:
        schema = pq.read_schema(source) if isinstance(source, str) else None
        text = [f.name for f in schema if pa.types.is_string(f.type)] if schema else []
    with pq.ParquetFile(source, read_dictionary=text or None) as handle:
        if handle.num_row_groups == 0:
            return handle.schema_arrow.empty_table().select(names) if names else \
                handle.schema_arrow.empty_table()
        return pa.concat_tables([handle.read_row_group(i, columns=names, use_threads=False)
                                 for i in range(handle.num_row_groups)])


def values(table, name: str) -> np.ndarray:
    """A 64-bit numeric column as a numpy array (a null is NaN in a float column).

    Reads Arrow's buffers directly: ``Array.to_numpy``, like anything that makes an Arrow
    scalar or array from Python values, makes pyarrow import pandas (about 55 MB of a study
    client's memory, bench/bench_study_memory.py).
    """
    pa = _pa()
    column = table.column(name)
    kind = column.type
    if kind == pa.float64():
        dtype = np.float64
    elif kind == pa.int64():
        dtype = np.int64
        if column.null_count:
            raise ValueError(f'column {name} has nulls')
    else:
        raise TypeError(f'column {name} is not float64 or int64 ({kind})')
    parts = []
    for chunk in column.chunks:
        n, at = len(chunk), chunk.offset
        if not n:
            continue
        validity, data = chunk.buffers()[:2]
        part = np.frombuffer(data, dtype=dtype)[at:at + n].copy()
        if chunk.null_count:
            bits = np.unpackbits(np.frombuffer(validity, dtype=np.uint8), bitorder='little')
            part[bits[at:at + n] == 0] = np.nan
        parts.append(part)
    return np.concatenate(parts) if parts else np.empty(0, dtype=dtype)


def read_verified(path: Path, spec_sha256: str, table_schema, rows: int):
    """The table of a Parquet file that matches its digest record, or raise Unusable.

    The digest is checked on the very bytes that are then parsed; the schema (with the
    study's digest in its metadata) and the number of rows must match too.
    """
    try:
        record = json.loads(read_regular(record_path(path), 4096))
    except ValueError:
        raise Unusable('unreadable digest record') from None
    if not isinstance(record, dict) or record.get('format') != DIGEST_FORMAT or \
            record.get('spec_sha256') != spec_sha256 or record.get('file') != Path(path).name \
            or not isinstance(record.get('bytes'), int) or record.get('rows') != rows:
        raise Unusable('digest record of another file or study')
    data = read_regular(path, max(0, record['bytes']))
    if len(data) != record['bytes'] or hashlib.sha256(data).hexdigest() != record.get('sha256'):
        raise Unusable('content differs from the digest recorded when it was written')
    try:
        table = read_parquet(_pa().BufferReader(data))
    except (OSError, ValueError) as exc:
        raise Unusable(f'not readable ({type(exc).__name__})') from None
    if table.num_rows != rows or not table.schema.equals(table_schema, check_metadata=True):
        raise Unusable('wrong rows or columns')
    return table


def write_json_atomic(data: Any, path: Path) -> None:
    """Write JSON by rename (never half a file)."""
    write_bytes_atomic((json.dumps(data, indent=2, default=_json_default) + '\n').encode(),
                       path)


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f'not JSON serialisable: {type(value).__name__}')


def chunk_folder(directory: Path, create: bool = False) -> Path:
    """The chunks folder: a real directory, never a link (StudyError-worthy otherwise)."""
    folder = Path(directory) / CHUNKS
    try:
        info = os.lstat(folder)
    except FileNotFoundError:
        if create:
            with contextlib.suppress(FileExistsError):
                os.mkdir(folder)
            return chunk_folder(directory)
        return folder
    if not stat.S_ISDIR(info.st_mode):
        raise Unusable(f'{folder} is not a directory (a link or a file): remove it')
    return folder


def remove_entry(path: Path) -> None:
    """Remove a directory entry (a link is removed itself, never its target)."""
    with contextlib.suppress(FileNotFoundError, IsADirectoryError, PermissionError):
        if not stat.S_ISDIR(os.lstat(path).st_mode):
            os.unlink(path)


def valid_chunks(directory: Path, ranges: Sequence[tuple], table_schema,
                 spec_sha256: str) -> Dict[int, int]:
    """The chunks of ``ranges`` whose files verify against their digest: start -> stop.

    A chunk file or record that does not verify (content changed, a link, a FIFO, another
    study's) is removed, never followed or opened for more than a non-blocking look, and
    its chunk is computed again; left-over temporary files are removed too.
    """
    folder = chunk_folder(directory)
    found = {}
    if not os.path.isdir(folder) or os.path.islink(folder):
        return found
    for entry in os.scandir(folder):
        if entry.name.endswith('.tmp'):
            remove_entry(Path(entry.path))
    for start, stop in ranges:
        path = chunk_path(directory, start, stop)
        try:
            read_verified(path, spec_sha256, table_schema, stop - start)
        except Unusable:
            remove_entry(path)
            remove_entry(record_path(path))
            continue
        found[start] = stop
    return found


def _split_rows(tables: list, n: int) -> tuple:
    """The first ``n`` rows of a list of tables, and the rest, as lists of slices (no copy)."""
    head, rest, left = [], [], n
    for table in tables:
        if left >= table.num_rows:
            head.append(table)
            left -= table.num_rows
        elif left > 0:
            head.append(table.slice(0, left))
            rest.append(table.slice(left))
            left = 0
        else:
            rest.append(table)
    return head, rest


def assemble(directory: Path, ranges: Sequence[tuple], table_schema,
             spec_sha256: str) -> Path:
    """Write the verified chunks in sample order into results.parquet, one at a time.

    Each chunk is read (and verified against its digest) and checked to hold exactly its
    samples; rows are written in row groups of ROW_GROUP_ROWS whatever the chunk size (the
    same bytes however the study was cut): the client holds at most a row group and a
    chunk, never the whole study. A row group is written from slices of the chunks, never
    copied into one table first (``combine_chunks`` of each row group, and of the rows left
    over for the next, made a 10^6-sample study's client peak 40 MB higher); the column
    chunk of a row group is one data page (2^16 rows of 8 bytes are under the writer's
    1 MB page), so the bytes do not depend on where the slices begin. The file's digest is
    computed from what was written, in pieces.
    """
    import pyarrow.parquet as pq
    path = Path(directory) / RESULTS
    tmp = path.with_name(f'{path.name}.{os.getpid()}.tmp')
    pa = _pa()
    rows = held = 0
    pending = []
    with pq.ParquetWriter(tmp, table_schema, **writer_options(table_schema)) as writer:
        for a, b in ranges:
            where = chunk_path(directory, a, b)
            try:
                table = read_verified(where, spec_sha256, table_schema, b - a)
            except Unusable as exc:
                raise ValueError(f'{where} changed while the study ran: {exc}') from None
            index = values(table, 'sample_index')
            if not np.array_equal(index, np.arange(a, b)):
                raise ValueError(f'{where} does not hold the samples {a}..{b - 1}')
            pending.append(table)
            held += table.num_rows
            while held >= ROW_GROUP_ROWS:
                group, pending = _split_rows(pending, ROW_GROUP_ROWS)
                writer.write_table(pa.concat_tables(group), row_group_size=ROW_GROUP_ROWS)
                held -= ROW_GROUP_ROWS
            rows += table.num_rows
        if held or not rows:
            writer.write_table(pa.concat_tables(pending) if pending else
                               table_schema.empty_table(), row_group_size=ROW_GROUP_ROWS)
    digest = hashlib.sha256()
    size = 0
    with open(tmp, 'rb') as handle:
        for piece in iter(lambda: handle.read(1 << 20), b''):
            digest.update(piece)
            size += len(piece)
        os.fsync(handle.fileno())
    os.replace(tmp, path)
    record = {'format': DIGEST_FORMAT, 'file': path.name, 'bytes': size,
              'sha256': digest.hexdigest(), 'spec_sha256': spec_sha256, 'rows': rows}
    write_bytes_atomic((json.dumps(record) + '\n').encode(), record_path(path))
    return path


def _results_path(directory_or_file: Path) -> str:
    path = Path(directory_or_file)
    return str(path / RESULTS if path.is_dir() else path)


def read_column(directory_or_file: Path, name: str) -> np.ndarray:
    """A number column of a results file as numpy (:func:`values`), a row group at a time.

    Holds the column and one row group of it: what a summary of 10^6 samples needs, without
    the Arrow table of the whole column beside it.
    """
    import pyarrow.parquet as pq
    with pq.ParquetFile(_results_path(directory_or_file)) as handle:
        kind = handle.schema_arrow.field(name).type
        out = np.empty(handle.metadata.num_rows,
                       dtype=np.int64 if _pa().types.is_integer(kind) else np.float64)
        at = 0
        for i in range(handle.num_row_groups):
            part = values(handle.read_row_group(i, columns=[name], use_threads=False), name)
            out[at:at + part.size] = part
            at += part.size
    return out


def count_values(directory_or_file: Path, name: str) -> Dict[str, int]:
    """How often each value of a text column occurs in a results file, a row group at a time."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq
    counts: Dict[str, int] = {}
    with pq.ParquetFile(_results_path(directory_or_file), read_dictionary=[name]) as handle:
        for i in range(handle.num_row_groups):
            group = handle.read_row_group(i, columns=[name], use_threads=False)
            # (value_counts: comparing with a Python string would import pandas, above)
            for row in pc.value_counts(group.column(name)).to_pylist():
                if row['values'] is not None:
                    counts[row['values']] = counts.get(row['values'], 0) + row['counts']
    return counts


def read_results(directory_or_file: Path, columns: Optional[Sequence[str]] = None):
    """The results table of a study directory (or a results file); ``columns``: only these.

    Text columns (statuses, modes) come as dictionary arrays.
    """
    return read_parquet(_results_path(directory_or_file), columns, dictionary=True)


def clopper_pearson(count: int, total: int, confidence: float = CONFIDENCE) -> List[float]:
    """Exact (Clopper-Pearson) confidence interval of a binomial proportion.

    The bounds are quantiles of beta distributions, computed as the inverse regularised
    incomplete beta function (``scipy.special.betaincinv(a, b, q)`` is
    ``scipy.stats.beta.ppf(q, a, b)``): importing scipy.stats would add about 40 MB to a
    study client (bench/bench_study_memory.py).
    """
    from scipy.special import betaincinv
    if total <= 0:
        return [0.0, 1.0]
    alpha = 1.0 - confidence
    lo = 0.0 if count == 0 else float(betaincinv(count, total - count + 1, alpha / 2.0))
    hi = 1.0 if count == total else float(betaincinv(count + 1, total - count,
                                                     1.0 - alpha / 2.0))
    return [lo, hi]


def shimmy_probability(critical_m_s: np.ndarray, speed_m_s: float) -> Dict[str, Any]:
    """P(V_c < speed): the share of samples that shimmy below ``speed``, with its interval.

    ``critical_m_s`` holds NaN for samples stable over the whole search range (they do not
    shimmy below any speed in it); a sample unstable from the start counts as shimmying.
    """
    v = np.asarray(critical_m_s, dtype=float)
    count = int(np.count_nonzero(v < speed_m_s))            # (NaN < speed is False)
    total = int(v.size)
    return {'speed_m_s': speed_m_s, 'speed_km_h': speed_m_s * 3.6, 'samples': total,
            'shimmy_samples': count, 'probability': count / total if total else math.nan,
            'confidence_interval': clopper_pearson(count, total),
            'confidence': CONFIDENCE, 'interval_method': 'Clopper-Pearson (exact binomial)'}


def critical_statistics(v: np.ndarray, status_counts: Dict[str, int]) -> Dict[str, Any]:
    """Statistics of the critical velocities ``v`` (NaN: none) with the onset statuses' counts."""
    found = v[~np.isnan(v)]
    out = {'samples': int(v.size), 'none_in_range': int(status_counts.get('none', 0)),
           'unstable_from_start': int(status_counts.get('unstable_from_start', 0))}
    if found.size:
        low, high, mean = float(found.min()), float(found.max()), float(found.mean())
        median = float(np.median(found, overwrite_input=True))     # (found is a copy)
        out.update({'min_m_s': low, 'median_m_s': median, 'max_m_s': high, 'mean_m_s': mean})
    return out
