"""What rosbag2 writes around the messages: definitions, offered QoS, bag metadata."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from rosbags.interfaces import QosDurability, QosHistory, QosReliability
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import get_types_from_msg

from mic_controller.analysis.msgdef import parse_schema
from mic_controller.recording.mcap_writer import McapWriter
from mic_controller.recording.rosbag2_layout import (
    DEFINITION_SEPARATOR,
    INFINITE_NS,
    DefinitionNotFoundError,
    OfferedQos,
    TopicSummary,
    bag_metadata_yaml,
    message_definition,
    qos_profiles_yaml,
)


def test_the_definition_is_the_msg_text_then_each_dependency_once_like_rosbag2() -> None:
    encoding, text = message_definition("mic_msgs/msg/MicState")
    assert encoding == "ros2msg"
    sections = text.split(f"\n{DEFINITION_SEPARATOR}\n")
    assert "uint32 STATUS_EFFORT_SATURATED = 4" in sections[0]
    names = [s.splitlines()[0] for s in sections[1:]]
    assert all(n.startswith("MSG: ") for n in names)
    assert len(names) == len(set(names))
    assert {
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
        "MSG: geometry_msgs/Wrench",
        "MSG: geometry_msgs/Pose",
        "MSG: geometry_msgs/Vector3",
    } <= set(names)
    assert names.index("MSG: geometry_msgs/Pose") < names.index(
        "MSG: geometry_msgs/Point"
    )  # depth first
    specs = parse_schema("mic_msgs/msg/MicState", text)  # every dependency resolves
    assert "builtin_interfaces/Time" in specs


def test_a_third_party_parser_reads_every_definition_we_write() -> None:
    for type_name in (
        "mic_msgs/msg/MicState",
        "mic_msgs/msg/SimStatus",
        "nav_msgs/msg/Odometry",
        "sensor_msgs/msg/JointState",
        "mic_msgs/msg/EffortCommand",
    ):
        _, text = message_definition(type_name)
        types = get_types_from_msg(text.split(f"\n{DEFINITION_SEPARATOR}\n")[0], type_name)
        assert type_name in types


def test_an_unknown_type_has_no_definition() -> None:
    with pytest.raises(DefinitionNotFoundError):
        message_definition("no_such_pkg/msg/Nothing")


def test_offered_qos_reads_back_as_rosbags_understands_it() -> None:
    offered = [
        OfferedQos(reliability="reliable", durability="transient_local", history="unknown"),
        OfferedQos(
            reliability="best_effort",
            durability="volatile",
            history="keep_last",
            depth=5,
            lifespan_ns=10_000_000_000,
        ),
    ]
    parsed = parse_qos(qos_profiles_yaml(offered))
    assert [q.reliability for q in parsed] == [QosReliability.RELIABLE, QosReliability.BEST_EFFORT]
    assert [q.durability for q in parsed] == [QosDurability.TRANSIENT_LOCAL, QosDurability.VOLATILE]
    assert parsed[1].history == QosHistory.KEEP_LAST and parsed[1].depth == 5
    assert (parsed[0].deadline.sec, parsed[0].deadline.nsec) == divmod(INFINITE_NS, 1_000_000_000)
    assert (parsed[1].lifespan.sec, parsed[1].lifespan.nsec) == (10, 0)


def test_the_bag_metadata_opens_the_file_as_a_rosbag2_directory(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    bag.mkdir()
    mcap = bag / "run.mcap"
    with McapWriter(mcap) as w:
        schema = w.add_schema("std_msgs/msg/String", "ros2msg", b"string data")
        channel = w.add_channel(
            "/chatter", "cdr", schema, {"offered_qos_profiles": qos_profiles_yaml([OfferedQos()])}
        )
        for i in range(7):
            w.write_message(channel, 100 + i, 100 + i, b"\x00\x01\x00\x00\x02\x00\x00\x00a\x00")
        text = bag_metadata_yaml(
            "run.mcap",
            [TopicSummary("/chatter", "std_msgs/msg/String", "RIHS01_00", (OfferedQos(),), 7)],
            100,
            106,
            {"mic_scenario": "unit"},
        )
        w.add_metadata("rosbag2", {"serialized_metadata": text})
    # rosbag2 writes the same YAML as metadata.yaml beside the file of a bag directory
    (bag / "metadata.yaml").write_text(
        yaml.safe_dump({"rosbag2_bagfile_information": yaml.safe_load(text)})
    )
    with RosbagsReader(bag) as reader:
        assert reader.message_count == 7
        assert reader.ros_distro
        [connection] = reader.connections
        assert connection.topic == "/chatter" and connection.digest == "RIHS01_00"
        assert sum(1 for _ in reader.messages()) == 7
    data = yaml.safe_load(text)
    assert data["version"] == 9 and data["storage_identifier"] == "mcap"
    assert data["custom_data"] == {"mic_scenario": "unit"}
