"""The tools' ``--foxglove`` option: serve a run live on a Foxglove WebSocket server."""

import functools
import sys

from shimmy_ros.core import interrupt
from shimmy_ros.core.live.server import DEFAULT_PORT, LiveServer
from shimmy_ros.core.live.stream import Pacer, stream
from shimmy_ros.tools.common import number, say

#: Speed factors the live view takes (1 = real time).
RATE_LIMITS = (1e-3, 1e6)


def port(text: str) -> int:
    """A TCP port number (0: any free one)."""
    return int(number(text, '--foxglove PORT', 0, 65535, integer=True))


def add_option(parser) -> None:
    """``--foxglove [PORT]``."""
    parser.add_argument('--foxglove', nargs='?', type=port, const=DEFAULT_PORT, default=None,
                        metavar='PORT',
                        help='serve the run live to Foxglove on ws://127.0.0.1:PORT (default '
                             f'{DEFAULT_PORT}; 0: any free port), from the first subscription '
                             'of a client on; Ctrl-C ends it (docs/live_view.md)')


def rate_option(name: str):
    """The type of a speed-factor option."""
    return functools.partial(number, name=name, lo=RATE_LIMITS[0], hi=RATE_LIMITS[1])


class LiveView:
    """One tool's live server: started, waited on, streamed to in blocks, closed."""

    def __init__(self, prog: str, channels, port_number: int, rate: float):
        self.prog = prog
        self.server = LiveServer(channels, port_number, name=prog)
        say(prog, 'info', f'serving Foxglove WebSocket on {self.server.url}')
        self.pacer = Pacer(rate)
        self.sent = 0

    def wait(self) -> None:
        """Until a client subscribed (and settled)."""
        self.server.wait_for_client(lambda text: say(self.prog, 'info', text),
                                    check=interrupt.check)
        say(self.prog, 'info', f'a client subscribed: streaming at x{self.pacer.rate:g}')

    def send(self, messages, specs=()) -> None:
        """Advertise channels that came since (``specs``), then stream ``messages``."""
        for spec in specs:
            self.server.add(spec)
        self.sent += stream(self.server, messages, self.pacer)

    def close(self, linger: bool = True) -> None:
        """Stop the server (after Ctrl-C at once, else once the clients had the tail)."""
        self.server.close(linger_s=None if linger else 0.0)
        print(f'{self.prog}: streamed {self.sent} messages', file=sys.stderr, flush=True)
