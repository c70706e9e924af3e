"""The shipped Fast DDS writer profile: named only where the user configured nothing.

Fast DDS of this installation reads it without complaint, and reports a broken one.
"""

import os
from pathlib import Path
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from conftest import REPO
from shimmy_ros.ros import middleware

NS = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'


def test_the_shipped_profile_is_named_when_nothing_is_configured(tmp_path):
    environ = {}
    path, why = middleware.use_shipped_profile(environ, cwd=tmp_path)
    assert path == REPO / 'config' / middleware.PROFILE_FILE_NAME and path.is_file()
    assert environ == {'FASTRTPS_DEFAULT_PROFILES_FILE': str(path)}
    assert why == 'shipped writer profile'
    environ = {'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'}
    assert middleware.use_shipped_profile(environ, cwd=tmp_path)[0] == path


def test_the_profile_sets_only_a_5_ms_nack_suppression_on_the_default_writer():
    root = ET.parse(REPO / 'config' / middleware.PROFILE_FILE_NAME).getroot()
    writers = root.findall(f'{NS}data_writer')
    assert len(writers) == 1 and writers[0].get('is_default_profile') == 'true'
    assert len(root) == 1                                   # no participant, no reader
    (times,) = list(writers[0])
    assert times.tag == f'{NS}times' and [c.tag for c in times] == [
        f'{NS}nackSupressionDuration']
    duration = times.find(f'{NS}nackSupressionDuration')
    assert (int(duration.find(f'{NS}sec').text), int(duration.find(f'{NS}nanosec').text)) == (
        0, 5_000_000)


@pytest.mark.parametrize('environ, reason', [
    ({'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}, 'FASTRTPS_DEFAULT_PROFILES_FILE'),
    ({'FASTDDS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'}, 'FASTDDS_DEFAULT_PROFILES_FILE'),
    ({'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}, 'rmw_cyclonedds_cpp'),
    ({'SKIP_DEFAULT_XML': '1'}, 'SKIP_DEFAULT_XML'),
])
def test_a_users_configuration_is_left_alone(environ, reason, tmp_path):
    before = dict(environ)
    path, why = middleware.use_shipped_profile(environ, cwd=tmp_path)
    assert path is None and reason in why and environ == before


def test_a_profile_in_the_working_directory_is_left_to_fast_dds(tmp_path):
    (tmp_path / 'DEFAULT_FASTRTPS_PROFILES.xml').write_text('<profiles/>')
    environ = {}
    path, why = middleware.use_shipped_profile(environ, cwd=tmp_path)
    assert path is None and 'DEFAULT_FASTRTPS_PROFILES.xml' in why and environ == {}


_PUBLISH = """
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('profile_check')
pub = node.create_publisher(JointState, 'profile_check',
                            QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE))
pub.publish(JointState())
node.destroy_node()
rclpy.shutdown()
print('published')
"""


def _publish_with(profile: Path, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(profile), PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, '-c', _PUBLISH], env=env, cwd=cwd, timeout=60,
                          capture_output=True, text=True)


def test_fast_dds_reads_the_shipped_profile_and_reports_a_broken_one(tmp_path):
    shipped = _publish_with(REPO / 'config' / middleware.PROFILE_FILE_NAME, tmp_path)
    assert shipped.returncode == 0 and 'published' in shipped.stdout
    assert 'XMLPARSER' not in shipped.stdout + shipped.stderr, shipped.stdout + shipped.stderr
    broken = tmp_path / 'broken.xml'
    broken.write_text((REPO / 'config' / middleware.PROFILE_FILE_NAME).read_text()
                      .replace('nackSupressionDuration', 'nackSuppressionDurationX'))
    reported = _publish_with(broken, tmp_path)
    assert 'XMLPARSER' in reported.stdout + reported.stderr, reported.stdout + reported.stderr
