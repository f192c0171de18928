"""Read an MCAP run in file order, complete or truncated, in batches (no ROS).

The reader scans the data section record by record (memory-mapped, so a long run is not
loaded at once) and hands out the messages in batches of at most ``batch_size`` messages,
grouped by channel. A file whose writer was killed has no summary and may end inside a
record: the scan stops at the last complete record and :class:`ReadReport` says how much
was recovered. Chunks are decompressed (zstd, lz4) and their CRCs checked; a chunk that
fails is skipped and counted.

Errors (:class:`McapError`): not an MCAP file, or nothing readable before the first
message.
"""

from __future__ import annotations

import mmap
import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mic_controller.recording.mcap_format import (
    FOOTER_LENGTH,
    MAGIC,
    MESSAGE_BODY_HEAD,
    RECORD_HEAD,
    U16,
    U32,
    U64,
    Op,
    decompress,
    read_string,
    read_string_map,
)

DEFAULT_BATCH = 50_000  # messages per batch
_CHUNK_HEAD_UNPACK = struct.Struct("<QQQI").unpack_from
_FOOTER_UNPACK = struct.Struct("<QQI").unpack_from
_TWO_U16 = struct.Struct("<HH").unpack_from
_TWO_U64 = struct.Struct("<QQ").unpack_from


class McapError(Exception):
    """The file cannot be read as an MCAP run (the message says why, in one line)."""


@dataclass(frozen=True)
class SchemaInfo:
    """A Schema record."""

    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class ChannelInfo:
    """A Channel record."""

    id: int
    topic: str
    schema_id: int
    message_encoding: str
    metadata: dict[str, str]


@dataclass
class ChannelBatch:
    """Messages of one channel, in file order: log times [ns] and CDR bytes."""

    channel: ChannelInfo
    log_time: NDArray[np.int64]
    data: list[bytes]


@dataclass
class ReadReport:
    """What a scan found. ``complete``: data section, summary and footer all present."""

    path: Path
    file_size: int
    complete: bool = False
    bytes_readable: int = 0  # length of the prefix that parsed as whole records
    messages: int = 0
    corrupt_chunks: int = 0
    stop_reason: str = ""
    first_log_time: int | None = None
    last_log_time: int | None = None
    summary_messages: int | None = None  # from the Statistics record, when present
    per_channel: dict[int, int] = field(default_factory=dict)

    @property
    def truncated(self) -> bool:
        """True when the file ends before its summary and footer (a killed writer)."""
        return not self.complete

    def describe(self) -> str:
        """One line for a warning about a truncated file."""
        span = 0.0
        if self.first_log_time is not None and self.last_log_time is not None:
            span = (self.last_log_time - self.first_log_time) * 1e-9
        pct = 100.0 * self.bytes_readable / self.file_size if self.file_size else 0.0
        return (
            f"{self.path} is truncated ({self.stop_reason}): recovered {self.messages} messages "
            f"over {span:.2f} s of log time from the first {self.bytes_readable} of "
            f"{self.file_size} bytes ({pct:.1f} %)"
            + (f"; {self.corrupt_chunks} corrupt chunk(s) skipped" if self.corrupt_chunks else "")
        )


class McapRun:
    """One MCAP file opened for a scan. Use as a context manager."""

    def __init__(self, path: str | os.PathLike[str], batch_size: int = DEFAULT_BATCH) -> None:
        self.path = Path(path)
        self.batch_size = batch_size
        self.schemas: dict[int, SchemaInfo] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.profile = ""
        try:
            size = self.path.stat().st_size
            self._file = self.path.open("rb")
        except OSError as exc:
            raise McapError(f"{self.path}: cannot open ({exc.strerror or exc})") from None
        self.report = ReadReport(self.path, size)
        self._mm: Any = None
        if size < len(MAGIC) + RECORD_HEAD.size:
            self._file.close()
            raise McapError(f"{self.path}: not an MCAP file ({size} bytes, too short)")
        self._mm = mmap.mmap(self._file.fileno(), 0, access=mmap.ACCESS_READ)
        if self._mm[: len(MAGIC)] != MAGIC:
            self.close()
            raise McapError(f"{self.path}: not an MCAP file (no MCAP magic at its start)")
        op, length = RECORD_HEAD.unpack_from(self._mm, len(MAGIC))
        body = len(MAGIC) + RECORD_HEAD.size
        if op != Op.HEADER or body + length > size:
            self.close()
            raise McapError(f"{self.path}: corrupt MCAP file (no valid Header record)")
        self.profile, _ = read_string(self._mm, body)
        self._data_start = body + length
        self._read_summary_metadata()

    def __enter__(self) -> McapRun:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Release the file."""
        if self._mm is not None:
            self._mm.close()
            self._mm = None
        self._file.close()

    # --- the scan ----------------------------------------------------------------------
    def batches(self) -> Iterator[dict[int, ChannelBatch]]:
        """Messages in file order, grouped per channel, ``batch_size`` at a time."""
        mm = self._mm
        size = len(mm)
        report = self.report
        pos = self._data_start
        pending: dict[int, tuple[list[int], list[bytes]]] = {}
        n_pending = 0
        data_end = False
        released = 0
        while True:
            if pos + RECORD_HEAD.size > size:
                report.stop_reason = "file ends between records" if pos < size else "file ends"
                break
            op, length = RECORD_HEAD.unpack_from(mm, pos)
            body = pos + RECORD_HEAD.size
            end = body + length
            if end > size:
                report.stop_reason = f"file ends inside a record (opcode 0x{op:02x})"
                break
            if op == Op.DATA_END:
                data_end = True
                report.bytes_readable = end
                break
            if op in (Op.FOOTER, Op.HEADER) or op == 0 or op > Op.DATA_END:
                report.stop_reason = f"unexpected record (opcode 0x{op:02x}) at byte {pos}"
                break
            try:
                n_pending += self._record(op, mm, body, end, pending)
            except (struct.error, ValueError) as exc:
                report.stop_reason = f"corrupt record (opcode 0x{op:02x}) at byte {pos}: {exc}"
                break
            # message indexes, attachments, summary records: nothing to read here
            pos = end
            report.bytes_readable = end
            if n_pending >= self.batch_size:
                yield self._flush(pending)
                pending, n_pending = {}, 0
                released = self._release(released, pos)
        if n_pending:
            yield self._flush(pending)
        report.complete = data_end and self._has_footer()
        if data_end and not report.complete:
            report.stop_reason = "no summary/footer after the data section"
        if report.complete:
            report.bytes_readable = size
        if report.messages == 0 and not (report.complete and report.summary_messages == 0):
            why = report.stop_reason or "no messages"
            raise McapError(f"{self.path}: corrupt or truncated before its first message ({why})")

    def _release(self, start: int, end: int) -> int:
        """Drop the mapped pages of [start, end) from this process's memory (the OS keeps them
        cached): a long run is scanned in bounded memory. Returns the new release mark."""
        page = mmap.PAGESIZE
        end = end // page * page
        if end > start and hasattr(mmap, "MADV_DONTNEED"):
            try:
                self._mm.madvise(mmap.MADV_DONTNEED, start, end - start)
            except (OSError, ValueError):
                return start
            return end
        return start

    def _record(
        self,
        op: int,
        mm: Any,
        body: int,
        end: int,
        pending: dict[int, tuple[list[int], list[bytes]]],
    ) -> int:
        """Handle one top-level record; the number of messages it added."""
        if op == Op.CHUNK:
            return self._chunk(mm, body, end, pending)
        if op == Op.MESSAGE:
            return self._messages(mm[body - RECORD_HEAD.size : end], pending)
        if op == Op.SCHEMA:
            self._schema(mm, body)
        elif op == Op.CHANNEL:
            self._channel(mm, body)
        elif op == Op.METADATA:
            name, p = read_string(mm, body)
            self.metadata[name], _ = read_string_map(mm, p)
        return 0

    def _flush(self, pending: dict[int, tuple[list[int], list[bytes]]]) -> dict[int, ChannelBatch]:
        out: dict[int, ChannelBatch] = {}
        report = self.report
        for cid, (times, datas) in pending.items():
            channel = self.channels.get(cid)
            if channel is None:
                continue  # a message before its channel: not decodable
            log_time = np.asarray(times, dtype=np.int64)
            out[cid] = ChannelBatch(channel, log_time, datas)
            report.messages += len(datas)
            report.per_channel[cid] = report.per_channel.get(cid, 0) + len(datas)
            first, last = int(log_time.min()), int(log_time.max())
            if report.first_log_time is None or first < report.first_log_time:
                report.first_log_time = first
            if report.last_log_time is None or last > report.last_log_time:
                report.last_log_time = last
        return out

    def _chunk(
        self, mm: Any, body: int, end: int, pending: dict[int, tuple[list[int], list[bytes]]]
    ) -> int:
        try:
            _start, _end, uncompressed_size, crc = _CHUNK_HEAD_UNPACK(mm, body)
            compression, p = read_string(mm, body + 28)
            (stored,) = U64.unpack_from(mm, p)
            p += 8
            if p + stored > end:
                raise ValueError("records run past the chunk")
            records = decompress(compression, mm[p : p + stored], uncompressed_size)
            if len(records) != uncompressed_size:
                raise ValueError("wrong uncompressed size")
            if crc and zlib.crc32(records) != crc:
                raise ValueError("CRC mismatch")
        except Exception:
            self.report.corrupt_chunks += 1
            return 0
        return self._messages(records, pending)

    def _messages(self, buf: bytes, pending: dict[int, tuple[list[int], list[bytes]]]) -> int:
        """Parse a run of records (a chunk's content, or one top-level Message record)."""
        pos = 0
        n = len(buf)
        count = 0
        head = RECORD_HEAD.unpack_from
        msg_head = MESSAGE_BODY_HEAD.unpack_from
        while pos + 9 <= n:
            op, length = head(buf, pos)
            body = pos + 9
            end = body + length
            if end > n:
                self.report.corrupt_chunks += 1
                break
            if op == 5:
                cid, _seq, log_time, _pub = msg_head(buf, body)
                slot = pending.get(cid)
                if slot is None:
                    slot = pending[cid] = ([], [])
                slot[0].append(log_time)
                slot[1].append(buf[body + 22 : end])
                count += 1
            elif op == Op.SCHEMA:
                self._schema(buf, body)
            elif op == Op.CHANNEL:
                self._channel(buf, body)
            pos = end
        return count

    def _schema(self, buf: Any, body: int) -> None:
        (sid,) = U16.unpack_from(buf, body)
        name, p = read_string(buf, body + 2)
        encoding, p = read_string(buf, p)
        (n,) = U32.unpack_from(buf, p)
        self.schemas[sid] = SchemaInfo(sid, name, encoding, bytes(buf[p + 4 : p + 4 + n]))

    def _channel(self, buf: Any, body: int) -> None:
        cid, sid = _TWO_U16(buf, body)
        topic, p = read_string(buf, body + 4)
        encoding, p = read_string(buf, p)
        metadata, _ = read_string_map(buf, p)
        self.channels[cid] = ChannelInfo(cid, topic, sid, encoding, metadata)

    # --- summary -----------------------------------------------------------------------
    def _has_footer(self) -> bool:
        mm = self._mm
        size = len(mm)
        if size < FOOTER_LENGTH + self._data_start or mm[size - len(MAGIC) :] != MAGIC:
            return False
        op, length = RECORD_HEAD.unpack_from(mm, size - FOOTER_LENGTH)
        return bool(op == Op.FOOTER and length == 20)

    def _read_summary_metadata(self) -> None:
        """From a complete file's summary: metadata records and message statistics."""
        if not self._has_footer():
            return
        mm = self._mm
        size = len(mm)
        summary_start, _offsets, _crc = _FOOTER_UNPACK(mm, size - FOOTER_LENGTH + RECORD_HEAD.size)
        if not self._data_start <= summary_start < size:
            return
        pos = summary_start
        limit = size - FOOTER_LENGTH
        while pos + RECORD_HEAD.size <= limit:
            op, length = RECORD_HEAD.unpack_from(mm, pos)
            body = pos + RECORD_HEAD.size
            if body + length > limit:
                return
            if op == Op.METADATA_INDEX:
                offset, rec_len = _TWO_U64(mm, body)
                if offset + rec_len <= size:
                    m_op, _ = RECORD_HEAD.unpack_from(mm, offset)
                    if m_op == Op.METADATA:
                        name, p = read_string(mm, offset + RECORD_HEAD.size)
                        self.metadata[name], _ = read_string_map(mm, p)
            elif op == Op.STATISTICS:
                (self.report.summary_messages,) = U64.unpack_from(mm, body)
            elif op == Op.SCHEMA:
                self._schema(mm, body)
            elif op == Op.CHANNEL:
                self._channel(mm, body)
            pos = body + length
