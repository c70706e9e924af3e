"""The middleware settings the package's nodes start with (before ``rclpy.init``).

With Fast DDS, ROS 2 Jazzy's default middleware, the nodes load the shipped writer profile
``config/fastdds_profile.xml`` (see the file for what it sets and why) by naming it in
``FASTRTPS_DEFAULT_PROFILES_FILE`` for their own process. A user's own profile always wins:
nothing is changed when ``FASTRTPS_DEFAULT_PROFILES_FILE`` or
``FASTDDS_DEFAULT_PROFILES_FILE`` is set, when Fast DDS would load
``DEFAULT_FASTRTPS_PROFILES.xml`` from the working directory, when ``SKIP_DEFAULT_XML`` is
set, or when ``RMW_IMPLEMENTATION`` names another middleware.
"""

import os
from pathlib import Path
from typing import MutableMapping, Optional, Tuple

from shimmy_ros.core.errors import ShimmyError
from shimmy_ros.core.physics.parameters import shipped_file

PROFILE_FILE_NAME = 'fastdds_profile.xml'
#: Environment variables naming a profiles file (Fast DDS 2.x, 3.x).
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
#: The profiles file Fast DDS loads from the working directory by itself.
CWD_PROFILE_FILES = ('DEFAULT_FASTRTPS_PROFILES.xml', 'DEFAULT_FASTDDS_PROFILES.xml')
FAST_DDS = ('rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')


def use_shipped_profile(environ: MutableMapping[str, str] = os.environ,
                        cwd: Optional[Path] = None) -> Tuple[Optional[Path], str]:
    """Name the shipped Fast DDS profile in ``environ`` where nothing else is configured.

    Returns (the profile now in use or None, why), for the node's log.
    """
    rmw = environ.get('RMW_IMPLEMENTATION') or FAST_DDS[0]
    if rmw not in FAST_DDS:
        return None, f'RMW_IMPLEMENTATION is {rmw}'
    for name in PROFILE_VARIABLES:
        if environ.get(name):
            return None, f'{name} names {environ[name]}'
    if environ.get('SKIP_DEFAULT_XML'):
        return None, 'SKIP_DEFAULT_XML is set'
    folder = Path.cwd() if cwd is None else Path(cwd)
    for name in CWD_PROFILE_FILES:
        if (folder / name).is_file():
            return None, f'{folder / name} is loaded by Fast DDS'
    try:
        path = shipped_file(PROFILE_FILE_NAME)
    except ShimmyError as exc:
        return None, str(exc)
    environ[PROFILE_VARIABLES[0]] = str(path)
    return path, 'shipped writer profile'
