"""Fast fixed-offset views of CDR payloads, straight from an MCAP file's chunks (no deserialiser)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import zstandard
from mcap.reader import make_reader

from ehgo_control.recording.mcap_files import RunReadError


def _cdr_align(off: int, a: int) -> int:
    """CDR alignment, counted from the end of the 4-byte encapsulation header."""
    return 4 + (off - 4 + a - 1) // a * a


def _u32(payload: bytes, off: int) -> int:
    return int.from_bytes(payload[off:off + 4], "little")


def _joint_state_layout(payload: bytes) -> tuple[int, int, int]:
    """(end of the names, offset of the position doubles, joint count) of a CDR JointState."""
    off = 12 + 4 + _u32(payload, 12)  # past the stamp and frame_id
    off = _cdr_align(off, 4)
    names = _u32(payload, off)
    off += 4
    for _ in range(names):
        off = _cdr_align(off, 4)
        off += 4 + _u32(payload, off)
    names_end = off
    off = _cdr_align(off, 4)
    count = _u32(payload, off)
    return names_end, _cdr_align(off + 4, 8), count


def channel_payloads(file: Path | list[Path] | Bag, topic: str) -> np.ndarray:
    """Every payload of `topic` as rows of a (messages, size) uint8 array, when all have one size."""
    return channel_records(file, topic)[0]


class Bag:
    """An indexed bag's files (one, or several once split): each file's summary, read once, and its
    chunks, each decompressed once (`cached`). Channel ids are looked up per file, by topic."""

    def __init__(self, files: Path | list[Path], cached: bool = False) -> None:
        self.files = [files] if isinstance(files, Path) else list(files)
        self.file = self.files[0]
        self.summaries = []
        for file in self.files:
            with open(file, "rb") as f:
                summary = make_reader(f).get_summary()
            if summary is None:
                raise RunReadError(f"{file}: no summary (unfinished file); use load_run")
            self.summaries.append(summary)
        self.cached = cached
        self._chunks: dict[tuple[int, int], np.ndarray] = {}
        self._dctx = zstandard.ZstdDecompressor()

    def counts(self) -> dict[str, int]:
        """Every topic's message count, over all files (from their statistics)."""
        counts: dict[str, int] = {}
        for summary in self.summaries:
            if summary.statistics is None:
                raise RunReadError(f"{self.file}: a file without statistics; use load_run")
            for c in summary.channels.values():
                counts[c.topic] = counts.get(c.topic, 0) + summary.statistics.channel_message_counts.get(c.id, 0)
        return counts

    def chunks(self, topic: str) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Per chunk holding `topic`'s messages: the decompressed chunk and the offsets of its messages
        (from the channel's MessageIndex, in log-time order); files, then chunks, in order."""
        for k, (file, summary) in enumerate(zip(self.files, self.summaries, strict=True)):
            cid = next((c.id for c in summary.channels.values() if c.topic == topic), None)
            if cid is None:
                continue
            with open(file, "rb") as f:
                for ci in summary.chunk_indexes:
                    if cid not in ci.message_index_offsets:
                        continue
                    f.seek(ci.message_index_offsets[cid])
                    head = f.read(1 + 8 + 2 + 4)
                    n_bytes = int.from_bytes(head[11:15], "little")
                    pairs = np.frombuffer(f.read(n_bytes), dtype="<u8").reshape(-1, 2)
                    buf = self._chunks.get((k, ci.chunk_start_offset))
                    if buf is None:
                        buf = self._decompress(f, ci, file)
                        if self.cached:
                            self._chunks[k, ci.chunk_start_offset] = buf
                    yield buf, pairs[:, 1].astype(np.int64)

    def _decompress(self, f: Any, ci: Any, file: Path) -> np.ndarray:
        f.seek(ci.chunk_start_offset)
        rec = f.read(ci.chunk_length)
        comp_len = int.from_bytes(rec[37:41], "little")
        comp = rec[41:41 + comp_len].decode()
        body = rec[41 + comp_len + 8:]
        if comp == "zstd":
            data = self._dctx.decompress(body, max_output_size=ci.uncompressed_size)
        elif comp == "":
            data = body
        else:
            raise RunReadError(f"{file}: chunk compression {comp!r} has no fast path; use load_run")
        return np.frombuffer(data, dtype=np.uint8)


def _bag(file: Path | list[Path] | Bag) -> Bag:
    return file if isinstance(file, Bag) else Bag(file)


def channel_records(file: Path | list[Path] | Bag, topic: str) -> tuple[np.ndarray, np.ndarray]:
    """Every payload of `topic` as rows of a (messages, size) uint8 array, when all have one size, and
    each message's log time (ns), in the file's order (chunks in order, by log time within each).

    Vectorised through the MCAP index: numpy gathers each chunk's messages in one go, so no
    Python code runs per message. Raises RunReadError when sizes differ or the file has no
    index (use load_run, which recovers such files).
    """
    rows: list[np.ndarray] = []
    logs: list[np.ndarray] = []
    size = -1
    bag = _bag(file)
    for buf, offs in bag.chunks(topic):
        lengths = buf[offs[:, None] + 1 + np.arange(8)].copy().view("<u8")[:, 0].astype(np.int64)
        sizes = lengths - 22  # channel id, sequence, log time, publish time
        if len(sizes) and (size < 0):
            size = int(sizes[0])
        if np.any(sizes != size):
            raise RunReadError(f"{bag.file}: {topic} messages differ in size; use load_run")
        logs.append(buf[offs[:, None] + 1 + 8 + 6 + np.arange(8)].copy().view("<u8")[:, 0].astype(np.int64))
        rows.append(buf[(offs + 1 + 8 + 22)[:, None] + np.arange(size)])
    if not rows:
        return np.zeros((0, 0), dtype=np.uint8), np.zeros(0, dtype=np.int64)
    return np.concatenate(rows), np.concatenate(logs)


def channel_messages(file: Path | list[Path] | Bag, topic: str) -> list[tuple[int, bytes]]:
    """(log time, payload) of every message of `topic`, any sizes, in the file's order."""
    out = []
    for buf, offs in _bag(file).chunks(topic):
        for off in offs.tolist():
            length = int.from_bytes(buf[off + 1:off + 9].tobytes(), "little")
            log = int.from_bytes(buf[off + 15:off + 23].tobytes(), "little")
            out.append((log, buf[off + 31:off + 9 + length].tobytes()))
    return out


def joint_state_arrays(file: Path | list[Path], topic: str = "/qarm/joint_states") -> tuple[np.ndarray, np.ndarray]:
    """Stamps (ns) and positions of every JointState on `topic`, from fixed-offset raw views.

    When every message has the same size and the same names (the sim's do), the positions sit
    at one offset, so they are viewed with numpy instead of being deserialised one by one.
    Otherwise RunReadError: use load_run.
    """
    raw = channel_payloads(file, topic)
    if raw.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 0))
    names_end, pos_off, count = _joint_state_layout(raw[0].tobytes())
    if not (raw[:, 12:names_end] == raw[0, 12:names_end]).all():
        raise RunReadError(f"{file}: {topic} messages differ in their names; use load_run")
    stamp = np.ascontiguousarray(raw[:, 4:12]).view("<u4")
    stamp_ns = stamp[:, 0].astype(np.int64) * 1_000_000_000 + stamp[:, 1]
    positions = np.ascontiguousarray(raw[:, pos_off:pos_off + 8 * count]).view("<f8")
    order = np.argsort(stamp_ns, kind="stable")
    return stamp_ns[order], positions[order]
