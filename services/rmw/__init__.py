"""rmw_zenoh's wire on Zenoh without ROS or rosbags: names, attachments, point CDR, and the
liveliness and publishers of a ROS 2 node, for any deixis service that is one."""
