"""A small MCAP writer: chunked, indexed, and tolerant of being killed (no ROS).

Layout of the file it writes (the one rosbag2's MCAP storage writes, see the spec):
``magic | Header | Schema, Channel, Metadata records and Chunks (each followed by its
Message Index records) | DataEnd | summary (Schemas, Channels, Chunk Indexes, Metadata
Indexes, Statistics) | Summary Offsets | Footer | magic``.

Crash safety: schemas, channels and metadata go to the file at once, outside chunks; a
chunk goes to the file (one ``write`` to an unbuffered file) as soon as it holds
``chunk_size`` bytes or :meth:`McapWriter.flush` is called (the recorder calls it when the
open chunk is older than its ``max_chunk_age``). A SIGKILL therefore loses only the open
chunk; the rest reads back by a linear scan (the summary is missing).
"""

from __future__ import annotations

import os
import time
import zlib
from array import array
from pathlib import Path
from types import TracebackType

from mic_controller.recording.mcap_format import (
    MAGIC,
    MESSAGE_HEAD,
    U16,
    U32,
    U64,
    Op,
    check_compression,
    compress,
    pack_bytes32,
    pack_string,
    pack_string_map,
    record,
)

DEFAULT_CHUNK_SIZE = 64 * 1024  # [bytes]: with the 0.1 s age limit a killed recorder keeps >= 99 %;
# each chunk costs ~0.2 kB of index in memory until the file closes (16 KiB chunks: +16 MB per 10 min at 1 kHz)


class McapWriter:
    """Writes one MCAP file; a context manager whose exit closes the file with its summary.

    Times are integers [ns]; ``log_time`` is when the message was received, ``publish_time``
    when it was sent. Not thread-safe: call it from one thread.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        profile: str = "ros2",
        library: str = "mic_record",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        compression: str = "",
        chunk_crc: bool = True,
    ) -> None:
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be > 0 bytes, got {chunk_size}")
        check_compression(compression)
        self.path = Path(path)
        self.chunk_size = chunk_size
        self.compression = compression
        self._chunk_crc = chunk_crc
        self._file = open(self.path, "xb", buffering=0)  # noqa: SIM115 (closed in close())
        self._pos = 0
        self._closed = False
        self._schemas: list[bytes] = []  # complete records, for the summary
        self._channels: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._next_schema = 1
        self._next_channel = 1
        self.message_count = 0
        self.channel_message_counts: dict[int, int] = {}
        self.message_start_time = 0
        self.message_end_time = 0
        self.metadata_count = 0
        self._chunk = bytearray()
        self._index: dict[int, array[int]] = {}  # channel -> (log_time, offset) pairs
        self._chunk_start = 2**64 - 1
        self._chunk_end = 0
        self._chunk_opened: float | None = None
        self._new_chunk()
        self._write(MAGIC + record(Op.HEADER, pack_string(profile) + pack_string(library)))

    # --- context manager ---------------------------------------------------------------
    def __enter__(self) -> McapWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # --- registering -------------------------------------------------------------------
    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Register a schema (e.g. ``sensor_msgs/msg/JointState``, ``ros2msg``); its id (>= 1)."""
        schema_id = self._next_schema
        self._next_schema += 1
        rec = record(
            Op.SCHEMA,
            U16.pack(schema_id) + pack_string(name) + pack_string(encoding) + pack_bytes32(data),
        )
        self._schemas.append(rec)
        self._write(rec)
        return schema_id

    def add_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]
    ) -> int:
        """Register a channel (a topic with its schema and metadata); its id (>= 1)."""
        channel_id = self._next_channel
        self._next_channel += 1
        rec = record(
            Op.CHANNEL,
            U16.pack(channel_id)
            + U16.pack(schema_id)
            + pack_string(topic)
            + pack_string(message_encoding)
            + pack_string_map(metadata),
        )
        self._channels.append(rec)
        self.channel_message_counts[channel_id] = 0
        self._write(rec)
        return channel_id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write a Metadata record (name and string map) now, and index it in the summary."""
        self.flush()
        rec = record(Op.METADATA, pack_string(name) + pack_string_map(data))
        self._metadata_indexes.append(
            record(Op.METADATA_INDEX, U64.pack(self._pos) + U64.pack(len(rec)) + pack_string(name))
        )
        self.metadata_count += 1
        self._write(rec)

    # --- messages ----------------------------------------------------------------------
    def write_message(
        self, channel_id: int, log_time: int, publish_time: int, data: bytes, sequence: int = 0
    ) -> None:
        """Append one message to the open chunk; write the chunk out once it is full."""
        chunk = self._chunk
        offset = len(chunk)
        chunk += MESSAGE_HEAD.pack(
            Op.MESSAGE, 22 + len(data), channel_id, sequence & 0xFFFFFFFF, log_time, publish_time
        )
        chunk += data
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = array("Q")
        index.append(log_time)
        index.append(offset)
        self._chunk_start = min(self._chunk_start, log_time)
        self._chunk_end = max(self._chunk_end, log_time)
        if self._chunk_opened is None:
            self._chunk_opened = time.monotonic()
        self.channel_message_counts[channel_id] += 1
        self.message_count += 1
        if len(chunk) >= self.chunk_size:
            self.flush()

    @property
    def chunk_age(self) -> float:
        """Seconds since the first message of the open chunk arrived (0 when it is empty)."""
        return 0.0 if self._chunk_opened is None else time.monotonic() - self._chunk_opened

    def flush(self) -> None:
        """Write the open chunk (if any) and its message indexes to the file."""
        if not self._chunk:
            return
        data = bytes(self._chunk)
        stored = compress(self.compression, data)
        crc = zlib.crc32(data) if self._chunk_crc else 0
        body = (
            U64.pack(self._chunk_start)
            + U64.pack(self._chunk_end)
            + U64.pack(len(data))
            + U32.pack(crc)
            + pack_string(self.compression)
            + U64.pack(len(stored))
        )
        chunk_record = record(Op.CHUNK, body + stored)
        chunk_start = self._pos
        index_pos = chunk_start + len(chunk_record)
        parts = [chunk_record]
        offsets = bytearray()
        for channel_id, entries in self._index.items():
            payload = entries.tobytes()
            rec = record(Op.MESSAGE_INDEX, U16.pack(channel_id) + U32.pack(len(payload)) + payload)
            offsets += U16.pack(channel_id) + U64.pack(index_pos)
            index_pos += len(rec)
            parts.append(rec)
        index_length = index_pos - chunk_start - len(chunk_record)
        self._chunk_indexes.append(
            record(
                Op.CHUNK_INDEX,
                U64.pack(self._chunk_start)
                + U64.pack(self._chunk_end)
                + U64.pack(chunk_start)
                + U64.pack(len(chunk_record))
                + U32.pack(len(offsets))
                + bytes(offsets)
                + U64.pack(index_length)
                + pack_string(self.compression)
                + U64.pack(len(stored))
                + U64.pack(len(data)),
            )
        )
        if self._chunk_indexes[:-1]:
            self.message_start_time = min(self.message_start_time, self._chunk_start)
        else:
            self.message_start_time = self._chunk_start
        self.message_end_time = max(self.message_end_time, self._chunk_end)
        self._new_chunk()
        self._write(b"".join(parts))

    # --- closing -----------------------------------------------------------------------
    def close(self) -> None:
        """Flush, then write DataEnd, the summary, the summary offsets and the footer."""
        if self._closed:
            return
        self._closed = True
        try:
            self.flush()
            self._write(record(Op.DATA_END, U32.pack(0)))
            summary_start = self._pos
            groups: list[tuple[Op, list[bytes]]] = [
                (Op.SCHEMA, self._schemas),
                (Op.CHANNEL, self._channels),
                (Op.CHUNK_INDEX, self._chunk_indexes),
                (Op.METADATA_INDEX, self._metadata_indexes),
                (Op.STATISTICS, [self._statistics()]),
            ]
            summary = bytearray()
            offsets = bytearray()
            for op, records in groups:
                if not records:
                    continue
                start = summary_start + len(summary)
                for rec in records:
                    summary += rec
                length = summary_start + len(summary) - start
                offsets += record(
                    Op.SUMMARY_OFFSET, bytes([op]) + U64.pack(start) + U64.pack(length)
                )
            summary_offset_start = summary_start + len(summary)
            head = (
                bytes([Op.FOOTER])
                + U64.pack(20)
                + U64.pack(summary_start)
                + U64.pack(summary_offset_start)
            )
            crc = zlib.crc32(head, zlib.crc32(bytes(offsets), zlib.crc32(bytes(summary))))
            self._write(bytes(summary) + bytes(offsets) + head + U32.pack(crc) + MAGIC)
        finally:
            self._file.close()

    # --- internals ---------------------------------------------------------------------
    def _statistics(self) -> bytes:
        counts = b"".join(U16.pack(c) + U64.pack(n) for c, n in self.channel_message_counts.items())
        return record(
            Op.STATISTICS,
            U64.pack(self.message_count)
            + U16.pack(len(self._schemas))
            + U32.pack(len(self._channels))
            + U32.pack(0)  # attachments
            + U32.pack(self.metadata_count)
            + U32.pack(len(self._chunk_indexes))
            + U64.pack(self.message_start_time if self.message_count else 0)
            + U64.pack(self.message_end_time if self.message_count else 0)
            + U32.pack(len(counts))
            + counts,
        )

    def _new_chunk(self) -> None:
        self._chunk = bytearray()
        self._index = {}
        self._chunk_start = 2**64 - 1
        self._chunk_end = 0
        self._chunk_opened = None

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            n = self._file.write(view)
            if n is None:  # pragma: no cover (non-blocking files only)
                continue
            view = view[n:]
        self._pos += len(data)
