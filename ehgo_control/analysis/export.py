"""A run, or a table of results, in the user's own tools: Parquet (pandas, with the run's info as
metadata), MATLAB (.mat, a struct per signal with its time base) and CSV (with the info beside it).

    analyze_run RUN --export parquet mat csv      # RUN/export/<run>.parquet, .mat, .csv
    export_table(rows, "robustness", "mat", out)  # one row per run or per twin (robustness, tuning, matrix)

MATLAB or Octave: `S = load('run.mat'); plot(S.y_rad.t, S.y_rad.values)`; each per-joint signal is
a struct with `t` (s, N x 1), `values` (N x 4), `joints` and `unit`; per-sample signals (the tool
points, the tool errors) have `values` of N x 1 or N x 3; `info` holds the run's info.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from scipy.io import savemat

from ehgo_control.analysis.runs import RecordedRun

FORMATS = ("parquet", "csv", "mat")
META_KEY = b"qarm_ehgo"


def _unit(name: str) -> str:
    for suffix, unit in (("_rad_s2", "rad/s^2"), ("_rad_s", "rad/s"), ("_rad", "rad"), ("_A", "A"), ("_m", "m")):
        if name.endswith(suffix):
            return unit
    return "u" if name.startswith("u") else ("duty" if name == "duty" else "")


def _plain(value: Any) -> Any:
    """A value savemat can write (None and nested dicts made plain)."""
    if value is None:
        return ""
    if isinstance(value, Mapping):
        return {_field(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return np.array([_plain(v) for v in value], dtype=object) if value else np.zeros((0,))
    return value


def _field(name: str) -> str:
    """A MATLAB field name: letters, digits, underscores, a letter first."""
    out = re.sub(r"\W", "_", str(name))
    return out if out[:1].isalpha() else f"f_{out}"


def mat_struct(df: pd.DataFrame, info: Mapping[str, Any]) -> dict[str, Any]:
    """The frame as MATLAB structs: per-joint signals grouped, per-sample ones (tool points by stem) apart."""
    t = df.index.to_numpy(dtype=float)[:, None]
    groups: dict[str, list[str]] = {}
    for col in df.columns:
        stem = col.split(".", 1)[0] if "." in col else re.sub(r"_[xyz]_m$", "_m", col)
        groups.setdefault(stem, []).append(col)
    out: dict[str, Any] = {"info": _plain(dict(info)), "t": t}
    for stem, cols in groups.items():
        per_joint = "." in cols[0]
        labels = [c.split(".", 1)[1] if per_joint else c for c in cols]
        out[_field(stem)] = {"t": t, "values": df[cols].to_numpy(dtype=float),
                             ("joints" if per_joint else "columns"): np.array(labels, dtype=object),
                             "unit": _unit(cols[0].split(".", 1)[0])}
    return out


def _parquet(df: pd.DataFrame, path: Path, info: Mapping[str, Any]) -> None:
    """The frame as Parquet, `info` as JSON in the schema's metadata."""
    table = pa.Table.from_pandas(df)
    meta = {**(table.schema.metadata or {}), META_KEY: json.dumps(dict(info)).encode()}
    pq.write_table(table.replace_schema_metadata(meta), path)


def export_run(rec: RecordedRun, fmt: str, out: Path | None = None) -> Path:
    """Write the run's frame in `fmt` under `out` (default RUN/export/); return the file."""
    if fmt not in FORMATS:
        raise ValueError(f"export format must be one of {FORMATS}, got {fmt!r}")
    folder = out or rec.path / "export"
    folder.mkdir(parents=True, exist_ok=True)
    df, info = rec.frame(), rec.info
    path = folder / f"{rec.path.name}.{fmt}"
    if fmt == "parquet":
        _parquet(df, path, info)
    elif fmt == "csv":
        df.to_csv(path)
        path.with_suffix(".info.json").write_text(json.dumps(info, indent=2))
    else:
        savemat(path, mat_struct(df, info), long_field_names=True, do_compression=True)
    return path


def read_parquet_info(path: Path | str) -> dict[str, Any]:
    """The run's info stored with a Parquet export."""
    meta = pq.read_schema(path).metadata or {}
    return dict(json.loads(meta[META_KEY])) if META_KEY in meta else {}


def export_table(rows: Sequence[Mapping[str, Any]], name: str, fmt: str, out: Path,
                 info: Mapping[str, Any] | None = None) -> Path:
    """A tidy table (one row per run or per twin; nested values flattened to `a.b` columns) in `fmt`."""
    if fmt not in FORMATS:
        raise ValueError(f"export format must be one of {FORMATS}, got {fmt!r}")
    df = pd.json_normalize([dict(r) for r in rows])
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.{fmt}"
    if fmt == "parquet":
        _parquet(df, path, info or {})
    elif fmt == "csv":
        df.to_csv(path, index=False)
    else:
        data = {_field(c): (df[c].to_numpy(dtype=float) if pd.api.types.is_numeric_dtype(df[c])
                            else df[c].astype(str).to_numpy(dtype=object)) for c in df.columns}
        savemat(path, {name: data, "columns": np.array(list(df.columns), dtype=object),
                       "info": _plain(dict(info or {}))}, long_field_names=True, do_compression=True)
    return path


RESULTS = {"robustness.json": "robustness", "summary.json": "matrix", "verdict.json": "tuning"}


def results_file(path: Path) -> Path | None:
    """A results file of scripts/robustness, run_experiment --all or scripts/tune --compare (or its folder)."""
    if path.is_file() and path.name in RESULTS:
        return path
    return next((path / n for n in RESULTS if (path / n).is_file()), None) if path.is_dir() else None


def results_rows(path: Path) -> tuple[str, list[dict[str, Any]], dict[str, Any]]:
    """A results file as a tidy table: (its kind, one row per twin / run / scenario, the file's own facts).

    robustness: a row per controller and twin (its scores); matrix: a row per run (the summary's row and
    its folder); tuning: a row per training scenario of the verdict (the EHGO's and the PID's errors).
    """
    data = json.loads(path.read_text())
    kind = RESULTS[path.name]
    if kind == "robustness":
        rows = [{"controller": label, "twin": i, **score} for label, scores in data["scores"].items()
                for i, score in enumerate(scores)]
        for row in rows:
            joint = row.pop("joint_error_max_rad", None)
            if isinstance(joint, list):
                row.update({f"joint_error_max_rad.{j}": v for j, v in zip(("base_joint", "shoulder_joint",
                                                                            "arm_joint"), joint, strict=False)})
        info = {k: data[k] for k in ("distributions", "seed", "twins", "duration_s", "transient_s", "date")
                if k in data}
    elif kind == "matrix":
        runs = data.get("runs", {})
        rows = [{**row, "run": runs.get(f"{row['scenario']}_{row['controller']}_{row['gains']}", "")}
                for row in data["rows"]]
        info = {"runs": len(rows)}
    else:
        rows = list(data["rows"])
        info = {k: v for k, v in data.items() if k != "rows"}
    return kind, rows, info
