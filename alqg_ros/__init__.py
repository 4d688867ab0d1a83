"""Indirect adaptive LQG control of a differential-drive robot's wheels, in ROS 2 Jazzy."""
