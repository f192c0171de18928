"""Running rclpy nodes until SIGINT/SIGTERM, with a clean exit and no traceback."""

from __future__ import annotations

import gc
import math
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
import rclpy.utilities
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from mic_controller.wire import type_name_of


class StopRequest:
    """Set by SIGINT or SIGTERM; loops poll :attr:`requested`."""

    def __init__(self) -> None:
        self.requested = False
        self.signal_name = ""
        signal.signal(signal.SIGINT, self._handler)
        signal.signal(signal.SIGTERM, self._handler)

    def _handler(self, signum: int, _frame: object) -> None:
        self.requested = True
        self.signal_name = signal.Signals(signum).name


class StartupError(Exception):
    """A node cannot start (bad parameter, bad scenario): one line for the user, exit status 2."""


def init_ros(args: list[str] | None) -> StopRequest:
    """rclpy.init without rclpy's own signal handlers, and ours instead."""
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    return StopRequest()


def matchable_subscriptions(node: Node, publisher: Any) -> list[Any]:
    """The graph's subscriptions to ``publisher``'s topic that can match it: of its type.
    (rclpy's qos_check_compatible is no help: on the graph's QoS of a remote reader it reports
    errors that are not.)"""
    type_name = type_name_of(publisher.msg_type)
    return [
        info
        for info in node.get_subscriptions_info_by_topic(publisher.topic_name)
        if info.topic_type == type_name
    ]


def subscriber_listens(node: Node, publishers: Sequence[Any], subscriber: str) -> bool:
    """The node named ``subscriber`` subscribes to the topic of each of ``node``'s
    ``publishers``, and each publisher has matched every subscription of its type the graph
    shows: what it publishes next reaches that node."""
    for publisher in publishers:
        infos = matchable_subscriptions(node, publisher)
        if not any(info.node_name == subscriber for info in infos):
            return False
        if publisher.get_subscription_count() < len(infos):
            return False
    return True


def make_executor(kind: str = "events") -> Executor:
    """``events``: rclpy's EventsExecutor (much lower overhead; must be spun with timeouts, its
    blocking ``spin()`` busy-loops in this rclpy); ``single``: SingleThreadedExecutor."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor  # noqa: PLC0415

        executor: Executor = EventsExecutor()
        return executor
    return SingleThreadedExecutor()


def shutdown(executor: Executor | None, node: Node | None) -> None:
    if executor is not None:
        executor.shutdown()
    if node is not None:
        node.destroy_node()
    if rclpy.utilities.ok():
        rclpy.shutdown()


def declare_checked(
    node: Node, name: str, default: Any, description: str, minimum: float | None = None
) -> Any:
    """Declare parameter ``name`` of ``node``. A value of the wrong type, or one below
    ``minimum`` (or not finite), raises StartupError naming it in one line, instead of
    rclpy's traceback. An integer given for a float parameter is taken as a float."""
    descriptor = ParameterDescriptor(description=description)
    if minimum is not None and isinstance(default, float):
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float(minimum), to_value=1e12, step=0.0)
        ]
    who = node.get_name()
    try:
        value = node.declare_parameter(name, default, descriptor).value
    except Exception as exc:  # rclpy raises several types for a mistyped or out-of-range value
        raise StartupError(f"{who}: parameter '{name}': {exc}") from None
    if isinstance(default, float) and isinstance(value, int):
        value = float(value)
    if minimum is not None and (not math.isfinite(value) or value < minimum):
        raise StartupError(f"{who}: parameter '{name}' must be >= {minimum:g}, got {value!r}")
    return value


def freeze_startup_objects() -> None:
    """Keep what start-up allocated (modules, models, messages) out of the garbage collector's
    sweeps: a full collection then walks only what the loop itself allocates, which keeps its
    pauses short in a 1 kHz loop."""
    gc.collect()
    gc.freeze()


def run_node(
    make_node: Callable[[], Node],
    args: list[str] | None = None,
    executor_kind: str = "single",
    on_tick: Callable[[], Any] | None = None,
) -> int:
    """Create the node from ``make_node`` and spin it until SIGINT or SIGTERM.

    Returns the process exit status: 0 on a signal-requested shutdown, 2 when the node could
    not start (:class:`StartupError`, printed as one line). The node is destroyed and the
    rclpy context shut down on every path.
    """
    stop = init_ros(args)
    node: Node | None = None
    executor = make_executor(executor_kind)
    try:
        node = make_node()
        executor.add_node(node)
        freeze_startup_objects()
        while not stop.requested and rclpy.utilities.ok():
            executor.spin_once(timeout_sec=0.1)
            if on_tick is not None:
                on_tick()
    except StartupError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        shutdown(executor, node)
    return 0
