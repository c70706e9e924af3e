"""The node's outputs: each period's messages from one prepared state, and the reports.

:class:`PeriodOutputs` owns the ``gear_states`` and ``tire_wrench`` (and ``/clock``)
publishers. The messages have a fixed layout, so each is encoded into a buffer made once
(:mod:`~shimmy_ros.core.formats.fixed_layout`: only the stamp and the numbers are written
per period), published as bytes (the very bytes recorded), and the values of both come from
one array the compiled period step fills. :class:`Reports` publishes what is not per
period: diagnostics and events (general codec; about once a second).
"""

from typing import Dict, Optional, Sequence, Tuple

from shimmy_ros.core.formats import fixed_layout
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.core.formats.mcap_io import Recorder
from shimmy_ros.core.run import stepper
from shimmy_ros.ros.interfaces import message_class, to_qos

_POSITION, _VELOCITY, _FORCE, _TORQUE = (stepper.POSITION, stepper.VELOCITY, stepper.FORCE,
                                         stepper.TORQUE)
#: The node's outputs by topic key (``clock`` only when the node is the time source).
OUTPUT_KEYS = ('gear_states', 'tire_wrench', 'clock', 'diagnostics', 'events')


def create_publishers(node, publish_clock: bool,
                      rig_keys: Tuple[str, ...] = ()) -> Dict[str, object]:
    """The node's publishers by topic key (``rig_keys``: the rig's enabled outputs)."""
    pubs = {}
    for key in OUTPUT_KEYS + tuple(rig_keys):
        if key == 'clock' and not publish_clock:
            continue
        topic = msgs.TOPICS[key]
        pubs[key] = node.create_publisher(message_class(topic.type_name), topic.name,
                                          to_qos(topic.qos))
    return pubs


class PeriodOutputs:
    """Publishes and records one period's messages (see the module docstring)."""

    def __init__(self, publishers: Dict[str, object], recorder: Recorder,
                 joint_names: Sequence[str] = msgs.JOINT_NAMES,
                 slices: Tuple[slice, ...] = (_POSITION, _VELOCITY, _FORCE, _TORQUE)):
        """``joint_names``, ``slices``: the session's gear_states joints and value layout."""
        self._states_pub = publishers['gear_states']
        self._wrench_pub = publishers['tire_wrench']
        # the rclpy publishers' raw publish, without the per-call type dispatch of publish()
        self._states = publishers['gear_states'].handle
        self._wrench = publishers['tire_wrench'].handle
        self._clock_pub = publishers.get('clock')
        self.names = {key: pub.topic_name for key, pub in publishers.items()}
        self._recorder = recorder
        self._js = fixed_layout.JointStateEncoder(names=tuple(joint_names))
        self._slices = slices
        self._ws = fixed_layout.WrenchEncoder()
        self._clk = fixed_layout.ClockEncoder()
        self._clock_name = self.names.get('clock')
        self._period_topics = (self.names['gear_states'], self.names['tire_wrench']) + (
            (self._clock_name,) if self._clock_name else ())
        self._rig = {key: (pub.topic_name, pub.handle) for key, pub in publishers.items()
                     if key in msgs.HIL_OUTPUT_KEYS}
        self._publishers = publishers
        #: the run's tf and markers (:class:`~shimmy_ros.ros.visual.Visualisation`), if any
        self.visual = None

    @property
    def has_clock(self) -> bool:
        """True when the node publishes /clock."""
        return self._clock_pub is not None

    def period(self, stamp_ns: int, values, rig: Sequence[Tuple[str, bytes]] = ()) -> None:
        """Publish and record one period's messages (the values are the stepper's).

        gear_states and tire_wrench, /clock when the node is the time source, then the
        rig's messages of the period (``rig``: (topic key, bytes), encoded by the core).
        """
        v = values.tolist()
        position, velocity, force, torque = self._slices
        states = bytes(self._js.encode_into(stamp_ns, v[position], v[velocity]))
        wrench = bytes(self._ws.encode_into(stamp_ns, v[force], v[torque]))
        self._states.publish_raw(states)
        self._wrench.publish_raw(wrench)
        topics = self._period_topics
        data = [states, wrench]
        if self._clock_pub is not None:
            clock = self._clk.encode(stamp_ns)
            self._clock_pub.publish(clock)
            data.append(clock)
        if self.visual is not None:
            tf = self.visual.period(stamp_ns, v[position], v[force][1])
            if tf is not None:
                topics = topics + (tf[0],)
                data.append(tf[1])
        if rig:
            names = []
            for key, payload in rig:
                name, handle = self._rig[key]
                handle.publish_raw(payload)
                names.append(name)
                data.append(payload)
            topics = topics + tuple(names)
        self._recorder.write_period(topics, stamp_ns, *data)

    def clock(self, stamp_ns: int) -> None:
        """Publish and record /clock at ``stamp_ns`` (when the node is the time source)."""
        data = self._clk.encode(stamp_ns)
        self._clock_pub.publish(data)
        self._recorder.write(self._clock_name, stamp_ns, data)

    def subscriber_count(self, key: str = 'gear_states') -> int:
        """Subscribers matched with gear_states (or with the output of topic key ``key``)."""
        return self._publishers[key].get_subscription_count()

    def wait_acked(self, timeout) -> None:
        """Wait until the reliable subscribers acknowledged everything published."""
        self._states_pub.wait_for_all_acked(timeout)
        self._wrench_pub.wait_for_all_acked(timeout)


class Reports:
    """Diagnostics and events: published with the general codec, and recorded."""

    def __init__(self, publishers: Dict[str, object], recorder: Recorder,
                 library: Optional[MessageLibrary] = None):
        library = library or MessageLibrary()
        self._pubs = {key: publishers[key] for key in ('diagnostics', 'events')}
        self._names = {key: pub.topic_name for key, pub in self._pubs.items()}
        self._codecs = {key: library.codec(msgs.TOPICS[key].type_name) for key in self._pubs}
        self._recorder = recorder

    def publish(self, key: str, message: dict, log_ns: Optional[int],
                record: bool = True) -> None:
        """Publish a diagnostics or events message and record it at ``log_ns``.

        ``log_ns`` None: the time base is not known yet (lockstep before the first /clock);
        the recorder keeps the message until it is.
        """
        data = self._codecs[key].encode(message)
        self._pubs[key].publish(data)
        if record:
            self._recorder.write(self._names[key], log_ns, data)
