"""What every command-line tool shares: one-line errors, exit statuses, checked numbers.

Exit statuses: 0 done (possibly with warnings), 1 the simulated run diverged (the file is
written and finalised up to the divergence, as a batch ``gear_sim`` run exits 1), 2 the
input was refused (one line
``<tool>: error: ...`` on stderr, naming the option, key or file), 3 an unexpected internal
error (one line too; set ``SHIMMY_TRACEBACK=1`` to see the traceback), 130 interrupted.
Warnings are lines ``<tool>: warning: ...``. Every such line is cut to
:data:`~shimmy_ros.core.errors.MAX_MESSAGE_CHARS` characters.
"""

import argparse
import functools
import math
import os
import signal
import sys
from typing import Callable, Optional, Sequence
import warnings

from shimmy_ros.core import interrupt
from shimmy_ros.core.errors import brief, capped, ShimmyError

EXIT_DIVERGED = 1
EXIT_REFUSED = 2
EXIT_INTERNAL = 3


def say(prog: str, kind: str, text: str) -> None:
    """Print one ``prog: kind: text`` line on stderr (cut to the message limit)."""
    line = capped(' '.join(str(text).split()))
    print(f'{prog}: {kind}: {line}', file=sys.stderr, flush=True)


def warner(prog: str) -> Callable[[str], None]:
    """A function printing warning lines for ``prog``."""
    return lambda text: say(prog, 'warning', text)


class Parser(argparse.ArgumentParser):
    """argparse with one-line, length-capped errors (status 2)."""

    def error(self, message: str):
        say(self.prog, 'error', f'{message} (see --help)')
        sys.exit(EXIT_REFUSED)


def _show_warning(prog: str, message, category, filename, lineno, file=None, line=None):
    """A Python warning (numpy's RuntimeWarning, ...) as one ``prog: warning:`` line."""
    say(prog, 'warning', f'{message} ({category.__name__})')


def run_tool(prog: str, body: Callable[[], int]) -> int:
    """Run a tool's body (argument parsing included): refusals give one line and status 2.

    Python warnings the body does not handle itself (numpy's floating-point warnings, a
    library's deprecation) come out as one capped ``prog: warning:`` line each, once per
    place, not as Python's two-line source quote.
    """
    try:                                        # a Ctrl-C a library swallows is still seen
        previous = signal.signal(signal.SIGINT, interrupt.handler)
    except ValueError:                          # (not the main thread: left as it is)
        previous = None
    try:
        with warnings.catch_warnings():
            warnings.showwarning = functools.partial(_show_warning, prog)
            return _run_body(prog, body)
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


def _run_body(prog: str, body: Callable[[], int]) -> int:
    try:
        return body()
    except SystemExit as exc:                       # argparse: --help, or a refused option
        return exc.code if isinstance(exc.code, int) else EXIT_REFUSED
    except (ShimmyError, OSError) as exc:
        text = exc.strerror if isinstance(exc, OSError) and not isinstance(exc, ShimmyError) \
            and exc.strerror else str(exc)
        if isinstance(exc, OSError) and getattr(exc, 'filename', None):
            text = f'{brief(str(exc.filename), 200)}: {text}'
        say(prog, 'error', text)
        return EXIT_REFUSED
    except KeyboardInterrupt:
        say(prog, 'error', 'interrupted')
        return 130
    except MemoryError:
        say(prog, 'error', 'out of memory')
        return EXIT_REFUSED
    except Exception as exc:  # noqa: B902 - the last resort: one line, never a traceback
        if os.environ.get('SHIMMY_TRACEBACK'):
            raise
        say(prog, 'error', f'internal error {type(exc).__name__}: {exc} (please report; '
                           f'SHIMMY_TRACEBACK=1 shows where)')
        return EXIT_INTERNAL


def number(text: str, name: str, lo: float, hi: float, integer: bool = False) -> float:
    """A command-line number: finite, within [lo, hi]; ArgumentTypeError naming ``name``."""
    if len(text) > 64:
        raise argparse.ArgumentTypeError(f'{name}: {brief(text)} is not a number of '
                                         f'reasonable length')
    try:
        value = int(text) if integer else float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f'{name} must be {"an integer" if integer else "a number"}, got {brief(text)}') \
            from None
    if not (math.isfinite(value) and lo <= value <= hi):
        bounds = f'[{int(lo)}, {int(hi)}]' if integer else f'[{lo:g}, {hi:g}]'
        raise argparse.ArgumentTypeError(f'{name} = {brief(value)} is outside {bounds}')
    return value


def numbers(text: str, name: str, count: int, what: str, limits: Sequence) -> list:
    """``count`` colon-separated numbers, each within its (lo, hi, integer) limits."""
    parts = text.split(':')
    if len(parts) != count:
        raise argparse.ArgumentTypeError(f'{name} must be {what}, got {brief(text)}')
    return [number(part, f'{name} {label}', lo, hi, integer)
            for part, (label, lo, hi, integer) in zip(parts, limits)]


def checked(value: Optional[float], name: str, lo: float, hi: float) -> Optional[float]:
    """A parsed number within [lo, hi] (None passes); ShimmyError naming the option."""
    if value is None:
        return None
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ShimmyError(f'{name} = {brief(value)} is outside [{lo:g}, {hi:g}]')
    return value
