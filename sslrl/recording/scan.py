"""Reading MCAP files record by record, in write order, up to the last complete chunk.

rosbags' reader needs a file's footer and summary, which a killed writer never wrote. This scanner walks
the data section from the start instead: every complete chunk is decompressed and yielded whole; the first
record cut short ends the file. In strict mode (a bag whose metadata.yaml says it was closed) a missing
footer is an error instead.
"""

from __future__ import annotations

import struct
import sys
from binascii import crc32
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from lz4.frame import decompress as lz4_decompress

if sys.version_info >= (3, 14):
    from compression import zstd
else:  # the backport rosbags itself depends on
    from backports import zstd

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06


class BagError(ValueError):
    """A bag that cannot be read as a transition recording; the message says what is wrong and what to do."""


@dataclass(frozen=True)
class ChannelInfo:
    id: int
    topic: str
    msgtype: str
    encoding: str
    msgdef: str
    offered_qos_profiles: str


@dataclass
class ScanState:
    """What one file's scan found; filled while iterating."""

    path: Path
    channels: dict[int, ChannelInfo] = field(default_factory=dict)
    complete: bool = False
    """The footer was reached: the writer closed this file."""
    truncated_at: int | None = None
    """Byte offset of the first incomplete record (a killed writer)."""
    chunks: int = 0


def _u16(b: bytes, o: int) -> int:
    return struct.unpack_from("<H", b, o)[0]


def _u32(b: bytes, o: int) -> int:
    return struct.unpack_from("<I", b, o)[0]


def _u64(b: bytes, o: int) -> int:
    return struct.unpack_from("<Q", b, o)[0]


def _string(b: bytes, o: int) -> tuple[str, int]:
    n = _u32(b, o)
    return bytes(b[o + 4:o + 4 + n]).decode(), o + 4 + n


def _parse_map(b: bytes) -> dict[str, str]:
    out, o = {}, 0
    while o < len(b):
        key, o = _string(b, o)
        value, o = _string(b, o)
        out[key] = value
    return out


def _decompress(data: bytes, compression: str, size: int, crc: int, where: str) -> bytes:
    try:
        if compression == "":
            raw = data
        elif compression == "zstd":
            raw = zstd.decompress(data)
        elif compression == "lz4":
            raw = lz4_decompress(data)
        else:
            raise BagError(f"{where}: unsupported chunk compression {compression!r}")
    except (zstd.ZstdError, RuntimeError) as exc:
        raise BagError(f"{where}: chunk does not decompress ({exc}); the file is corrupt") from exc
    if len(raw) != size or (crc and crc32(raw) != crc):
        raise BagError(f"{where}: chunk size or checksum mismatch; the file is corrupt")
    return raw


class McapScanner:
    """Yields ``(channel, log_time, data)`` for every message of complete chunks, in write order."""

    def __init__(self, path: str | Path, strict: bool, last: bool = False) -> None:
        self.state = ScanState(Path(path))
        self.strict = strict
        self.last = last
        """The bag's last file: the only one a killed recording may leave empty."""
        self._schemas: dict[int, tuple[str, str]] = {}

    def _records(self, data: bytes) -> Iterator[tuple[int, bytes]]:
        o = 0
        while o + 9 <= len(data):
            op, n = data[o], _u64(data, o + 1)
            yield op, data[o + 9:o + 9 + n]
            o += 9 + n

    def _handle(self, op: int, body: bytes, messages: list) -> None:
        if op == OP_SCHEMA:
            sid = _u16(body, 0)
            name, o = _string(body, 2)
            encoding, o = _string(body, o)
            n = _u32(body, o)
            self._schemas[sid] = (name, bytes(body[o + 4:o + 4 + n]).decode())
        elif op == OP_CHANNEL:
            cid, sid = _u16(body, 0), _u16(body, 2)
            topic, o = _string(body, 4)
            encoding, o = _string(body, o)
            n = _u32(body, o)
            meta = _parse_map(body[o + 4:o + 4 + n])
            name, msgdef = self._schemas.get(sid, ("", ""))
            self.state.channels[cid] = ChannelInfo(cid, topic, name, encoding, msgdef,
                                                   meta.get("offered_qos_profiles", ""))
        elif op == OP_MESSAGE:
            cid = _u16(body, 0)
            if cid not in self.state.channels:
                raise BagError(f"{self.state.path}: message on channel {cid} before its channel record; corrupt file")
            messages.append((self.state.channels[cid], _u64(body, 6), bytes(body[22:])))

    def _read(self, f: BinaryIO, n: int) -> bytes | None:
        data = f.read(n)
        return data if len(data) == n else None

    def messages(self) -> Iterator[tuple[ChannelInfo, int, bytes]]:
        try:
            yield from self._messages()
        except (struct.error, UnicodeDecodeError, IndexError) as exc:
            raise BagError(f"{self.state.path}: malformed MCAP record ({exc}); the file is corrupt") from exc

    def _messages(self) -> Iterator[tuple[ChannelInfo, int, bytes]]:
        path = self.state.path
        with open(path, "rb") as f:
            head = f.read(8)
            if head != MAGIC:
                if not self.strict and self.last and MAGIC.startswith(head):
                    self._cut(0)  # the last file of a killed recording, killed before its first bytes
                    return
                raise BagError(f"{path}: not an MCAP file (bad magic {head[:8]!r})" if head else f"{path}: empty file")
            while True:
                offset = f.tell()
                prefix = self._read(f, 9)
                body = None if prefix is None else self._read(f, _u64(prefix, 1))
                if body is None:  # the writer was killed: no footer, maybe half a record
                    self._cut(offset)
                    return
                op = prefix[0]
                if op == OP_HEADER:
                    profile, _ = _string(body, 0)
                    if profile != "ros2":
                        raise BagError(f"{path}: MCAP profile {profile!r}, not a ROS 2 bag")
                elif op == OP_FOOTER:
                    if f.read(8) != MAGIC:
                        raise BagError(f"{path}: damaged MCAP footer; the file is corrupt")
                    self.state.complete = True
                    return
                elif op == OP_CHUNK:
                    size, crc = _u64(body, 16), _u32(body, 24)
                    compression, o = _string(body, 28)
                    n = _u64(body, o)
                    raw = _decompress(body[o + 8:o + 8 + n], compression, size, crc, f"{path} @ {offset}")
                    messages: list = []
                    for inner_op, inner in self._records(raw):
                        self._handle(inner_op, inner, messages)
                    self.state.chunks += 1
                    yield from messages  # a chunk counts only once it decoded whole
                else:
                    messages = []
                    self._handle(op, body, messages)
                    yield from messages

    def _cut(self, offset: int) -> None:
        self.state.truncated_at = offset
        if self.strict:
            raise BagError(f"{self.state.path} ends without its MCAP footer at byte {offset}: the file is truncated; "
                           "`sslrl bag recover BAG NEW_BAG` copies every complete step into a new bag")

