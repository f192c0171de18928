"""mic_node: the cooperative-manipulation controller as a ROS 2 node.

This version creates the node and its diagnostics publisher and stops cleanly on
SIGINT/SIGTERM; the control loop (sensors in, efforts out) arrives with the
"mic_node and mic_run" work and computes no efforts yet.
"""

from __future__ import annotations

import sys

from rclpy.node import Node

from mic_controller.ros_runtime import run_node
from mic_msgs.msg import MicState


class MicNode(Node):
    """The controller node (law: ``mic``, ``oic`` or ``impedance``)."""

    def __init__(self) -> None:
        super().__init__("mic_node")
        self._state_pub = self.create_publisher(MicState, "/mic/state", 10)
        self.get_logger().warning(
            "mic_node: the control loop is not yet available in this version; "
            "the node publishes no efforts."
        )


def main(args: list[str] | None = None) -> int:
    return run_node(MicNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
