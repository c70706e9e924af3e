"""The ROS-free core: parameters, model, runway, integration, stability, MCAP I/O, analysis.

Nothing in this package imports rclpy or any ROS message package.
"""
