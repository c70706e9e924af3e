"""shimmy_ros: nose-landing-gear shimmy dynamics for ROS 2.

The ROS-free core lives in :mod:`shimmy_ros.core`; the ROS 2 adapter in
:mod:`shimmy_ros.ros`; command-line tools in :mod:`shimmy_ros.tools`.
"""

__version__ = '0.1.0'
