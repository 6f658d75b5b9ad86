# What the robot should do (deixis/{cell}/robot/command), positions in header.frame_id
# (the workplane frame, metres).
std_msgs/Header header
string task_id
# pick, place or give
string action
string target_id
string target_name
# the strategy whose selection it carries (gesture-pick, speech-object, ...)
string strategy
geometry_msgs/Point position
# give: where to hand the object over; false when there is none
bool has_handover
geometry_msgs/Point handover
