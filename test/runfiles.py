"""Run files for tests: a node-like recording made offline, rewriting, record offsets, rosbag2."""

from pathlib import Path
import struct
from typing import Callable, List, Optional

from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
import yaml

from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.formats.mcap_io import RunWriter
from shimmy_ros.core.formats.mcap_read import (
    Channel, Header, MAGIC, MessageBatch, Metadata, Scanner, Schema)
from shimmy_ros.core.formats.mcap_write import McapWriter
from shimmy_ros.core.physics import runway
from shimmy_ros.core.physics.parameters import load_parameters
from shimmy_ros.core.run.replay import OFFLINE_TOPICS, run_metadata, RunEngine, TimedInput
from shimmy_ros.core.run.session import GearSession, SpeedSchedule
from shimmy_ros.core.run.settings import defaults

LIBRARY = MessageLibrary()
#: A wall-clock-like epoch, as a real-time node's recording has (2026-01-01).
EPOCH_NS = 1_767_225_600 * 1_000_000_000
MALFORMED_VELOCITY = b'\x00\x01\x00\x00\x07\x00\x00\x00'


def recorded_inputs(epoch_ns: int = EPOCH_NS) -> List[TimedInput]:
    """The inputs a node might have received: speeds, a malformed one, a profile, events."""
    tw, ev, path = (LIBRARY.codec(t) for t in (msgs.TWIST_STAMPED, msgs.STRING, msgs.PATH))
    at = [epoch_ns + int(s * 1e9) for s in (0.3, 0.3, 0.55, 0.8, 1.05, 1.3, 1.6)]
    bump = runway.cosine_bump(0.02, 0.5, 12.0)
    return [TimedInput(at[0], 1, 'velocity', tw.encode(msgs.twist(0, 14.0))),
            TimedInput(at[1], 2, 'velocity', MALFORMED_VELOCITY),
            TimedInput(at[2], 3, 'events', ev.encode(msgs.event('disturb', psi_rad=0.004))),
            TimedInput(at[3], 4, 'runway_profile',
                       path.encode(msgs.path_from_profile(0, bump))),
            TimedInput(at[4], 5, 'velocity', tw.encode(msgs.twist(0, float('nan')))),
            TimedInput(at[5], 6, 'events', ev.encode(msgs.event(
                'parameters', changes={'gear.torsional_damping_nm_s_per_rad': 5.0}))),
            TimedInput(at[6], 7, 'velocity', tw.encode(msgs.twist(0, 19.0)))]


def make_run(path: Path, seconds: float = 2.0, rate_hz: float = 200.0, epoch_ns: int = EPOCH_NS,
             inputs: Optional[List[TimedInput]] = None, profile=None, node_changes=None,
             by_period: bool = False, flush_clock: str = 'log', gear=None) -> Path:
    """A run file with a node recording's channels and inputs, made without ROS."""
    node = defaults()
    node.update({'publish_rate_hz': rate_hz, 'velocity.constant_m_s': 12.0})
    node.update(node_changes or {})
    steps = int(round(1.0 / (rate_hz * node['model_step_s'])))
    session = GearSession(gear or load_parameters(), SpeedSchedule.from_settings(node),
                          profile or runway.from_settings(node), node['model_step_s'], steps,
                          node['initial_disturbance_rad'])
    writer = RunWriter(path, run_metadata(session, node, epoch_ns, OFFLINE_TOPICS, 'realtime'),
                       LIBRARY, exclusive_suffix=False, flush_clock=flush_clock)
    engine = RunEngine(session, node, epoch_ns, writer, OFFLINE_TOPICS, LIBRARY)
    n = int(round(seconds * rate_hz))
    items = recorded_inputs(epoch_ns) if inputs is None else inputs
    if by_period:
        engine.run_by_period(n, items)
    else:
        engine.run(n, items)
    writer.close()
    return path


def rewrite(source: Path, target: Path,
            metadata: Optional[Callable[[str, dict], Optional[dict]]] = None,
            message: Optional[Callable[[int, int, int, int, bytes], Optional[tuple]]] = None
            ) -> Path:
    """Copy a run file record by record, changing metadata records or messages on the way.

    ``metadata(name, values)`` returns the new values (None drops the record);
    ``message(channel, sequence, log, publish, data)`` returns the new tuple or None.
    """
    with open(target, 'xb') as handle:
        writer = McapWriter(handle)
        for record in Scanner(source).records():
            if isinstance(record, Header):
                writer.start(record.profile, record.library)
            elif isinstance(record, Schema):
                writer.add_schema(record.schema_id, record.name, record.encoding, record.data)
            elif isinstance(record, Channel):
                writer.add_channel(record.channel_id, record.schema_id, record.topic,
                                   record.message_encoding, record.metadata)
            elif isinstance(record, Metadata):
                values = dict(record.metadata)
                if metadata is not None:
                    values = metadata(record.name, values)
                if values is not None:
                    writer.add_metadata(record.name, values)
            elif isinstance(record, MessageBatch):
                for k, fields in enumerate(zip(record.channel.tolist(), record.sequence.tolist(),
                                               record.log_time.tolist(),
                                               record.publish_time.tolist())):
                    item = (*fields, record.payload(k))
                    if message is not None:
                        item = message(*item)
                    if item is not None:
                        cid, seq, log, pub, data = item
                        writer.add_message(cid, log, pub, data, seq)
        writer.finish()
    return target


def record_offsets(path: Path) -> List[int]:
    """Byte offsets of every top-level record of an MCAP file (and of its closing magic)."""
    data = Path(path).read_bytes()
    pos = len(MAGIC)
    out = []
    while pos + 9 <= len(data) - len(MAGIC):
        out.append(pos)
        op, length = struct.unpack_from('<BQ', data, pos)
        pos += 9 + length
    out.append(pos)
    return out


def check_rosbag2_record(path: Path) -> list:
    """Assert that a run file's last rosbag2 metadata record is its MCAP summary; its records.

    What ``ros2 bag info`` reads: version 9, storage mcap, a distro; the message count, start,
    duration, file and per-topic counts of the summary; per topic its type hash (RIHS01), CDR
    and an offered QoS. rosbags' strict reader finds the same topics and every message.
    Returns every rosbag2 record of the file, in order.
    """
    with open(path, 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        records = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
    assert records, f'{path.name} has no rosbag2 metadata record'
    bag = yaml.safe_load(records[-1].metadata['serialized_metadata'])
    stats = summary.statistics
    assert bag['version'] == 9 and bag['storage_identifier'] == 'mcap' and bag['ros_distro']
    assert bag['message_count'] == stats.message_count > 0
    assert bag['starting_time']['nanoseconds_since_epoch'] == stats.message_start_time
    assert bag['duration']['nanoseconds'] == stats.message_end_time - stats.message_start_time
    assert bag['relative_file_paths'] == [path.name] and bag['files'][0]['path'] == path.name
    by_topic = {c.topic: stats.channel_message_counts.get(c.id, 0)
                for c in summary.channels.values()}
    assert {t['topic_metadata']['name']: t['message_count']
            for t in bag['topics_with_message_count']} == by_topic
    for topic in bag['topics_with_message_count']:
        meta = topic['topic_metadata']
        assert meta['serialization_format'] == 'cdr'
        assert meta['type_description_hash'].startswith('RIHS01_')
        qos = meta['offered_qos_profiles'][0]
        assert qos['reliability'] in ('reliable', 'best_effort')
        assert qos['durability'] in ('volatile', 'transient_local')
    with AnyReader([path]) as reader:                 # an independent, strict reader
        assert {c.topic for c in reader.connections} == set(by_topic)
        assert sum(1 for _ in reader.messages()) == stats.message_count
    return records
