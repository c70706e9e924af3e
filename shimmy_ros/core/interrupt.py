"""A Ctrl-C that a library swallowed still ends long work.

A SIGINT that arrives while numba compiles or loads its cache can be swallowed on the way
(the KeyboardInterrupt never reaches the tool). The tools' SIGINT handler (:func:`handler`,
installed by ``tools.common.run_tool``) raises KeyboardInterrupt as Python's own does and also
notes the request; long loops of the core call :func:`check` between their batches, which
raises it again if it was lost.
"""

import threading

_requested = threading.Event()


def handler(signum, frame) -> None:
    """SIGINT: note the request and raise KeyboardInterrupt (as Python's default handler)."""
    _requested.set()
    raise KeyboardInterrupt


def check() -> None:
    """Raise KeyboardInterrupt if a Ctrl-C was requested (and perhaps swallowed) before."""
    if _requested.is_set():
        raise KeyboardInterrupt
