"""Read a recorded run in file order, complete or truncated, in batches (no ROS).

A run is an MCAP file, or a rosbag2 bag folder of MCAP files as ``ros2 bag info`` takes it
(the files ``metadata.yaml`` lists; without one, the folder's only ``.mcap`` file), written by
mic_record or by another rosbag2 writer. The messages come in batches of at most
``batch_size``, grouped by channel (log times as a numpy column, the CDR bytes as a list),
which the analysis decodes into columns (:mod:`mic_controller.wire.cdr`).

What the ``mcap`` package does here: read the header (``SeekingReader``), parse the records
(``mcap.records``), decompress and CRC-check the chunks
(``mcap.stream_reader.get_chunk_data_stream``). Its summary reader is not used: the data
section holds every schema, channel and metadata record too, and ``get_summary`` parses
every chunk index (a quarter of a second on a 60 s run) that a scan in file order never needs.

What is our own, because no library does it:

- the recovery of truncated files: the data section is walked record by record; the walk
  stops at the last complete record (a killed writer leaves no summary and may end inside a
  record), skips and counts a chunk that fails its decompression or CRC, and
  :class:`ReadReport` says how much was recovered. mcap's readers raise at the first of
  either, and keep no account of what they had read;
- cutting the messages out of a chunk into the per-channel batches, in one loop: mcap's
  readers build a ``Message`` object per message, which alone takes longer than the whole
  analysis (``bench/analysis.py`` measures both).

Errors (:class:`McapError`): not an MCAP file or bag folder, or nothing readable before the
first message.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Generator, Iterator
from dataclasses import dataclass, field, replace
from io import BytesIO
from pathlib import Path, PurePath
from typing import BinaryIO

import numpy as np
import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError as _McapLibraryError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Metadata, Schema
from mcap.stream_reader import get_chunk_data_stream
from numpy.typing import NDArray

DEFAULT_BATCH = 50_000  # messages per batch
BAG_METADATA_FILE = "metadata.yaml"
MAGIC = b"\x89MCAP0\r\n"
_HEAD = struct.Struct("<BQ")  # a record's opcode and body length
_MESSAGE_HEAD = struct.Struct("<HIQQ").unpack_from  # channel, sequence, log and publish time
_FOOTER_LENGTH = _HEAD.size + 20 + len(MAGIC)
# What parsing a damaged record raises (mcap's EndOfFile among its errors; UnicodeDecodeError).
_DAMAGED = (struct.error, ValueError, _McapLibraryError)

# The Schema and Channel records as the mcap package gives them (ids unique over the run).
SchemaInfo = Schema
ChannelInfo = Channel


class McapError(Exception):
    """The run cannot be read (the message says why, in one line)."""


@dataclass
class ChannelBatch:
    """Messages of one channel, in file order: log times [ns] and CDR bytes."""

    channel: ChannelInfo
    log_time: NDArray[np.int64]
    data: list[bytes]


@dataclass
class ReadReport:
    """What a scan found. ``complete``: every file has its data section, summary and footer."""

    path: Path
    file_size: int
    complete: bool = False
    bytes_readable: int = 0  # the prefixes that parsed as whole records, summed over the files
    messages: int = 0
    corrupt_chunks: int = 0
    stop_reason: str = ""
    first_log_time: int | None = None
    last_log_time: int | None = None
    per_channel: dict[int, int] = field(default_factory=dict)

    @property
    def truncated(self) -> bool:
        """True when a file ends before its summary and footer (a killed writer)."""
        return not self.complete

    def describe(self) -> str:
        """One line for a warning about a truncated run."""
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


def run_files(path: Path) -> list[Path]:
    """The MCAP files of the run at ``path``: the file itself, or those of a bag folder."""
    if not path.is_dir():
        return [path]
    meta = path / BAG_METADATA_FILE
    if not meta.exists():
        found = sorted(path.glob("*.mcap"))
        if len(found) == 1:
            return found
        many = ", ".join(p.name for p in found) if found else "none"
        raise McapError(f"{path}: a folder without {BAG_METADATA_FILE} and MCAP files: {many}")
    try:
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        storage = info.get("storage_identifier", "")
        names = [str(n) for n in info.get("relative_file_paths", [])]
        compressed = str(info.get("compression_mode") or "none").lower() != "none"
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError) as exc:
        why = f"{type(exc).__name__}: {exc}"
        if isinstance(exc, yaml.MarkedYAMLError) and exc.problem_mark is not None:
            why = f"{exc.problem}, line {exc.problem_mark.line + 1}"
        raise McapError(f"{meta}: not rosbag2 bag metadata ({why})") from None
    if storage != "mcap":
        raise McapError(f"{path}: a bag of storage {storage!r}; only MCAP bags can be read")
    if compressed:
        raise McapError(f"{path}: a bag with compressed files or messages: not read here")
    files = [path / PurePath(name).name for name in names]
    missing = [f.name for f in files if not f.is_file()]
    if not files or missing:
        raise McapError(f"{meta}: lists {', '.join(missing) or 'no files'}, not in {path}")
    return files


@dataclass
class _File:
    """One file of the run: where its data section starts, and its ids -> the run's."""

    path: Path
    size: int
    data_start: int
    has_footer: bool
    schemas: dict[int, int] = field(default_factory=dict)
    channels: dict[int, int] = field(default_factory=dict)


class McapRun:
    """One recorded run (an MCAP file or a bag folder) opened for a scan; a context manager.

    ``schemas`` and ``channels`` are keyed by ids unique over the run: in a folder of several
    files, the same topic of the same type is one channel.
    """

    def __init__(self, path: str | os.PathLike[str], batch_size: int = DEFAULT_BATCH) -> None:
        self.path = Path(path)
        self.batch_size = batch_size
        self.schemas: dict[int, SchemaInfo] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.profile = ""
        self._schema_ids: dict[tuple[str, str, bytes], int] = {}
        self._channel_ids: dict[tuple[str, str, int], int] = {}
        self._files = [self._open(p) for p in run_files(self.path)]
        self.report = ReadReport(self.path, sum(f.size for f in self._files))

    def __enter__(self) -> McapRun:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Nothing to release: each file is open only while it is read."""

    # --- opening -----------------------------------------------------------------------
    def _open(self, path: Path) -> _File:
        """Check the magic and the header (its profile read by mcap's SeekingReader)."""
        try:
            f = path.open("rb")
        except OSError as exc:
            raise McapError(f"{path}: cannot open ({exc.strerror or exc})") from None
        with f:
            size = os.fstat(f.fileno()).st_size
            if f.read(len(MAGIC)) != MAGIC:
                raise McapError(f"{path}: not an MCAP file (no MCAP magic at its start)")
            head = f.read(_HEAD.size)
            op, length = _HEAD.unpack(head) if len(head) == _HEAD.size else (0, 0)
            if op != Opcode.HEADER or f.seek(length, os.SEEK_CUR) > size:
                raise McapError(f"{path}: corrupt MCAP file (no valid Header record)")
            file = _File(path, size, len(MAGIC) + _HEAD.size + length, self._has_footer(f, size))
            f.seek(0)
            self.profile = self.profile or SeekingReader(f).get_header().profile
        return file

    @staticmethod
    def _has_footer(f: BinaryIO, size: int) -> bool:
        if size < len(MAGIC) + _HEAD.size + _FOOTER_LENGTH:
            return False
        f.seek(size - _FOOTER_LENGTH)
        tail = f.read(_FOOTER_LENGTH)
        op, length = _HEAD.unpack_from(tail)
        return bool(op == Opcode.FOOTER and length == 20 and tail.endswith(MAGIC))

    # --- ids over the run --------------------------------------------------------------
    def _schema(self, file: _File, schema: Schema) -> None:
        key = (schema.name, schema.encoding, bytes(schema.data))
        sid = self._schema_ids.get(key)
        if sid is None:
            sid = self._schema_ids[key] = len(self._schema_ids) + 1
            self.schemas[sid] = replace(schema, id=sid)
        file.schemas[schema.id] = sid

    def _channel(self, file: _File, channel: Channel) -> None:
        sid = file.schemas.get(channel.schema_id, 0)
        key = (channel.topic, channel.message_encoding, sid)
        cid = self._channel_ids.get(key)
        if cid is None:
            cid = self._channel_ids[key] = len(self._channel_ids) + 1
            self.channels[cid] = replace(channel, id=cid, schema_id=sid)
        file.channels[channel.id] = cid

    # --- the scan ----------------------------------------------------------------------
    def batches(self) -> Iterator[dict[int, ChannelBatch]]:
        """Messages in file order, grouped per channel, ``batch_size`` at a time."""
        report = self.report
        complete = True
        reasons = []
        for file in self._files:
            file_complete, reason = yield from self._scan(file)
            complete = complete and file_complete
            if reason:
                reasons.append(f"{file.path.name}: {reason}" if len(self._files) > 1 else reason)
        report.complete = complete
        report.stop_reason = "; ".join(reasons)
        if report.messages == 0 and not (report.complete and not report.corrupt_chunks):
            why = report.stop_reason or "no messages"
            raise McapError(f"{self.path}: corrupt or truncated before its first message ({why})")

    def _scan(self, file: _File) -> Generator[dict[int, ChannelBatch], None, tuple[bool, str]]:
        """One file's data section; returns (complete, why the walk stopped early)."""
        pending: dict[int, tuple[list[int], list[bytes]]] = {}
        n_pending = 0
        reason = ""
        data_end = False
        with file.path.open("rb") as f:
            pos = f.seek(file.data_start)
            while True:
                head = f.read(_HEAD.size)
                if len(head) < _HEAD.size:
                    reason = "file ends between records" if head else "file ends"
                    break
                op, length = _HEAD.unpack(head)
                end = pos + _HEAD.size + length
                if end > file.size:
                    reason = f"file ends inside a record (opcode 0x{op:02x})"
                    break
                if op == Opcode.DATA_END:
                    data_end = True
                    pos = end
                    break
                if op in (Opcode.FOOTER, Opcode.HEADER) or op == 0 or op > Opcode.DATA_END:
                    reason = f"unexpected record (opcode 0x{op:02x}) at byte {pos}"
                    break
                if op in _READ:
                    try:
                        n_pending += self._record(file, op, f.read(length), pending)
                    except _DAMAGED as exc:
                        reason = f"corrupt record (opcode 0x{op:02x}) at byte {pos}: {exc}"
                        break
                else:  # message indexes, attachments, summary records: nothing to read here
                    f.seek(length, os.SEEK_CUR)
                pos = end
                if n_pending >= self.batch_size:
                    yield self._flush(file, pending)
                    pending, n_pending = {}, 0
        if n_pending:
            yield self._flush(file, pending)
        complete = data_end and file.has_footer
        if data_end and not complete:
            reason = "no summary/footer after the data section"
        self.report.bytes_readable += file.size if complete else pos
        return complete, reason

    def _record(
        self, file: _File, op: int, body: bytes, pending: dict[int, tuple[list[int], list[bytes]]]
    ) -> int:
        """Handle one top-level record; the number of messages it added."""
        if op == Opcode.CHUNK:
            return self._chunk(file, body, pending)
        if op == Opcode.MESSAGE:
            return self._messages(file, _HEAD.pack(op, len(body)) + body, pending)
        stream = ReadDataStream(BytesIO(body))
        if op == Opcode.SCHEMA:
            self._schema(file, Schema.read(stream))
        elif op == Opcode.CHANNEL:
            self._channel(file, Channel.read(stream))
        elif op == Opcode.METADATA:
            record = Metadata.read(stream)
            self.metadata[record.name] = dict(record.metadata)
        return 0

    def _flush(
        self, file: _File, pending: dict[int, tuple[list[int], list[bytes]]]
    ) -> dict[int, ChannelBatch]:
        out: dict[int, ChannelBatch] = {}
        report = self.report
        for local, (times, datas) in pending.items():
            cid = file.channels.get(local)
            if cid is None:
                continue  # a message before its channel: not decodable
            log_time = np.asarray(times, dtype=np.int64)
            out[cid] = ChannelBatch(self.channels[cid], log_time, datas)
            report.messages += len(datas)
            report.per_channel[cid] = report.per_channel.get(cid, 0) + len(datas)
            first, last = int(log_time.min()), int(log_time.max())
            if report.first_log_time is None or first < report.first_log_time:
                report.first_log_time = first
            if report.last_log_time is None or last > report.last_log_time:
                report.last_log_time = last
        return out

    def _chunk(
        self, file: _File, body: bytes, pending: dict[int, tuple[list[int], list[bytes]]]
    ) -> int:
        try:
            chunk = Chunk.read(ReadDataStream(BytesIO(body)))
            stream, size = get_chunk_data_stream(chunk, validate_crc=True)
            if size != chunk.uncompressed_size:
                raise ValueError("wrong uncompressed size")
            records = stream.read(size)
        except Exception:
            self.report.corrupt_chunks += 1
            return 0
        return self._messages(file, records, pending)

    def _messages(
        self, file: _File, buf: bytes, pending: dict[int, tuple[list[int], list[bytes]]]
    ) -> int:
        """Cut the messages out of a run of records (a chunk's content, or one Message)."""
        pos = 0
        n = len(buf)
        count = 0
        head = _HEAD.unpack_from
        msg_head = _MESSAGE_HEAD
        while pos + 9 <= n:
            op, length = head(buf, pos)
            body = pos + 9
            end = body + length
            if end > n:
                self.report.corrupt_chunks += 1
                break
            if op == 5:  # Opcode.MESSAGE
                cid, _seq, log_time, _pub = msg_head(buf, body)
                slot = pending.get(cid)
                if slot is None:
                    slot = pending[cid] = ([], [])
                slot[0].append(log_time)
                slot[1].append(buf[body + 22 : end])
                count += 1
            elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
                self._record(file, op, buf[body:end], pending)
            pos = end
        return count


# The top-level records the scan reads; it skips the others.
_READ = frozenset((Opcode.CHUNK, Opcode.MESSAGE, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA))
