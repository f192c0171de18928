# The case study of Moosavian & Papadopoulos (IROS 1998), Sec. IV, Fig. 1 and Fig. 4:
# manipulator m1 -k1,b1- end-effector m2 -k2,b2- object m3, a wall at x_w = 0.7 m.
# The controller sees a rigid 1-DOF prismatic arm (m1 + m2 = 120 kg), the actuated joint's
# encoder (x1), the force sensor in the k2 spring, and the object's motion.
name: paper_1dof
description: "Paper Sec. IV: one flexible arm pushes a flexibly held object into a wall"
duration_s: 10.0

physics:
  control_rate_hz: 1000.0      # the paper's 1 ms estimation step
  substeps: 20                 # 50 us physics steps: the stiffest mode (k1 on m2) is ~19 Hz
  gravity: [0.0, 0.0, 0.0]     # motion along world x only: gravity plays no part
  solver_iterations: 50

plant:                         # the sim's truth; the controller's model is the URDF below
  type: chain_1dof
  manipulator_mass: 100.0      # m1 [kg]
  end_effector_mass: 20.0      # m2 [kg]
  stiffness: 260000.0             # k1 [N/m]: 20 Hz, logarithmic decrement 0.2 with b1
  damping: 325.0               # b1 [kg/s]
  rest_length: 0.1             # x2 - x1 with k1 free of tension [m]

arms:
  - name: arm
    urdf: package://mic_sim_bridge/config/urdf/prismatic_1dof.urdf
    ee_frame: ee               # 0.1 m ahead of the joint: x2 under the rigid view
    joints: [joint_1]
    base_position: [0.0, 0.0, 0.0]
    initial_q: [-0.2]          # x1(0) [m]
    task_axes: [x]

object:
  shape: box
  size: [0.1, 0.1, 0.1]
  mass: 10.0                   # m3 [kg]
  inertia: [0.0167, 0.0167, 0.0167]
  initial_position: [0.01, 0.0, 0.0]   # x3(0) [m]

grasps:
  - arm: arm
    position: [-0.11, 0.0, 0.0]        # the end-effector sits 0.11 m behind the object's COM
    stiffness: [20000.0, 20000.0, 20000.0, 100.0, 100.0, 100.0]   # k2 [N/m] along x (the rest is constrained)
    damping: [100.0, 100.0, 100.0, 1.0, 1.0, 1.0]           # b2 [kg/s]

obstacle:
  type: wall
  position: [0.7, 0.0, 0.0]    # x_w [m]: the wall's surface; contact when x3 > x_w (Eq. 23)
  normal: [-1.0, 0.0, 0.0]
  model: penalty
  stiffness: 100000.0             # k_w [N/m]
  damping: 0.0

actuator:
  type: butterworth2           # Eq. 22: w0^2 / (s^2 + sqrt(2) w0 s + w0^2)
  cutoff_rad_s: 30.0

sensors:
  seed: 0                      # noise-free, as the paper's simulation

trajectory:
  type: exponential            # x3_des = 1 - e^-t
  start_position: [0.0, 0.0, 0.0]
  goal_position: [1.0, 0.0, 0.0]
  time_constant: 1.0

controller:
  law: mic
  object_gains:                # m_des = 100, k_d = 700, k_p = 100 (the paper's)
    m_des: [100.0, 100.0, 100.0, 1.0, 1.0, 1.0]
    k_d: [700.0, 700.0, 700.0, 7.0, 7.0, 7.0]
    k_p: [100.0, 100.0, 100.0, 1.0, 1.0, 1.0]
  estimator: exact             # the paper feeds the exact contact force

watchdog:
  command_timeout_s: 0.1           # [s, wall] real time
  lockstep_timeout_s: 2.0          # [s, wall] lockstep: the world waits meanwhile
  hold: damping
  hold_damping: 500.0          # [N s/m] on the prismatic joint while held
