"""rosbag2-compatible MCAP bags: writer, reader, crash recovery (DESIGN.md section 8).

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
did not close": `recover_bag` salvages every complete chunk from it.

No rclpy import at module level; `write_message` and `read_bag(decode=True)` import
rclpy.serialization lazily.
"""

from __future__ import annotations

import importlib
import os
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from . import msgdef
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
    qos: list[QosSpec]
    type_hash: str
    channel_id: int
    count: int = 0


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
            self._stream, chunk_size=chunk_size, compression=_COMPRESSION[compression]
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
    ) -> None:
        """Register a topic once (schema with the full .msg definition, channel with QoS)."""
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
        profiles = [] if qos is None else ([qos] if isinstance(qos, QosSpec) else list(qos))
        type_hash = msgdef.type_hash(msg_type)
        channel_id = self._writer.register_channel(
            topic=topic,
            message_encoding=MESSAGE_ENCODING,
            schema_id=self._schemas[msg_type],
            metadata={
                "offered_qos_profiles": offered_qos_profiles_yaml(profiles),
                "topic_type_hash": type_hash,
            },
        )
        self._topics[topic] = _Topic(topic, msg_type, profiles, type_hash, channel_id)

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
                        "offered_qos_profiles": [q.to_rosbag2_dict() for q in t.qos],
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
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


# ---------------------------------------------------------------- reading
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
    files = sorted(p.glob("*.mcap"))
    if not files:
        parts = sorted(p.glob("*.mcap" + PART_SUFFIX))
        hint = f" (found unfinished {parts[0].name}: use recover_bag)" if parts else ""
        raise FileNotFoundError(f"no .mcap file in {p}{hint}")
    if len(files) > 1:
        raise ValueError(f"{p}: {len(files)} .mcap splits; this reader handles one")
    return files[0]


def read_bag(
    path: str | Path, topics: Iterable[str] | None = None, *, decode: bool = True
) -> Iterator[BagMessage]:
    """Iterate messages in log-time order; decode=True deserialises with rclpy."""
    deserialize = None
    classes: dict[str, type] = {}
    if decode:
        from rclpy.serialization import deserialize_message as deserialize
    with open(find_mcap(path), "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(
            topics=list(topics) if topics is not None else None, log_time_order=True
        ):
            msg_type = schema.name if schema is not None else ""
            obj = None
            if deserialize is not None:
                if msg_type not in classes:
                    classes[msg_type] = message_class(msg_type)
                obj = deserialize(message.data, classes[msg_type])
            yield BagMessage(
                channel.topic, msg_type, message.log_time, message.publish_time, message.data, obj
            )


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
    """Read the MCAP summary (statistics, channels, schemas)."""
    with open(find_mcap(path), "rb") as f:
        summary = make_reader(f).get_summary()
    if summary is None or summary.statistics is None:
        raise ValueError(f"{path}: MCAP file has no summary/statistics")
    st = summary.statistics
    topics, counts, qos = {}, {}, {}
    for cid, ch in summary.channels.items():
        topics[ch.topic] = summary.schemas[ch.schema_id].name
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
def recover_bag(bag_dir: str | Path) -> int:
    """Rewrite an unfinished `<name>_0.mcap.part` into a complete bag; returns messages saved.

    The part file is streamed record by record; everything up to the first truncated record
    (the last incomplete chunk) is kept. The part file is removed only after the new bag closed.
    """
    bag_dir = Path(bag_dir)
    part = bag_dir / (mcap_file_name(bag_dir) + PART_SUFFIX)
    if not part.is_file():
        raise FileNotFoundError(f"no unfinished recording {part}")
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    with open(part, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
        except (McapError, EOFError, ValueError, Exception):
            pass
    tmp_dir = bag_dir.with_name(bag_dir.name + ".recovering")
    salvage = bag_dir / (bag_dir.name + ".salvaged")
    tmp_dir.mkdir()
    # The writer names its file after the directory, so write into a directory of the final name.
    final_tmp = tmp_dir / bag_dir.name
    with BagWriter(final_tmp, custom_data={"recovered_from": part.name}) as w:
        for ch in channels.values():
            sc = schemas[ch.schema_id]
            w.add_topic(
                ch.topic,
                sc.name,
                parse_offered_qos_profiles(ch.metadata.get("offered_qos_profiles", "")),
                definition=sc.data.decode("utf-8"),
            )
        for m in sorted(messages, key=lambda m: m.log_time):
            w.write_raw(channels[m.channel_id].topic, m.data, m.log_time, m.publish_time)
    part.rename(salvage)
    for item in final_tmp.iterdir():
        os.replace(item, bag_dir / item.name)
    final_tmp.rmdir()
    tmp_dir.rmdir()
    salvage.unlink()
    return len(messages)
