"""`deixis run ros2`: a ROS 2 node on rmw_zenoh's keys, without a ROS install."""
