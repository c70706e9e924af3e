"""shimmy_repair: rewrite a run file cut off by a crash into a finalised, indexed file.

A recorder killed by SIGKILL or a power loss leaves an MCAP file without its summary:
sequential readers (the tools here) read it with a warning, but strict readers (rosbags,
Foxglove's indexed reader, ``ros2 bag``) refuse it. This tool reads everything up to the last
intact chunk (checked as every reader here checks it) and writes it to a new file with the
same header, metadata records, schemas, channels and messages (ids, sequence numbers, log
and publish times, payloads unchanged), newly chunked, with message indexes, statistics,
chunk and metadata indexes and the footer. The original file is never changed.
"""

import argparse
from pathlib import Path
import sys

from shimmy_ros.core.errors import brief, RecordingError
from shimmy_ros.core.formats.mcap_io import CHUNK_SIZE_BYTES
from shimmy_ros.core.formats.mcap_read import Channel, Header, MessageBatch, Metadata, \
    Scanner, Schema
from shimmy_ros.core.formats.mcap_write import McapWriter
from shimmy_ros.tools.common import Parser, run_tool, say

PROG = 'shimmy_repair'
EPILOG = """examples:
  shimmy_repair shimmy_runs/gear_sim_X.mcap                 # writes gear_sim_X.repaired.mcap
  shimmy_repair cut.mcap -o fixed.mcap
  shimmy_repair good.mcap --force -o copy.mcap              # rewrite an intact file too
"""


def build_parser():
    """The command-line interface."""
    parser = Parser(prog=PROG, description=__doc__.split('\n\n')[0], epilog=EPILOG,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('run', type=Path, help='run file (.mcap) to repair')
    parser.add_argument('-o', '--output', type=Path,
                        help='repaired file (must not exist; default <run>.repaired.mcap)')
    parser.add_argument('--force', action='store_true',
                        help='rewrite the file even when it is intact')
    return parser


def repair(source: Path, target: Path) -> dict:
    """Copy what ``source`` holds up to its last intact chunk into a finalised ``target``.

    Returns what was found and kept: messages, channels, the reason the source stopped.
    """
    scanner = Scanner(source)
    try:
        handle = open(target, 'xb', buffering=1 << 20)
    except OSError as exc:
        raise RecordingError(f'cannot create {brief(str(target), 200)}: {exc.strerror}') \
            from None
    try:
        with handle:
            result = _copy(scanner, handle)
        if result['started'] is False or not (result['messages'] or result['channels']):
            raise RecordingError(f'{brief(str(source), 200)} holds no run to repair (no '
                                 f'MCAP header, channel or message could be read'
                                 + (f': {scanner.problem}' if scanner.problem else '') + ')')
    except BaseException:                   # refused or interrupted: no partial output left
        target.unlink(missing_ok=True)
        raise
    return result


def _copy(scanner: Scanner, handle) -> dict:
    """Write what the scanner reads to ``handle``; the counts (see :func:`repair`)."""
    kept = dropped = 0
    channels = set()
    writer = McapWriter(handle, chunk_size=CHUNK_SIZE_BYTES)
    started = False
    for record in scanner.records():
        if isinstance(record, Header):
            writer.start(record.profile, record.library)
            started = True
        elif isinstance(record, Schema):
            writer.add_schema(record.schema_id, record.name, record.encoding, record.data)
        elif isinstance(record, Channel):
            if record.channel_id not in channels:
                channels.add(record.channel_id)
                writer.add_channel(record.channel_id, record.schema_id, record.topic,
                                   record.message_encoding, record.metadata)
        elif isinstance(record, Metadata):
            writer.add_metadata(record.name, record.metadata)
        elif isinstance(record, MessageBatch):
            for k, (cid, seq, log, pub) in enumerate(zip(
                    record.channel.tolist(), record.sequence.tolist(),
                    record.log_time.tolist(), record.publish_time.tolist())):
                if cid in channels:
                    writer.add_message(cid, log, pub, record.payload(k), seq)
                    kept += 1
                else:
                    dropped += 1
    if not started:
        writer.start('', '')
    writer.finish()
    return {'messages': kept, 'dropped': dropped, 'channels': len(channels),
            'problem': scanner.problem, 'complete': scanner.complete,
            'crc_mismatch': scanner.crc_mismatch, 'started': started}


def main(argv=None) -> int:
    """Entry point of ``shimmy_repair``."""
    return run_tool(PROG, lambda: _main(build_parser().parse_args(argv)))


def _main(args) -> int:
    target = args.output or args.run.with_name(f'{args.run.stem}.repaired.mcap')
    if not args.force:
        probe = Scanner(args.run)
        for _ in probe.records():
            pass
        if probe.complete and probe.problem is None and not probe.crc_mismatch:
            print(f'{args.run} is finalised and intact: nothing to repair (--force rewrites it)')
            return 0
    result = repair(args.run, target)
    if result['dropped']:
        say(PROG, 'warning', f'{result["dropped"]} messages on undeclared channels were left out')
    cause = result['problem'] or ('its indexes did not match its data' if result['crc_mismatch']
                                  else 'it was intact')
    print(f'wrote {target}: {result["messages"]} messages on {result["channels"]} channels '
          f'from {args.run} ({cause})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
