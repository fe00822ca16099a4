"""rosbag2-compatible MCAP bags: writer, reader, crash recovery (docs/decisions.md, environment).

A bag is a directory `<name>/` with `<name>_0.mcap` and `metadata.yaml`, as
`ros2 bag record -s mcap` writes it (rosbag2 Jazzy, metadata version 9):
- MCAP profile `ros2`; one schema per type, encoding `ros2msg`, name `pkg/msg/Name`, data = the
  full definition (`msgdef.full_definition`); one channel per topic, message encoding `cdr`,
  channel metadata `offered_qos_profiles` (YAML string) and `topic_type_hash` (RIHS01);
- an MCAP metadata record `rosbag2` whose `serialized_metadata` is the bag metadata, so rosbag2
  parses the version-9 QoS strings of the channels;
- metadata.yaml with `rosbag2_bagfile_information` (version, storage_identifier mcap,
  relative_file_paths, duration, starting_time, message_count, topics_with_message_count, ...).

Crash safety: while recording, the file is `<name>_0.mcap.part`; chunks are flushed to the OS at
least every `flush_period_s`; `close()` writes the summary and footer, then renames the file and
writes metadata.yaml atomically (tmp + rename). A `.part` file therefore always means "recording
did not close": `recover_bag` salvages every complete chunk from it, with the schemas, type hashes
and QoS of the file itself (no ROS environment needed); `ensure_bag_closed` does that at the end
of a run. Chunk, data-section and summary CRCs are written and checked by `read_bag`; damage is
a one-line `BagCorruptError` (a cut or unfinished file `BagTruncatedError`).

No rclpy import at module level; `write_message` and `read_bag(decode=True)` import
rclpy.serialization lazily.
"""

from __future__ import annotations

import heapq
import importlib
import io
import os
import shutil
import struct
import tempfile
import time
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Message,
    MessageIndex,
    Schema,
)
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.summary import Summary
from mcap.writer import CompressionType, Writer

from . import msgdef, workspace
from .qos import QosSpec, offered_qos_profiles_yaml, parse_offered_qos_profiles

PROFILE: str = "ros2"
SCHEMA_ENCODING: str = "ros2msg"
MESSAGE_ENCODING: str = "cdr"
METADATA_VERSION: int = 9
ROS_DISTRO: str = "jazzy"
PART_SUFFIX: str = ".part"
LIBRARY: str = "rov_msgs_py.mcap_io"
_COMPRESSION = {
    "none": CompressionType.NONE,
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
}


@dataclass
class _Topic:
    name: str
    msg_type: str
    qos_yaml: str  # channel metadata `offered_qos_profiles`
    type_hash: str
    channel_id: int
    count: int = 0

    def qos_dicts(self) -> list[dict[str, Any]]:
        loaded = yaml.safe_load(self.qos_yaml) if self.qos_yaml.strip() else []
        return list(loaded) if isinstance(loaded, list) else []


def mcap_file_name(bag_dir: Path) -> str:
    """rosbag2's file name of the first (only) split of a bag directory."""
    return f"{bag_dir.name}_0.mcap"


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


class BagWriter:
    """Write raw CDR messages into a rosbag2-readable MCAP bag directory.

    Use as a context manager or call `close()`; `close()` is idempotent and safe to call from a
    signal-triggered shutdown path.
    """

    def __init__(
        self,
        bag_dir: str | Path,
        *,
        compression: str = "none",
        chunk_size: int = 1024 * 1024,
        flush_period_s: float = 1.0,
        custom_data: dict[str, str] | None = None,
    ) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(f"compression = {compression!r}: must be one of {tuple(_COMPRESSION)}")
        if not chunk_size > 0:
            raise ValueError(f"chunk_size = {chunk_size}: must be > 0")
        if not flush_period_s > 0:
            raise ValueError(f"flush_period_s = {flush_period_s}: must be > 0")
        self.bag_dir = Path(bag_dir)
        if self.bag_dir.exists() and any(self.bag_dir.iterdir()):
            raise FileExistsError(f"bag directory {self.bag_dir} exists and is not empty")
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self.mcap_path = self.bag_dir / mcap_file_name(self.bag_dir)
        self.part_path = self.mcap_path.with_name(self.mcap_path.name + PART_SUFFIX)
        self.compression = compression
        self.custom_data = dict(custom_data or {})
        self._flush_period_s = float(flush_period_s)
        self._stream = open(self.part_path, "wb")
        self._writer = Writer(
            self._stream,
            chunk_size=chunk_size,
            compression=_COMPRESSION[compression],
            enable_data_crcs=True,
        )
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._t_min: int | None = None
        self._t_max: int | None = None
        self._last_flush = time.monotonic()
        self._closed = False

    # ------------------------------------------------------------ topics
    @property
    def topics(self) -> dict[str, str]:
        """Registered topic -> type."""
        return {k: v.msg_type for k, v in self._topics.items()}

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    def add_topic(
        self,
        topic: str,
        msg_type: str,
        qos: QosSpec | list[QosSpec] | None = None,
        *,
        definition: str | None = None,
        type_hash: str | None = None,
        offered_qos_profiles: str | None = None,
    ) -> None:
        """Register a topic once (schema with the full .msg definition, channel with QoS).

        `definition`, `type_hash` and `offered_qos_profiles` (the channel-metadata YAML string,
        used verbatim instead of `qos`) let a caller copy them from an existing bag; with all
        three given nothing is looked up in the ament index (what `recover_bag` relies on).
        """
        self._check_open()
        msg_type = msgdef.normalize_type(msg_type)
        if topic in self._topics:
            if self._topics[topic].msg_type != msg_type:
                raise ValueError(
                    f"topic {topic!r} already registered with type {self._topics[topic].msg_type}"
                )
            return
        if msg_type not in self._schemas:
            text = definition if definition is not None else msgdef.full_definition(msg_type)
            self._schemas[msg_type] = self._writer.register_schema(
                name=msg_type, encoding=SCHEMA_ENCODING, data=text.encode("utf-8")
            )
        if offered_qos_profiles is None:
            profiles = [] if qos is None else ([qos] if isinstance(qos, QosSpec) else list(qos))
            offered_qos_profiles = offered_qos_profiles_yaml(profiles)
        if type_hash is None:
            type_hash = msgdef.type_hash(msg_type)
        channel_id = self._writer.register_channel(
            topic=topic,
            message_encoding=MESSAGE_ENCODING,
            schema_id=self._schemas[msg_type],
            metadata={
                "offered_qos_profiles": offered_qos_profiles,
                "topic_type_hash": type_hash,
            },
        )
        self._topics[topic] = _Topic(topic, msg_type, offered_qos_profiles, type_hash, channel_id)

    # ------------------------------------------------------------ messages
    def write_raw(
        self,
        topic: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        sequence: int = 0,
    ) -> None:
        """Append one CDR-serialised message (as rclpy delivers with raw=True)."""
        self._check_open()
        try:
            info = self._topics[topic]
        except KeyError:
            raise KeyError(f"topic {topic!r} not registered; call add_topic first") from None
        log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise ValueError(f"log_time_ns = {log_time_ns}: must be >= 0")
        pub = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        self._writer.add_message(
            channel_id=info.channel_id,
            log_time=log_time_ns,
            data=bytes(data),
            publish_time=pub,
            sequence=int(sequence) & 0xFFFFFFFF,
        )
        info.count += 1
        self._t_min = log_time_ns if self._t_min is None else min(self._t_min, log_time_ns)
        self._t_max = log_time_ns if self._t_max is None else max(self._t_max, log_time_ns)
        if time.monotonic() - self._last_flush >= self._flush_period_s:
            self.flush()

    def write_message(
        self,
        topic: str,
        msg: Any,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        qos: QosSpec | list[QosSpec] | None = None,
    ) -> None:
        """Serialise an rclpy message object and append it (registers the topic if needed)."""
        from rclpy.serialization import serialize_message

        if topic not in self._topics:
            self.add_topic(topic, message_type_name(msg), qos)
        self.write_raw(topic, serialize_message(msg), log_time_ns, publish_time_ns)

    def flush(self) -> None:
        """Close the current chunk and hand everything to the OS (survives a process kill)."""
        self._check_open()
        self._writer.flush()
        self._last_flush = time.monotonic()

    # ------------------------------------------------------------ close
    def metadata(self) -> dict[str, Any]:
        """The rosbag2_bagfile_information mapping of what has been written so far."""
        start = self._t_min or 0
        duration = 0 if self._t_min is None else self._t_max - self._t_min
        count = self.message_count
        name = self.mcap_path.name
        return {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.msg_type,
                        "serialization_format": MESSAGE_ENCODING,
                        "offered_qos_profiles": t.qos_dicts(),
                        "type_description_hash": t.type_hash,
                    },
                    "message_count": t.count,
                }
                for t in self._topics.values()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [name],
            "files": [
                {
                    "path": name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": count,
                }
            ],
            "custom_data": dict(self.custom_data),
            "ros_distro": ROS_DISTRO,
        }

    def close(self) -> None:
        """Finish the MCAP (summary + footer), rename it into place, write metadata.yaml."""
        if self._closed:
            return
        self._closed = True
        meta = self.metadata()
        self._writer.add_metadata(
            "rosbag2", {"serialized_metadata": yaml.safe_dump(meta, sort_keys=False)}
        )
        self._writer.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        os.replace(self.part_path, self.mcap_path)
        write_metadata_yaml(self.bag_dir, meta)

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"bag {self.bag_dir} is closed")

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_metadata_yaml(bag_dir: Path, meta: dict[str, Any]) -> Path:
    """Atomically write metadata.yaml (tmp file + rename + directory fsync)."""
    path = Path(bag_dir) / "metadata.yaml"
    tmp = path.with_name("metadata.yaml.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        yaml.safe_dump({"rosbag2_bagfile_information": meta}, f, sort_keys=False)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(Path(bag_dir))
    return path


def message_type_name(msg: Any) -> str:
    """'pkg/msg/Name' of an rclpy message object or class."""
    cls = msg if isinstance(msg, type) else type(msg)
    pkg = cls.__module__.split(".")[0]
    return f"{pkg}/msg/{cls.__name__}"


def message_class(msg_type: str) -> type:
    """The rclpy message class of 'pkg/msg/Name' (imported on demand)."""
    pkg, name = msgdef.split_type(msg_type)
    if pkg == workspace.INTERFACE_PACKAGE:
        workspace.try_load_interfaces()
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


# ---------------------------------------------------------------- reading
MAGIC: bytes = b"\x89MCAP0\r\n"
_FOOTER_RECORD_SIZE = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, crc
_DATA_END_RECORD_SIZE = 1 + 8 + 4  # opcode, length, data_section_crc
_CRC_BLOCK = 1 << 20
_ON_CORRUPT = ("raise", "skip")
# What the mcap library raises on damaged bytes (short reads show up as struct.error, bad
# compressed data as the codec's own errors, garbage lengths as MemoryError/OverflowError).
_DAMAGE_ERRORS = (McapError, EOFError, struct.error, ValueError, KeyError, MemoryError,
                  OverflowError, UnicodeDecodeError, RuntimeError)  # fmt: skip


class BagCorruptError(ValueError):
    """A bag file is damaged (CRC mismatch, unreadable record, not MCAP, ...).

    `str(e)` is one line: the file, what is wrong, and what to do. `path` is the MCAP file.
    """

    def __init__(self, path: str | Path, problem: str, fix: str | None = None) -> None:
        self.path = Path(path)
        self.problem = " ".join(str(problem).split())
        if fix is None:
            fix = (
                f"salvage the intact chunks with: python -m rov_msgs_py.recover_bag {self.path} "
                "(or read with on_corrupt='skip')"
            )
        self.fix = fix
        super().__init__(f"{self.path}: {self.problem}; {fix}")


class BagTruncatedError(BagCorruptError):
    """The MCAP has no footer/summary or a record runs past the end of the file (cut or
    unfinished recording). The message names `recover_bag` and how to run it."""

    def __init__(self, path: str | Path, problem: str) -> None:
        bag = Path(path)
        target = bag.parent if bag.name.endswith((".mcap", ".mcap" + PART_SUFFIX)) else bag
        super().__init__(
            path,
            problem,
            f"recover the complete messages with: python -m rov_msgs_py.recover_bag {target} "
            "(or mcap_io.recover_bag(path))",
        )


@dataclass
class ReadStats:
    """Filled by `read_bag(..., stats=ReadStats())`: what was read and what was skipped."""

    chunks_read: int = 0
    chunks_skipped: int = 0
    messages_read: int = 0
    messages_skipped: int = 0  # from the message indexes of skipped chunks (0 if unreadable)
    problems: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class BagMessage:
    """One recorded message. `msg` is the deserialised rclpy object when decode=True."""

    topic: str
    msg_type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    msg: Any = field(default=None, compare=False)


def find_mcap(path: str | Path) -> Path:
    """The .mcap file of a bag directory (or the file itself)."""
    p = Path(path)
    if p.is_file():
        return p
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such bag directory or file")
    files = sorted(p.glob("*.mcap"))
    if not files:
        parts = sorted(p.glob("*.mcap" + PART_SUFFIX))
        hint = (
            f" (found unfinished {parts[0].name}: run python -m rov_msgs_py.recover_bag {p})"
            if parts
            else ""
        )
        raise FileNotFoundError(f"no .mcap file in {p}{hint}")
    if len(files) > 1:
        raise ValueError(f"{p}: {len(files)} .mcap splits; this reader handles one")
    return files[0]


def _damage_text(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _crc_of_range(f: Any, start: int, end: int) -> int:
    f.seek(start)
    crc, left = 0, end - start
    while left > 0:
        block = f.read(min(_CRC_BLOCK, left))
        if not block:
            break
        crc = zlib.crc32(block, crc)
        left -= len(block)
    return crc


def _check_magic(f: Any, path: Path, size: int) -> None:
    f.seek(0)
    head = f.read(len(MAGIC))
    if head == MAGIC:
        return
    if MAGIC.startswith(head):
        raise BagTruncatedError(path, f"truncated MCAP ({size} bytes, not even a header)")
    raise BagCorruptError(
        path, "not an MCAP file (bad magic bytes)", "give a bag directory or its .mcap file"
    )


@dataclass(frozen=True)
class _Opened:
    summary: Summary
    footer: Footer
    data_end_offset: int  # offset of the DataEnd record
    size: int


def _open_checked(f: Any, path: Path, *, data_crc: bool) -> _Opened:
    """Footer, summary (CRC-checked) and, with data_crc, the data-section CRC of an MCAP file."""
    size = os.fstat(f.fileno()).st_size
    _check_magic(f, path, size)
    min_size = 2 * len(MAGIC) + _DATA_END_RECORD_SIZE + _FOOTER_RECORD_SIZE
    f.seek(max(size - len(MAGIC), 0))
    if size < min_size or f.read(len(MAGIC)) != MAGIC:
        raise BagTruncatedError(
            path, f"truncated MCAP ({size} bytes, no footer/summary: cut or unfinished recording)"
        )
    try:
        f.seek(size - len(MAGIC) - _FOOTER_RECORD_SIZE)
        footer = next(StreamReader(f, skip_magic=True, record_size_limit=size).records)
    except _DAMAGE_ERRORS as e:
        raise BagCorruptError(path, f"unreadable MCAP footer ({_damage_text(e)})") from None
    if not isinstance(footer, Footer) or not 0 < footer.summary_start < size:
        raise BagTruncatedError(path, "MCAP has no summary section (index)")
    summary_end = size - len(MAGIC) - 4  # the summary CRC covers up to the footer's CRC field
    if footer.summary_crc and _crc_of_range(f, footer.summary_start, summary_end) != (
        footer.summary_crc
    ):
        raise BagCorruptError(path, "summary section CRC mismatch (index or statistics damaged)")
    try:
        f.seek(0)
        summary = make_reader(f, validate_crcs=True).get_summary()
        f.seek(footer.summary_start - _DATA_END_RECORD_SIZE)
        data_end = next(StreamReader(f, skip_magic=True, record_size_limit=size).records)
    except _DAMAGE_ERRORS as e:
        raise BagCorruptError(path, f"unreadable MCAP summary ({_damage_text(e)})") from None
    if summary is None or not isinstance(data_end, DataEnd):
        raise BagCorruptError(path, "MCAP summary or data-end record missing")
    data_end_offset = footer.summary_start - _DATA_END_RECORD_SIZE
    if data_crc and data_end.data_section_crc:
        if _crc_of_range(f, 0, data_end_offset) != data_end.data_section_crc:
            raise BagCorruptError(
                path, "data section CRC mismatch (bytes of the recording changed)"
            )
    return _Opened(summary, footer, data_end_offset, size)


def _read_chunk(f: Any, index: ChunkIndex, size: int) -> list[Any]:
    """The CRC-checked records of one chunk (ValueError/McapError/... on damage)."""
    if index.chunk_start_offset + index.chunk_length > size:
        raise EOFError(f"chunk at byte {index.chunk_start_offset} extends past the end of the file")
    f.seek(index.chunk_start_offset)
    raw = f.read(index.chunk_length)
    stream = ReadDataStream(io.BytesIO(raw))
    if stream.read1() != Opcode.CHUNK:
        raise McapError(f"no chunk record at byte {index.chunk_start_offset}")
    stream.read8()
    chunk = Chunk.read(stream)
    if chunk.uncompressed_crc == 0:
        raise McapError(f"chunk at byte {index.chunk_start_offset} has no CRC")
    return breakup_chunk(chunk, validate_crc=True)


def _chunk_message_count(f: Any, index: ChunkIndex, size: int) -> int:
    """Messages of a chunk according to its message indexes (0 when unreadable)."""
    n = 0
    for offset in index.message_index_offsets.values():
        try:
            f.seek(offset)
            rec = next(StreamReader(f, skip_magic=True, record_size_limit=size).records)
            n += len(rec.records) if isinstance(rec, MessageIndex) else 0
        except _DAMAGE_ERRORS:
            pass
    return n


def _iter_checked_messages(
    f: Any,
    path: Path,
    opened: _Opened,
    channel_ids: set[int] | None,
    on_corrupt: str,
    stats: ReadStats,
) -> Iterator[Message]:
    """Messages of the chunks (CRC-checked) in log-time order, ties in file order."""
    indexes = [
        ci
        for ci in opened.summary.chunk_indexes
        if channel_ids is None
        or not ci.message_index_offsets
        or channel_ids & set(ci.message_index_offsets)
    ]
    indexes.sort(key=lambda ci: (ci.message_start_time, ci.chunk_start_offset))
    heap: list[tuple[int, int, int, Message]] = []
    i = 0
    while i < len(indexes) or heap:
        while i < len(indexes) and (not heap or indexes[i].message_start_time <= heap[0][0]):
            ci = indexes[i]
            i += 1
            try:
                records = _read_chunk(f, ci, opened.size)
            except _DAMAGE_ERRORS as e:
                what = f"chunk at byte {ci.chunk_start_offset} is corrupt ({_damage_text(e)})"
                if on_corrupt == "raise":
                    raise BagCorruptError(path, what) from None
                stats.chunks_skipped += 1
                stats.messages_skipped += _chunk_message_count(f, ci, opened.size)
                stats.problems.append(what)
                continue
            stats.chunks_read += 1
            for k, rec in enumerate(records):
                if isinstance(rec, Message) and (
                    channel_ids is None or rec.channel_id in channel_ids
                ):
                    heapq.heappush(heap, (rec.log_time, ci.chunk_start_offset, k, rec))
        if heap:
            yield heapq.heappop(heap)[3]


def read_bag(
    path: str | Path,
    topics: Iterable[str] | None = None,
    *,
    decode: bool = True,
    on_corrupt: str = "raise",
    stats: ReadStats | None = None,
) -> Iterator[BagMessage]:
    """Iterate messages in log-time order; decode=True deserialises with rclpy.

    Before the first message it checks the file: MCAP magic, footer, summary CRC and (with
    on_corrupt='raise') the data-section CRC; every chunk is CRC-checked before its messages are
    used. Damage raises `BagCorruptError` (a truncated/unfinished file `BagTruncatedError`, whose
    message says how to run `recover_bag`). on_corrupt='skip' drops corrupt chunks instead and
    counts them in `stats` (a `ReadStats` the caller passes). A missing footer is never skipped.
    """
    if on_corrupt not in _ON_CORRUPT:
        raise ValueError(f"on_corrupt = {on_corrupt!r}: must be one of {_ON_CORRUPT}")
    stats = ReadStats() if stats is None else stats
    deserialize = None
    classes: dict[str, type] = {}
    if decode:
        from rclpy.serialization import deserialize_message as deserialize
    mcap_path = find_mcap(path)
    with open(mcap_path, "rb") as f:
        opened = _open_checked(f, mcap_path, data_crc=on_corrupt == "raise")
        summary = opened.summary
        wanted = set(topics) if topics is not None else None
        channel_ids = (
            None
            if wanted is None
            else {cid for cid, ch in summary.channels.items() if ch.topic in wanted}
        )
        expected = summary.statistics.message_count if summary.statistics else None
        if expected and not summary.chunk_indexes:
            raise BagCorruptError(mcap_path, f"{expected} messages but no chunk index")
        for message in _iter_checked_messages(f, mcap_path, opened, channel_ids, on_corrupt, stats):
            channel = summary.channels.get(message.channel_id)
            schema = summary.schemas.get(channel.schema_id) if channel is not None else None
            if channel is None or schema is None:
                what = f"message on unknown channel/schema id {message.channel_id}"
                if on_corrupt == "raise":
                    raise BagCorruptError(mcap_path, what)
                stats.messages_skipped += 1
                stats.problems.append(what)
                continue
            obj = None
            if deserialize is not None:
                if schema.name not in classes:
                    classes[schema.name] = message_class(schema.name)
                obj = deserialize(message.data, classes[schema.name])
            stats.messages_read += 1
            yield BagMessage(
                channel.topic,
                schema.name,
                message.log_time,
                message.publish_time,
                message.data,
                obj,
            )
        if (
            on_corrupt == "raise"
            and channel_ids is None
            and expected is not None
            and stats.messages_read != expected
        ):
            raise BagCorruptError(
                mcap_path, f"read {stats.messages_read} messages, the summary says {expected}"
            )


def verify_bag(path: str | Path) -> int:
    """Check every CRC and record of a bag without decoding; returns its message count.

    Raises `BagCorruptError` / `BagTruncatedError` (one-line messages) on damage.
    """
    return sum(1 for _ in read_bag(path, decode=False))


@dataclass(frozen=True)
class BagInfo:
    """Summary of a bag from its MCAP summary section."""

    message_count: int
    start_ns: int
    end_ns: int
    topics: dict[str, str]  # topic -> type
    counts: dict[str, int]  # topic -> messages
    qos: dict[str, list[QosSpec]]


def bag_info(path: str | Path) -> BagInfo:
    """Read the MCAP summary (statistics, channels, schemas); the summary CRC is checked."""
    mcap_path = find_mcap(path)
    with open(mcap_path, "rb") as f:
        summary = _open_checked(f, mcap_path, data_crc=False).summary
    if summary.statistics is None:
        raise BagCorruptError(mcap_path, "MCAP file has no statistics record")
    st = summary.statistics
    topics, counts, qos = {}, {}, {}
    for cid, ch in summary.channels.items():
        sc = summary.schemas.get(ch.schema_id)
        topics[ch.topic] = sc.name if sc is not None else ""
        counts[ch.topic] = st.channel_message_counts.get(cid, 0)
        qos[ch.topic] = parse_offered_qos_profiles(ch.metadata.get("offered_qos_profiles", ""))
    return BagInfo(
        st.message_count, st.message_start_time, st.message_end_time, topics, counts, qos
    )


def read_metadata_yaml(bag_dir: str | Path) -> dict[str, Any]:
    """The rosbag2_bagfile_information mapping of a bag directory."""
    with open(Path(bag_dir) / "metadata.yaml", encoding="utf-8") as f:
        return yaml.safe_load(f)["rosbag2_bagfile_information"]


# ---------------------------------------------------------------- recovery
@dataclass(frozen=True)
class RecoveryReport:
    """What `recover_bag` / `ensure_bag_closed` did.

    recovered: messages written to the new bag; dropped: messages known to be lost (in corrupt
    chunks, on channels whose schema was lost, or missing against the count the original's
    summary / metadata.yaml gave); expected: that original count when known, else None;
    tail_bytes: bytes after the last complete record that were discarded (a cut chunk whose
    message count is unknown when expected is None); bad_chunks: chunks that failed their CRC.
    """

    source: Path
    bag_dir: Path
    recovered: int
    dropped: int
    expected: int | None
    bad_chunks: int
    tail_bytes: int
    problem: str  # first damage found ('' = none)

    def line(self) -> str:
        """One-line human summary."""
        exp = "unknown" if self.expected is None else str(self.expected)
        text = (
            f"recovered {self.recovered} messages into {self.bag_dir} "
            f"(dropped {self.dropped}, expected {exp}, {self.bad_chunks} corrupt chunks, "
            f"{self.tail_bytes} trailing bytes discarded)"
        )
        return text + (f"; damage: {self.problem}" if self.problem else "")


@dataclass
class _Salvage:
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    dropped: int = 0
    bad_chunks: int = 0
    tail_bytes: int = 0
    problem: str = ""
    expected: int | None = None

    def note(self, problem: str) -> None:
        if not self.problem:
            self.problem = " ".join(problem.split())

    def add_records(self, records: Iterable[Any]) -> None:
        for rec in records:
            if isinstance(rec, Schema):
                self.schemas.setdefault(rec.id, rec)
            elif isinstance(rec, Channel):
                self.channels.setdefault(rec.id, rec)
            elif isinstance(rec, Message):
                self.messages.append(rec)


def _salvage_indexed(f: Any, opened: _Opened, sv: _Salvage) -> None:
    """Closed file with an intact summary: every chunk on its own, corrupt ones counted."""
    sv.schemas.update(opened.summary.schemas)
    sv.channels.update(opened.summary.channels)
    if opened.summary.statistics is not None:
        sv.expected = opened.summary.statistics.message_count
    for ci in sorted(opened.summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        try:
            sv.add_records(_read_chunk(f, ci, opened.size))
        except _DAMAGE_ERRORS as e:
            sv.bad_chunks += 1
            sv.dropped += _chunk_message_count(f, ci, opened.size)
            sv.note(f"chunk at byte {ci.chunk_start_offset}: {_damage_text(e)}")


def _salvage_stream(f: Any, size: int, sv: _Salvage) -> None:
    """Unfinished or truncated file: read records in order up to the first damaged one."""
    f.seek(0)
    records = StreamReader(f, skip_magic=False, emit_chunks=True, record_size_limit=size).records
    good_end = 0
    after_bad_chunk = False
    while True:
        try:
            rec = next(records)
        except StopIteration:
            break
        except _DAMAGE_ERRORS as e:
            sv.tail_bytes = size - good_end
            sv.note(f"unreadable record at byte {good_end}: {_damage_text(e)}")
            break
        good_end = f.tell()
        if isinstance(rec, Chunk):
            after_bad_chunk = False
            try:
                if rec.uncompressed_crc == 0:
                    raise McapError("chunk has no CRC")
                sv.add_records(breakup_chunk(rec, validate_crc=True))
            except _DAMAGE_ERRORS as e:
                sv.bad_chunks += 1
                after_bad_chunk = True
                sv.note(f"chunk ending at byte {good_end}: {_damage_text(e)}")
        elif isinstance(rec, MessageIndex):
            if after_bad_chunk:
                sv.dropped += len(rec.records)
        elif isinstance(rec, DataEnd | Footer):
            break
        else:
            after_bad_chunk = False
            sv.add_records([rec])


def _source_of(path: Path) -> tuple[Path, Path]:
    """(damaged MCAP file, its bag directory) of a bag directory or a file path."""
    if path.is_file():
        return path, path.parent
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such bag directory or file")
    own = path / (mcap_file_name(path) + PART_SUFFIX)
    if own.is_file():
        return own, path
    parts = sorted(path.glob("*.mcap" + PART_SUFFIX))
    if len(parts) == 1:
        return parts[0], path
    mcaps = sorted(path.glob("*.mcap"))
    if len(parts) + len(mcaps) == 1:
        return mcaps[0], path
    if not parts and not mcaps:
        raise FileNotFoundError(f"{path}: no .mcap or .mcap{PART_SUFFIX} file to recover")
    raise ValueError(f"{path}: {len(parts) + len(mcaps)} MCAP files; give the one to recover")


def _salvage(source: Path) -> _Salvage:
    sv = _Salvage()
    with open(source, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size == 0:
            sv.note("empty file")
            return sv
        _check_magic(f, source, size)
        try:
            opened = _open_checked(f, source, data_crc=False)
        except BagCorruptError as e:
            sv.note(e.problem)
            _salvage_stream(f, size, sv)
        else:
            _salvage_indexed(f, opened, sv)
    return sv


def _source_metadata(bag_dir: Path) -> dict[str, Any]:
    try:
        meta = read_metadata_yaml(bag_dir)
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return {}
    return meta if isinstance(meta, dict) else {}


def recover_bag(path: str | Path, out: str | Path | None = None) -> RecoveryReport:
    """Rewrite a damaged or unfinished bag into a complete rosbag2-layout bag.

    `path`: a bag directory, its `<name>_0.mcap` or a `.mcap.part` left by a killed recorder.
    Schemas (ros2msg text), type hashes and offered QoS are copied from the damaged file's own
    schema/channel records, so no ROS environment (AMENT_PREFIX_PATH) is needed. Every message
    of a CRC-valid chunk is kept; with an intact summary each chunk is checked on its own,
    otherwise the file is read in order up to the first unreadable record.

    out=None recovers in place: the new `<dir>_0.mcap` and metadata.yaml replace the damaged
    files; a `.part` is deleted and a damaged `.mcap` is kept as `<file>.damaged`. With `out` the
    new bag is the directory `out` (must not exist or be empty) and the source is untouched.
    The bag is written in a temporary sibling folder that is removed on any failure, so a retry
    works. Raises FileNotFoundError, BagCorruptError (not an MCAP file) or ValueError (an intact
    bag: nothing to recover).
    """
    source, src_dir = _source_of(Path(path))
    is_part = source.name.endswith(PART_SUFFIX)
    if not is_part and out is None:
        try:
            verify_bag(source)
        except BagCorruptError:
            pass
        else:
            raise ValueError(f"{source}: complete bag with valid CRCs; nothing to recover")
    sv = _salvage(source)
    meta = _source_metadata(src_dir)
    if sv.expected is None and isinstance(meta.get("message_count"), int):
        sv.expected = meta["message_count"]
    target = Path(out) if out is not None else src_dir
    if out is not None and target.exists() and (not target.is_dir() or any(target.iterdir())):
        raise FileExistsError(f"--out {target}: exists and is not an empty directory")
    kept: list[Message] = []
    topics: dict[int, tuple[Channel, Schema]] = {}
    for cid, ch in sv.channels.items():
        sc = sv.schemas.get(ch.schema_id)
        if sc is not None and sc.encoding == SCHEMA_ENCODING:
            topics[cid] = (ch, sc)
    for m in sv.messages:
        if m.channel_id in topics:
            kept.append(m)
        else:
            sv.dropped += 1
            sv.note(f"messages on channel {m.channel_id} without a ros2msg schema")
    kept.sort(key=lambda m: m.log_time)  # stable: ties keep file order
    if sv.expected is not None:
        sv.dropped = max(sv.dropped, sv.expected - len(kept))
    custom = {str(k): str(v) for k, v in (meta.get("custom_data") or {}).items()}
    custom["recovered_from"] = source.name
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp_root = Path(tempfile.mkdtemp(prefix=f".{target.name}.recovering.", dir=target.parent))
    try:
        new_dir = tmp_root / target.name
        with BagWriter(new_dir, custom_data=custom) as w:
            for ch, sc in topics.values():
                w.add_topic(
                    ch.topic,
                    sc.name,
                    definition=sc.data.decode("utf-8"),
                    type_hash=ch.metadata.get("topic_type_hash", ""),
                    offered_qos_profiles=ch.metadata.get("offered_qos_profiles", ""),
                )
            for m in kept:
                ch = topics[m.channel_id][0]
                w.write_raw(ch.topic, m.data, m.log_time, m.publish_time, m.sequence)
        if out is not None:
            if target.exists():
                target.rmdir()
            os.replace(new_dir, target)
        else:
            new_mcap = target / mcap_file_name(target)
            if not is_part:
                os.replace(source, source.with_name(source.name + ".damaged"))
            os.replace(new_dir / new_mcap.name, new_mcap)
            os.replace(new_dir / "metadata.yaml", target / "metadata.yaml")
            if is_part:
                source.unlink()
            _fsync_dir(target)
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
    return RecoveryReport(
        source, target, len(kept), sv.dropped, sv.expected, sv.bad_chunks, sv.tail_bytes,
        sv.problem,
    )  # fmt: skip


def ensure_bag_closed(bag_dir: str | Path) -> RecoveryReport | None:
    """End-of-run check of a recorder's bag directory; None when the bag is already closed.

    - only a `.mcap.part` (recorder killed): `recover_bag(bag_dir)` in place, report returned;
    - a `.mcap` but no metadata.yaml (killed between rename and metadata write): metadata.yaml
      is rewritten from the MCAP's `rosbag2` metadata record, report returned;
    - a closed `.mcap` and metadata.yaml: None (the bag is not read; use `verify_bag` for that).
    Raises FileNotFoundError when the directory holds no bag file.
    """
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise FileNotFoundError(f"{bag_dir}: no such bag directory")
    parts = sorted(bag_dir.glob("*.mcap" + PART_SUFFIX))
    mcaps = sorted(bag_dir.glob("*.mcap"))
    if parts and not mcaps:
        return recover_bag(bag_dir)
    if parts:
        raise ValueError(f"{bag_dir}: both {mcaps[0].name} and {parts[0].name}; inspect by hand")
    if not mcaps:
        raise FileNotFoundError(f"{bag_dir}: no .mcap or .mcap{PART_SUFFIX} file")
    if (bag_dir / "metadata.yaml").is_file():
        return None
    source = find_mcap(bag_dir)
    with open(source, "rb") as f:
        opened = _open_checked(f, source, data_crc=False)
        f.seek(0)
        meta = None
        for rec in make_reader(f).iter_metadata():
            if rec.name == "rosbag2":
                meta = yaml.safe_load(rec.metadata["serialized_metadata"])
    if not isinstance(meta, dict):
        raise BagCorruptError(source, "no rosbag2 metadata record to rebuild metadata.yaml from")
    write_metadata_yaml(bag_dir, meta)
    n = opened.summary.statistics.message_count if opened.summary.statistics else 0
    return RecoveryReport(
        source, bag_dir, n, 0, n, 0, 0, "metadata.yaml was missing; rewritten from the MCAP"
    )
