"""mic_node's rules, ROS-free: what the node does with its inputs, apart from how they arrive.

- :mod:`.node_config`: the node's parameter spec and the configuration built from it.
- :mod:`.intake`: checks and conversions of each input (joint states, wrenches, odometry, the
  bridge's one-message tick) into the core's numpy values, or a refusal with its reason.
- :mod:`.samples`: the newest sample of each input, and which are fresh for a tick.
- :mod:`.gate`: when a tick runs (lockstep on a new stamp, timer, the wait for a subscriber)
  and when the node stops commanding (silent joint states).
- :mod:`.safe_step`: the law's call, with gravity compensation as the safe output and never a
  non-finite effort; the tick's status bits.
- :mod:`.envelope`: how the law's efforts are let onto the robot: the start on the grasps, the
  ramps, the stop to a gravity hold, arms that compensate their own gravity.
- :mod:`.tick_cycle`: the above composed: a sample in, a tick's efforts out.
- :mod:`.inputs`: each input's path from a message, or its wire image, into the cycle.
- :mod:`.outgoing`: the tick written into the serialized /mic/effort_command and /mic/state.

None imports rclpy or a message package (tests/rules/test_rules_ros_free.py holds them to it);
the node converts messages and publishes.
"""
