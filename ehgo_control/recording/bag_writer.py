"""A rosbag2-compatible MCAP bag: `<dir>/<name>_0.mcap` (`_1`, ... once split) plus `metadata.yaml`.

Written the way rosbag2_storage_mcap writes it: profile `ros2`, `ros2msg` schemas with
their dependencies, `cdr` messages as received, channel metadata `offered_qos_profiles`
and `topic_type_hash`, and at close a `rosbag2` metadata record and `metadata.yaml`
(bag format version 9). Small chunks plus a periodic flush bound what a SIGKILL loses.

A file keeps its chunk index in memory until it is finished (about 2 KiB per chunk, a chunk
every half second or 256 KiB), so a long recording is split, as rosbag2's `--max-bag-duration`
splits it: after `max_file_duration_s` of receive time the file is finished and the next
begins, with every schema, channel and metadata record again, each file complete on its own.
"""

from __future__ import annotations

import contextlib
import errno
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import yaml
from mcap.writer import CompressionType, Writer

from ehgo_control.recording.ros2_schema import message_definition, type_hash
from qarm_ros.files import replace_text

BAG_VERSION = 9
# The room kept free on the bag's filesystem: the writer stops while the bag can still be finished
# (its summary and metadata.yaml) and the run's own results (metrics, figures) still fit.
RESERVE_BYTES = 64 * 1024 * 1024
RESERVE_SHARE = 0.2  # of a small filesystem (a test's tmpfs): the reserve is the smaller of the two
CHECK_EVERY = 128  # messages between two looks at the free space


class DiskNearlyFull(OSError):
    """The bag's filesystem has less free than the writer's reserve: stop and finish the bag."""

    def __init__(self, free: int, reserve: int, path: Path) -> None:
        super().__init__(errno.ENOSPC, f"the disk is nearly full ({free / 2**20:.1f} MiB free, under the reserve "
                                       f"of {reserve / 2**20:.1f} MiB)", str(path))


@dataclass
class _File:
    path: Path
    first_ns: int | None = None
    last_ns: int = 0
    count: int = 0

    def info(self) -> dict[str, Any]:
        start = self.first_ns or 0
        return {"path": self.path.name, "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": max(0, self.last_ns - start)}, "message_count": self.count}


@dataclass
class _Topic:
    channel_id: int
    type_name: str
    qos: list[dict[str, Any]]
    type_hash: str
    count: int = 0


class BagWriter:
    """Raw CDR messages in, a bag that ros2 bag, Foxglove and rosbags all open."""

    def __init__(self, directory: Path, chunk_size: int = 256 * 1024, flush_period_s: float = 0.5,
                 max_file_duration_s: float = 0.0) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.chunk_size = chunk_size
        self.max_file_ns = int(max_file_duration_s * 1e9)  # 0: one file
        self._schemas: dict[str, tuple[int, bytes]] = {}
        self.topics: dict[str, _Topic] = {}
        self._channels: list[tuple[str, int, dict[str, str]]] = []  # as registered: topic, schema id, metadata
        self.metadata: list[tuple[str, dict[str, str]]] = []  # every record added, in order
        self.files: list[_File] = []
        self._flush_period = flush_period_s
        self._last_flush = time.monotonic()
        self.closed = False
        self.reserve = min(RESERVE_BYTES, int(RESERVE_SHARE * shutil.disk_usage(self.directory).total))
        self._written = 0
        self._begin_file()

    @property
    def path(self) -> Path:
        """The file being written."""
        return self.files[-1].path

    def _begin_file(self) -> None:
        """A new file, holding every schema, channel and metadata record so far (same ids)."""
        self.files.append(_File(self.directory / f"{self.directory.name}_{len(self.files)}.mcap"))
        self._file: IO[bytes] = open(self.path, "wb")  # noqa: SIM115 - closed in _finish_file()
        self._writer = Writer(self._file, chunk_size=self.chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="qarm_ehgo")
        for name, (sid, data) in self._schemas.items():
            assert self._writer.register_schema(name=name, encoding="ros2msg", data=data) == sid
        for topic, sid, meta in self._channels:
            cid = self._writer.register_channel(topic=topic, message_encoding="cdr", schema_id=sid, metadata=meta)
            assert cid == self.topics[topic].channel_id  # ids are given in order: the same in every file
        for name, values in self.metadata:
            self._writer.add_metadata(name=name, data=values)

    def _finish_file(self) -> None:
        info = self.bag_info()
        self._writer.add_metadata(name="rosbag2", data={"serialized_metadata": yaml.safe_dump(info, sort_keys=False)})
        self._writer.finish()
        self._file.close()

    def add_topic(
        self, topic: str, type_name: str, qos: list[dict[str, Any]], schema_text: str | None = None,
        qos_text: str | None = None,
    ) -> None:
        """Register a topic; `schema_text`/`qos_text` copy them from another bag as they were."""
        if topic in self.topics:
            return
        if type_name not in self._schemas:
            text = schema_text if schema_text is not None else message_definition(type_name)
            data = text.encode()
            self._schemas[type_name] = (self._writer.register_schema(name=type_name, encoding="ros2msg", data=data),
                                        data)
        schema_id = self._schemas[type_name][0]
        digest = type_hash(type_name)
        if qos_text is None:
            qos_text = yaml.safe_dump(qos, sort_keys=False) if qos else ""
        elif qos_text and not qos:
            qos = yaml.safe_load(qos_text) or []
        meta = {"offered_qos_profiles": qos_text, "topic_type_hash": digest}
        channel_id = self._writer.register_channel(topic=topic, message_encoding="cdr", schema_id=schema_id,
                                                   metadata=meta)
        self._channels.append((topic, schema_id, meta))
        self.topics[topic] = _Topic(channel_id, type_name, qos, digest)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        t = self.topics[topic]
        file = self.files[-1]
        if self.max_file_ns and file.first_ns is not None and log_time_ns - file.first_ns >= self.max_file_ns:
            self._finish_file()
            self._begin_file()
            file = self.files[-1]
        self._writer.add_message(channel_id=t.channel_id, log_time=log_time_ns, data=data,
                                 publish_time=publish_time_ns, sequence=t.count)
        t.count += 1
        self._written += 1
        file.count += 1
        file.first_ns = log_time_ns if file.first_ns is None else min(file.first_ns, log_time_ns)
        file.last_ns = max(file.last_ns, log_time_ns)
        if self._written % CHECK_EVERY == 0:
            free = shutil.disk_usage(self.directory).free
            if free < self.reserve:
                raise DiskNearlyFull(free, self.reserve, self.path)
        now = time.monotonic()
        if now - self._last_flush >= self._flush_period:
            self._writer.flush()  # closes the open chunk: a SIGKILL loses at most one period
            self._last_flush = now

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """A metadata record, written into this file and every later one."""
        data = {k: str(v) for k, v in values.items()}
        self.metadata.append((name, data))
        self._writer.add_metadata(name=name, data=data)

    def bag_info(self) -> dict[str, Any]:
        """The rosbag2 BagMetadata (v9) of what has been written."""
        starts = [f.first_ns for f in self.files if f.first_ns is not None]
        start = min(starts, default=0)
        duration = max(0, max(f.last_ns for f in self.files) - start)
        count = sum(t.count for t in self.topics.values())
        return {
            "version": BAG_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": name, "type": t.type_name, "serialization_format": "cdr",
                        "offered_qos_profiles": t.qos, "type_description_hash": t.type_hash,
                    },
                    "message_count": t.count,
                }
                for name, t in self.topics.items()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [f.path.name for f in self.files],
            "files": [f.info() for f in self.files],
            "custom_data": {},
            "ros_distro": "jazzy",
        }

    def close(self) -> None:
        """Finish the file (summary, index, rosbag2 record) and write metadata.yaml."""
        if self.closed:
            return
        self.closed = True
        self._finish_file()
        info = self.bag_info()
        meta = self.directory / "metadata.yaml"
        replace_text(meta, yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))

    def abort(self) -> None:
        """Stop without finishing (e.g. the disk is full): close what can be closed."""
        self.closed = True
        with contextlib.suppress(OSError):
            self._file.close()

    def counts(self) -> dict[str, int]:
        return {name: t.count for name, t in self.topics.items()}
