# One control tick of the simulation bridge's sensors in one message (/sim/sensors).
#
# The bridge publishes it first in every tick, then the same values on their own topics
# (/joint_states, /<arm>/ft_sensor/wrench, /object/odom, /sim/contact_wrench), which stay
# the interface that real hardware offers and that recordings are analysed from. A
# controller in lockstep with the bridge reads this one message instead of 3 + n_arms:
# in a 1 kHz loop through DDS every message per tick costs both ends ~0.05-0.1 ms. mic_node
# reads it with `sensor_input:=sim_sensors` (mic_run sets it).
#
# Every part keeps the contract of its own topic (mic_controller/topics.py), stamps and
# frames included; the bridge stamps all of them with the same sim time.

# = /joint_states: every arm's joints, names "<arm>_<joint>"
sensor_msgs/JointState joint_states

# The arms of wrist_wrenches, in that order.
string[] arm_names

# = /<arm>/ft_sensor/wrench, one per arm: the wrench its end-effector applies ON the
# object, at the grasp point, in header.frame_id ("world") [N, N m]
geometry_msgs/WrenchStamped[] wrist_wrenches

# = /object/odom: the object's pose (world) and twist (child_frame_id, body frame)
nav_msgs/Odometry object_odom

# = /sim/contact_wrench: ground truth, the obstacle's wrench ON the object at its centre
# of mass, world frame [N, N m]
geometry_msgs/WrenchStamped contact_wrench
