"""Recording: the rosbag2 MCAP format (writer, reader, ROS 2 schemas) and the recorder node."""
