# Parameters of mic_node, for `ros2 run mic_controller mic_node --ros-args --params-file ...`.
# Everything not given here comes from the scenario file, the run's source of truth.
mic_node:
  ros__parameters:
    scenario: paper_1dof          # name in config/scenarios, or a YAML path
    law: mic                      # mic | oic | impedance
    estimator: exact              # exact | fd1 | fd2 | fd3 | desired | commanded
    estimator_filter_hz: 0.0      # low-pass of the estimate [Hz]; 0 = none
    # Object impedance M_des e'' + k_d e' + k_p e = -F_c, diagonal over (x, y, z, rx, ry, rz).
    object_m_des: [100.0, 100.0, 100.0, 1.0, 1.0, 1.0]
    object_k_d: [700.0, 700.0, 700.0, 7.0, 7.0, 7.0]
    object_k_p: [100.0, 100.0, 100.0, 1.0, 1.0, 1.0]
    # End-effector impedance (MIC enforces it on every end-effector; the paper: same as the object's).
    ee_m_des: [100.0, 100.0, 100.0, 1.0, 1.0, 1.0]
    ee_k_d: [700.0, 700.0, 700.0, 7.0, 7.0, 7.0]
    ee_k_p: [100.0, 100.0, 100.0, 1.0, 1.0, 1.0]
    tick_source: sensors          # sensors: a tick per new sensor stamp (lockstep); timer: control_rate_hz
    control_rate_hz: 1000.0
    sensor_timeout_s: 0.05        # oldest sample (sensor time) the law may use [s]
    sensor_timeout_wall_s: 0.5    # no /joint_states for this long: stop commanding [s]
    publish_per_arm: true         # /<arm>/effort_controller/commands (ros2_control) besides /mic/effort_command
    sensor_input: topics          # topics: /joint_states, wrist wrenches, /object/odom (real hardware);
                                  # sim_sensors: sim_node's /sim/sensors, one message per tick (mic_run)
    wait_for_subscriber: ""       # a node name (mic_run: mic_record): no command before it listens
    use_sim_time: true
