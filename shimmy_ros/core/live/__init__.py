"""A live view without ROS: a Foxglove WebSocket server streaming a run's CDR messages."""
