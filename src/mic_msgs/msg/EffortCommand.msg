# Joint efforts of one tick for all arms, stamped with the sensor time they answer.
# Published by mic_node on /mic/effort_command beside the per-arm
# std_msgs/Float64MultiArray topics (which carry no header), so that a lockstep bridge
# knows which tick a command belongs to.
#
# header.stamp: the sensor stamp (from /joint_states) this command was computed from [s]
std_msgs/Header header

# Joint names, prefixed per arm (e.g. "left_joint_1"), in the order of effort.
string[] joint_names

# Commanded joint efforts after saturation [N m] for revolute, [N] for prismatic joints.
float64[] effort
