"""The recorder node in this process: it adapts to the publishers' QoS, never lets one
message's failure end the recording, and its timer writes a quiet recording's messages out."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from mic_controller.analysis.mcap_reader import McapError, McapRun
from mic_controller.recording.recorder import Recorder, RecorderConfigError, RecorderOptions

pytestmark = pytest.mark.ros


def spin_until(
    executor: SingleThreadedExecutor,
    recorder: Recorder,
    done: Callable[[], bool],
    timeout: float = 10.0,
) -> None:
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
        recorder.poll()


def recorded(path: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    with McapRun(path) as run:
        for batch in run.batches():
            for cb in batch.values():
                out.setdefault(cb.channel.topic, []).extend(cb.data)
    return out


def test_a_failing_message_is_counted_and_the_recording_goes_on(
    rclpy_context: Context, tmp_path: Path
) -> None:
    recorder = Recorder(
        RecorderOptions(output=tmp_path / "e.mcap", topics=("/rec_test/errors",)),
        node_name="rec_errors",
        context=rclpy_context,
    )
    real_write = recorder._writer.write
    calls = {"n": 0}

    def flaky(*args: Any) -> None:
        calls["n"] += 1
        if calls["n"] == 3:
            raise OSError("disk hiccup")
        real_write(*args)

    recorder._writer.write = flaky  # type: ignore[method-assign,assignment]
    node = rclpy.create_node("talker_errors", context=rclpy_context)
    pub = node.create_publisher(String, "/rec_test/errors", QoSProfile(depth=50))
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(recorder)
    try:
        spin_until(executor, recorder, lambda: pub.get_subscription_count() > 0)
        time.sleep(0.3)
        for i in range(10):
            pub.publish(String(data=f"m{i}"))
        spin_until(executor, recorder, lambda: calls["n"] >= 10)
    finally:
        summary = recorder.close()
        executor.shutdown()
        recorder.destroy_node()
        node.destroy_node()
    assert summary.errors == 1 and summary.messages == 9
    assert recorded(tmp_path / "e.mcap")["/rec_test/errors"][2].endswith(
        b"m3\x00"
    )  # m2 was the lost one


def test_the_subscription_follows_the_publishers_offer(
    rclpy_context: Context, tmp_path: Path
) -> None:
    node = rclpy.create_node("talker_qos", context=rclpy_context)
    latched = node.create_publisher(
        String,
        "/rec_test/latched",
        QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        ),
    )
    lossy = node.create_publisher(
        String, "/rec_test/lossy", QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    )
    latched.publish(String(data="published before the recorder started"))
    recorder = Recorder(
        RecorderOptions(
            output=tmp_path / "q.mcap", topics=("/rec_test/latched", "/rec_test/lossy")
        ),
        node_name="rec_qos",
        context=rclpy_context,
    )
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(recorder)
    try:
        spin_until(executor, recorder, lambda: len(recorder._topics) == 2)
        spin_until(executor, recorder, lambda: lossy.get_subscription_count() > 0)
        time.sleep(0.3)
        for i in range(5):
            lossy.publish(String(data=f"lossy {i}"))
            spin_until(executor, recorder, lambda: False, timeout=0.05)
        spin_until(executor, recorder, lambda: recorder.message_count >= 6, timeout=5.0)
        infos = {
            i.node_name: i.qos_profile
            for i in node.get_subscriptions_info_by_topic("/rec_test/lossy")
        }
        latched_infos = {
            i.node_name: i.qos_profile
            for i in node.get_subscriptions_info_by_topic("/rec_test/latched")
        }
    finally:
        recorder.close()
        executor.shutdown()
        recorder.destroy_node()
        node.destroy_node()
    assert infos["rec_qos"].reliability == ReliabilityPolicy.BEST_EFFORT
    assert latched_infos["rec_qos"].durability == DurabilityPolicy.TRANSIENT_LOCAL
    got = recorded(tmp_path / "q.mcap")
    assert len(got["/rec_test/latched"]) == 1  # the latched message, though published before
    assert got["/rec_test/latched"][0].endswith(b"published before the recorder started\x00")
    assert 1 <= len(got["/rec_test/lossy"]) <= 5


def test_parameters_are_validated_once_naming_the_bad_value(
    rclpy_context: Context, tmp_path: Path
) -> None:
    with pytest.raises(RecorderConfigError, match="max_chunk_age_s must be > 0 s, got -1"):
        Recorder(
            RecorderOptions(output=tmp_path / "p.mcap", max_chunk_age_s=-1.0),
            node_name="rec_bad",
            context=rclpy_context,
        )
    assert not (tmp_path / "p.mcap").exists()


def test_the_timer_writes_a_quiet_recording_out_within_the_chunk_age_limit(
    rclpy_context: Context, tmp_path: Path
) -> None:
    """Three messages, then silence: within max_chunk_age_s (and a spin) they are in the file,
    though no message arrives after them and the chunk is far from full."""
    path = tmp_path / "quiet.mcap"
    recorder = Recorder(
        RecorderOptions(output=path, topics=("/rec_test/quiet",), max_chunk_age_s=0.1),
        node_name="rec_quiet",
        context=rclpy_context,
    )
    node = rclpy.create_node("talker_quiet", context=rclpy_context)
    pub = node.create_publisher(String, "/rec_test/quiet", QoSProfile(depth=10))
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(recorder)

    def on_disk() -> int:
        try:
            return len(recorded(path).get("/rec_test/quiet", []))
        except McapError:  # nothing written yet
            return 0

    try:
        spin_until(executor, recorder, lambda: pub.get_subscription_count() > 0)
        time.sleep(0.3)
        for i in range(3):
            pub.publish(String(data=f"q{i}"))
        spin_until(executor, recorder, lambda: recorder.message_count >= 3, timeout=5.0)
        received = time.monotonic()
        deadline = received + 2.0
        while on_disk() < 3 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)  # the timer only: no poll(), no message
        written_after = time.monotonic() - received
        assert on_disk() == 3, "the open chunk was never written out"
        assert written_after < 0.1 + 0.2  # the limit, and slack for a loaded machine
    finally:
        recorder.close()
        executor.shutdown()
        recorder.destroy_node()
        node.destroy_node()
    assert (tmp_path / "metadata.yaml").is_file()
