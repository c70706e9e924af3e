<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>shimmy_ros</name>
  <version>0.1.0</version>
  <description>
    Real-time 5-DOF nose-landing-gear shimmy simulation (shimmy angle, lateral bending, tire and
    strut vertical motion, tire lateral deflection, gyroscopic couples) for ROS 2, with stability
    analysis, MCAP recording, replay and offline analysis.
  </description>
  <maintainer email="shimmy_ros@example.com">shimmy_ros developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <!-- /tf, /tf_static and ~/markers (tf.enabled, markers.enabled) -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- only for launch/closed_loop.launch.py (ros2 launch); the nodes do not need them -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- MCAP chunks (the run-file writer and readers) -->
  <exec_depend>python3-zstandard</exec_depend>
  <!-- the -pip keys are not in rosdistro (numba is, but not for Ubuntu noble): they are
       defined in this package's rosdep.yaml -->
  <exec_depend>python3-numba-pip</exec_depend>
  <exec_depend>python3-dask-distributed-pip</exec_depend>
  <exec_depend>python3-pyarrow-pip</exec_depend>
  <!-- the live view: a Foxglove WebSocket server (docs/live_view.md) -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <exec_depend>python3-salib-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-mcap-pip</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>python3-mcap-ros2-support-pip</test_depend>
  <test_depend>python3-websockets-pip</test_depend>
  <test_depend>python3-yourdfpy-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
    <rosdoc2>rosdoc2.yaml</rosdoc2>
  </export>
</package>
