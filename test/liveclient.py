"""A Foxglove WebSocket client for the tests, written with ``websockets`` from the protocol.

It speaks the Foxglove WebSocket protocol (the ``foxglove.sdk.v1`` subprotocol of the
foxglove-sdk server, also offering its former name ``foxglove.websocket.v1``): JSON
``serverInfo`` and ``advertise`` messages, a ``subscribe`` to every advertised channel, and
binary ``messageData`` frames (opcode 1: uint32 subscription id, uint64 log time, payload)
and ``time`` frames (opcode 2: uint64 time), all little-endian.
"""

import asyncio
import dataclasses
import json
import re
import struct
import subprocess
import threading
import time
from typing import Dict, List, Optional, Tuple

import websockets

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
OP_MESSAGE_DATA = 1
OP_TIME = 2


@dataclasses.dataclass
class Session:
    """What a client saw: the server's info, advertised channels, messages by topic."""

    subprotocol: str = ''
    server_info: dict = dataclasses.field(default_factory=dict)
    channels: Dict[str, dict] = dataclasses.field(default_factory=dict)
    messages: Dict[str, List[Tuple[int, bytes]]] = dataclasses.field(default_factory=dict)
    times: List[int] = dataclasses.field(default_factory=list)
    closed_by_server: bool = False


async def _collect(url: str, session: Session, until, idle_s: float, limit_s: float):
    deadline = time.monotonic() + limit_s
    async with websockets.connect(url, subprotocols=SUBPROTOCOLS, max_size=None) as ws:
        session.subprotocol = ws.subprotocol
        by_subscription: Dict[int, str] = {}
        while time.monotonic() < deadline and not until(session):
            try:
                frame = await asyncio.wait_for(ws.recv(), idle_s)
            except asyncio.TimeoutError:
                break
            except websockets.ConnectionClosed:
                session.closed_by_server = True
                break
            if isinstance(frame, str):
                message = json.loads(frame)
                if message['op'] == 'serverInfo':
                    session.server_info = message
                elif message['op'] == 'advertise':
                    subscribe = []
                    for channel in message['channels']:
                        sid = len(by_subscription) + 1
                        by_subscription[sid] = channel['topic']
                        session.channels[channel['topic']] = channel
                        subscribe.append({'id': sid, 'channelId': channel['id']})
                    await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subscribe}))
            elif frame[0] == OP_MESSAGE_DATA:
                sid, log_ns = struct.unpack_from('<IQ', frame, 1)
                session.messages.setdefault(by_subscription[sid], []).append(
                    (log_ns, bytes(frame[13:])))
            elif frame[0] == OP_TIME:
                session.times.append(struct.unpack_from('<Q', frame, 1)[0])


def collect(url: str, until=lambda session: False, idle_s: float = 30.0,
            limit_s: float = 120.0) -> Session:
    """Connect, subscribe to everything, and collect until the server closes (or ``until``)."""
    session = Session()
    asyncio.run(_collect(url, session, until, idle_s, limit_s))
    return session


class Tool:
    """A tool in its own process; its stderr lines are read as they come."""

    def __init__(self, args, env=None, cwd=None):
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     env=env, cwd=cwd, text=True)
        self.lines: List[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.stdout = ''

    def _read(self):
        for line in self.proc.stderr:
            self.lines.append(line.rstrip('\n'))

    def wait_for_line(self, pattern: str, timeout: float = 120.0) -> Optional[re.Match]:
        """The first stderr line matching ``pattern`` (None if the tool ended without it)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in list(self.lines):
                match = re.search(pattern, line)
                if match:
                    return match
            if self.proc.poll() is not None and not self._reader.is_alive():
                return None
            time.sleep(0.05)
        return None

    def port(self) -> int:
        match = self.wait_for_line(r'serving Foxglove WebSocket on ws://127\.0\.0\.1:(\d+)')
        assert match, self.log()
        return int(match.group(1))

    def finish(self, timeout: float = 120.0) -> int:
        self.stdout = self.proc.stdout.read() if self.proc.stdout else ''
        code = self.proc.wait(timeout)
        self._reader.join(5)
        return code

    def log(self) -> str:
        return '\n'.join(self.lines)
