"""Topic names and their contract, shared by every node of the suite (no ROS imports).

A bridge to another simulator (or a robot driver) that keeps this contract drives mic_node
unchanged. The laws of our simulated world (the grasp spring-damper, the wall's penalty,
effort clipping and the actuator, the 1-DOF chain) are written out in docs/bridge_contract.md;
this docstring is what goes on the wire. Units SI; vectors in the world frame
(``WORLD_FRAME``) unless said otherwise; a wrench is (force [N], moment [N m]).

| topic                                | type                          | contract |
|--------------------------------------|-------------------------------|----------|
| /clock                               | rosgraph_msgs/Clock           | sim time, one message per control tick (every ``clock_period_ticks``), the tick's sensor stamp; mic_node's lockstep ticks go by the sensor stamps, not by /clock |
| /joint_states                        | sensor_msgs/JointState        | all arms, names "<arm>_<joint>" (arm order, each arm in its scenario joint order; mic_node accepts any order and extra joints); position [rad or m] and velocity [rad/s or m/s] at the sample instant; effort [N m or N] = what the actuator applied during the last physics step before the sample: the *previous* tick's command after the bridge's clipping to the effort limits, plus the arm's gravity torque for ``robot_compensates_gravity`` arms, through the actuator filter (0 at tick 0). Not the command answering this tick; mic_node does not read it. header.stamp = sim time of the sample |
| /<arm>/ft_sensor/wrench              | geometry_msgs/WrenchStamped   | the wrench the end-effector applies ON the object (minus the one the object applies on the arm), force at the object's grasp point p + R r_g (not at the tool point), moment a pure couple, expressed in header.frame_id ("world") [N, N m]; value at the sample instant (compliant grasps: the spring-damper evaluated at the sampled state; rigid: the constraint force of the last physics step, see docs/bridge_contract.md); sensor noise and bias added. "" is accepted as "world", any other frame_id is refused. An arm with a wrist sensor (scenario ``arms[].ft_sensor``) publishes instead what that sensor measures, in its own frame (below) |
| /object/odom                         | nav_msgs/Odometry             | pose of the object's centre of mass in header.frame_id ("world"), quaternion (x, y, z, w) with w >= 0; twist in child_frame_id ("object", body frame) as ROS specifies: R^T v of the centre of mass and R^T w; at the sample instant |
| /sim/contact_wrench                  | geometry_msgs/WrenchStamped   | ground truth: the obstacle's contact wrench ON the object, moment about its centre of mass, world frame [N, N m]. On the dual-arm plant the MEAN over the period's physics steps that led to the sample (each step's wrench as it was applied), not its value at the sample instant; on the 1-DOF chain plant its value at the sample instant. No noise. An input of mic_node only with ``estimator: exact`` (dual_arm_box's), and then required: a tick waits for it |
| /sim/status                          | mic_msgs/SimStatus            | bridge health: watchdog, command counts, real-time jitter |
| /sim/sensors                         | mic_msgs/SimSensors           | the four sensor topics above of one tick in one message, published first (lockstep fast path: mic_node sensor_input:=sim_sensors) |
| /<arm>/effort_controller/commands    | std_msgs/Float64MultiArray    | joint efforts in the arm's joint order (ros2_control JointGroupEffortController) |
| /mic/effort_command                  | mic_msgs/EffortCommand        | the same efforts for all arms, stamped with the /joint_states stamp they answer (lockstep) |
| /mic/state                           | mic_msgs/MicState             | controller diagnostics per tick |
| /mic/object_reference                | mic_msgs/ObjectReference      | replaces the scenario's object trajectory live |

**A wrist force/torque sensor in its own frame** (``arms[].ft_sensor``, config/scenarios/README.md):
/<arm>/ft_sensor/wrench then carries header.frame_id = the sensor frame's name
(``ft_sensor.name``), and the wrench that the **tool side applies on the flange side** (the
tool: everything between the sensor and the grasp), referred to the sensor frame's origin o
and expressed in the sensor frame S [N, N m], as a real wrist sensor reports it. With R_S
(world from S), the wrench (f, n) the end-effector applies on the object (the contract
above; its reaction acts on the tool at the end-effector point e), the tool's mass m, centre
of mass c (from o, in S), inertia I_c (about c, in S), g, and the tool's motion (a_c of its
centre of mass, w, al; world):

    R_S f_S = m (g - a_c) - f
    R_S n_S = r_c x m (g - a_c) - (I al + w x I w) - ((e - o) x f + n)
    r_c = R_S c,  I = R_S I_c R_S^T

plus the sensor's constant bias ``ft_sensor.bias`` and ``sensors``' wrench noise (both in S).
So a tool hanging free reads its weight, m R_S^T g. sim_node takes the tool's motion from the
sensor link's state, differenced over the control period; the tool is a load the sensor sees,
not a body of the simulation. mic_node refuses any other frame_id on that topic (naming it,
once per cause) and maps the reading back to (f, n) at e through its own model: the sensor
frame added to the arm's Pinocchio model under its name, forward kinematics at the tick's
measured q (no tf2); the bias subtracted, the tool's gravity removed, its inertial wrench too
with ``ft_sensor.remove_inertia`` (``mic_controller.core.ft_sensor``).

A tick, as sim_node keeps it (``mic_sim_bridge.rules.loops``, ``sim_node.py``):

- **Stamps.** Tick k's sensors are the state at sim time t_k = k T (T = 1 / control_rate_hz):
  every sensor message of the tick (all of /sim/sensors' parts, the separate topics, /clock)
  carries header.stamp = t_k exactly. mic_node ticks once every input holds its sample of
  that one stamp, so the stamps must be equal, not merely close.
- **Order.** /sim/sensors, then /clock (when due), /joint_states, the wrist wrenches (arm
  order), /object/odom, /sim/contact_wrench. (sim_node's ``separate_after_command``, lockstep
  only: everything after /sim/sensors goes out once the tick's command came.) /sim/status every
  ``status_period_ticks`` after a step, stamped with the new tick's time, before its sensors.
- **Lockstep.** After tick k's sensors the world waits. The command that answers them is an
  EffortCommand stamped t_k naming every arm (once one stamped command has come, only stamps
  count), or, before any, one Float64MultiArray per arm received after the sensors went out.
  Then the world steps one control period, t_k -> t_{k+1}, with that command held (zero
  sim-time latency: the command computed from the state at t_k acts from t_k on), and
  publishes tick k+1. A command of another stamp is still taken as the held effort but does
  not answer the tick.
- **Tick 0** (the handshake): the world does not move before the first answer; tick 0's
  sensors are re-sent (the same bytes, stamp 0, the same noise) every 0.5 s of wall time until
  it comes. mic_node answers a re-sent stamp with its last command, unchanged.
- **Watchdog** (lockstep, after the first answer): no answer within ``lockstep_timeout_s`` of
  wall time (scenario ``watchdog``, 2 s by default) since the sensors went out: the tick is
  stepped with the hold efforts (``damping`` or ``gravity``) instead, and so is every further
  tick, one per control period of wall time, until an answer comes. Real time: the latest
  commands are held, the hold after ``command_timeout_s`` without one.
- **Efforts taken.** A command is refused whole (the last good one held, counted, logged once
  a second per cause) when it has the wrong length, a non-finite value, an unknown joint, or
  names an arm only in part; otherwise each joint is clipped to +-its limit (scenario
  ``effort_limits``, else the URDF's; <= 0: none), counted as clipped, and taken.
- **QoS.** Reliable, keep-last 100, volatile (mic_node subscribes reliable: a best-effort
  publisher does not match); /sim/status transient local, depth 10.
"""

from __future__ import annotations

CLOCK = "/clock"  # sim time of the tick (= its sensor stamp), every clock_period_ticks
# Positions, velocities at the sample instant; effort: applied in the last physics step.
JOINT_STATES = "/joint_states"
# COM pose (world) and body-frame twist (child_frame_id "object") at the sample instant.
OBJECT_ODOM = "/object/odom"
# Ground truth on the object at its COM, world; dual-arm plant: mean over the period's steps.
CONTACT_WRENCH = "/sim/contact_wrench"
SIM_STATUS = "/sim/status"  # transient local, depth 10
SIM_SENSORS = "/sim/sensors"  # published first in every tick; all parts share one stamp
# Stamped with the /joint_states stamp it answers; lockstep steps on it.
EFFORT_COMMAND = "/mic/effort_command"
MIC_STATE = "/mic/state"
OBJECT_REFERENCE = "/mic/object_reference"

WORLD_FRAME = "world"  # frame_id of the wrenches and of the odometry's pose ("" accepted too)
# (a wrist sensor's wrench: frame_id = its ft_sensor.name, the sensor frame)
OBJECT_FRAME = "object"  # child_frame_id of /object/odom: the twist is in the body frame


def ft_wrench(arm: str) -> str:
    """The wrist force/torque sensor topic of ``arm``: the wrench the end-effector applies on
    the object, at the grasp point, world frame, at the sample instant."""
    return f"/{arm}/ft_sensor/wrench"


def effort_commands(arm: str) -> str:
    """The per-arm effort command topic of ``arm`` (ros2_control's JointGroupEffortController)."""
    return f"/{arm}/effort_controller/commands"


def joint_state_name(arm: str, joint: str) -> str:
    """The name of ``joint`` of ``arm`` on /joint_states."""
    return f"{arm}_{joint}"
