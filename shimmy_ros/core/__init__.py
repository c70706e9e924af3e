"""The ROS-free core of shimmy_ros. Nothing in it imports rclpy or any ROS message package.

* :mod:`~shimmy_ros.core.physics`: gear parameters, the 5-DOF model, runway profiles, the
  fixed-step integrator;
* :mod:`~shimmy_ros.core.analysis`: stability of straight rolling, the paper's findings,
  analysis of run files, figures;
* :mod:`~shimmy_ros.core.run`: a run period by period (session, settings, pacing, health
  report), offline runs and re-simulation;
* :mod:`~shimmy_ros.core.formats`: topics and message layouts, the exact CDR codec, MCAP run files.

The compiled (numba) functions are cached on disk. numba invalidates a cached function
when its own file changes, not when a function it calls in another file does, so the cache
directory is keyed by a hash of the core's sources: a changed core never runs stale code.
It is ``$XDG_CACHE_HOME/shimmy_ros/numba-<hash>`` (``~/.cache`` without XDG_CACHE_HOME);
set NUMBA_CACHE_DIR to choose the directory yourself.

A cache built at install for every user: ``scripts/setup.sh`` and ``colcon build`` compile
into ``shimmy_ros/_compiled/numba-<hash>`` inside the installed package (readable by all,
see :mod:`~shimmy_ros.core.precompile`). When the cache directory in use holds nothing of
it yet (a fresh user, a container), the first import copies those files in (a few
milliseconds: :func:`seed_cache`), so a first start loads compiled code instead of
compiling for tens of seconds. numba checks each entry against this machine's CPU and the
source file's stamp: an entry built for another CPU is compiled anew (the start says so).
"""

import hashlib
import os
from pathlib import Path
import shutil
import tempfile
from typing import Optional

#: Where the install puts the cache it builds for every user (inside this package);
#: SHIMMY_ROS_COMPILED_CACHE names another directory, or none when empty (a truly cold start,
#: as the tests and bench/bench_startup.py make one).
PACKAGE_CACHE_ROOT = Path(__file__).resolve().parent.parent / '_compiled'
_ROOT = os.environ.get('SHIMMY_ROS_COMPILED_CACHE')
SHIPPED_ROOT: Optional[Path] = (PACKAGE_CACHE_ROOT if _ROOT is None else
                                Path(_ROOT) if _ROOT else None)
#: Marker file of a cache directory seeded from the shipped cache.
SEEDED_MARKER = '.seeded'
#: File of the shipped cache naming its build (the install writes it last).
BUILD_ID = 'BUILD_ID'


def _source_digest() -> str:
    digest = hashlib.sha1()
    for source in sorted(Path(__file__).parent.rglob('*.py')):
        digest.update(source.read_bytes())
    return digest.hexdigest()[:16]


#: Name of the cache directory of these sources.
CACHE_NAME = f'numba-{_source_digest()}'


def _numba_cache_dir() -> str:
    base = Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache')
    return str(base / 'shimmy_ros' / CACHE_NAME)


def shipped_cache_dir() -> Optional[Path]:
    """The cache built at install for these sources, when there is one."""
    if SHIPPED_ROOT is None:
        return None
    path = SHIPPED_ROOT / CACHE_NAME
    return path if path.is_dir() else None


def seed_cache(cache_dir: str) -> int:
    """Copy the shipped cache into ``cache_dir`` once per install; how many files were copied.

    The shipped cache's build id (``BUILD_ID``, written by the install) is kept in a marker
    file of ``cache_dir``: a later install of the same sources (new file stamps, so new
    entries) is copied again. Each file is copied to a temporary name then renamed, so
    processes starting at once see whole files only. A cache directory that cannot be
    written is left alone (numba then compiles, or uses its own fallback).
    """
    shipped = shipped_cache_dir()
    if shipped is None:
        return 0
    target = Path(cache_dir)
    try:
        build = (shipped / BUILD_ID).read_text()
    except OSError:              # not built yet, or being built
        return 0
    try:
        if (target / SEEDED_MARKER).read_text() == build:
            return 0
    except OSError:
        pass
    copied = 0
    try:
        for source in shipped.rglob('*.nb[ic]'):
            dest = target / source.relative_to(shipped)
            dest.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix='.seed-')
            os.close(fd)
            shutil.copyfile(source, tmp)
            os.replace(tmp, dest)
            copied += 1
        (target / SEEDED_MARKER).write_text(build)
    except OSError:
        pass
    return copied


if 'NUMBA_CACHE_DIR' not in os.environ:
    os.environ['NUMBA_CACHE_DIR'] = _numba_cache_dir()
    import sys
    if 'numba' in sys.modules:      # numba already configured: point it there too
        sys.modules['numba'].config.CACHE_DIR = os.environ['NUMBA_CACHE_DIR']
if os.environ['NUMBA_CACHE_DIR']:
    seed_cache(os.environ['NUMBA_CACHE_DIR'])
