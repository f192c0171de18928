"""sim_node's rules, ROS-free: what the bridge does each tick, apart from how messages move.

- :mod:`.bridge_config`: the node's parameter spec and the configuration built from it with
  the scenario (the watchdog, the loop's mode and way of waiting, the start conditions).
- :mod:`.command_intake`: commands off the wire into the command book: counted, refusals
  logged at most once a second per cause, and the sensor-to-command time of each answer.
- :mod:`.loops`: the lockstep and real-time loops, over a :class:`~.loops.Bridge` (the node:
  publish the tick's sensors, wait for and take commands, step the plant).
- :mod:`.run_timing`: the figures of /sim/status and the run's timing report.

None imports rclpy or a message package (a test holds them to it); the node publishes, spins
and steps the plant.
"""
