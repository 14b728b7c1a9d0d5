"""`scripts/benchmark`: speed figures of the loop and the tools; prints a table, writes JSON.

Not a test: the machine is shared and noisy, so each figure comes with a baseline
measured in the same run, and ratios are what to compare.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np

from ehgo_control.experiment.benchmark_report import update_docs


def _timeit(fn: Any, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def _batch_job(seconds: float, sampled: bool, epsilon_scale: float = 1.0) -> float:
    """One batch run of the nominal circle, timed whole as a user pays it: the twin, the
    controller and the reference (its table, when sampled: the cache is cleared first)."""
    from ehgo_control.controller import EhgoController
    from ehgo_control.experiment.batch import run_batch, sampled_circle
    from ehgo_control.reference import CartesianReference, CirclePath, SmoothStart
    from ehgo_control.ros_params import default_gains
    from qarm_sim.twin import QArmTwin

    sampled_circle.cache_clear()
    t0 = time.perf_counter()
    gains = [g.with_values(epsilon=g.epsilon * epsilon_scale) for g in default_gains()]
    twin, ctl = QArmTwin(), EhgoController(gains, hold="foh")
    path: Any
    if sampled:
        path = sampled_circle(twin.config.period_ns, round(seconds * twin.config.control_rate_hz))
    else:
        path = SmoothStart(CartesianReference(CirclePath(), [0, 0, 0]), [0, 0, 0, 0])
    run_batch(twin, ctl, path, seconds)
    return time.perf_counter() - t0


def _sweep_job(runs: int, seconds: float) -> float:
    """`runs` nominal circles with different epsilons stepped as one (run_sweep), timed whole."""
    from ehgo_control.experiment.batch import run_sweep, sampled_circle
    from ehgo_control.ros_params import default_gains
    from qarm_sim.twin import QArmTwin

    sampled_circle.cache_clear()  # the sweep pays for its reference table, as one run by one does
    t0 = time.perf_counter()
    twins = [QArmTwin() for _ in range(runs)]
    gains = [[g.with_values(epsilon=g.epsilon * (1.0 + 0.1 * i)) for g in default_gains()] for i in range(runs)]
    cfg = twins[0].config
    run_sweep(twins, gains, sampled_circle(cfg.period_ns, round(seconds * cfg.control_rate_hz)), seconds, hold="foh")
    return time.perf_counter() - t0


def bench_cores() -> dict[str, float]:
    from ehgo_control.controller import EhgoController, Reference
    from ehgo_control.reference import CartesianReference, CirclePath
    from ehgo_control.ros_params import default_gains
    from qarm_sim.twin import QArmTwin

    ctl = EhgoController(default_gains(), hold="foh")
    ref = Reference.hold([0.1, 0.2, 0.3, 0.0])
    k = [0]

    def step() -> None:
        k[0] += 1
        ctl.step(k[0] * 2_000_000, [0.1, 0.2, 0.3, 0.0], ref)

    twin = QArmTwin()

    def sim_step() -> None:
        twin.step()
        twin.measure()

    circle = CartesianReference(CirclePath(), [0, 0, 0])
    kk = [0]

    def reference() -> None:
        kk[0] += 1
        circle(kk[0] * 0.002)

    out = {"controller_step_us": 1e6 * _timeit(step, 20000), "sim_step_us": 1e6 * _timeit(sim_step, 5000),
           "circle_reference_us": 1e6 * _timeit(reference, 5000)}
    seconds = 4.0
    out["batch_real_time_factor"] = seconds / _batch_job(seconds, False)
    out["batch_sampled_reference_real_time_factor"] = seconds / _batch_job(seconds, True)
    # A sweep the size of --recovery's (16 EHGO runs of 4 s), timed whole: start-up included.
    # The same 16 runs (the same epsilons) one by one, each paying for everything, against the sweep.
    runs = 16
    t0 = time.perf_counter()
    for i in range(runs):
        _batch_job(seconds, True, 1.0 + 0.1 * i)
    out["sweep_one_by_one_real_time_factor"] = runs * seconds / (time.perf_counter() - t0)
    out["sweep_real_time_factor"] = runs * seconds / _sweep_job(runs, seconds)
    out["sweep_32_real_time_factor"] = 32 * seconds / _sweep_job(32, seconds)
    return out


def _loop_timing(folder: Path) -> tuple[float, dict[str, float]]:
    """One pass over a run's bag: the stepping span (s) and the command latency figures.

    Span: recorder receive times of the states after t = 0 (t = 0 goes out while paused).
    Latency: a state's send time to the send time of the command answering it; both are
    DDS source timestamps (the bag's publish_time), so the recorder's delays do not enter.
    """
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from qarm_sim.ros_common import stamp_to_ns

    received: list[int] = []
    sent: dict[int, int] = {}
    got: dict[int, int] = {}
    with open(next(folder.glob("*.mcap")), "rb") as f:
        for _s, ch, msg in make_reader(f).iter_messages(topics=["/qarm/joint_states", "/qarm/joint_effort_cmd"]):
            stamp = stamp_to_ns(deserialize_message(msg.data, JointState).header.stamp)
            if stamp == 0:
                continue
            if ch.topic.endswith("joint_states"):
                received.append(msg.log_time)
                sent.setdefault(stamp, msg.publish_time)
            else:
                got.setdefault(stamp, msg.publish_time)
    span = (max(received) - min(received)) * 1e-9
    lat = np.array([got[s] - sent[s] for s in got if s in sent], dtype=float) * 1e-6
    if lat.size == 0:
        return span, {}
    return span, {"latency_ms_median": float(np.median(lat)), "latency_ms_p99": float(np.percentile(lat, 99)),
                  "latency_ms_max": float(lat.max())}


def _loop_run(tmp: Path, label: str, clock: str, rate: float, composed: bool, executor: str,
              realtime: int = 0, backpressure: bool = True, sim: dict[str, Any] | None = None,
              controller: dict[str, Any] | None = None) -> dict[str, Any]:
    """One closed loop through DDS (nominal scenario), as run_experiment runs it; its figures."""
    from ehgo_control import scenarios
    from ehgo_control.experiment.runner import RunSpec, run_one

    scen = scenarios.load("nominal")
    seconds = 4.0 if clock == "lockstep" else 3.0
    extra = {"control_rate_hz": rate, "physics_rate_hz": 4 * rate}
    spec = RunSpec(scen, "tuned", seconds, clock, out=tmp / label, progress=False, composed=composed,
                   extra_sim={**extra, "realtime_priority": realtime, "record_backpressure": backpressure,
                              **(sim or {})},
                   extra_controller={"realtime_priority": realtime, **(controller or {})})
    spec.scenario = scenarios.Scenario(**{**scen.__dict__, "trajectory": {"control_rate_hz": rate}})
    with mock.patch.dict(os.environ, {"QARM_EXECUTOR": executor}):
        t0 = time.monotonic()
        folder, m = run_one(spec)
    total = round(seconds * rate)
    steps = total - m["ticks_before_first_command"]  # the ticks the controller had to answer
    span, latency = _loop_timing(folder)
    per_step = span / (total - 1)
    cpu = json.loads((folder / "cpu.json").read_text())["cpu_share"]
    return {"steps_per_s": 1.0 / per_step, "real_time_factor": 1.0 / (rate * per_step),
            "wall_incl_startup_s": time.monotonic() - t0,
            "late_fraction": m["late_commands"] / steps, "late_commands": m["late_commands"],
            "ticks_before_first_command": m["ticks_before_first_command"],
            **latency, **{f"cpu_{k}": v for k, v in cpu.items()}}


LOOPS: dict[str, tuple[Any, ...]] = {  # label: (clock, rate, composed, executor[, priority[, backpressure]])
    "processes_lockstep": ("lockstep", 500.0, False, "events"),
    "processes_lockstep_no_backpressure": ("lockstep", 500.0, False, "events", 0, False),
    "processes_lockstep_single": ("lockstep", 500.0, False, "single"),
    "composed_lockstep": ("lockstep", 500.0, True, "events"),
    "processes_wall_500hz": ("wall", 500.0, False, "events"),
    "processes_wall_500hz_single": ("wall", 500.0, False, "single"),
    "processes_wall_500hz_fifo50": ("wall", 500.0, False, "events", 50),
    "composed_wall_500hz": ("wall", 500.0, True, "events"),
    "processes_wall_1000hz": ("wall", 1000.0, False, "events"),
    "composed_wall_1000hz": ("wall", 1000.0, True, "events"),
}


def bench_loops(tmp: Path) -> dict[str, Any]:
    """The closed loop through DDS: layouts (processes, composed) and executors, same run."""
    return {label: _loop_run(tmp, label, *cfg) for label, cfg in LOOPS.items()}


VIEWING: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {  # label: (sim, controller) parameters
    "with_markers": ({}, {}),
    "no_markers": ({"markers_rate_hz": 0.0}, {}),
    "no_markers_no_sigma_true": ({"markers_rate_hz": 0.0}, {"publish_sigma_true": False}),
}


def _draw_us(publishes: int = 300) -> tuple[float, int]:
    """Wall us of one robot_markers update (FK of every geom, the message, its publish) in steady
    state, and every how many control steps it comes."""
    import rclpy
    from rclpy.node import Node

    from qarm_sim.sim_visuals import RobotVisuals

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = Node("bench_draw", namespace="qarm", context=context)
        visuals = RobotVisuals(node, 30.0, 8.0, 500.0)
        visuals.reference_q = [0.1, 0.2, -0.3]
        q = np.array([0.1, 0.2, -0.3, 0.0])
        for k in range(2 * publishes):  # the trails fill up first
            visuals.after_state(k * visuals.every, k * 2_000_000, q)
        t0 = time.perf_counter()
        for k in range(publishes):
            visuals.after_state(k * visuals.every, k * 2_000_000, q)
        per_draw = (time.perf_counter() - t0) / publishes
        node.destroy_node()
        return 1e6 * per_draw, visuals.every
    finally:
        rclpy.shutdown(context=context)


def bench_viewing(tmp: Path, loop_step_us: float, repeats: int = 5) -> dict[str, float]:
    """What drawing costs the lockstep loop, two ways.

    Direct: the time of one robot_markers update (at 30 Hz, every 17th step) per control step,
    against the loop's step time in this run (processes_lockstep). End to end: lockstep runs with
    markers (and sigma_true) on and off, interleaved `repeats` times; their medians. On this VM the
    end-to-end spread between runs of one variant is larger than the effect.
    """
    draw, every = _draw_us()
    rtf: dict[str, list[float]] = {k: [] for k in VIEWING}
    for i in range(repeats):
        for label, (sim, ctl) in VIEWING.items():
            run = _loop_run(tmp, f"viewing_{label}_{i}", "lockstep", 500.0, False, "events", sim=sim, controller=ctl)
            rtf[label].append(run["real_time_factor"])
    med = {k: float(np.median(v)) for k, v in rtf.items()}
    return {"draw_us": draw, "draw_us_per_step": draw / every, "draw_share_of_step": draw / every / loop_step_us,
            **{f"{k}_real_time_factor": v for k, v in med.items()},
            **{f"{k}_real_time_factor_spread": float(np.max(v) - np.min(v)) for k, v in rtf.items()},
            "markers_cost": 1.0 - med["with_markers"] / med["no_markers"],
            "markers_and_sigma_true_cost": 1.0 - med["with_markers"] / med["no_markers_no_sigma_true"],
            "repeats": float(repeats)}


def _echo_server() -> None:
    """The far end of bench_echo: send every JointState on `ping` straight back on `pong`."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from qarm_sim.ros_common import make_executor, reliable_qos, spin

    rclpy.init()
    node = Node("bench_echo_server")
    pub = node.create_publisher(JointState, "pong", reliable_qos())
    node.create_subscription(JointState, "ping", pub.publish, reliable_qos())
    executor = make_executor()
    executor.add_node(node)
    try:
        spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):  # SIGINT: the end of the benchmark
        pass
    finally:
        rclpy.try_shutdown()


def bench_echo(round_trips: int = 3000) -> dict[str, float]:
    """The floor under any lockstep loop of two processes: a bare JointState echo, no work, no recorder.

    One lockstep step is at least one such round trip (state out, command back).
    """
    import subprocess

    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from qarm_sim.ros_common import make_executor, reliable_qos

    proc = subprocess.Popen([sys.executable, "-m", "ehgo_control.experiment.benchmark", "--echo-server"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    try:
        node = Node("bench_echo_client")
        pub = node.create_publisher(JointState, "ping", reliable_qos())
        got = [0]
        node.create_subscription(JointState, "pong", lambda _m: got.__setitem__(0, got[0] + 1), reliable_qos())
        executor = make_executor()
        executor.add_node(node)
        msg = JointState(name=["a", "b", "c", "d", "e"], position=[0.1] * 5, velocity=[0.0] * 5, effort=[0.0] * 5)
        end = time.monotonic() + 30
        while time.monotonic() < end and got[0] == 0:  # matched both ways once an echo comes back
            pub.publish(msg)
            executor.spin_once(timeout_sec=0.1)
        if got[0] == 0:
            raise RuntimeError("bench_echo: the echo server did not answer within 30 s")
        while True:  # let the echoes of the warm-up pings come in before counting
            before = got[0]
            executor.spin_once(timeout_sec=0.3)
            if got[0] == before:
                break
        got[0] = 0
        t0, c0 = time.perf_counter(), time.process_time()
        for k in range(round_trips):
            pub.publish(msg)
            while got[0] <= k:
                executor.spin_once(timeout_sec=1.0)
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
        proc.send_signal(2)
        proc.wait(timeout=30)
    return {"round_trips_per_s": round_trips / wall, "round_trip_us": 1e6 * wall / round_trips,
            "client_cpu_share": cpu / wall}


def bench_recorder(count: int = 5000) -> dict[str, float]:
    """Messages per second the recorder takes without loss, from a publisher in another process."""
    import subprocess
    import tempfile

    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "rec"
        proc = subprocess.Popen([sys.executable, "-m", "ehgo_control.recording.recorder_node", "--ros-args",
                                 "-p", f"output_dir:={folder}"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        rclpy.init()
        node = Node("bench_source", namespace="qarm")
        pub = node.create_publisher(JointState, "joint_states", 1000)
        end = time.monotonic() + 30
        while pub.get_subscription_count() < 1 and time.monotonic() < end:
            time.sleep(0.05)
        time.sleep(1.0)
        for rate in (500.0, 2000.0, 5000.0):
            msg = JointState(name=["a", "b", "c", "d", "e"], position=[0.1] * 5, velocity=[0.0] * 5,
                             effort=[0.0] * 5)
            n = int(min(count, rate * 2))
            t0 = time.monotonic()
            for k in range(n):
                msg.header.stamp.nanosec = k
                pub.publish(msg)
                delay = t0 + (k + 1) / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            out[f"offered_{int(rate)}_per_s_achieved"] = n / (time.monotonic() - t0)
        time.sleep(1.0)
        node.destroy_node()
        rclpy.try_shutdown()
        from ehgo_control.experiment.nodes import cpu_seconds

        cpu = cpu_seconds(proc.pid) or float("nan")
        proc.send_signal(2)
        proc.wait(timeout=30)
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            got = sum(c.msgcount for c in reader.connections if c.topic == "/qarm/joint_states")
        sent = sum(int(min(count, r * 2)) for r in (500.0, 2000.0, 5000.0))
        out["messages_sent"] = float(sent)
        out["messages_recorded"] = float(got)
        out["recorder_cpu_s_total"] = cpu
    return out


def bench_reading(folder: Path) -> dict[str, float]:
    """JointState/s into numpy: rosbags deserialisation against a fixed-offset raw view."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from ehgo_control.recording.bag_reader import joint_state_arrays

    store = get_typestore(Stores.ROS2_JAZZY)

    def read_rosbags() -> list[Any]:
        rows = []
        with AnyReader([folder], default_typestore=store) as reader:
            con = [c for c in reader.connections if c.topic == "/qarm/joint_states"]
            for c, _t, raw in reader.messages(connections=con):
                rows.append(reader.deserialize(raw, c.msgtype).position)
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
    return {"rosbags_msgs_per_s": deser, "raw_view_msgs_per_s": raw}


def _warm(_: int) -> int:
    return 0


def bench_monte_carlo(twins: int = 64, seconds: float = 4.0, workers: int = 2, repeats: int = 3) -> dict[str, float]:
    """scripts/robustness' work for the EHGO, N twins of `seconds`: in this process, on a plain process pool
    and on a Dask LocalCluster, the same chunks each time, interleaved `repeats` times (medians).

    The pool is the machine's own parallel scaling; Dask's overhead is its time beyond the pool's.
    Every side gets the reference table from this process and warm workers (start-up timed apart).
    """
    from concurrent.futures import ProcessPoolExecutor

    from ehgo_control.experiment import monte_carlo as mc
    from ehgo_control.experiment import robustness
    from ehgo_control.ros_params import controller_values
    from ehgo_control.scenarios import config_dir

    dist = mc.load(config_dir() / "robustness" / "default.yaml").with_duration(seconds)
    which = [("ehgo", "tuned")]
    values, reference = controller_values("tuned"), mc.reference_for(seconds)
    work = robustness.jobs(dist, twins, which)
    times: dict[str, list[float]] = {"in_process": [], "pool": [], "dask": []}
    identical = True
    t0 = time.perf_counter()
    client, cluster = robustness.connect(workers, None)
    start_up = time.perf_counter() - t0
    try:
        with ProcessPoolExecutor(workers) as pool:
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
    finally:
        client.close()
        cluster.close()
    med = {k: float(np.median(v)) for k, v in times.items()}
    sim = twins * seconds
    return {"twins": twins, "sim_s_per_twin": seconds, "workers": workers,
            "in_process_twin_s_per_s": sim / med["in_process"], "pool_twin_s_per_s": sim / med["pool"],
            "cluster_twin_s_per_s": sim / med["dask"], "cluster_start_s": start_up,
            "dask_overhead_vs_pool": med["dask"] / med["pool"] - 1.0,
            "cluster_core_time_overhead": workers * med["dask"] / med["in_process"] - 1.0,
            "identical": float(identical)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="benchmark", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/benchmark"))
    ap.add_argument("--quick", action="store_true", help="cores only, no process runs")
    ap.add_argument("--update-docs", action="store_true",
                    help="write docs/benchmarks/latest.json and docs/performance.md's table from it")
    ap.add_argument("--echo-server", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.echo_server:
        _echo_server()
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    from ehgo_control.experiment.nodes import isolate_env

    os.environ.update(isolate_env(dict(os.environ)))  # every process of the benchmark on a private domain
    res: dict[str, Any] = {"cores": bench_cores()}
    if not args.quick:
        res["monte_carlo"] = bench_monte_carlo()
        res["echo"] = bench_echo()
        res["loops"] = bench_loops(args.out)
        res["viewing"] = bench_viewing(args.out, 1e6 / res["loops"]["processes_lockstep"]["steps_per_s"])
        res["recorder"] = bench_recorder()
        res["reading"] = bench_reading(args.out / "processes_lockstep")
    (args.out / "benchmark.json").write_text(json.dumps(res, indent=2))
    print("| figure | value |\n|---|---|")
    for group, values in res.items():
        for key, val in values.items():
            if isinstance(val, dict):
                for k2, v2 in val.items():
                    print(f"| {group}.{key}.{k2} | {v2:.4g} |")
            else:
                print(f"| {group}.{key} | {val:.4g} |")
    print(f"written: {args.out / 'benchmark.json'}")
    if args.update_docs and not args.quick:
        update_docs(res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
