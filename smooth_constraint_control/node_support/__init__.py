"""ROS node support."""
