"""How the package's nodes run as processes (``gear_sim``, ``shimmy_damper``).

Before ``rclpy.init`` the process names the shipped Fast DDS writer profile, unless the user
configured one (:mod:`.middleware`). rclpy starts without its own signal handlers: SIGINT
and SIGTERM complete a future, so the spin ends between callbacks (a tick is never cut
between publishing and recording) and the node is closed and destroyed before rclpy shuts
down. The EventsExecutor (rclpy 7.1.6) is spun only with a finite timeout (without one it
busy-loops and ignores signals), until that future: a node ends its run itself by
completing it too. A node whose ``paced_loop(executor, done)`` returns True (gear_sim in
real time) has run its own loop instead, serving the executor from it. Exit status: the
node's ``exit_code`` (0 when it has none), or 2 when it cannot start (malformed
``--ros-args``, or a :class:`~shimmy_ros.core.errors.ShimmyError` from its construction:
one line says why). Python warnings the node does not handle itself (numpy's
floating-point ones, a library's deprecation) go to the node's logger (and so /rosout) as one
capped line each, once per place, not as Python's source quote on stderr.
"""

import functools
import signal
from typing import Callable, List, Optional
import warnings

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from shimmy_ros.core.errors import capped, ShimmyError
from shimmy_ros.ros import middleware

EXIT_OK, EXIT_STARTUP = 0, 2


def log_warning(logger, message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.showwarning`` for a node: one capped line to the node's logger."""
    logger.warning(capped(f'{message} ({category.__name__})'))


def run_node(name: str, make_node: Callable[[Future], Node],
             args: Optional[List[str]] = None) -> int:
    """Run the node ``make_node(done)`` builds until a signal or ``done``; its exit status."""
    logger = rclpy.logging.get_logger(name)
    profile, why = middleware.use_shipped_profile()
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:            # malformed --ros-args: rcl says what it could not parse
        logger.fatal(f'cannot start: {str(exc).splitlines()[0][:300]}')
        return EXIT_STARTUP
    logger.debug(f'Fast DDS profile {profile} ({why})' if profile else
                 f'no shipped Fast DDS profile: {why}')
    done = Future()

    def on_signal(signum, frame):
        if not done.done():
            done.set_result(signum)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, on_signal)
    node = None
    code = EXIT_OK
    previous_showwarning = warnings.showwarning
    warnings.showwarning = functools.partial(log_warning, logger)
    try:
        node = make_node(done)
        executor = EventsExecutor()
        executor.add_node(node)
        paced = getattr(node, 'paced_loop', None)
        if paced is None or not paced(executor, done):
            while rclpy.ok() and not done.done():
                executor.spin_until_future_complete(done, timeout_sec=0.5)
        code = getattr(node, 'exit_code', EXIT_OK)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ShimmyError as exc:
        logger.fatal(f'cannot start: {exc}')
        code = EXIT_STARTUP
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
        warnings.showwarning = previous_showwarning
    return code
