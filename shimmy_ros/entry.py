"""The console scripts' entry points: the tools' modules imported under a Ctrl-C guard.

A tool's module imports numpy, scipy, numba and rclpy: a second or more. A Ctrl-C in that
time used to end in a KeyboardInterrupt traceback from the import, and one that arrived
while numba loaded its compile cache could be swallowed by it (the tool went on). Here the
import runs first, with nothing heavy imported yet: a Ctrl-C during it ends the tool with one
line and exit status 130, and a SIGINT handler notes every Ctrl-C of the start, so that one
swallowed on the way ends the tool as soon as the import returns.
"""

import importlib
import signal
import sys

EXIT_INTERRUPTED = 130


class _Guard:
    """SIGINT during the start: raise KeyboardInterrupt (as Python does), and remember it."""

    def __init__(self):
        self.interrupted = False

    def __call__(self, signum, frame):
        self.interrupted = True
        raise KeyboardInterrupt


def run(module: str, prog: str) -> int:
    """Import ``module`` under the guard, then run its ``main()``."""
    guard = _Guard()
    try:
        previous = signal.signal(signal.SIGINT, guard)
    except ValueError:                      # not the main thread: no guard to install
        previous = None
    try:
        main = importlib.import_module(module).main
        if guard.interrupted:               # swallowed on the way (a compile-cache load)
            raise KeyboardInterrupt
    except KeyboardInterrupt:
        print(f'{prog}: error: interrupted while starting', file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    return main()


#: The module of each console script: its ``main()`` is the tool.
MODULES = {
    'gear_sim': 'shimmy_ros.ros.gear_sim',
    'shimmy_damper': 'shimmy_ros.ros.damper',
    'shimmy_stability': 'shimmy_ros.tools.stability_cli',
    'shimmy_simulate': 'shimmy_ros.tools.simulate_cli',
    'shimmy_resimulate': 'shimmy_ros.tools.resimulate_cli',
    'shimmy_report': 'shimmy_ros.tools.report_cli',
    'shimmy_study': 'shimmy_ros.tools.study_cli',
    'shimmy_play': 'shimmy_ros.ros.play',
    'shimmy_repair': 'shimmy_ros.tools.repair_cli',
    'shimmy_fmu': 'shimmy_ros.tools.fmu_cli',
    'shimmy_urdf': 'shimmy_ros.tools.urdf_cli',
}


def gear_sim() -> int:
    """``gear_sim``."""
    return run(MODULES['gear_sim'], 'gear_sim')


def shimmy_damper() -> int:
    """``shimmy_damper``."""
    return run(MODULES['shimmy_damper'], 'shimmy_damper')


def shimmy_stability() -> int:
    """``shimmy_stability``."""
    return run(MODULES['shimmy_stability'], 'shimmy_stability')


def shimmy_simulate() -> int:
    """``shimmy_simulate``."""
    return run(MODULES['shimmy_simulate'], 'shimmy_simulate')


def shimmy_resimulate() -> int:
    """``shimmy_resimulate``."""
    return run(MODULES['shimmy_resimulate'], 'shimmy_resimulate')


def shimmy_report() -> int:
    """``shimmy_report``."""
    return run(MODULES['shimmy_report'], 'shimmy_report')


def shimmy_study() -> int:
    """``shimmy_study``."""
    return run(MODULES['shimmy_study'], 'shimmy_study')


def shimmy_play() -> int:
    """``shimmy_play``."""
    return run(MODULES['shimmy_play'], 'shimmy_play')


def shimmy_repair() -> int:
    """``shimmy_repair``."""
    return run(MODULES['shimmy_repair'], 'shimmy_repair')


def shimmy_fmu() -> int:
    """``shimmy_fmu``."""
    return run(MODULES['shimmy_fmu'], 'shimmy_fmu')


def shimmy_urdf() -> int:
    """``shimmy_urdf``."""
    return run(MODULES['shimmy_urdf'], 'shimmy_urdf')
