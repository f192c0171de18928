"""The MCAP writer: files the mcap and rosbags readers trust, and that survive being cut short."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.reader import NonSeekingReader, SeekingReader
from rosbags.rosbag2 import Reader as RosbagsReader

from mic_controller.analysis.mcap_reader import McapRun
from mic_controller.recording.mcap_writer import McapWriter

TOPICS = ("/a", "/b", "/c")


def _payload(i: int) -> bytes:
    # a CDR std_msgs/String: encapsulation header, length, text, NUL
    text = f"message {i}".encode()
    return b"\x00\x01\x00\x00" + len(text + b"\0").to_bytes(4, "little") + text + b"\0"


def write_file(path: Path, n: int, chunk_size: int = 4096, compression: str = "") -> None:
    with McapWriter(path, chunk_size=chunk_size, compression=compression) as w:
        w.add_metadata("mic_run", {"scenario": "unit"})
        schema = w.add_schema("std_msgs/msg/String", "ros2msg", b"string data")
        channels = [
            w.add_channel(t, "cdr", schema, {"offered_qos_profiles": "", "topic_type_hash": ""})
            for t in TOPICS
        ]
        for i in range(n):
            w.write_message(channels[i % 3], 1_000 + 10 * i, 995 + 10 * i, _payload(i), i)


def test_a_closed_file_has_the_summary_index_and_statistics_the_mcap_reader_trusts(
    tmp_path: Path,
) -> None:
    path = tmp_path / "a.mcap"
    write_file(path, 3000)
    with path.open("rb") as f:
        reader = SeekingReader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert reader.get_header().profile == "ros2"
        assert summary.statistics.message_count == 3000
        assert sorted(summary.statistics.channel_message_counts.values()) == [1000, 1000, 1000]
        assert len(summary.chunk_indexes) > 10  # 4 KiB chunks
        assert {c.topic for c in summary.channels.values()} == set(TOPICS)
        messages = list(reader.iter_messages())
        assert [m.log_time for _, _, m in messages] == [1_000 + 10 * i for i in range(3000)]
        assert all(m.publish_time == m.log_time - 5 for _, _, m in messages)
        assert [m.data for _, _, m in messages] == [_payload(i) for i in range(3000)]
        assert [md.name for md in reader.iter_metadata()] == ["mic_run"]


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_compressed_chunks_read_back_in_our_reader_and_in_rosbags(
    tmp_path: Path, compression: str
) -> None:
    path = tmp_path / f"{compression}.mcap"
    write_file(path, 900, compression=compression)
    with McapRun(path) as run:
        got = [d for batch in run.batches() for cb in batch.values() for d in cb.data]
    assert sorted(got) == sorted(_payload(i) for i in range(900))
    with RosbagsReader(path) as bag:
        assert bag.message_count == 900
        assert sum(1 for _ in bag.messages()) == 900


def test_a_file_cut_anywhere_keeps_every_chunk_written_before_the_cut(tmp_path: Path) -> None:
    path = tmp_path / "full.mcap"
    write_file(path, 2000, chunk_size=2048)
    data = path.read_bytes()
    with path.open("rb") as f:
        summary = SeekingReader(f).get_summary()
        assert summary is not None
        chunks = summary.chunk_indexes
    log_times = [1_000 + 10 * i for i in range(2000)]  # chunks hold consecutive messages
    per_chunk = [
        sum(1 for t in log_times if ci.message_start_time <= t <= ci.message_end_time)
        for ci in chunks
    ]
    assert sum(per_chunk) == 2000
    for cut in (len(data) // 3, len(data) // 2, len(data) - 200):
        cut_path = tmp_path / f"cut{cut}.mcap"
        cut_path.write_bytes(data[:cut])
        expected = sum(
            n
            for ci, n in zip(chunks, per_chunk, strict=True)
            if ci.chunk_start_offset + ci.chunk_length <= cut
        )
        with McapRun(cut_path) as run:
            got = sum(len(cb.data) for batch in run.batches() for cb in batch.values())
        assert run.report.truncated
        assert got == expected
        with cut_path.open("rb") as f:  # the third-party reader agrees
            third_party = 0
            try:
                for _ in NonSeekingReader(f).iter_messages(log_time_order=False):
                    third_party += 1
            except Exception:
                pass
        assert third_party == expected


def test_flush_puts_the_open_chunk_on_disk_before_close(tmp_path: Path) -> None:
    path = tmp_path / "open.mcap"
    w = McapWriter(path, chunk_size=1 << 20)
    schema = w.add_schema("std_msgs/msg/String", "ros2msg", b"string data")
    channel = w.add_channel("/a", "cdr", schema, {})
    for i in range(5):
        w.write_message(channel, i + 1, i + 1, _payload(i))
    assert w.chunk_age > 0.0
    w.flush()
    assert w.chunk_age == 0.0
    with McapRun(path) as run:  # as another process would see it after a SIGKILL
        got = [d for batch in run.batches() for cb in batch.values() for d in cb.data]
    assert got == [_payload(i) for i in range(5)]
    w.close()


def test_the_writer_does_not_overwrite_an_existing_file(tmp_path: Path) -> None:
    path = tmp_path / "exists.mcap"
    path.write_bytes(b"precious")
    with pytest.raises(FileExistsError):
        McapWriter(path)
    assert path.read_bytes() == b"precious"


def test_an_unknown_compression_is_refused_with_its_name(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="brotli"):
        McapWriter(tmp_path / "x.mcap", compression="brotli")
