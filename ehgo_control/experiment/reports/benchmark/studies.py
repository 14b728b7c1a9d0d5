"""Benchmark: reading a bag into numpy (rosbags against the raw views; load_run's two paths), and the Monte-Carlo's
layouts (one process, a plain pool, Dask) on the same chunks."""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from ehgo_control.control.gain_files import controller_values
from ehgo_control.experiment.studies import monte_carlo as mc
from ehgo_control.experiment.studies import robustness
from ehgo_control.experiment.studies.cluster import dask_client
from ehgo_control.recording.bag_reader import load_fast, load_messages
from ehgo_control.recording.cdr_views import joint_state_arrays
from ehgo_control.recording.mcap_files import readable_bag
from qarm_ros.files import config_dir


def bench_reading(folder: Path) -> dict[str, float]:
    """JointState/s into numpy: rosbags deserialisation against a fixed-offset raw view."""
    store = get_typestore(Stores.ROS2_JAZZY)

    def read_rosbags() -> list[Any]:
        rows = []
        with AnyReader([folder], default_typestore=store) as reader:
            con = [c for c in reader.connections if c.topic == "/qarm/joint_states"]
            for c, _t, raw in reader.messages(connections=con):
                msg: Any = reader.deserialize(raw, c.msgtype)
                rows.append(msg.position)
        return rows

    file = next(folder.glob("*.mcap"))
    read_rosbags()  # both sides warmed alike: page cache, imports, type store
    joint_state_arrays(file)
    t0 = time.perf_counter()
    rows = read_rosbags()
    deser = len(rows) / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    _stamps, pos = joint_state_arrays(file)
    raw = len(pos) / (time.perf_counter() - t0)
    assert np.array_equal(pos[:, :4], np.array([list(r)[:4] for r in rows]))
    file_, _rec = readable_bag(folder)
    load_fast(folder, file_)
    t0 = time.perf_counter()
    fast = load_fast(folder, file_)
    fast_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    load_messages(folder, file_, False)
    slow_s = time.perf_counter() - t0
    messages = sum(fast.counts.values())
    return {"rosbags_msgs_per_s": deser, "raw_view_msgs_per_s": raw,
            "load_run_msgs_per_s": messages / fast_s, "load_run_by_message_msgs_per_s": messages / slow_s,
            "load_run_speedup": slow_s / fast_s}


def _warm(_: int) -> int:
    return 0


def bench_monte_carlo(twins: int = 64, seconds: float = 4.0, workers: int = 2, repeats: int = 3) -> dict[str, float]:
    """scripts/robustness' work for the EHGO, N twins of `seconds`: in this process, on a plain process pool
    and on a Dask LocalCluster, the same chunks each time, interleaved `repeats` times (medians).

    The pool is the machine's own parallel scaling; Dask's overhead is its time beyond the pool's.
    Every side gets the reference table from this process and warm workers (start-up timed apart).
    """
    dist = mc.load(config_dir() / "robustness" / "default.yaml").with_duration(seconds)
    which = [("ehgo", "tuned")]
    values, reference = controller_values("tuned"), mc.reference_for(seconds)
    work = robustness.jobs(dist, twins, which)
    times: dict[str, list[float]] = {"in_process": [], "pool": [], "dask": []}
    identical = True
    t0 = time.perf_counter()
    with dask_client(workers, None) as client, ProcessPoolExecutor(workers) as pool:
        start_up = time.perf_counter() - t0
        list(pool.map(_warm, range(workers)))
        for _ in range(repeats):
            t0 = time.perf_counter()
            alone = robustness.evaluate(dist, twins, which, progress=False)
            times["in_process"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            list(pool.map(robustness._run, work, *zip(*[(values, dist, reference)] * len(work), strict=True)))
            times["pool"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            spread = robustness.evaluate(dist, twins, which, client, progress=False)
            times["dask"].append(time.perf_counter() - t0)
            identical = identical and spread == alone
    med = {k: float(np.median(v)) for k, v in times.items()}
    sim = twins * seconds
    return {"twins": twins, "sim_s_per_twin": seconds, "workers": workers,
            "in_process_twin_s_per_s": sim / med["in_process"], "pool_twin_s_per_s": sim / med["pool"],
            "cluster_twin_s_per_s": sim / med["dask"], "cluster_start_s": start_up,
            "dask_overhead_vs_pool": med["dask"] / med["pool"] - 1.0,
            "cluster_core_time_overhead": workers * med["dask"] / med["in_process"] - 1.0,
            "identical": float(identical)}
