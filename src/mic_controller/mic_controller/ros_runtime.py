"""Running an rclpy node until SIGINT/SIGTERM, with a clean exit and no traceback."""

from __future__ import annotations

import signal
from collections.abc import Callable

import rclpy
import rclpy.utilities
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


def run_node(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Create the node from ``make_node`` and spin it until SIGINT or SIGTERM.

    Returns the process exit status: 0 on a signal-requested shutdown. The node is
    destroyed and the rclpy context shut down on every path.
    """
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = {"requested": False}

    def _request_stop(signum: int, _frame: object) -> None:
        stop["requested"] = True

    signal.signal(signal.SIGINT, _request_stop)
    signal.signal(signal.SIGTERM, _request_stop)
    node: Node | None = None
    executor = SingleThreadedExecutor()
    try:
        node = make_node()
        executor.add_node(node)
        while not stop["requested"] and rclpy.utilities.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        if rclpy.utilities.ok():
            rclpy.shutdown()
    return 0
