"""shimmy_play: publish a recorded run's topics onto the ROS graph at recorded timing.

For pipelines on machines without rosbag2: the recorded CDR bytes are published as they are,
with the QoS each channel's ``offered_qos_profiles`` records (so a latched runway profile is
latched again), at the recorded timing scaled by ``--rate``, optionally looped. With
``--foxglove [PORT]`` they go to a Foxglove WebSocket server on 127.0.0.1 instead, with the
schemas the file holds: no ROS graph, no rclpy started (docs/live_view.md).
"""

import functools
from pathlib import Path
import signal
import sys
import time
from typing import Dict, List, Tuple

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from shimmy_ros.core import interrupt
from shimmy_ros.core.errors import brief, RunFileError
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.mcap_io import read_run_reporting
from shimmy_ros.core.formats.yaml_strict import load_strict_yaml
from shimmy_ros.core.live.stream import file_channels, file_messages
from shimmy_ros.core.text import plural
from shimmy_ros.ros.gear_sim import message_class, to_qos
from shimmy_ros.tools import live
from shimmy_ros.tools.common import EXIT_REFUSED, number, Parser, run_tool, say, warner

PROG = 'shimmy_play'
#: Longest offered_qos_profiles text read from a channel, characters.
MAX_QOS_TEXT = 64 * 1024


def qos_of(metadata: Dict[str, str]) -> msgs.Qos:
    """The first offered QoS profile of a channel (rosbag2's YAML), or a reliable default.

    The YAML comes from the file: anything unexpected (not YAML, too long, wrong shapes or
    values) gives the default, never an error.
    """
    text = metadata.get('offered_qos_profiles')
    if not text or not isinstance(text, str) or len(text) > MAX_QOS_TEXT:
        return msgs.STREAM
    try:
        profiles = load_strict_yaml(text, 'offered_qos_profiles', RunFileError,
                                    max_depth=8) or [{}]
    except RunFileError:
        return msgs.STREAM
    p = profiles[0] if isinstance(profiles, list) and profiles else {}
    if not isinstance(p, dict):
        return msgs.STREAM
    names = {1: 'reliable', 2: 'best_effort', 'reliable': 'reliable',
             'best_effort': 'best_effort'}
    durability = {1: 'transient_local', 2: 'volatile', 'transient_local': 'transient_local',
                  'volatile': 'volatile'}
    depth = p.get('depth')
    depth = depth if isinstance(depth, int) and not isinstance(depth, bool) and \
        1 <= depth <= 10_000 else 10

    def pick(table, key, default):
        value = p.get(key)
        return table.get(value, default) if isinstance(value, (int, str)) else default
    return msgs.Qos(pick(names, 'reliability', 'reliable'),
                    pick(durability, 'durability', 'volatile'), depth)


def build_parser():
    """The command-line interface."""
    parser = Parser(prog=PROG, description=__doc__.split('\n\n')[0])
    parser.add_argument('run', type=Path, help='run file (.mcap)')
    parser.add_argument('--rate', type=functools.partial(number, name='--rate', lo=1e-3, hi=1e6),
                        default=1.0, help='playback rate factor (2 = twice as fast)')
    parser.add_argument('--loop', action='store_true', help='start again at the end')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='play only these topics')
    parser.add_argument('--wait-for-subscribers', default=0, metavar='N',
                        type=functools.partial(number, name='--wait-for-subscribers', lo=0,
                                               hi=1000, integer=True),
                        help='start once one of the played topics has N subscribers (the '
                             'wait is logged)')
    parser.add_argument('--hold', default=0.0, metavar='S',
                        type=functools.partial(number, name='--hold', lo=0.0, hi=1e6),
                        help='keep the publishers (and latched messages) alive S seconds after '
                             'the end')
    parser.add_argument('--max-gap', default=MAX_GAP_S, metavar='S',
                        type=functools.partial(number, name='--max-gap', lo=0.0, hi=1e6),
                        help='longest pause between two messages, s of recorded time: longer '
                             f'gaps are shortened to it (default {MAX_GAP_S:g})')
    live.add_option(parser)
    return parser


#: Longest wait between two recorded messages, s (a damaged log time must not stall play).
MAX_GAP_S = 10.0


def compress_gaps(times: List[int], max_gap_s: float) -> Tuple[List[int], int]:
    """Log times with every gap longer than ``max_gap_s`` shortened to it; and their count."""
    limit = int(max_gap_s * 1e9)
    out = []
    shift = 0
    shortened = 0
    previous = None
    for t in times:
        if previous is not None and t - previous > limit:
            shift += t - previous - limit
            shortened += 1
        previous = t
        out.append(t - shift)
    return out, shortened


class Player:
    """Publishes a run's messages when they are due (steady clock)."""

    #: Wait after the subscribers matched before playing, s (discovery is not symmetric).
    SETTLE_S = 0.5
    #: How often a wait for subscribers is logged again, s.
    WAIT_LOG_S = 5.0

    def __init__(self, node, messages: List[Tuple[int, str, bytes]], publishers, rate: float,
                 loop: bool, wait_for: int = 0):
        self.node, self.messages, self.publishers = node, messages, publishers
        self.rate, self.loop, self.wait_for = rate, loop, wait_for
        self.clock = Clock(clock_type=ClockType.STEADY_TIME)
        self.index = 0
        self.published = 0
        self.finished = not messages
        self.started = False
        self._matched_at = None
        self._logged_at = None

    def _start(self):
        self.index = 0
        self.t0_ns = self.clock.now().nanoseconds
        self.first_log = self.messages[0][0] if self.messages else 0

    def _waited(self) -> bool:
        """True once a played topic has ``wait_for`` subscribers (and settled); logs the wait."""
        if not self.wait_for:
            return True
        if self._matched_at is None:
            counts = {topic: pub.get_subscription_count()
                      for topic, pub in self.publishers.items()}
            best = max(counts.values(), default=0)
            now = time.monotonic()
            if best < self.wait_for:
                if self._logged_at is None or now - self._logged_at >= self.WAIT_LOG_S:
                    what = 'waiting for' if self._logged_at is None else 'still waiting for'
                    self._logged_at = now
                    topics = list(self.publishers)
                    self.node.get_logger().info(
                        f'{what} {plural(self.wait_for, "subscriber")} on any of the '
                        f'{plural(len(topics), "played topic")} ({", ".join(topics[:6])}'
                        f'{", ..." if len(topics) > 6 else ""}); {best} so far')
                return False
            self._matched_at = now
            self.node.get_logger().info(
                ', '.join(f'{plural(n, "subscriber")} on {topic}'
                          for topic, n in counts.items() if n)
                + f'; playing in {self.SETTLE_S:g} s')
        return time.monotonic() - self._matched_at >= self.SETTLE_S

    def tick(self):
        if self.finished:
            return
        if not self.started:
            if not self._waited():
                return
            self.started = True
            self._start()
        elapsed = (self.clock.now().nanoseconds - self.t0_ns) * self.rate
        while self.index < len(self.messages) and \
                self.messages[self.index][0] - self.first_log <= elapsed:
            _, topic, data = self.messages[self.index]
            self.publishers[topic].publish(data)
            self.index += 1
            self.published += 1
        if self.index >= len(self.messages):
            if self.loop:
                self._start()
            else:
                self.finished = True


def main(argv=None) -> int:
    """Entry point of ``shimmy_play``."""
    parsed = {}

    def parse():
        parsed['args'], parsed['ros'] = build_parser().parse_known_args(argv)
        return 0
    code = run_tool(PROG, parse)
    if code or 'args' not in parsed:
        return code
    args, ros_args = parsed['args'], parsed['ros']
    run = {}

    def load():
        run['run'] = read_run_reporting(args.run, warner(PROG))
        return 0
    code = run_tool(PROG, load)
    if code:
        return code
    run = run['run']
    topics = args.topics or list(run.channels)
    missing = [t for t in topics if t not in run.channels]
    if missing:
        say(PROG, 'error', f'no topic {brief(missing[0])} in {args.run} (it has '
                           f'{", ".join(brief(t) for t in list(run.channels)[:20])})')
        return EXIT_REFUSED
    if args.foxglove is not None:
        return run_tool(PROG, lambda: _play_live(args, run, topics))
    classes = {}
    for topic in list(topics):
        type_name = run.channels[topic].type_name
        try:
            classes[topic] = message_class(type_name)
        except (ImportError, AttributeError, ValueError):
            if not args.topics:             # all topics: play those this machine can publish
                say(PROG, 'warning', f'topic {brief(topic)} is not played: its type '
                                     f'{brief(type_name)} is not installed here')
                topics.remove(topic)
                continue
            say(PROG, 'error', f'topic {brief(topic)} has type {brief(type_name)}, which is not '
                               f'an installed ROS message type')
            return EXIT_REFUSED
    return run_tool(PROG, lambda: _play(args, ros_args, run, topics, classes))


def _play_live(args, run, topics) -> int:
    """Serve the topics on a Foxglove WebSocket server (--rate, --loop, --max-gap apply)."""
    merged = file_messages(run, topics)
    times, shortened = compress_gaps([m[0] for m in merged], args.max_gap)
    if shortened:
        say(PROG, 'warning', f'{plural(shortened, "gap")} longer than {args.max_gap:g} s '
                             f'between recorded messages shortened to it')
    messages = [(t, m[2], m[3]) for t, m in zip(times, merged)]
    view = live.LiveView(PROG, file_channels(run, topics), args.foxglove, args.rate)
    interrupted = False
    try:
        view.wait()
        while True:
            view.send(messages)
            if not args.loop or not messages:
                break
            view.pacer.restart()
        deadline = time.monotonic() + args.hold
        while time.monotonic() < deadline:
            time.sleep(min(0.1, deadline - time.monotonic()))
            interrupt.check()
    except KeyboardInterrupt:
        interrupted = True
        say(PROG, 'info', 'ended by Ctrl-C')
    finally:
        view.close(linger=not interrupted)
    return 0


def _play(args, ros_args, run, topics, classes) -> int:
    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
    stop = {'signal': None}
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda s, f: stop.__setitem__('signal', s))
    node = rclpy.create_node('shimmy_play')
    try:
        publishers = {}
        for topic in topics:
            channel = run.channels[topic]
            try:
                publishers[topic] = node.create_publisher(classes[topic], topic,
                                                          to_qos(qos_of(channel.metadata)))
            except Exception as exc:  # noqa: B902 - rclpy's name checks raise several kinds
                raise RunFileError(f'cannot publish topic {brief(topic)}: '
                                   f'{type(exc).__name__}') from None
        merged = sorted((t, seq, topic, data) for topic in topics
                        for (t, data), seq in zip(run.channels[topic].messages,
                                                  run.channels[topic].sequences))
        times, shortened = compress_gaps([m[0] for m in merged], args.max_gap)
        if shortened:
            say(PROG, 'warning', f'{plural(shortened, "gap")} longer than {args.max_gap:g} s '
                                 f'between recorded messages shortened to it')
        player = Player(node, [(t, m[2], m[3]) for t, m in zip(times, merged)], publishers,
                        args.rate, args.loop, args.wait_for_subscribers)
        node.create_timer(0.001, player.tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        node.get_logger().info(f'playing {plural(len(merged), "message")} on '
                               f'{plural(len(topics), "topic")} from {args.run} at '
                               f'x{args.rate:g}' + (' (loop)' if args.loop else ''))
        executor = EventsExecutor()
        executor.add_node(node)
        hold_until = None
        while rclpy.ok() and stop['signal'] is None:
            executor.spin_once(timeout_sec=0.01)
            if player.finished:
                hold_until = hold_until or time.monotonic() + args.hold
                if time.monotonic() >= hold_until:
                    break
        node.get_logger().info(f'published {plural(player.published, "message")}')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
