"""The former writer's calls over the ``mcap`` package's ``Writer``, for ``bench/analysis.py`` only.

Delete this module once ``bench/analysis.py`` writes its run through
:class:`mic_controller.recording.bag_writer.BagWriter` (``add_topic`` instead of
``add_schema`` + ``add_channel``, ``write`` instead of ``write_message``).
"""

from __future__ import annotations

import os
from types import TracebackType

from mcap.writer import CompressionType, Writer

from mic_controller.recording.bag_writer import DEFAULT_CHUNK_SIZE


class McapWriter:
    """One MCAP file (profile ros2, uncompressed chunks); a context manager that closes it."""

    def __init__(
        self, path: str | os.PathLike[str], *, chunk_size: int = DEFAULT_CHUNK_SIZE
    ) -> None:
        self._file = open(path, "xb")  # noqa: SIM115 (closed in close())
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.NONE)
        self._writer.start(profile="ros2", library="mic_record")

    def __enter__(self) -> McapWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Register a schema; its id."""
        return int(self._writer.register_schema(name, encoding, data))

    def add_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]
    ) -> int:
        """Register a channel; its id."""
        return self._writer.register_channel(topic, message_encoding, schema_id, metadata)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A Metadata record."""
        self._writer.add_metadata(name, data)

    def write_message(
        self, channel_id: int, log_time: int, publish_time: int, data: bytes, sequence: int = 0
    ) -> None:
        """One message."""
        self._writer.add_message(channel_id, log_time, data, publish_time, sequence)

    def close(self) -> None:
        """Write the summary and the footer, and close the file."""
        if not self._file.closed:
            try:
                self._writer.finish()
            finally:
                self._file.close()
