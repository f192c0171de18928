# The 6-D law exercised: dual_arm_box's two iiwa turn the box 40 deg about the vertical while
# carrying it 0.2 m sideways, into a wall slanted to every world axis, then hold the contact.
# Turned, the box meets the wall with one corner (+x +y -z in its body frame), 0.2 m off its
# centre of mass: the contact puts a moment on the object about every axis (~2, 1.3, 3.3 N m)
# besides its force (~33 N), and the object's and each end-effector's rotational impedance and
# the T(r) transport of Eq. 15b carry it. At rest the box stays turned 35 deg (the moment turns
# it back 5 deg). tests/test_stack_rotation.py checks, from the recording, that the object and
# each end-effector follow the designated impedance on every axis
# (mic_controller.analysis.impedance_residual). initial_q puts each end-effector exactly on its
# grasp (checked by the simulator at start).
name: dual_arm_box_turn
description: "Two iiwa turn a 2 kg box 40 deg while carrying it, corner first into a slanted wall"
duration_s: 7.0                # 0.5 s hold, 3 s move, in steady contact from ~4 s

physics:
  control_rate_hz: 1000.0
  substeps: 2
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
    posture_stiffness: 10.0
    posture_damping: 2.0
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
  size: [0.3, 0.2, 0.2]
  mass: 2.0
  initial_position: [0.0, 0.0, 0.55]

grasps:
  - arm: left                   # dual_arm_box_stiff's grasps: stiff, well damped
    position: [-0.15, 0.0, 0.0]
    rpy: [0.0, 1.5707963267948966, 0.0]
    stiffness: [20000.0, 20000.0, 20000.0, 500.0, 500.0, 500.0]  # [N/m], [N m/rad]
    damping: [100.0, 100.0, 100.0, 2.0, 2.0, 2.0]                # [N s/m], [N m s/rad]
  - arm: right
    position: [0.15, 0.0, 0.0]
    rpy: [0.0, 1.5707963267948966, 3.141592653589793]
    stiffness: [20000.0, 20000.0, 20000.0, 500.0, 500.0, 500.0]
    damping: [100.0, 100.0, 100.0, 2.0, 2.0, 2.0]

obstacle:                      # a plane: its normal tilted 14 deg towards +x and +z from -y
  type: wall
  position: [0.0, 0.25, 0.55]  # a point of the wall's surface [m]
  normal: [0.25, -1.0, 0.25]   # facing the box (made unit on load)
  size: [0.05, 1.0, 1.0]
  model: penalty               # per box corner, a quarter of the stiffness: one corner touches
  stiffness: 20000.0           # [N/m]
  damping: 200.0               # [N s/m]

sensors:                       # no noise: the figures are the law's, not the sensors'
  seed: 7

trajectory:                    # hold 0.5 s, then 3 s minimum-jerk: 0.2 m sideways, 40 deg about z
  type: minimum_jerk
  start_position: [0.0, 0.0, 0.55]
  goal_position: [0.0, 0.2, 0.55]
  start_rpy: [0.0, 0.0, 0.0]
  goal_rpy: [0.0, 0.0, 0.6981317007977318]
  duration: 3.0
  start: 0.5

# Rotation as translation: the same natural frequency (k_p / m_des = 75 1/s^2) and damping
# ratio (1.15) on every axis. Eq. 15b carries the object's compliant response M_des^-1 F_c to
# each grasp by T(r); only with k_p / m_des the same in translation and rotation does that
# agree in steady contact with the end-effector's own stiffness (otherwise its translational
# balance is off by (k_v/k_w - m_v/m_w) r x moment). k_p 40 N m/rad keeps the turn within 6 deg.
controller:
  law: mic
  object_gains:                # ee_gains: the same (the default)
    m_des: [4.0, 4.0, 4.0, 0.5333333333333333, 0.5333333333333333, 0.5333333333333333]
    k_d: [80.0, 80.0, 80.0, 10.666666666666666, 10.666666666666666, 10.666666666666666]
    k_p: [300.0, 300.0, 300.0, 40.0, 40.0, 40.0]
  estimator: observer          # no double differentiation: a robot can run it
  squeeze_pairs: [[0, 1]]
  squeeze_forces: [10.0]       # [N] internal squeeze between the two grasps

watchdog:
  command_timeout_s: 0.1       # [s, wall] real time
  lockstep_timeout_s: 2.0      # [s, wall] lockstep: the world waits meanwhile
  hold: gravity
  hold_damping: 5.0
