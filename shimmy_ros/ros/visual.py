"""gear_sim's visualisation outputs: /robot_description, /tf_static, /tf and ~/markers.

The bytes come from the core (:class:`~shimmy_ros.core.geometry.tf.RunTf`,
:class:`~shimmy_ros.core.geometry.markers.MarkerMaker`); this module publishes and records
them. /robot_description is published at start (transient local: late joiners get it),
/tf_static with the first period (stamped with it), /tf with every period due at
``tf.rate_hz``, all recorded at the period's stamp. When ``tf2_msgs`` has no type support
here (a pip environment where scripts/build_tf2_msgs.py did not run), /tf and /tf_static are
recorded but not published, and the start says so once.
"""

from typing import Dict, Optional, Tuple

from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.geometry.markers import MarkerMaker
from shimmy_ros.core.geometry.tf import geometry_or_reason, RunTf
from shimmy_ros.ros.interfaces import message_class, to_qos


def _importable(type_name: str) -> bool:
    """True when the message class of ``type_name`` imports with a type support."""
    try:
        cls = message_class(type_name)
        cls.__class__.__import_type_support__()
        return cls.__class__._TYPE_SUPPORT is not None
    except (ImportError, AttributeError):
        return False


class Visualisation:
    """Publishes and records the run's tf and markers (see the module docstring)."""

    def __init__(self, node, session, settings: Dict, recorder, library, log):
        self.recorder = recorder
        self.names: Dict[str, str] = {}
        self.tf: Optional[RunTf] = None
        self._pubs = {}
        gear, reason = geometry_or_reason(session.params)
        drawable = gear is not None
        if (settings['tf.enabled'] or settings['markers.enabled']) and not drawable:
            log.warning(f'{reason}: no /robot_description, /tf or markers')
        if settings['tf.enabled'] and drawable:
            extra = [(msgs.IMU_FRAME, settings['sensors.imu.frame_id'])]
            self.tf = RunTf(session.params, session.period_s, settings['tf.rate_hz'], library,
                            extra)
            self._pubs['robot_description'] = node.create_publisher(
                message_class(msgs.STRING), msgs.TOPICS['robot_description'].name,
                to_qos(msgs.TOPICS['robot_description'].qos))
            tf_ok = _importable(msgs.TF_MESSAGE)
            if not tf_ok:
                log.warning(f'{msgs.TF_MESSAGE} has no type support here: /tf and /tf_static '
                            f'are recorded but not published (build it: python '
                            f'scripts/build_tf2_msgs.py)')
            for key in ('tf_static', 'tf'):
                topic = msgs.TOPICS[key]
                self._pubs[key] = node.create_publisher(
                    message_class(topic.type_name), topic.name, to_qos(topic.qos)) \
                    if tf_ok else None
            self._pubs['robot_description'].publish(self.tf.description)
        self.markers: Optional[MarkerMaker] = None
        if settings['markers.enabled'] and drawable:
            source = self.tf if self.tf is not None else RunTf(
                session.params, session.period_s, 0.0, library)
            self.markers = MarkerMaker(source.gear, source.wheel_radius_m,
                                       settings['markers.force_scale_m_per_n'],
                                       settings['markers.trace_points'], library)
            self._markers_every = max(1, int(round(1.0 / (settings['markers.rate_hz']
                                                          * session.period_s))))
            self._pubs['markers'] = node.create_publisher(
                message_class(msgs.MARKER_ARRAY), msgs.TOPICS['markers'].name,
                to_qos(msgs.TOPICS['markers'].qos))
        for key, pub in self._pubs.items():
            self.names[key] = (pub.topic_name if pub is not None else msgs.TOPICS[key].name)
        self._tf_handle = self._pubs['tf'].handle if self._pubs.get('tf') else None
        self._session = session
        self._index = 0

    def recorded(self) -> Dict[str, Tuple[str, msgs.Qos]]:
        """The recorded topics: {name: (type, QoS)} (markers are not recorded)."""
        return {self.names[key]: (msgs.TOPICS[key].type_name, msgs.TOPICS[key].qos)
                for key in msgs.TF_KEYS if key in self.names}

    def write_statics(self, log_ns: int) -> None:
        """Record /robot_description and /tf_static (at a new file's start, once known)."""
        if self.tf is not None and self.tf.static is not None:
            self.recorder.write(self.names['robot_description'], log_ns, self.tf.description)
            self.recorder.write(self.names['tf_static'], log_ns, self.tf.static)

    def period(self, stamp_ns: int, positions, force_y: float) -> Optional[Tuple[str, bytes]]:
        """Publish this period's visual messages; (topic, /tf bytes) for the period's record."""
        self._index += 1
        out = None
        if self.tf is not None:
            for key, data in self.tf.messages(stamp_ns, positions):
                if key == 'tf':
                    if self._tf_handle is not None:
                        self._tf_handle.publish_raw(data)
                    out = (self.names['tf'], data)
                    continue
                if key == 'tf_static' and self._pubs['tf_static'] is not None:
                    self._pubs['tf_static'].publish(data)
                self.recorder.write(self.names[key], stamp_ns, data)
        if self.markers is not None and (self._index - 1) % self._markers_every == 0:
            profile = self._session.sim.profile
            self._pubs['markers'].publish(self.markers.encode(
                stamp_ns, positions, force_y, profile.distance_m, profile.elevation_m))
        return out
