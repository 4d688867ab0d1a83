"""ROS 2 nodes of alqg_ros: thin layers over alqg_ros.core."""
