"""
Pure numerical core of alqg_ros: numpy and scipy only, no ROS import.

The offline simulation and the ROS nodes call the same step functions from here, so a lockstep
ROS run and an offline run agree to the last digit.
"""
