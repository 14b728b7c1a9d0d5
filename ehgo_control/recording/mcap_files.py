"""A run's MCAP file: found in its folder, checked, recovered when a SIGKILL left it unfinished,
and its metadata (run_info, each node's parameters) read."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from ehgo_control.recording.bag_writer import BagWriter


class RunReadError(Exception):
    """A recording that cannot be read; the message says what is wrong, in one line."""


def _mcap_file(path: Path) -> Path:
    if path.is_dir():
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise RunReadError(f"{path}: no .mcap file in this folder")
        return files[0]
    if not path.exists():
        raise RunReadError(f"{path}: no such file")
    return path


def _check_magic(file: Path) -> None:
    with open(file, "rb") as f:
        head = f.read(8)
    if head != b"\x89MCAP0\r\n":
        raise RunReadError(f"{file}: not an MCAP file")


def readable_bag(path: Path) -> tuple[Path, bool]:
    """The .mcap of a run folder or file, checked; a copy recovered first if it was cut short.

    Returns the file to read and whether it is a recovered copy (see `recover`).
    """
    file = _mcap_file(path)
    _check_magic(file)
    if has_summary(file) and (file.parent / "metadata.yaml").exists():
        return file, False
    return next(recover(file).glob("*.mcap")), True


def has_summary(file: Path) -> bool:
    try:
        with open(file, "rb") as f:
            return make_reader(f).get_summary() is not None
    except Exception:
        return False


def recover(file: Path) -> Path:
    """Stream the complete records of an unfinished bag into `<dir>/recovered/`; return that dir.

    Messages and the metadata written as the run went (run_info at the start, each node's
    parameters) are kept, so a killed run's scenario and gains survive.
    """
    out = file.parent / "recovered"
    writer = BagWriter(out)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with open(file, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Metadata) and record.name != "rosbag2":
                    writer.add_metadata(record.name, dict(record.metadata))
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    ch = channels[record.channel_id]
                    if ch.topic not in writer.topics:
                        schema = schemas[ch.schema_id]
                        writer.add_topic(ch.topic, schema.name, [], schema_text=schema.data.decode(),
                                         qos_text=ch.metadata.get("offered_qos_profiles", ""))
                    writer.write(ch.topic, record.data, record.log_time, record.publish_time)
        except Exception:
            pass
    writer.close()
    return out


def read_metadata(file: Path) -> tuple[dict[str, str], dict[str, dict[str, Any]]]:
    """The run's facts (run_info) and each node's parameters, by the node's full name."""
    run_info: dict[str, str] = {}
    params: dict[str, dict[str, Any]] = {}
    try:
        with open(file, "rb") as f:
            for meta in make_reader(f).iter_metadata():
                if meta.name == "run_info":
                    run_info.update(meta.metadata)
                elif meta.name.startswith("parameters:"):
                    params[meta.name.split(":", 1)[1]] = {k: json.loads(v) for k, v in meta.metadata.items()}
    except Exception:
        pass
    return run_info, params
