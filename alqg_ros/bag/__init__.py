"""rosbag2-compatible MCAP bags: writing and reading."""
