"""`scripts/benchmark --soak MINUTES`: hours, not seconds.

One wall-clock run at 500 Hz (the paper's disturbance, the tuned EHGO) of MINUTES, recorded,
with foxglove_live serving it to a Foxglove client that subscribes to every channel. Every
`sample_s` the resident memory (VmRSS) of each process is read from /proc; after the run the
late commands over time come from the sim's diagnostics in the bag, and the bag is read back
with the analysis. Figures: the memory growth of each process after the first minute, and the
late commands per minute in the first and the last window. A figure draws both.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader

from ehgo_control import scenarios
from ehgo_control.experiment.reports.docs_blocks import replace_block
from ehgo_control.experiment.run.procs import cpu_seconds, find_executable
from ehgo_control.experiment.run.runner import CPU_FILE, RunSpec, run_one
from ehgo_control.recording.cdr_views import Bag
from ehgo_control.recording.fast_read import STORE
from ehgo_control.recording.mcap_files import readable_bag
from ehgo_control.viewing.foxglove_client import FoxgloveClient
from qarm_ros.interface import SIM_STATUS
from qarm_ros.provenance import docs_dir, generated_by

WARM_S = 60.0  # memory is judged after the first minute (imports, pools and histories filled)
ROLES = {"qarm_sim.node.sim_node": "qarm_sim", "ehgo_control.nodes.controller_node": "ehgo_controller",
         "ehgo_control.nodes.trajectory_node": "trajectory", "ehgo_control.recording.recorder_node": "recorder"}


def rss_mib(pid: int) -> float | None:
    """A process's resident memory (MiB), or None once it has gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def run_processes(folder: Path) -> dict[str, int]:
    """The run's node processes (by role), found by their command lines naming the run folder."""
    found: dict[str, int] = {}
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        if str(folder) not in cmd:
            continue
        for module, role in ROLES.items():
            if module in cmd:
                found[role] = int(proc.name)
    return found


def _foxglove_port(proc: subprocess.Popen[str], timeout: float = 60.0) -> int:
    assert proc.stdout is not None
    end = time.monotonic() + timeout
    for line in proc.stdout:
        if "Foxglove: open ws://" in line:
            return int(line.rsplit(":", 1)[1].split()[0])
        if time.monotonic() > end:
            break
    raise RuntimeError("foxglove_live did not say its port")


def _thread_cpu(thread: threading.Thread) -> float:
    """CPU seconds of one thread of this process so far (the Foxglove client's)."""
    return cpu_seconds(os.getpid(), thread.native_id) or 0.0


def late_per_window(folder: Path, window_s: float) -> list[tuple[float, int]]:
    """(window start in sim s, late commands in it) from the sim's diagnostics recorded in the bag."""
    points: list[tuple[float, int]] = []
    with AnyReader([folder], default_typestore=STORE) as reader:
        con = [c for c in reader.connections if c.topic.endswith("/diagnostics")]
        for c, _t, raw in reader.messages(connections=con):
            msg: Any = reader.deserialize(raw, c.msgtype)
            for st in msg.status:
                if st.name == SIM_STATUS:
                    values = {kv.key: kv.value for kv in st.values}
                    points.append((float(values.get("sim_time", "0")), int(values.get("late_commands", "0"))))
    if not points:
        return []
    t, late = np.array(points).T
    edges = np.arange(0.0, t.max() + window_s, window_s)
    at = np.interp(edges, t, late)
    return [(float(edges[i]), round(float(at[i + 1] - at[i]))) for i in range(len(edges) - 1)]


def soak(out: Path, minutes: float, sample_s: float = 5.0) -> dict[str, Any]:
    """The soak run of `minutes`; its figures (JSON-ready) and figure file."""
    folder = (out / "soak").resolve()
    duration = 60.0 * minutes
    spec = RunSpec(scenarios.load("disturbance"), "tuned", duration, "wall", out=folder, progress=False,
                   timeout_s=duration + 600.0)
    fox = subprocess.Popen([str(find_executable("foxglove_live")), "--ros-args", "-r", "__ns:=/qarm",
                            "-p", "port:=0"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    client: FoxgloveClient | None = None
    result: dict[str, Any] = {}
    try:
        client = FoxgloveClient(_foxglove_port(fox))
        client.start()
        threading.Thread(target=lambda: fox.stdout and fox.stdout.read(), daemon=True).start()  # keep it drained
        done = threading.Event()

        def run() -> None:
            try:
                result["metrics"] = run_one(spec)[1]
            except BaseException as exc:
                result["error"] = exc
            finally:
                done.set()

        threading.Thread(target=run, daemon=True).start()
        series: dict[str, list[tuple[float, float]]] = {}
        t0 = time.monotonic()
        cpu0 = {"foxglove_live": cpu_seconds(fox.pid) or 0.0, "foxglove_client": _thread_cpu(client)}
        pids: dict[str, int] = {}
        while not done.wait(sample_s):
            pids.update(run_processes(folder))
            pids["foxglove_live"] = fox.pid
            now = time.monotonic() - t0
            for role, pid in pids.items():
                mib = rss_mib(pid)
                if mib is not None:
                    series.setdefault(role, []).append((now, mib))
            sys.stderr.write(f"\r[soak] {now / 60:5.1f} of {minutes:g} min (plus start-up)")
        sys.stderr.write("\n")
        wall = time.monotonic() - t0
        viewers = {"foxglove_live": ((cpu_seconds(fox.pid) or 0.0) - cpu0["foxglove_live"]) / wall,
                   "foxglove_client": (_thread_cpu(client) - cpu0["foxglove_client"]) / wall}
        if "error" in result:
            raise result["error"]
    finally:
        if client is not None:
            client.stop.set()
        fox.terminate()
        fox.wait(timeout=30)
    metrics = result["metrics"]
    growth = {}
    for role, pts in series.items():
        t, mib = np.array(pts).T
        after = mib[t >= t[0] + WARM_S] if t[-1] - t[0] > WARM_S else mib
        growth[role] = float(after.max() - after[0]) if len(after) else float("nan")
    window = 60.0 if duration >= 180.0 else duration / 3.0
    late = late_per_window(folder, window)
    bag = Bag(readable_bag(folder)[0])
    figure = draw(series, late, window, out / "soak.png")
    return {"minutes": minutes, "rss_growth_after_first_minute_mib": growth,
            "rss_mib_end": {r: pts[-1][1] for r, pts in series.items()},
            "late_first_window": late[0][1] if late else 0, "late_last_window": late[-1][1] if late else 0,
            "late_window_s": window, "late_commands": metrics["late_commands"],
            "watchdog_trips": metrics["watchdog_trips"], "ee_error_max_mm": 1000.0 * metrics["ee_error_max_m"],
            "recording_complete": metrics["recording_complete"], "bag_messages": sum(metrics["messages"].values()),
            "bag_files": len(bag.files), "bag_chunks": sum(len(s.chunk_indexes) for s in bag.summaries),
            "foxglove_messages": int(sum(client.counts.values())) if client is not None else 0,
            "cpu_share": {**json.loads((folder / CPU_FILE).read_text())["cpu_share"], **viewers},
            "figure": str(figure), "series": {r: [list(p) for p in pts] for r, pts in series.items()},
            "late_per_window": late}


def draw(series: dict[str, list[tuple[float, float]]], late: list[tuple[float, int]], window_s: float,
         path: Path) -> Path:
    import matplotlib  # only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=False)
    for role, pts in sorted(series.items()):
        t, mib = np.array(pts).T
        top.plot(t / 60.0, mib, label=role)
    top.set(xlabel="wall time (min)", ylabel="resident memory (MiB)", title="Soak: memory of every process")
    top.legend(fontsize=8, ncol=3)
    top.grid(alpha=0.3)
    if late:
        starts, counts = zip(*late, strict=True)
        bottom.bar(np.array(starts) / 60.0, counts, width=window_s / 60.0 * 0.9, align="edge")
    bottom.set(xlabel="sim time (min)", ylabel=f"late commands per {window_s:g} s", title="Late commands over time")
    bottom.grid(alpha=0.3)
    fig.subplots_adjust(left=0.1, right=0.97, top=0.94, bottom=0.08, hspace=0.45)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def table(res: dict[str, Any]) -> str:
    """The soak's figures as a Markdown table: one row per process, then the loop's."""
    lines = ["| process | resident memory at the end (MiB) | growth after the first minute (MiB) |", "|---|---|---|"]
    for role in sorted(res["rss_mib_end"]):
        growth = res["rss_growth_after_first_minute_mib"][role]
        lines.append(f"| {role} | {res['rss_mib_end'][role]:.0f} | {growth:.1f} |")
    lines += ["", "| the loop | |", "|---|---|",
              f"| late commands in the first {res['late_window_s']:g} s | {res['late_first_window']} |",
              f"| late commands in the last {res['late_window_s']:g} s | {res['late_last_window']} |",
              f"| late commands in all, watchdog trips | {res['late_commands']}, {res['watchdog_trips']} |",
              f"| max tool error (mm) | {res['ee_error_max_mm']:.2f} |",
              f"| bag: messages, complete | {res['bag_messages']}, {'yes' if res['recording_complete'] else 'no'} |",
              f"| bag: files, chunks | {res['bag_files']}, {res['bag_chunks']} |",
              f"| messages the Foxglove client got | {res['foxglove_messages']} |"]
    if "cpu_share" in res:
        shares = res["cpu_share"]
        lines.append(f"| CPU, share of a core (total {sum(shares.values()):.2f} of {os.cpu_count()}) | "
                     + ", ".join(f"{k} {v:.2f}" for k, v in shares.items()) + " |")
    return "\n".join(lines)


def update_docs(res: dict[str, Any], text: str) -> None:
    """docs/performance.md's soak block and docs/figures/soak.png."""
    docs = docs_dir()
    shutil.copyfile(res["figure"], docs / "figures" / "soak.png")
    command = f"scripts/benchmark --soak {res['minutes']:g} --update-docs"
    replace_block(docs / "performance.md", "<!-- soak:begin -->", "<!-- soak:end -->",
                  f"\n{generated_by(command)}, on {os.cpu_count()} cores.\n\n{text}\n\n![soak](figures/soak.png)\n")


def write(res: dict[str, Any], out: Path) -> Path:
    path = out / "soak.json"
    path.write_text(json.dumps(res, indent=1))
    return path
