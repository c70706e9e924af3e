"""Compile ahead: fill the numba cache with the compiled code the node and the tools run.

Compiling the model takes seconds (the period step about 2 s, the stability analysis
about 5 s, more on a loaded machine); numba caches the result on disk (see
:mod:`shimmy_ros.core`). ``scripts/setup.sh`` and ``colcon build`` run this module once
after installing, so that the first start is a warm one::

    python -m shimmy_ros.core.precompile          # prints what it compiled, and how long

:func:`cache_warm` tells a starting node whether the compiled period step and the analysis
are in the cache already (the node logs what it is doing before it compiles anything).
"""

import argparse
from pathlib import Path
import sys
import time
from typing import Callable, Dict, List, Optional, Tuple

from shimmy_ros.core.errors import ShimmyError


def _dispatchers():
    """(label, compiled function) of everything compiled, cheapest module imports first."""
    from shimmy_ros.core.analysis import stability
    from shimmy_ros.core.control import actuator
    from shimmy_ros.core.physics import integrate, model
    from shimmy_ros.core.run import stepper
    return [('period step', stepper.advance_period), ('period step', actuator._fill),
            ('model outputs', model.outputs),
            ('stability analysis', stability._abscissa_curve),
            ('stability analysis', stability._eigenvalues),
            ('offline integrator', integrate._integrate)]


def cached(dispatcher) -> bool:
    """True when numba's cache holds an index for this compiled function (this source)."""
    name = dispatcher.py_func.__qualname__
    try:
        directory = Path(dispatcher._cache.cache_path)
    except AttributeError:                  # not a caching dispatcher
        return False
    return any(directory.glob(f'*.{name}-*.nbi'))


def cache_warm(which: Tuple[str, ...] = ('period step', 'stability analysis')) -> bool:
    """True when the compiled functions of ``which`` are all in the cache."""
    return all(cached(d) for label, d in _dispatchers() if label in which)


def _steps(gear_file: Optional[Path] = None) -> List[Tuple[str, Callable[[], None]]]:
    from shimmy_ros.core.analysis import stability
    from shimmy_ros.core.physics import integrate
    from shimmy_ros.core.physics.parameters import load_parameters
    from shimmy_ros.core.run.session import GearSession, SpeedSchedule
    params = load_parameters(gear_file) if gear_file else load_parameters()

    def period():
        from shimmy_ros.core.run.settings import defaults
        session = GearSession(params, SpeedSchedule('constant', 10.0, 0.0, 1.0, 30.0))
        session.configure_rig(dict(defaults(), **{'actuator.enabled': True}))
        session.command(1.0)
        session.step_period()

    def analysis():
        stability.critical_velocity(params)
        stability.spectral_abscissa(params, [10.0, 20.0])

    def offline():
        integrate.simulate_response(params, 10.0, 0.01)
    return [('period step', period), ('stability analysis', analysis),
            ('offline integrator', offline)]


def compile_all(report: Callable[[str], None] = lambda line: None,
                skip: Tuple[str, ...] = (), gear_file: Optional[Path] = None
                ) -> Dict[str, float]:
    """Compile (or load) everything; returns seconds per step and calls ``report`` per step.

    ``gear_file``: the gear parameters to compile with (any valid set; default: the shipped
    one as the node finds it).
    """
    times = {}
    for label, run in _steps(gear_file):
        if label in skip:
            continue
        t0 = time.perf_counter()
        run()
        times[label] = time.perf_counter() - t0
        report(f'{label}: {times[label]:.2f} s')
    return times


def main(argv=None) -> int:
    """``python -m shimmy_ros.core.precompile``: compile ahead, print what it did."""
    parser = argparse.ArgumentParser(prog='shimmy_precompile', description=__doc__.split('\n')[0])
    parser.add_argument('--quiet', action='store_true', help='print nothing')
    parser.add_argument('--skip', nargs='*', default=(), metavar='WHAT',
                        help="leave these out ('period step', 'stability analysis', "
                             "'offline integrator')")
    parser.add_argument('--gear-file', type=Path, help='gear parameters to compile with')
    args = parser.parse_args(argv)
    import os
    say = (lambda line: None) if args.quiet else (lambda line: print(line, flush=True))
    say(f'compiling into {os.environ.get("NUMBA_CACHE_DIR")} ...')
    t0 = time.perf_counter()
    try:
        compile_all(lambda line: say('  ' + line), tuple(args.skip), args.gear_file)
    except ShimmyError as exc:
        print(f'shimmy_precompile: error: {exc}', file=sys.stderr)
        return 2
    say(f'done in {time.perf_counter() - t0:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
