# dual_arm_box with stiff (20 kN/m), well-damped grasps: as the paper finds for a well-damped
# object, MIC and OIC are then both stable and behave almost alike. initial_q puts each end-effector exactly on its grasp
# (checked by the simulator at start). Noisy sensors and the momentum observer, as in
# dual_arm_box (docs/estimator_study.md).
name: dual_arm_box_stiff
description: "dual_arm_box with stiff, well-damped grasps: MIC and OIC both stable"
duration_s: 6.0

physics:
  control_rate_hz: 1000.0
  substeps: 2                  # 500 us physics steps (4 gives the same MIC result to 1e-3 N)
  gravity: [0.0, 0.0, -9.81]
  solver_iterations: 50

arms:
  - name: left
    urdf: pybullet_data://kuka_iiwa/model.urdf
    ee_frame: lbr_iiwa_link_7
    joints: [lbr_iiwa_joint_1, lbr_iiwa_joint_2, lbr_iiwa_joint_3, lbr_iiwa_joint_4,
             lbr_iiwa_joint_5, lbr_iiwa_joint_6, lbr_iiwa_joint_7]
    base_position: [-0.75, 0.0, 0.0]
    base_rpy: [0.0, 0.0, 0.0]
    initial_q: [0.0, 0.415101, 0.0, -1.663007, 0.0, -0.507312, 0.0]
    posture_stiffness: 10.0    # [N m/rad] in the null space of the 6-D task
    posture_damping: 2.0       # [N m s/rad]
  - name: right
    urdf: pybullet_data://kuka_iiwa/model.urdf
    ee_frame: lbr_iiwa_link_7
    joints: [lbr_iiwa_joint_1, lbr_iiwa_joint_2, lbr_iiwa_joint_3, lbr_iiwa_joint_4,
             lbr_iiwa_joint_5, lbr_iiwa_joint_6, lbr_iiwa_joint_7]
    base_position: [0.75, 0.0, 0.0]
    base_rpy: [0.0, 0.0, 3.141592653589793]
    initial_q: [0.0, 0.415101, 0.0, -1.663007, 0.0, -0.507312, 0.0]
    posture_stiffness: 10.0
    posture_damping: 2.0

object:
  shape: box
  size: [0.3, 0.2, 0.2]        # [m]; inertia: a solid box
  mass: 2.0
  initial_position: [0.0, 0.0, 0.55]

grasps:                        # link 7's z axis points into the box at each face
  - arm: left
    position: [-0.15, 0.0, 0.0]
    rpy: [0.0, 1.5707963267948966, 0.0]
    stiffness: [20000.0, 20000.0, 20000.0, 500.0, 500.0, 500.0]   # [N/m], [N m/rad]
    damping: [100.0, 100.0, 100.0, 2.0, 2.0, 2.0]           # [N s/m], [N m s/rad]
  - arm: right
    position: [0.15, 0.0, 0.0]
    rpy: [0.0, 1.5707963267948966, 3.141592653589793]
    stiffness: [20000.0, 20000.0, 20000.0, 500.0, 500.0, 500.0]
    damping: [100.0, 100.0, 100.0, 2.0, 2.0, 2.0]

obstacle:
  type: wall
  position: [0.0, 0.25, 0.55]  # a point of the wall's surface [m]
  normal: [0.0, -1.0, 0.0]     # facing the box
  size: [0.05, 1.0, 1.0]
  model: penalty               # on the box's corners; stiffness is per face (4 corners)
  stiffness: 20000.0             # [N/m]
  damping: 200.0               # [N s/m]

sensors:                       # issue #26's middle noise level (standard deviations)
  seed: 7
  joint_position_noise: 1.0e-4     # [rad]
  joint_velocity_noise: 1.0e-3     # [rad/s]
  wrench_force_noise: 0.5          # [N]
  wrench_torque_noise: 0.05        # [N m]
  object_position_noise: 1.0e-4    # [m]
  object_orientation_noise: 1.0e-4 # [rad]
  object_velocity_noise: 1.0e-3    # [m/s]

trajectory:                    # hold 0.5 s, then 3 s minimum-jerk 0.25 m sideways (past the wall face)
  type: minimum_jerk
  start_position: [0.0, 0.0, 0.55]
  goal_position: [0.0, 0.25, 0.55]
  duration: 3.0
  start: 0.5

controller:
  law: mic
  object_gains:
    m_des: [4.0, 4.0, 4.0, 0.05, 0.05, 0.05]
    k_d: [80.0, 80.0, 80.0, 1.0, 1.0, 1.0]
    k_p: [300.0, 300.0, 300.0, 5.0, 5.0, 5.0]
  estimator: observer           # a momentum observer: what a robot can run (docs/estimator_study.md)
  squeeze_pairs: [[0, 1]]
  squeeze_forces: [10.0]       # [N] internal squeeze between the two grasps

watchdog:
  command_timeout_s: 0.1           # [s, wall] real time
  lockstep_timeout_s: 2.0          # [s, wall] lockstep: the world waits meanwhile
  hold: gravity
  hold_damping: 5.0
