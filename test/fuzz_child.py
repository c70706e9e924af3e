"""Run many tool invocations in one process, for the fuzz suite (test_fuzz.py).

Usage: ``python fuzz_child.py JOBS.json RESULTS.json``. Each job is {"tool", "argv",
"timeout", "cleanup"}; the tool's ``main(argv)`` runs with stdout and stderr captured, under
an alarm (a hang guard), and the result records the exit status, the captured text, whether
anything escaped ``main``, the wall time and the process's peak resident memory so far.
One process for hundreds of cases keeps the suite fast (the imports cost seconds); the
peak memory of the process bounds every case's. A job may prepare files first ("before":
copy a study directory, flip a byte, put a FIFO or a link in place, forge a chunk) and ask
for the SHA-256 of files afterwards ("digests").
"""

import contextlib
import hashlib
import json
import os
from pathlib import Path
import shutil
import signal
import sys
import tempfile
import time
import traceback


class Hang(BaseException):
    """A case ran past its time limit (not an Exception: the tools must not catch it)."""


def _alarm(signum, frame):
    raise Hang()


def _tools():
    from shimmy_ros.tools import (
        repair_cli, report_cli, resimulate_cli, simulate_cli, stability_cli)
    from shimmy_ros.tools import study_cli
    tools = {'shimmy_study': study_cli, 'shimmy_report': report_cli,
             'shimmy_resimulate': resimulate_cli,
             'shimmy_repair': repair_cli, 'shimmy_simulate': simulate_cli,
             'shimmy_stability': stability_cli}
    try:
        from shimmy_ros.ros import play
        tools['shimmy_play'] = play
    except ImportError:
        pass
    return tools


def peak_kb() -> int:
    """Peak resident memory of this process since exec, KB (VmHWM).

    Not ``getrusage().ru_maxrss``: Linux carries the high-water mark of the address space a
    child had before exec (a copy of the pytest process that started it) over the exec.
    """
    with open('/proc/self/status') as status:
        return int(next(line.split()[1] for line in status if line.startswith('VmHWM:')))


def _remove(path: Path) -> None:
    if path.is_symlink() or (path.exists() and not path.is_dir()):
        path.unlink()
    elif path.is_dir():
        shutil.rmtree(path)


def _forge(path: Path) -> None:
    """Rewrite a Parquet chunk with the same schema and other float values."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    table = pq.read_table(path)
    columns = [pa.array(c.to_numpy(zero_copy_only=False) * 1.5, type=c.type)
               if pa.types.is_floating(c.type) else c for c in table.columns]
    pq.write_table(pa.Table.from_arrays(columns, schema=table.schema), path,
                   compression='zstd')


def prepare(ops) -> None:
    """Carry out a job's "before" operations (lists: name, then paths and values)."""
    for op, *args in ops:
        path = Path(args[0]) if args else None
        if op == 'copytree':
            _remove(Path(args[1]))
            shutil.copytree(path, args[1], symlinks=True)
        elif op == 'flip':
            data = bytearray(path.read_bytes())
            data[int(args[1])] ^= 0xFF
            path.write_bytes(bytes(data))
        elif op == 'write':
            _remove(path)
            path.write_text(args[1])
        elif op == 'fifo':
            _remove(path)
            os.mkfifo(path)
        elif op == 'symlink':
            _remove(path)
            path.symlink_to(args[1])
        elif op == 'remove':
            _remove(path)
        elif op == 'forge':
            _forge(path)
        elif op == 'json':
            data = json.loads(path.read_text())
            data[args[1]] = args[2]
            path.write_text(json.dumps(data))
        else:
            raise ValueError(f'unknown operation {op!r}')


def _digest(path: Path):
    if path.is_dir():
        return sorted(p.name for p in path.iterdir())
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


def main() -> int:
    jobs = json.loads(Path(sys.argv[1]).read_text())
    tools = _tools()
    signal.signal(signal.SIGALRM, _alarm)
    results = []
    for job in jobs:
        # real files, not StringIO: rclpy asks sys.stderr for its file number
        out = tempfile.TemporaryFile('w+', encoding='utf-8', errors='replace')
        err = tempfile.TemporaryFile('w+', encoding='utf-8', errors='replace')
        escaped = None
        prepare(job.get('before', []))
        t0 = time.monotonic()
        signal.alarm(int(job.get('timeout', 60)))
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                code = tools[job['tool']].main(job['argv'])
        except Hang:
            code, escaped = None, 'hang'
        except BaseException:  # noqa: B902 - anything escaping main is what we look for
            code, escaped = None, traceback.format_exc(limit=5)
        finally:
            signal.alarm(0)
        wall = time.monotonic() - t0
        digests = {p: _digest(Path(p)) for p in job.get('digests', [])}
        for path in job.get('cleanup', []):
            with contextlib.suppress(OSError):
                os.unlink(path)
        texts = []
        for handle in (out, err):
            handle.seek(0)
            texts.append(handle.read()[-20000:])
            handle.close()
        results.append({'code': code, 'stdout': texts[0], 'stderr': texts[1],
                        'escaped': escaped, 'wall_s': wall, 'digests': digests,
                        'maxrss_kb': peak_kb()})
    Path(sys.argv[2]).write_text(json.dumps(results))
    return 0


if __name__ == '__main__':
    sys.exit(main())
