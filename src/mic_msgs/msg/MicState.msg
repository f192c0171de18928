# Per-tick diagnostics of the cooperative-manipulation controller (/mic/state).
# All vectors are in the world frame unless said otherwise. Errors are e = desired - measured.

# Status bits (field `status`).
uint32 STATUS_OK = 0
uint32 STATUS_STALE_SENSORS = 1           # a sensor topic is older than its timeout: safe output
uint32 STATUS_INPUT_REJECTED = 2          # a non-finite or malformed input sample was refused
uint32 STATUS_EFFORT_SATURATED = 4        # at least one joint effort was clipped to its limit
uint32 STATUS_GRASP_REGULARIZED = 8       # G W^-1 G^T was ill-conditioned and regularized
uint32 STATUS_JACOBIAN_DAMPED = 16        # an arm was near a singularity: damped inverse used
uint32 STATUS_NONFINITE_OUTPUT = 32       # the law produced a non-finite effort: safe output sent
uint32 STATUS_HOLD = 64                   # not the law's efforts alone: waiting for every end-effector to be on its grasp, ramping in or out, or holding after a stop

# header.stamp: the sensor time this tick answers [s]; header.frame_id: the world frame.
std_msgs/Header header

string law                                # "mic", "oic" or "impedance"
string estimator                          # contact-force estimator: exact, fd1, fd2, desired, commanded...
uint64 tick                               # ticks computed since the node started
uint32 status                             # bit set of STATUS_* above

# --- Object (centre of mass) ---
geometry_msgs/Pose object_pose_desired    # x_des: position [m], unit quaternion
geometry_msgs/Pose object_pose            # x: measured pose
geometry_msgs/Vector3 object_position_error     # e, translational part [m]
geometry_msgs/Vector3 object_orientation_error  # e, rotational part: rotation vector of R_des R^T [rad]
geometry_msgs/Twist object_twist_error    # e': linear [m/s], angular [rad/s]
geometry_msgs/Wrench contact_wrench_estimated   # F_c_hat at the centre of mass [N], [N m]
geometry_msgs/Wrench object_wrench_required     # M a_obj + F_w - F_c_hat - F_o at the centre of mass [N], [N m]

# --- Grasp distribution ---
float64 grasp_condition_number            # condition number of G W^-1 G^T [-]
float64 grasp_regularization              # Tikhonov term added to G W^-1 G^T (0 when well conditioned) [-]

# --- Per arm, in the order of arm_names ---
string[] arm_names
geometry_msgs/Wrench[] ee_wrench_required # F_e,req(i) the end-effector applies on the object, at its grasp point [N], [N m]
geometry_msgs/Wrench[] ee_wrench_internal # the null-space part (1 - G# G) F_int of F_e,req(i) [N], [N m]
geometry_msgs/Wrench[] ee_wrench_measured # wrist force/torque sensor, world frame, at the grasp point [N], [N m]
geometry_msgs/Vector3[] ee_position_error # e~(i), translational [m]
geometry_msgs/Vector3[] ee_orientation_error # e~(i), rotation vector [rad]
float64[] jacobian_damping                # damping of the task-space inverse per arm (0 = none) [-]

# --- Joint efforts, all arms, in the order of joint_names ---
string[] joint_names
float64[] effort_commanded                # after saturation [N m] / [N]
float64[] effort_unsaturated              # as the law computed it [N m] / [N]
bool[] effort_saturated                   # true where the effort was clipped

float64 compute_time_s                    # wall time from the sensor sample to the published effort [s]
