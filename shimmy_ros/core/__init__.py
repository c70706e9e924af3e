"""The ROS-free core: parameters, model, runway, integration, stability, MCAP I/O, analysis.

Nothing in this package imports rclpy or any ROS message package.

The compiled (numba) functions are cached on disk. numba invalidates a cached function
when its own file changes, not when a function it calls in another file does, so the cache
directory is keyed by a hash of the core's sources: a changed core never runs stale code.
Set NUMBA_CACHE_DIR to choose the directory yourself.
"""

import hashlib
import os
from pathlib import Path


def _numba_cache_dir() -> str:
    digest = hashlib.sha1()
    for source in sorted(Path(__file__).parent.glob('*.py')):
        digest.update(source.read_bytes())
    base = Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache')
    return str(base / 'shimmy_ros' / f'numba-{digest.hexdigest()[:16]}')


if 'NUMBA_CACHE_DIR' not in os.environ:
    os.environ['NUMBA_CACHE_DIR'] = _numba_cache_dir()
    import sys
    if 'numba' in sys.modules:      # numba already configured: point it there too
        sys.modules['numba'].config.CACHE_DIR = os.environ['NUMBA_CACHE_DIR']
