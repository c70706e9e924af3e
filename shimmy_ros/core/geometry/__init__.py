"""The gear as a kinematic tree: links, joints, forward kinematics and its URDF (no ROS)."""
