"""Compile ahead: fill the numba cache with the compiled code the node and the tools run.

Compiling the model takes tens of seconds of CPU (the period step about
:data:`COMPILE_CPU_S` ``['period step']``, the stability analysis more; longer in wall time
on a loaded machine); numba caches the result on disk (see :mod:`shimmy_ros.core`).
``scripts/setup.sh`` and ``colcon build`` run this module once after installing with
``--ship``: the cache is then built inside the installed package, readable by every user,
and each user's first import copies it into their own cache directory, so that a first
start is a warm one::

    python -m shimmy_ros.core.precompile          # into this user's cache; what, how long
    python -m shimmy_ros.core.precompile --ship   # into the package, for every user

:func:`cache_warm` tells a starting node whether the compiled period step and the analysis
are in the cache for this machine's CPU (the node logs what it is doing, and how long a
compile will take, :func:`compile_estimate_s`, before it compiles anything).
"""

import argparse
import os
from pathlib import Path
import sys
import threading
import time
from typing import Callable, Dict, List, Optional, Tuple
import uuid

import shimmy_ros.core as core
from shimmy_ros.core.errors import ShimmyError

#: CPU seconds a compile from an empty cache takes on one idle core (measured on the
#: development machine, an x86-64 VM, numba 0.68.1), for the estimate a cold start logs.
COMPILE_CPU_S = {'period step': 6.0, 'stability analysis': 9.0, 'offline integrator': 2.5}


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
    """True when numba's cache holds this compiled function for this source and this CPU.

    Reads the function's cache index as numba does (its version and the source file's
    stamp checked) and looks for an entry of this machine's code generator (target triple,
    CPU name and features): a cache built on another CPU does not count.
    """
    try:
        index = dispatcher._cache._cache_file._load_index()
        machine = dispatcher.targetctx.codegen().magic_tuple()
    except (AttributeError, OSError, ValueError, EOFError):   # not caching, unreadable
        return False
    return any(key[1] == machine for key in index)


def cache_warm(which: Tuple[str, ...] = ('period step', 'stability analysis')) -> bool:
    """True when the compiled functions of ``which`` are all in the cache."""
    return all(cached(d) for label, d in _dispatchers() if label in which)


def compile_estimate_s(which: Tuple[str, ...] = ('period step',)) -> float:
    """Seconds a compile of ``which`` from an empty cache should take on this machine now.

    :data:`COMPILE_CPU_S` scaled by the share of a core the compile can get: a CPU-bound
    process gets about ``cores / (load + 1)`` of one when the 1-minute load average exceeds
    the cores.
    """
    cpu_s = sum(COMPILE_CPU_S[label] for label in which)
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = 0.0
    cores = os.cpu_count() or 1
    return cpu_s * max(1.0, (load + 1.0) / cores)


class CompileNotice:
    """A context around a start's first call of compiled code: what a cold start tells.

    With ``cold`` (:func:`cache_warm` was False), entering logs that the code is compiled
    now, where the cache is, how long it should take (:func:`compile_estimate_s`) and how
    to build it ahead; meanwhile a thread logs the time elapsed against that estimate every
    ``interval_s``; leaving logs how long it took. Warm, it does nothing.
    """

    def __init__(self, info: Callable[[str], None], cold: bool,
                 which: Tuple[str, ...] = ('period step',), interval_s: float = 5.0):
        self.info, self.cold, self.which, self.interval_s = info, cold, which, interval_s
        self.estimate_s = compile_estimate_s(which) if cold else 0.0
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._t0 = 0.0

    def __enter__(self) -> 'CompileNotice':
        if not self.cold:
            return self
        what = ' and '.join(self.which)
        self.info(f'the compile cache {os.environ.get("NUMBA_CACHE_DIR")} holds no compiled '
                  f'{what} for this CPU: compiling it now, about {self.estimate_s:.0f} s '
                  f'on this machine ({sum(COMPILE_CPU_S[w] for w in self.which):g} s of CPU; '
                  f'`python -m shimmy_ros.core.precompile --ship`, which scripts/setup.sh and '
                  f'colcon build run, compiles it ahead for every user)')
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._report, name='compile progress',
                                        daemon=True)
        self._thread.start()
        return self

    def _report(self) -> None:
        while not self._stop.wait(self.interval_s):
            elapsed = time.monotonic() - self._t0
            left = self.estimate_s - elapsed
            self.info(f'compiling: {elapsed:.0f} s elapsed, ' + (
                f'about {left:.0f} s left' if left >= 1.0 else 'should end soon'))

    def __exit__(self, *exc) -> None:
        if self._thread is None:
            return
        self._stop.set()
        self._thread.join()
        if exc[0] is None:
            self.info(f'compiled in {time.monotonic() - self._t0:.1f} s (cached for the next '
                      f'start)')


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

    def plant_models():
        import numpy as np
        from shimmy_ros.core import plants
        for name in plants.names():          # every plant's compiled functions, once
            plant = plants.get(name)
            c = plant.pack(plant.defaults())
            x = np.zeros(plant.n_states)
            plant.rhs(x, 10.0, c)
            plant.jacobian(x, 10.0, c)
            plant.wrench(x, 10.0, c)
    return [('period step', period), ('stability analysis', analysis),
            ('offline integrator', offline), ('plant models', plant_models)]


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
                             "'offline integrator', 'plant models')")
    parser.add_argument('--gear-file', type=Path, help='gear parameters to compile with')
    parser.add_argument('--ship', action='store_true',
                        help='compile into the package (shimmy_ros/_compiled), readable by '
                             'every user, whose first import copies it (what the install '
                             'does)')
    args = parser.parse_args(argv)
    say = (lambda line: None) if args.quiet else (lambda line: print(line, flush=True))
    target = core.PACKAGE_CACHE_ROOT / core.CACHE_NAME if args.ship else None
    if target is not None:
        if 'shimmy_ros.core.physics' in sys.modules:
            print('shimmy_precompile: error: --ship must run before the model is imported',
                  file=sys.stderr)
            return 2
        try:
            target.mkdir(parents=True, exist_ok=True)
            (target / core.BUILD_ID).unlink(missing_ok=True)     # not seeded from meanwhile
        except OSError as exc:
            print(f'shimmy_precompile: error: cannot write {target}: {exc}', file=sys.stderr)
            return 2
        os.environ['NUMBA_CACHE_DIR'] = str(target)
        if 'numba' in sys.modules:
            sys.modules['numba'].config.CACHE_DIR = str(target)
    say(f'compiling into {os.environ.get("NUMBA_CACHE_DIR")} ...')
    t0 = time.perf_counter()
    try:
        compile_all(lambda line: say('  ' + line), tuple(args.skip), args.gear_file)
    except ShimmyError as exc:
        print(f'shimmy_precompile: error: {exc}', file=sys.stderr)
        return 2
    if target is not None:
        _publish(target)
    say(f'done in {time.perf_counter() - t0:.1f} s')
    return 0


def _publish(target: Path) -> None:
    """Make a shipped cache readable by every user, then name its build (seeding starts)."""
    for path in [target, *target.rglob('*')]:
        path.chmod(0o755 if path.is_dir() else 0o644)
    target.parent.chmod(0o755)
    build = target / core.BUILD_ID
    build.write_text(f'{uuid.uuid4().hex}\n')
    build.chmod(0o644)


if __name__ == '__main__':
    sys.exit(main())
