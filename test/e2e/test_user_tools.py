"""A run in the user's own tools: the Python API (load_run, load_runs), the exports (Parquet, MATLAB, CSV)
of runs and of results tables, the notebook, executed, and the Gymnasium environment with its policy
adapter. On short runs made here, of the twin and of the real arm's node on the twin board."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from conftest import REPO, RUN

from ehgo_control.analysis.export import export_run, read_parquet_info, results_rows
from ehgo_control.analysis.runs import COLUMNS, JOINT_COLUMNS, load_run, load_runs

# One worker takes them all (pytest-xdist's loadgroup): the runs they share are made once.
pytestmark = pytest.mark.xdist_group("user_tools")

ANALYZE = RUN.replace("run_experiment", "analyze_run")
ROBUSTNESS = RUN.replace("run_experiment", "robustness")


def _run(args: list[str], timeout: float = 400) -> subprocess.CompletedProcess[str]:
    res = subprocess.run(args, capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, res.stderr[-3000:]
    return res


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("user_tools")
    out = {"ehgo": root / "sweep" / "ehgo", "pid": root / "sweep" / "pid", "real": root / "real",
           "mc": root / "robustness"}
    _run([RUN, "--duration", "3", "--out", str(out["ehgo"]), "--no-progress"])
    _run([RUN, "--duration", "3", "--controller", "pid", "--out", str(out["pid"]), "--no-progress"])
    res = subprocess.run([RUN, "--arm", "hil-twin", "--duration", "3", "--out", str(out["real"]), "--no-progress"],
                         capture_output=True, text=True, timeout=400)
    assert res.returncode in (0, 3), res.stderr[-3000:]  # 3: a busy host made the recorder lose messages
    _run([ROBUSTNESS, "--twins", "3", "--duration", "1", "--controllers", "ehgo/tuned", "pid/tuned", "--out",
          str(out["mc"]), "--no-progress"])
    return out


def numbers(m: dict[str, Any]) -> dict[str, Any]:
    """metrics.json without what names where files were written."""
    return {k: v for k, v in m.items() if k not in ("figures", "metrics_path", "exports", "video")}


def test_load_run_gives_the_numbers_analyze_run_prints_and_a_frame_that_agrees(runs):
    rec = load_run(runs["ehgo"])
    saved = json.loads((runs["ehgo"] / "metrics.json").read_text())
    same = [json.dumps(numbers(m), sort_keys=True, default=str) for m in (rec.metrics, saved)]
    assert same[0] == same[1]
    out = _run([ANALYZE, str(runs["ehgo"]), "--no-figures"]).stdout
    assert f"tool error max {rec.metrics['ee_error_max_m'] * 1000:.3f} mm" in out
    df = rec.frame()
    after = df[df.index >= rec.info["transient_s"]]
    for joint, value in rec.metrics["joint_error_max_rad"].items():
        assert (after[f"q_rad.{joint}"] - after[f"r_rad.{joint}"]).abs().max() == value
    assert after["ee_error_m"].max() == rec.metrics["ee_error_max_m"]
    assert rec.info["scenario"] == "disturbance" and rec.info["controller"] == "ehgo" and rec.info["git_commit"]
    assert rec.segments["count"] == 1 and df.index.name == "t_s" and len(df) == rec.metrics["samples"] + (
        df.index < rec.info["transient_s"]).sum()
    documented = {c.name for c in COLUMNS}
    for col in df.columns:
        stem = col.split(".", 1)[0]
        assert stem in documented or any(c.name.replace("{x,y,z}", a) == col for c in COLUMNS for a in "xyz"), col


def test_a_real_arm_s_run_has_no_ground_truth_columns_rather_than_nan_ones(runs):
    rec = load_run(runs["real"])
    df = rec.frame()
    assert not rec.has_ground_truth and rec.info["arm"] == "hil-twin"
    twin_only = {c.name for c in JOINT_COLUMNS if c.twin_only}
    assert not [c for c in df.columns if c.split(".", 1)[0] in twin_only or c in ("ee_error_m", "tool_x_m")]
    assert {"y_rad.base_joint", "e1_rad.base_joint", "ee_error_measured_m", "duty.arm_joint"} <= set(df.columns)
    assert df["y_rad.base_joint"].notna().all()
    after = df[df.index >= rec.info["transient_s"]]
    assert after["ee_error_measured_m"].max() == rec.metrics["ee_error_max_m"]


def test_a_folder_of_runs_is_one_long_frame_keyed_by_run(runs):
    long = load_runs(runs["ehgo"].parent)
    assert set(long["run"]) == {"ehgo", "pid"} and set(long["controller"]) == {"ehgo", "pid"}
    worst = long[long["t_s"] >= 2.0].groupby("run")["ee_error_m"].max()
    assert worst["pid"] == load_run(runs["pid"]).metrics["ee_error_max_m"]


def test_exports_read_back_in_pandas_matlab_and_csv(runs, tmp_path):
    from scipy.io import loadmat

    rec = load_run(runs["ehgo"])
    df = rec.frame()
    back = pd.read_parquet(export_run(rec, "parquet", tmp_path))
    pd.testing.assert_frame_equal(back, df)
    assert read_parquet_info(tmp_path / f"{rec.path.name}.parquet")["scenario"] == "disturbance"
    csv = pd.read_csv(export_run(rec, "csv", tmp_path), index_col="t_s")
    assert np.allclose(csv.to_numpy(), df.to_numpy(), equal_nan=True, rtol=1e-12)
    mat = loadmat(export_run(rec, "mat", tmp_path), squeeze_me=True, struct_as_record=False)
    q = mat["q_rad"]
    assert np.array_equal(q.t, df.index.to_numpy()) and list(q.joints) == list(rec.data.joints)
    assert np.array_equal(q.values, df[[f"q_rad.{j}" for j in rec.data.joints]].to_numpy()) and q.unit == "rad"
    assert mat["ee_error_m"].values.shape == (len(df),) and mat["tool_m"].values.shape == (len(df), 3)
    assert mat["info"].scenario == "disturbance"


def test_analyze_run_exports_runs_and_results_tables(runs):
    out = _run([ANALYZE, str(runs["pid"]), "--no-figures", "--export", "parquet", "mat", "csv"]).stdout
    for fmt in ("parquet", "mat", "csv"):
        assert (runs["pid"] / "export" / f"pid.{fmt}").is_file(), out
    out = _run([ANALYZE, str(runs["mc"]), "--export", "parquet", "mat"]).stdout
    table = pd.read_parquet(runs["mc"] / "export" / "robustness.parquet")
    assert len(table) == 6 and set(table["controller"]) == {"ehgo/tuned", "pid/tuned"}
    kind, rows, info = results_rows(runs["mc"] / "robustness.json")
    assert kind == "robustness" and info["twins"] == 3
    assert table["ee_error_max_m"].tolist() == [r["ee_error_max_m"] for r in rows]


def test_the_notebook_runs_against_runs_made_here(runs):
    import nbformat
    from nbclient import NotebookClient

    path = REPO / "docs" / "examples" / "analysis.ipynb"
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit it without outputs"
    env = {"QARM_RUN_A": str(runs["ehgo"]), "QARM_RUN_B": str(runs["pid"]), "QARM_MONTE_CARLO": str(runs["mc"])}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(REPO)}}).execute()
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    text = "".join(str(o.get("text", "")) for c in nb.cells for o in c.get("outputs", []))
    assert "disturbance ehgo" in text and "twins drawn from" in text


def python_blocks(doc: Path, heading: str) -> list[str]:
    """The ```python blocks of one section of a doc, as a user would paste them."""
    text = doc.read_text()
    start = text.index(heading)
    end = text.find("\n## ", start + len(heading))
    return re.findall(r"```python\n(.*?)```", text[start:end if end > 0 else None], flags=re.S)


def test_the_docs_python_examples_run_as_written_in_a_fresh_interpreter(runs, tmp_path):
    """reference.md's "Your data in your tools" and own_controller.md's policy section, pasted into a fresh
    interpreter (nothing imported first: the Gymnasium id is registered by the install), on runs made here."""
    blocks = python_blocks(REPO / "docs" / "reference.md", "## Your data in your tools")
    blocks += python_blocks(REPO / "docs" / "own_controller.md", "## 4. A policy")
    assert len(blocks) == 2 and "load_run(" in blocks[0] and "QArmTrack-v0" in blocks[1]
    code = blocks[0].replace("runs/<run>", str(runs["ehgo"])).replace('"runs/sweep"', repr(str(runs["ehgo"].parent)))
    code += "\nprint('worst', sweep[sweep.t_s >= 2].groupby('run')['ee_error_m'].max().to_dict())\n"
    code += blocks[1] + "\nprint('policy', truncated, info['tool_error_m'])\n"
    env = {**os.environ, "PYTHONPATH": str(REPO / "docs" / "examples" / "pd_gravity")}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path,
                         env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    worst = load_runs(runs["ehgo"].parent)
    expected = worst[worst.t_s >= 2].groupby("run")["ee_error_m"].max().to_dict()
    assert f"worst {expected}" in res.stdout
    policy = res.stdout.split("policy ")[1].split()
    assert policy[0] == "True" and float(policy[1]) < 0.02


def test_a_policy_runs_through_run_experiment_as_batch_mode_runs_it(tmp_path):
    """docs/own_controller.md: the policy as a node (ehgo_control.nodes.batch_node) gives batch mode's run bit for
    bit, and the Monte-Carlo takes it as --controller-class."""
    from ehgo_control.control.batch import run_batch
    from ehgo_control.control.controllers import load_factory
    from ehgo_control.experiment.studies import monte_carlo as mc
    from qarm_sim.twin import QArmTwin

    factory = f"{REPO / 'docs' / 'examples' / 'pd_gravity' / 'policy.py'}:make_controller"
    out = tmp_path / "run"
    _run([RUN, "--scenario", "nominal", "--duration", "1.5", "--controller-exe",
          f"python -m ehgo_control.nodes.batch_node {factory}", "--out", str(out), "--no-progress"])
    run = load_run(out).data
    batch = run_batch(QArmTwin(), load_factory(factory)(), mc.reference_for(1.5), 1.5)
    n = len(batch.u)
    np.testing.assert_array_equal(run.u[:n], batch.u)
    np.testing.assert_array_equal(run.q[:n], batch.q)
    _run([ROBUSTNESS, "--twins", "2", "--duration", "0.5", "--controller-class", factory, "--controllers",
          "ehgo/tuned", "--out", str(tmp_path / "mc"), "--no-progress"])
    assert "own/make_controller" in json.loads((tmp_path / "mc" / "robustness.json").read_text())["scores"]


def test_the_fast_reader_gives_what_rosbags_message_by_message_gives(runs):
    """load_run's fixed-offset views (fast_read) against every message deserialised by rosbags, field by field."""
    from ehgo_control.recording.bag_reader import load_fast, load_messages
    from ehgo_control.recording.mcap_files import readable_bag

    for run in (runs["ehgo"], runs["real"]):
        files, recovered = readable_bag(run)
        assert_same_run(load_fast(run, files), load_messages(run, files, recovered))


def assert_same_run(a: Any, b: Any, skip: tuple[str, ...] = ()) -> None:
    """Two RunData equal field by field, arrays exactly (`skip`: fields not compared)."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name in skip:
            continue
        if f.name == "signals":
            assert set(x) == set(y)
            for topic in x:
                for meaning in x[topic]:
                    np.testing.assert_array_equal(x[topic][meaning], y[topic][meaning], err_msg=topic)
        elif isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y, f.name


def _split_copy(src: Path, dst: Path, parts: int) -> None:
    """`src`'s bag written again by the recorder's writer, split into `parts` files by receive time."""
    from mcap.reader import make_reader

    from ehgo_control.recording.bag_writer import BagWriter
    from ehgo_control.recording.mcap_files import bag_files

    (file,) = bag_files(src)
    with open(file, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        span = summary.statistics.message_end_time - summary.statistics.message_start_time
        writer = BagWriter(dst, max_file_duration_s=span * 1e-9 / parts * 1.001)
        for meta in reader.iter_metadata():
            if meta.name != "rosbag2":
                writer.add_metadata(meta.name, dict(meta.metadata))
        for channel in sorted(summary.channels.values(), key=lambda c: c.id):
            schema = summary.schemas[channel.schema_id]
            writer.add_topic(channel.topic, schema.name, [], schema_text=schema.data.decode(),
                             qos_text=channel.metadata.get("offered_qos_profiles", ""))
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            writer.write(channel.topic, message.data, message.log_time, message.publish_time)
    writer.close()


def test_a_bag_split_in_files_reads_as_its_one_file_does(runs, tmp_path):
    """The recorder splits long recordings (max_file_duration_s): every reader takes the files as one bag, and
    a split bag cut short by a SIGKILL is recovered whole."""

    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from ehgo_control.recording.bag_reader import load_fast, load_messages, load_run
    from ehgo_control.recording.cdr_views import Bag
    from ehgo_control.recording.mcap_files import bag_files, has_summary, readable_bag

    src, split = runs["ehgo"], tmp_path / "split"
    _split_copy(src, split, 3)
    files = bag_files(split)
    assert [f.name for f in files] == [f"split_{k}.mcap" for k in range(3)]
    assert all(has_summary(f) for f in files)
    whole = load_run(src)
    assert Bag(files).counts() == Bag(bag_files(src)).counts() == whole.counts

    assert_same_run(load_fast(split, files), whole, skip=("path",))
    assert_same_run(load_messages(split, files, False), whole, skip=("path",))
    with AnyReader([split], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert reader.message_count == sum(whole.counts.values())
    # The last file cut short (a SIGKILL): the earlier files and the last's complete chunks are recovered.
    cut = tmp_path / "cut"
    _split_copy(src, cut, 3)
    last = bag_files(cut)[-1]
    last.write_bytes(last.read_bytes()[: last.stat().st_size // 2])
    (cut / "metadata.yaml").unlink()
    read, recovered = readable_bag(cut)
    assert recovered and len(read) == 1
    run = load_run(cut)
    assert run.recovered and 0.5 * whole.t[-1] < run.t[-1] < whole.t[-1]
    np.testing.assert_array_equal(run.y, whole.y[: len(run.y)])
