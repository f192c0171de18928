# Desired motion of the manipulated object (the paper's x_des and its derivatives).
# Published on /mic/object_reference; replaces the scenario's trajectory in mic_node
# from the moment it arrives.
#
# header.stamp:    the time at which this reference holds [s] (sim time in simulation)
# header.frame_id: the world frame the pose and twist are expressed in
std_msgs/Header header

# Desired pose of the object's centre of mass in the world frame:
# position [m], orientation as a unit quaternion (x, y, z, w).
geometry_msgs/Pose pose

# Desired twist of the object, world frame: linear velocity of the centre of mass [m/s],
# angular velocity [rad/s] (world-frame angular velocity, not Euler rates).
geometry_msgs/Twist twist

# Desired acceleration of the object, world frame: linear [m/s^2], angular [rad/s^2].
geometry_msgs/Accel accel
