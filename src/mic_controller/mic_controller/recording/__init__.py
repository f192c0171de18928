"""Recording runs to MCAP the way rosbag2's MCAP storage writes them.

- :mod:`.mcap_format`: the MCAP record layouts (opcodes, packing), shared with the reader;
- :mod:`.mcap_writer`: a small chunked, indexed, crash-tolerant MCAP writer (no ROS);
- :mod:`.rosbag2_layout`: what rosbag2 puts around the messages: concatenated message
  definitions, offered-QoS YAML, the ``rosbag2`` bag-metadata record (no rclpy);
- :mod:`.recorder`: the rclpy node behind ``mic_record`` (raw subscriptions, discovery).
"""
