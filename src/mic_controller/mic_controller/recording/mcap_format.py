"""MCAP records as the specification lays them out (https://mcap.dev/spec), no ROS.

Every record is ``opcode (uint8) | length (uint64) | body``; integers are little endian,
strings are ``uint32 length | UTF-8``, byte arrays ``uint32|uint64 length | bytes``, maps
``uint32 byte length | entries``. Shared by :mod:`.mcap_writer` and the analysis reader.
"""

from __future__ import annotations

import struct
import sys
from collections.abc import Callable, Mapping
from enum import IntEnum

MAGIC = b"\x89MCAP0\r\n"


class Op(IntEnum):
    """Record opcodes."""

    HEADER = 0x01
    FOOTER = 0x02
    SCHEMA = 0x03
    CHANNEL = 0x04
    MESSAGE = 0x05
    CHUNK = 0x06
    MESSAGE_INDEX = 0x07
    CHUNK_INDEX = 0x08
    ATTACHMENT = 0x09
    ATTACHMENT_INDEX = 0x0A
    STATISTICS = 0x0B
    METADATA = 0x0C
    METADATA_INDEX = 0x0D
    SUMMARY_OFFSET = 0x0E
    DATA_END = 0x0F


RECORD_HEAD = struct.Struct("<BQ")  # opcode, body length
# A Message record's head: opcode, length, channel_id, sequence, log_time, publish_time.
MESSAGE_HEAD = struct.Struct("<BQHIQQ")
MESSAGE_BODY_HEAD = struct.Struct("<HIQQ")
U16 = struct.Struct("<H")
U32 = struct.Struct("<I")
U64 = struct.Struct("<Q")
FOOTER_BODY = struct.Struct("<QQI")  # summary_start, summary_offset_start, summary_crc
FOOTER_LENGTH = RECORD_HEAD.size + FOOTER_BODY.size + len(MAGIC)


def pack_string(text: str) -> bytes:
    """``uint32 length | UTF-8 bytes``."""
    raw = text.encode()
    return U32.pack(len(raw)) + raw


def pack_bytes32(data: bytes) -> bytes:
    """``uint32 length | bytes``."""
    return U32.pack(len(data)) + data


def pack_string_map(entries: Mapping[str, str]) -> bytes:
    """``map<string, string>``: uint32 byte length, then key/value strings."""
    body = b"".join(pack_string(k) + pack_string(v) for k, v in entries.items())
    return U32.pack(len(body)) + body


def record(op: Op, body: bytes) -> bytes:
    """One complete record."""
    return RECORD_HEAD.pack(op, len(body)) + body


def read_string(buf: bytes, pos: int) -> tuple[str, int]:
    """The string at ``pos`` and the position after it."""
    (n,) = U32.unpack_from(buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise ValueError("string runs past the end of its record")
    return bytes(buf[pos + 4 : end]).decode(errors="replace"), end


def read_string_map(buf: bytes, pos: int) -> tuple[dict[str, str], int]:
    """The ``map<string, string>`` at ``pos`` and the position after it."""
    (n,) = U32.unpack_from(buf, pos)
    end = pos + 4 + n
    pos += 4
    out: dict[str, str] = {}
    while pos < end:
        key, pos = read_string(buf, pos)
        value, pos = read_string(buf, pos)
        out[key] = value
    return out, end


# --- chunk compression ------------------------------------------------------------------
def _zstd() -> tuple[Callable[[bytes], bytes], Callable[[bytes, int], bytes]] | None:
    try:
        if sys.version_info >= (3, 14):  # pragma: no cover
            from compression import zstd  # type: ignore[import-not-found]  # noqa: PLC0415
        else:
            from backports import zstd  # type: ignore[import-not-found,unused-ignore]  # noqa: PLC0415
    except ImportError:
        try:
            import zstandard  # type: ignore[import-not-found,unused-ignore]  # noqa: PLC0415
        except ImportError:
            return None
        return (
            lambda d: bytes(zstandard.ZstdCompressor(level=1).compress(d)),
            lambda d, n: bytes(zstandard.ZstdDecompressor().decompress(d, max_output_size=n)),
        )
    return (lambda d: bytes(zstd.compress(d, level=1)), lambda d, _n: bytes(zstd.decompress(d)))


def _lz4() -> tuple[Callable[[bytes], bytes], Callable[[bytes, int], bytes]] | None:
    try:
        import lz4.frame  # type: ignore[import-untyped,unused-ignore]  # noqa: PLC0415
    except ImportError:
        return None
    return (lambda d: bytes(lz4.frame.compress(d)), lambda d, _n: bytes(lz4.frame.decompress(d)))


_CODECS: dict[str, tuple[Callable[[bytes], bytes], Callable[[bytes, int], bytes]] | None] = {}


def _codec(name: str) -> tuple[Callable[[bytes], bytes], Callable[[bytes, int], bytes]]:
    if name not in _CODECS:
        _CODECS[name] = {"zstd": _zstd, "lz4": _lz4}[name]() if name in ("zstd", "lz4") else None
    codec = _CODECS[name]
    if codec is None:
        raise ValueError(f"chunk compression {name!r} is not available in this Python")
    return codec


COMPRESSIONS = ("", "zstd", "lz4")


def check_compression(name: str) -> None:
    """Raise ValueError unless chunks can be compressed with ``name`` ("" = none) here."""
    if name not in COMPRESSIONS:
        raise ValueError(f"unknown chunk compression {name!r}: expected one of none, zstd, lz4")
    if name:
        _codec(name)


def compress(name: str, data: bytes) -> bytes:
    """``data`` compressed with ``name`` ("" returns it unchanged)."""
    return data if not name else _codec(name)[0](data)


def decompress(name: str, data: bytes, uncompressed_size: int) -> bytes:
    """The inverse of :func:`compress`."""
    return data if not name else _codec(name)[1](data, uncompressed_size)
