"""rosbag2's bag metadata, as the record in the file and as the folder's metadata.yaml."""

from __future__ import annotations

import yaml
from rosbags.rosbag2.metadata import parse_qos

from mic_controller.recording.definitions import offered_qos
from mic_controller.recording.rosbag2_layout import (
    TopicSummary,
    bag_metadata,
    bag_metadata_file_yaml,
    bag_metadata_record_yaml,
)


def test_the_metadata_lists_topics_counts_times_and_files_as_rosbag2_jazzy() -> None:
    qos = (offered_qos(history="keep_last", depth=100),)
    data = bag_metadata(
        ["run.mcap"],
        [
            TopicSummary("/chatter", "std_msgs/msg/String", "RIHS01_00", qos, 7),
            TopicSummary("/quiet", "std_msgs/msg/String", "RIHS01_00", (), 0),
        ],
        100,
        106,
        {"mic_scenario": "unit"},
    )
    record = yaml.safe_load(bag_metadata_record_yaml(data))
    assert record == yaml.safe_load(bag_metadata_file_yaml(data))["rosbag2_bagfile_information"]
    assert record["version"] == 9 and record["storage_identifier"] == "mcap"
    assert record["message_count"] == 7 and record["duration"] == {"nanoseconds": 6}
    assert record["starting_time"] == {"nanoseconds_since_epoch": 100}
    assert record["relative_file_paths"] == ["run.mcap"]
    assert record["files"][0]["path"] == "run.mcap" and record["files"][0]["message_count"] == 7
    assert record["custom_data"] == {"mic_scenario": "unit"}
    chatter, quiet = record["topics_with_message_count"]
    assert chatter["message_count"] == 7 and quiet["message_count"] == 0
    assert chatter["topic_metadata"]["type_description_hash"] == "RIHS01_00"
    assert parse_qos(chatter["topic_metadata"]["offered_qos_profiles"]) == list(qos)


def test_a_recording_without_messages_starts_and_lasts_zero() -> None:
    data = bag_metadata(["empty.mcap"], [], 2**63 - 1, 0)
    assert data["message_count"] == 0
    assert data["duration"] == {"nanoseconds": 0}
    assert data["starting_time"] == {"nanoseconds_since_epoch": 0}
