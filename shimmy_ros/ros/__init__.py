"""The ROS 2 layer: the gear_sim node and its parameter declarations."""
