"""Writing rosbag2 (version 9) MCAP bags that split by size, with rosbags' MCAP storage writer.

rosbags' ``Writer`` writes one file per bag; rosbag2 splits a bag into ``NAME_0.mcap``, ``NAME_1.mcap``, ...
listed in one ``metadata.yaml``. :class:`BagWriter` does that with rosbags' pieces: its MCAP storage writer
(schemas and channels inside chunks, zstd chunk compression, chunk and message indexes, summary, footer), its
Jazzy typestore (message definitions and RIHS01 hashes) and its v9 QoS dump. Two things are added for
crash safety: chunks end at step boundaries only (rosbags' own close past 1 MiB, inside a write, is deferred
to the step's end) and every closed chunk is flushed to the OS, so a process killed at any moment leaves every
earlier complete step on disk, readable by :mod:`sslrl.recording.scan` and by any MCAP reader. The split size
is the size on disk (compressed chunks), as rosbag2's ``max_bagfile_size``.
"""

from __future__ import annotations

import sys
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.metadata import version
from io import BytesIO, StringIO
from pathlib import Path
from typing import Any

from rosbags.interfaces import Connection, ConnectionExtRosbag2, MessageDefinition, MessageDefinitionFormat, Qos
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk, write_record, write_string
from ruamel.yaml import YAML

from sslrl.recording.topics import typestore

if sys.version_info >= (3, 14):
    from compression import zstd
else:  # the backport rosbags itself depends on
    from backports import zstd

BAG_VERSION = 9
MCAP_MAGIC = b"\x89MCAP0\r\n"
# rosbags closes a chunk by itself past 1 MiB of records; a smaller chunk_bytes closes it earlier.
MAX_CHUNK_BYTES = 2**20


class McapFile(McapWriter):
    """rosbags' MCAP storage writer aimed at a chosen file name, flushing every chunk it closes.

    ``McapWriter.__init__`` always opens ``DIR/DIR.mcap``; split files need ``DIR/DIR_<i>.mcap``, so this
    repeats its few lines of set-up with another path and inherits everything else.
    """

    def __init__(self, path: Path, compress: bool) -> None:
        self.path = path
        self.bio = path.open("xb")
        self.bio.write(MCAP_MAGIC)
        rec = BytesIO()
        write_string(rec, "ros2")
        write_string(rec, f"rosbags-{version('rosbags')}")
        write_record(self.bio, 0x01, rec)
        self.schemas = []
        self.channels = []
        self.chunks = []
        self.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
        if compress:
            self.compression = "zstd"
            self.compressor = zstd.compress
        else:
            self.compression = ""
            self.compressor = lambda data: data
        self.message_start_time = 2**63 - 1
        self.message_end_time = 0
        self.channel_stats = {}

    _in_write = False
    raw_bytes = 0
    """Uncompressed bytes of the chunks closed so far (with ``bio.tell()``: this file's compression ratio)."""

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        self._in_write = True  # rosbags closes a chunk past 1 MiB inside write, in the middle of a step
        try:
            super().write(connection, timestamp, data)
        finally:
            self._in_write = False

    def close_chunk(self) -> None:
        if self._in_write:
            return  # chunks end at step boundaries only (BagWriter.end_step, close)
        self.raw_bytes += self.chunk.bio.tell()
        super().close_chunk()
        self.bio.flush()  # a SIGKILL now loses nothing before this chunk

    @property
    def pending_bytes(self) -> int:
        return self.chunk.bio.tell()

    @property
    def disk_bytes(self) -> int:
        """Bytes written to the file so far (every closed chunk, compressed)."""
        return self.bio.tell()

    declared_bytes = 0
    """Schema and channel records: the summary that ``close`` writes repeats them."""
    metadata_bytes = 0
    """Expected size of the rosbag2 metadata record that ``close`` writes (set by BagWriter)."""

    def add_msgtype(self, connection: Connection) -> None:
        before = self.chunk.bio.tell()
        super().add_msgtype(connection)
        self.declared_bytes += self.chunk.bio.tell() - before

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        before = self.chunk.bio.tell()
        super().add_connection(connection, offered_qos_profiles)
        self.declared_bytes += self.chunk.bio.tell() - before

    def estimated_bytes(self) -> int:
        """The file's size on disk if it were closed after the pending chunk: its chunks so far, the pending
        chunk compressed by this file's ratio so far, and the summary and footer that ``close`` adds."""
        ratio = self.disk_bytes / self.raw_bytes if self.raw_bytes else 1.0
        index = sum(9 + len(rec.getvalue()) for rec in self.chunks) + 100 + 10 * len(self.channels)
        summary = self.declared_bytes + self.metadata_bytes + index + 256 + 10 * len(self.channels)
        return self.disk_bytes + int(self.pending_bytes * min(1.0, ratio)) + summary


@dataclass
class _FileStats:
    path: str
    start: int = 2**63 - 1
    end: int = 0
    counts: dict[int, int] = field(default_factory=lambda: defaultdict(int))

    def add(self, connection_id: int, timestamp: int) -> None:
        self.start = min(self.start, timestamp)
        self.end = max(self.end, timestamp)
        self.counts[connection_id] += 1

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def info(self) -> dict[str, Any]:
        count = self.message_count
        return {"path": self.path, "starting_time": {"nanoseconds_since_epoch": self.start if count else 0},
                "duration": {"nanoseconds": self.end - self.start if count else 0}, "message_count": count}


def _yaml_dump(data: Any) -> str:
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    out = StringIO()
    yaml.dump(data, out)
    return out.getvalue()


class BagWriter:
    """A rosbag2 v9 MCAP bag, split into a new file when a file passes ``split_bytes``.

    Declare topics with :meth:`add_topic` (any time), write with :meth:`write` and call :meth:`end_step`
    after each step: chunks close and files split only there, so no step straddles two files.
    ``metadata.yaml`` is written by :meth:`close` (rosbag2's layout); until then the bag is a directory of
    MCAP files, which is what a killed recording leaves.
    """

    def __init__(self, path: str | Path, *, split_bytes: int = 0, chunk_bytes: int = MAX_CHUNK_BYTES,
                 compress: bool = True, custom_data: dict[str, str] | None = None,
                 on_new_file: Callable[[int], None] | None = None) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"{self.path} already exists; choose a new bag path (bags are never overwritten)")
        if not 0 < chunk_bytes <= MAX_CHUNK_BYTES:
            raise ValueError(f"chunk size must be in (0, {MAX_CHUNK_BYTES}] bytes, got {chunk_bytes}")
        if split_bytes < 0:
            raise ValueError(f"split size must be >= 0 (0: no split), got {split_bytes}")
        self.path.mkdir(parents=True)
        self.split_bytes = split_bytes
        self.chunk_bytes = chunk_bytes
        self.compress = compress
        self.custom_data = dict(custom_data or {})
        self.on_new_file = on_new_file
        """Called with the timestamp of the message that opens a file, before it is written (e.g. to write
        a latched self-description at the start of every file)."""
        self.connections: dict[str, Connection] = {}
        self.files: list[_FileStats] = []
        self.file: McapFile | None = None
        self.closed = False

    def add_topic(self, topic: str, msgtype: str, qos: Qos) -> None:
        if topic in self.connections:
            return
        ts = typestore()
        msgdef, _ = ts.generate_msgdef(msgtype, ros_version=2)
        connection = Connection(
            id=len(self.connections) + 1, topic=topic, msgtype=msgtype,
            msgdef=MessageDefinition(MessageDefinitionFormat.MSG, msgdef), digest=ts.hash_rihs01(msgtype),
            msgcount=0, ext=ConnectionExtRosbag2(serialization_format="cdr", offered_qos_profiles=[qos]), owner=self)
        self.connections[topic] = connection
        if self.file is not None:
            self._declare(connection)

    def _declare(self, connection: Connection) -> None:
        if connection.msgtype not in {s.name for s in self.file.schemas}:
            self.file.add_msgtype(connection)
        self.file.add_connection(connection, _yaml_dump(dump_qos_v9(connection.ext.offered_qos_profiles)).strip())

    # --- writing -------------------------------------------------------------------------------------
    def _open_file(self, timestamp: int) -> None:
        name = f"{self.path.name}_{len(self.files)}.mcap"
        self.file = McapFile(self.path / name, self.compress)
        self.files.append(_FileStats(name))
        self.file.metadata_bytes = len(_yaml_dump(self.metadata([self.files[-1]])).strip()) + 64
        for connection in self.connections.values():
            self._declare(connection)
        if self.on_new_file is not None:
            self.on_new_file(timestamp)

    def write(self, topic: str, timestamp: int, data: bytes | memoryview) -> None:
        if self.closed:
            raise RuntimeError(f"bag {self.path} is closed")
        if topic not in self.connections:
            raise KeyError(f"topic {topic} was not added to bag {self.path}")
        if self.file is None:
            self._open_file(timestamp)
        connection = self.connections[topic]
        self.file.write(connection, timestamp, data)
        self.files[-1].add(connection.id, timestamp)

    def end_step(self, flush: bool = False) -> None:
        """A step boundary: close the chunk when it is full (or ``flush``), split the file when it is full.

        ``split_bytes`` is the size on disk: the pending chunk is closed (compressed) when the file would reach
        it, and the file is split once it holds that much on disk, summary included."""
        if self.file is None:
            return
        full = bool(self.split_bytes) and self.file.estimated_bytes() >= self.split_bytes
        if self.file.pending_bytes and (flush or full or self.file.pending_bytes >= self.chunk_bytes):
            self.file.close_chunk()
        if full and self.file.estimated_bytes() >= self.split_bytes:
            self._close_file()

    def _close_file(self) -> None:
        file, self.file = self.file, None
        # rosbag2 stores each file's own metadata in the MCAP "rosbag2" record as well.
        file.close(BAG_VERSION, _yaml_dump(self.metadata([self.files[-1]])).strip())

    # --- metadata ------------------------------------------------------------------------------------
    def metadata(self, files: list[_FileStats] | None = None) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` mapping of Jazzy's metadata.yaml (version 9)."""
        files = self.files if files is None else files
        counts: dict[int, int] = defaultdict(int)
        for stats in files:
            for cid, n in stats.counts.items():
                counts[cid] += n
        total = sum(counts.values())
        start = min((f.start for f in files if f.message_count), default=0)
        end = max((f.end for f in files if f.message_count), default=0)
        return {
            "version": BAG_VERSION,
            "storage_identifier": "mcap",
            "relative_file_paths": [f.path for f in files],
            "duration": {"nanoseconds": end - start if total else 0},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": total,
            "topics_with_message_count": [
                {"topic_metadata": {"name": c.topic, "type": c.msgtype, "serialization_format": "cdr",
                                    "offered_qos_profiles": dump_qos_v9(c.ext.offered_qos_profiles),
                                    "type_description_hash": c.digest},
                 "message_count": counts.get(c.id, 0)}
                for c in self.connections.values()
            ],
            # Chunk (storage) compression lives inside the MCAP files: rosbag2 leaves these empty for it.
            "compression_format": "",
            "compression_mode": "",
            "files": [f.info() for f in files],
            "custom_data": dict(self.custom_data),
            "ros_distro": "jazzy",
        }

    def close(self) -> None:
        """Finish the open file and write metadata.yaml atomically (a bag without it is a killed recording)."""
        if self.closed:
            return
        if self.file is None and not self.files:
            self._open_file(0)  # an empty recording is still a valid bag with its topics
        if self.file is not None:
            self._close_file()
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(_yaml_dump({"rosbag2_bagfile_information": self.metadata()}), "utf8")
        tmp.replace(self.path / "metadata.yaml")
        self.closed = True
