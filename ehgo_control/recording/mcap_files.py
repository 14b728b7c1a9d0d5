"""A run's MCAP files: found in its folder (one, or several once the recorder split it), checked,
recovered when a SIGKILL left the last unfinished, and its metadata (run_info, each node's
parameters) read."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import yaml
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from ehgo_control.recording.bag_writer import BagWriter

FAULT_FILE = "fault.txt"  # in a run folder: the one line of the fault that stopped the run (experiment.run.runner)


class RunReadError(Exception):
    """A recording that cannot be read; the message says what is wrong, in one line."""


def _file_index(file: Path) -> int:
    found = re.search(r"_(\d+)\.mcap$", file.name)
    return int(found.group(1)) if found else 0


def bag_files(path: Path) -> list[Path]:
    """The .mcap files of a run folder in their order (metadata.yaml's, else by the `_N` suffix),
    or the one file given."""
    if path.is_dir():
        files = sorted(path.glob("*.mcap"), key=lambda f: (_file_index(f), f.name))
        if not files:
            raise RunReadError(f"{path}: no .mcap file in this folder")
        try:
            listed = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"][
                "relative_file_paths"]
            in_order = [path / name for name in listed]
            if in_order and all(f.exists() for f in in_order):
                return in_order
        except (OSError, KeyError, TypeError, yaml.YAMLError):
            pass
        return files
    if not path.exists():
        raise RunReadError(f"{path}: no such file")
    return [path]


def _check_magic(file: Path) -> None:
    with open(file, "rb") as f:
        head = f.read(8)
    if head != b"\x89MCAP0\r\n":
        raise RunReadError(f"{file}: not an MCAP file")


def readable_bag(path: Path) -> tuple[list[Path], bool]:
    """The .mcap files of a run folder (or the file given), checked; a copy recovered first if one
    was cut short or the folder's metadata.yaml is missing.

    Returns the files to read, in order, and whether they are a recovered copy (see `recover`).
    """
    files = bag_files(path)
    for file in files:
        _check_magic(file)
    if all(has_summary(f) for f in files) and (files[0].parent / "metadata.yaml").exists():
        return files, False
    return bag_files(recover(files)), True


def has_summary(file: Path) -> bool:
    try:
        with open(file, "rb") as f:
            return make_reader(f).get_summary() is not None
    except Exception:
        return False


def recover(files: list[Path]) -> Path:
    """Stream the complete records of an unfinished bag's files into one file in `<dir>/recovered/`;
    return that dir.

    Messages and the metadata written as the run went (run_info at the start, each node's
    parameters) are kept, so a killed run's scenario and gains survive.
    """
    writer = BagWriter(files[0].parent / "recovered")
    for file in files:
        _stream_into(writer, file)
    writer.close()
    return writer.directory


def _stream_into(writer: BagWriter, file: Path) -> None:
    """One file's complete records into `writer` (each metadata record once, however many files hold it)."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    seen = {(name, tuple(sorted(values.items()))) for name, values in writer.metadata}
    with open(file, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Metadata) and record.name != "rosbag2":
                    if (record.name, tuple(sorted(record.metadata.items()))) not in seen:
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


def read_metadata(files: list[Path]) -> tuple[dict[str, str], dict[str, dict[str, Any]]]:
    """The run's facts (run_info) and each node's parameters, by the node's full name."""
    run_info: dict[str, str] = {}
    params: dict[str, dict[str, Any]] = {}
    for file in files:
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
