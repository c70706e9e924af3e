"""The stability analysis of a starting node, made ready beside the running simulation.

The critical velocity (and the linear verdict) take a moment: about 0.3 s from a warm
compile cache (scipy.optimize is imported for it), seconds to compile on a first start.
The node publishes its first states without waiting: :class:`BackgroundAnalysis` computes
the critical velocity in a thread (the GIL is handed over often meanwhile, so the periods
stay on time) or, with a cold cache, first compiles the analysis in a child process; the
diagnostics report the critical velocity and the verdict 'pending' until it is ready.
"""

import subprocess
import sys
import threading
from typing import Optional

from shimmy_ros.core import precompile
from shimmy_ros.core.analysis import closed_loop

#: The GIL switch interval while the background thread runs, s (Python's default: 5 ms).
SWITCH_INTERVAL_S = 0.0005


class BackgroundAnalysis:
    """The critical velocity of a session, computed aside (see the module docstring)."""

    def __init__(self, session, log):
        self.session = session
        self.log = log
        self.ready = False
        self._result = None
        self._thread: Optional[threading.Thread] = None
        self._compiler: Optional[subprocess.Popen] = None
        self._interval = sys.getswitchinterval()
        if precompile.cache_warm(('stability analysis',)):
            self._start_thread()
            return
        estimate = precompile.compile_estimate_s(('stability analysis',))
        self.log.info(f'the stability analysis (critical velocity, verdict) is compiled in a '
                      f'background process, about {estimate:.0f} s on this machine; the '
                      f'simulation runs meanwhile and diagnostics report it when it is ready')
        self._compiler = subprocess.Popen(
            [sys.executable, '-m', 'shimmy_ros.core.precompile', '--quiet', '--skip',
             'period step', 'offline integrator', 'plant models'],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def _start_thread(self) -> None:
        linear = self.session.linear      # (open or closed loop: the session's analysis)

        def compute():
            self._result = (linear.critical_velocity(), linear.open_loop_critical_velocity())
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        self._thread = threading.Thread(target=compute, name='critical velocity', daemon=True)
        self._thread.start()

    def poll(self) -> bool:
        """True once the analysis is ready (logs the critical velocity when it becomes so)."""
        if self.ready:
            return True
        if self._compiler is not None:
            if self._compiler.poll() is None:
                return False
            self._compiler = None
            self._start_thread()
            return False
        if self._thread is not None and self._thread.is_alive():
            return False
        sys.setswitchinterval(self._interval)
        self.ready = True       # (a gear or loop changed meanwhile is computed when asked)
        linear = self.session.linear
        if linear.closed:           # (the diagnostics use it while the controller's commands act)
            self.log.info(closed_loop.describe(linear.open_loop_critical_velocity(),
                                               linear.critical_velocity(), linear.loop))
        else:
            self.log.info(f'critical velocity {linear.critical_velocity().describe()}')
        return True

    def close(self) -> None:
        """Stop a compiling child (the next start compiles again)."""
        if self._compiler is not None:
            self._compiler.terminate()
            self._compiler.wait()
            self._compiler = None
