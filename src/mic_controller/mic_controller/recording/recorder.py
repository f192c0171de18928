"""The rclpy node behind ``mic_record``: raw subscriptions to every topic, into a rosbag2 MCAP.

Per topic the recorder subscribes with ``raw=True`` (the CDR bytes as they came off the
wire) and a QoS adapted to the publishers' offers, as ``ros2 bag record`` does: reliable
if every publisher offers reliable, else best effort; transient local if every publisher
offers it, else volatile; keep-last with a deep queue (``qos_depth``) so that a burst does
not overwrite samples before they are taken. Log time = the DDS reception time (wall clock),
publish time = the publisher's source timestamp, both [ns] since the Unix epoch.

Topics are discovered every ``discovery_period_s``, so topics that appear later are
recorded too. The messages go to a :class:`.bag_writer.BagWriter`, which a timer on the
steady clock flushes every ``max_chunk_age_s`` (a SIGKILL loses at most that much). A
failure while handling one message is counted and logged (throttled), never raised: the
recording goes on.
"""

from __future__ import annotations

import importlib
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.subscription import Subscription
from rosbags.interfaces import Qos, QosDurability, QosReliability

from mic_controller import __version__
from mic_controller.recording.bag_writer import (
    DEFAULT_CHUNK_SIZE,
    DEFAULT_MAX_CHUNK_AGE_S,
    BagWriter,
    RecordedTopic,
    check_compression,
)
from mic_controller.recording.definitions import offered_qos
from mic_controller.ros_runtime import StartupError

RUN_METADATA = "mic_run"  # our own Metadata record (scenario, recorder settings)
SCENARIO_METADATA = "mic_scenario_"  # + view: the effective scenario file of that view


class RecorderConfigError(StartupError):
    """A parameter has a value the recorder cannot work with (the message names it)."""


@dataclass(frozen=True)
class RecorderOptions:
    """What to record and how. Sizes [bytes], periods [s]."""

    output: Path
    topics: tuple[str, ...] = ()  # empty: every topic
    exclude: str = ""  # regular expression of topic names not to record
    include_hidden: bool = False
    scenario: str = ""
    # The effective scenario files of the run, by view (controller, world): stored whole in
    # the recording's metadata (records mic_scenario_<view>: file, yaml).
    scenario_files: tuple[tuple[str, Path], ...] = ()
    chunk_size: int = DEFAULT_CHUNK_SIZE
    max_chunk_age_s: float = DEFAULT_MAX_CHUNK_AGE_S
    compression: str = ""  # "", "zstd" or "lz4"
    qos_depth: int = 1000
    discovery_period_s: float = 0.2

    def validated(self) -> RecorderOptions:
        """Self, or RecorderConfigError naming the bad parameter and value."""
        if self.chunk_size < 512:
            raise RecorderConfigError(f"chunk_size must be >= 512 bytes, got {self.chunk_size}")
        if not self.max_chunk_age_s > 0.0:
            raise RecorderConfigError(f"max_chunk_age_s must be > 0 s, got {self.max_chunk_age_s}")
        if self.qos_depth < 1:
            raise RecorderConfigError(f"qos_depth must be >= 1, got {self.qos_depth}")
        if not self.discovery_period_s > 0.0:
            raise RecorderConfigError(
                f"discovery_period_s must be > 0 s, got {self.discovery_period_s}"
            )
        try:
            check_compression(self.compression)
        except ValueError as exc:
            raise RecorderConfigError(f"compression: {exc}") from None
        try:
            re.compile(self.exclude)
        except re.error as exc:
            raise RecorderConfigError(
                f"exclude is not a regular expression ({exc}): {self.exclude!r}"
            ) from None
        if not str(self.output):
            raise RecorderConfigError("output must name a file")
        return self


@dataclass
class _Topic:
    recorded: RecordedTopic
    subscription: Subscription | None = None
    errors: int = 0


@dataclass
class RecordingSummary:
    """What a finished recording holds."""

    path: Path
    messages: int
    topics: int
    duration_s: float
    errors: int
    per_topic: dict[str, int] = field(default_factory=dict)


def _policy_name(policy: Any) -> str:
    return str(policy.name).lower()


def _offered(profile: QoSProfile) -> Qos:
    return offered_qos(
        history=_policy_name(profile.history),
        depth=int(profile.depth),
        reliability=_policy_name(profile.reliability),
        durability=_policy_name(profile.durability),
        deadline_ns=int(profile.deadline.nanoseconds),
        lifespan_ns=int(profile.lifespan.nanoseconds),
        liveliness=_policy_name(profile.liveliness),
        liveliness_lease_duration_ns=int(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def _is_hidden(topic: str) -> bool:
    return any(token.startswith("_") for token in topic.split("/") if token)


def _import_message(type_name: str) -> Any:
    package, namespace, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{namespace}"), name)


class Recorder(Node):
    """Records topics to one MCAP file; call :meth:`poll` from the spin loop, :meth:`close` at the end."""

    def __init__(
        self,
        defaults: RecorderOptions,
        node_name: str = "mic_record",
        context: Context | None = None,
    ) -> None:
        super().__init__(node_name, context=context)
        try:
            self.options = self._declare(defaults).validated()
            opts = self.options
            opts.output.parent.mkdir(parents=True, exist_ok=True)
            self._writer = BagWriter(
                opts.output, chunk_size=opts.chunk_size, compression=opts.compression
            )
        except FileExistsError:
            self.destroy_node()
            raise RecorderConfigError(
                f"output {str(defaults.output)!r} exists already; not overwriting"
            ) from None
        except BaseException:
            self.destroy_node()
            raise
        self._writer.add_metadata(
            RUN_METADATA,
            {
                "scenario": opts.scenario,
                "recorder": "mic_record",
                "recorder_version": __version__,
                "start_time_ns": str(time.time_ns()),
                "topics": ",".join(opts.topics) if opts.topics else "all",
                "chunk_size": str(opts.chunk_size),
                "compression": opts.compression or "none",
            },
        )
        for view, path in opts.scenario_files:
            try:
                text = path.read_text()
            except OSError as exc:
                self.destroy_node()
                raise RecorderConfigError(
                    f"{view} scenario {str(path)!r}: cannot read it: {exc.strerror or exc}"
                ) from None
            self._writer.add_metadata(
                f"{SCENARIO_METADATA}{view}", {"file": str(path), "yaml": text}
            )
        self._types: set[str] = set()
        self._topics: dict[str, _Topic] = {}
        self._ignored: set[str] = set()
        self._wanted = {self.resolve_topic_name(t) for t in opts.topics}
        self._exclude = re.compile(opts.exclude) if opts.exclude else None
        self._next_discovery = 0.0
        self._closed = False
        self.errors = 0
        self._flush_timer = self.create_timer(
            opts.max_chunk_age_s, self._flush, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self.get_logger().info(
            f"recording {'all topics' if not opts.topics else ', '.join(sorted(self._wanted))} "
            f"to {opts.output} (chunks of {opts.chunk_size} B, "
            f"compression {opts.compression or 'none'}, scenario {opts.scenario or '-'})"
        )
        self.discover()

    # --- parameters --------------------------------------------------------------------
    def _declare(self, d: RecorderOptions) -> RecorderOptions:
        def param(name: str, default: Any, text: str) -> Any:
            return self.declare_parameter(
                name, default, ParameterDescriptor(description=text)
            ).value

        topics = param("topics", list(d.topics) or [""], "topics to record (empty: all)")
        given = {view: str(path) for view, path in d.scenario_files}
        scenario_files = []
        for view in ("controller", "world"):
            text = f"the {view}'s effective scenario file, stored whole in the metadata"
            file = param(f"{view}_scenario", given.get(view, ""), text)
            if file:
                scenario_files.append((view, Path(file)))
        return RecorderOptions(
            output=Path(param("output", str(d.output), "MCAP file to write")),
            topics=tuple(t for t in topics if t),
            exclude=param("exclude", d.exclude, "regular expression of topics not to record"),
            include_hidden=param("include_hidden", d.include_hidden, "also record hidden topics"),
            scenario=param("scenario", d.scenario, "scenario name, stored in the mic_run metadata"),
            scenario_files=tuple(scenario_files),
            chunk_size=param("chunk_size", d.chunk_size, "MCAP chunk size [bytes]"),
            max_chunk_age_s=param(
                "max_chunk_age_s", d.max_chunk_age_s, "write a chunk at the latest this old [s]"
            ),
            compression=param("compression", d.compression, "chunk compression: '', zstd, lz4"),
            qos_depth=param("qos_depth", d.qos_depth, "subscription queue depth [messages]"),
            discovery_period_s=param(
                "discovery_period_s", d.discovery_period_s, "topic discovery period [s]"
            ),
        )

    # --- discovery ---------------------------------------------------------------------
    def _wants(self, topic: str) -> bool:
        if self._wanted:
            return topic in self._wanted
        if not self.options.include_hidden and _is_hidden(topic):
            return False
        return not (self._exclude is not None and self._exclude.search(topic))

    def discover(self) -> None:
        """Subscribe to every wanted topic that has a publisher and is not recorded yet."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._topics or topic in self._ignored or not self._wants(topic):
                continue
            if len(types) != 1:
                self._ignore(topic, f"it has {len(types)} types ({', '.join(types)})")
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # subscribers only so far: nothing to record yet
            try:
                self._subscribe(topic, types[0], publishers)
            except Exception as exc:  # one topic must not stop the others
                self._ignore(topic, f"{type(exc).__name__}: {exc}")

    def _ignore(self, topic: str, why: str) -> None:
        self._ignored.add(topic)
        self.get_logger().warning(f"not recording {topic}: {why}")

    def _subscribe(self, topic: str, type_name: str, publishers: list[Any]) -> None:
        msg_type = _import_message(type_name)
        offered = tuple(_offered(p.qos_profile) for p in publishers)
        recorded = self._writer.add_topic(topic, type_name, offered)
        if recorded.problem and type_name not in self._types:
            self.get_logger().warning(f"{type_name}: {recorded.problem}")
        self._types.add(type_name)
        advertised = str(publishers[0].topic_type_hash)
        if advertised != "INVALID" and recorded.type_hash not in ("", advertised):
            self.get_logger().warning(
                f"{topic}: the publishers' type hash {advertised} is not that of the recorded "
                f"definition of {type_name} ({recorded.type_hash}): another version of the type?"
            )
        entry = _Topic(recorded)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.options.qos_depth,
            reliability=ReliabilityPolicy.RELIABLE
            if all(q.reliability == QosReliability.RELIABLE for q in offered)
            else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL
            if all(q.durability == QosDurability.TRANSIENT_LOCAL for q in offered)
            else DurabilityPolicy.VOLATILE,
        )
        subscription = self.create_subscription(
            msg_type, topic, self._callback(entry), qos, raw=True
        )
        # rclpy's EventsExecutor hands a message-info callback the (message, info) tuple as
        # ONE argument, the other executors pass two: the callback takes either, and is
        # marked as wanting the info (for the reception and source timestamps).
        if hasattr(subscription, "_callback_type"):
            subscription._callback_type = Subscription.CallbackType.WithMessageInfo
        entry.subscription = subscription
        self._topics[topic] = entry
        self.get_logger().info(
            f"recording {topic} [{type_name}] ({len(offered)} publisher(s), "
            f"{qos.reliability.name.lower()}, {qos.durability.name.lower()})"
        )

    def _callback(self, entry: _Topic) -> Callable[..., None]:
        write = self._writer.write
        recorded = entry.recorded
        channel_id = recorded.channel_id

        def on_message(first: Any, info: Any = None) -> None:
            try:
                if info is None and type(first) is tuple:
                    data, info = first
                else:
                    data = first
                if info:
                    log_time = info["received_timestamp"] or time.time_ns()
                    publish_time = info["source_timestamp"] or log_time
                else:
                    log_time = publish_time = time.time_ns()
                write(channel_id, log_time, publish_time, data, recorded.count)
            except Exception as exc:  # never let one message end the recording
                entry.errors += 1
                self.errors += 1
                self.get_logger().error(
                    f"{recorded.name}: message dropped ({type(exc).__name__}: {exc}); "
                    f"{entry.errors} on this topic so far",
                    throttle_duration_sec=5.0,
                )

        return on_message

    # --- loop hooks --------------------------------------------------------------------
    def _flush(self) -> None:
        """The timer's: write the open chunk out, however few messages it holds."""
        try:
            self._writer.flush()
        except Exception as exc:
            self.errors += 1
            self.get_logger().error(
                f"flush: {type(exc).__name__}: {exc}", throttle_duration_sec=5.0
            )

    def poll(self) -> None:
        """Periodic work of the spin loop: discovery when due."""
        try:
            now = time.monotonic()
            if now >= self._next_discovery:
                self._next_discovery = now + self.options.discovery_period_s
                self.discover()
        except Exception as exc:
            self.errors += 1
            self.get_logger().error(f"{type(exc).__name__}: {exc}", throttle_duration_sec=5.0)

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._writer.message_count

    def close(self) -> RecordingSummary:
        """Stop the subscriptions and the timer, close the file with its summary and the
        rosbag2 metadata, and write ``metadata.yaml`` beside it (unless one exists there)."""
        if not self._closed:
            self._closed = True
            for entry in self._topics.values():
                if entry.subscription is not None:
                    self.destroy_subscription(entry.subscription)
                    entry.subscription = None
            self.destroy_timer(self._flush_timer)
            custom = {"mic_scenario": self.options.scenario} if self.options.scenario else {}
            bag = self._writer.close(custom)
            if bag.bag_metadata_problem:
                self.get_logger().warning(f"no bag metadata file: {bag.bag_metadata_problem}")
        bag = self._writer.close()
        return RecordingSummary(
            path=self.options.output,
            messages=bag.messages,
            topics=len(self._topics),
            duration_s=bag.duration_s,
            errors=self.errors,
            per_topic={t.recorded.name: t.recorded.count for t in self._topics.values()},
        )
