"""The rig around the gear: actuator, sensors and a shimmy damper (no ROS)."""
