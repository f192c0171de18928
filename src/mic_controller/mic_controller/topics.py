"""Topic names and their contract, shared by every node of the suite (no ROS imports).

| topic                                | type                          | contract |
|--------------------------------------|-------------------------------|----------|
| /clock                               | rosgraph_msgs/Clock           | sim time, one message per control tick |
| /joint_states                        | sensor_msgs/JointState        | all arms, names "<arm>_<joint>"; position [rad or m], velocity, effort = the effort the actuator applies after its dynamics [N m or N]; header.stamp = sim time of the sample |
| /<arm>/ft_sensor/wrench              | geometry_msgs/WrenchStamped   | the wrench the end-effector applies ON the object, at the grasp point, expressed in header.frame_id ("world") [N, N m] |
| /object/odom                         | nav_msgs/Odometry             | pose of the object's centre of mass in header.frame_id ("world"); twist in child_frame_id ("object", body frame) as ROS specifies |
| /sim/contact_wrench                  | geometry_msgs/WrenchStamped   | ground truth: the obstacle's contact wrench ON the object, referred to its centre of mass, world frame |
| /sim/status                          | mic_msgs/SimStatus            | bridge health: watchdog, command counts, real-time jitter |
| /sim/sensors                         | mic_msgs/SimSensors           | the four sensor topics above of one tick in one message, published first (lockstep fast path: mic_node sensor_input:=sim_sensors) |
| /<arm>/effort_controller/commands    | std_msgs/Float64MultiArray    | joint efforts in the arm's joint order (ros2_control JointGroupEffortController) |
| /mic/effort_command                  | mic_msgs/EffortCommand        | the same efforts for all arms, stamped with the /joint_states stamp they answer (lockstep) |
| /mic/state                           | mic_msgs/MicState             | controller diagnostics per tick |
| /mic/object_reference                | mic_msgs/ObjectReference      | replaces the scenario's object trajectory live |
"""

from __future__ import annotations

CLOCK = "/clock"
JOINT_STATES = "/joint_states"
OBJECT_ODOM = "/object/odom"
CONTACT_WRENCH = "/sim/contact_wrench"
SIM_STATUS = "/sim/status"
SIM_SENSORS = "/sim/sensors"
EFFORT_COMMAND = "/mic/effort_command"
MIC_STATE = "/mic/state"
OBJECT_REFERENCE = "/mic/object_reference"

WORLD_FRAME = "world"
OBJECT_FRAME = "object"


def ft_wrench(arm: str) -> str:
    """The wrist force/torque sensor topic of ``arm``."""
    return f"/{arm}/ft_sensor/wrench"


def effort_commands(arm: str) -> str:
    """The per-arm effort command topic of ``arm`` (ros2_control's JointGroupEffortController)."""
    return f"/{arm}/effort_controller/commands"


def joint_state_name(arm: str, joint: str) -> str:
    """The name of ``joint`` of ``arm`` on /joint_states."""
    return f"{arm}_{joint}"
