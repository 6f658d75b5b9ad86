# A task started from ROS 2 (the task topic), as the orchestrator's action reports it.
std_msgs/Header header
string goal_id
# pick, place or give
string task
# the words that started it
string text
# ACCEPTED, EXECUTING, SUCCEEDED, ABORTED, CANCELED, REJECTED or LOST
string status
string reason
string target_id
string target_name
string strategy
# the selected position in header.frame_id (the workplane frame, metres); valid when has_position
bool has_position
geometry_msgs/Point position
