# Parameters of mic_node, for `ros2 run mic_controller mic_node --ros-args --params-file ...`.
# Everything not given here comes from the scenario file, the run's source of truth.
mic_node:
  ros__parameters:
    scenario: paper_1dof          # name in config/scenarios, or a YAML path
    law: mic                      # mic | oic | impedance
    estimator: exact              # exact | fd1 | fd2 | fd3 | desired | commanded | observer
    estimator_filter_hz: 0.0      # low-pass of the estimate [Hz]; 0 = none
    observer_gain: 200.0          # estimator observer: bandwidth K_O [1/s], at most the control rate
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
    grasp_tolerance_m: 0.02       # the law commands once every end-effector is this close to its grasp
    grasp_tolerance_rad: 0.1      #   (and this in orientation); before, gravity compensation
    ramp_in_s: 0.0                # the law's efforts ramp in from gravity compensation [s]
    ramp_out_s: 0.0               # on SIGINT or enabled:=false, ramp out to a gravity hold [s]
    enabled: true                 # live: false ramps out and holds, true waits for the grasps again
    use_sim_time: true
