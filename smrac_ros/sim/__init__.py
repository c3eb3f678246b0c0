"""In-process simulators over core + aircraft (no ROS)."""
