"""`scripts/benchmark`: speed figures of the loop and the tools; prints a table, writes JSON.

Not a test: the machine is shared and noisy, so each figure comes with a baseline
measured in the same run, and ratios are what to compare.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np


def _timeit(fn: Any, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def bench_cores() -> dict[str, float]:
    from ehgo_control.controller import EhgoController, Reference
    from ehgo_control.experiment.batch import run_batch
    from ehgo_control.reference import CartesianReference, CirclePath, SmoothStart
    from ehgo_control.ros_params import default_gain_params, gains_from
    from qarm_sim.twin import QArmTwin

    gains = gains_from({k: v for k, (v, _d) in default_gain_params().items()})
    ctl = EhgoController(gains, hold="foh")
    ref = Reference.hold([0.1, 0.2, 0.3, 0.0])
    k = [0]

    def step() -> None:
        k[0] += 1
        ctl.step(k[0] * 2_000_000, [0.1, 0.2, 0.3, 0.0], ref)

    twin = QArmTwin()

    def sim_step() -> None:
        twin.step()
        twin.measure()

    out = {"controller_step_us": 1e6 * _timeit(step, 20000), "sim_step_us": 1e6 * _timeit(sim_step, 5000)}
    twin = QArmTwin()
    ctl = EhgoController(gains, hold="foh")
    path = SmoothStart(CartesianReference(CirclePath(), [0, 0, 0]), [0, 0, 0, 0])
    t0 = time.perf_counter()
    run_batch(twin, ctl, path, 4.0)
    out["batch_real_time_factor"] = 4.0 / (time.perf_counter() - t0)
    return out


def _latencies(folder: Path) -> dict[str, float]:
    """Command latency: joint_states send time to the receive time of the command answering it."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    sent: dict[int, int] = {}
    got: dict[int, int] = {}
    with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        cons = [c for c in reader.connections if c.topic in ("/qarm/joint_states", "/qarm/joint_effort_cmd")]
        for con, log_time, raw in reader.messages(connections=cons):
            m = reader.deserialize(raw, con.msgtype)
            stamp = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            if con.topic.endswith("joint_states"):
                sent.setdefault(stamp, log_time)
            else:
                got.setdefault(stamp, log_time)
    lat = np.array([got[s] - sent[s] for s in got if s in sent], dtype=float) * 1e-6
    if lat.size == 0:
        return {}
    return {"latency_ms_median": float(np.median(lat)), "latency_ms_p99": float(np.percentile(lat, 99)),
            "latency_ms_max": float(lat.max())}


def bench_processes(tmp: Path) -> dict[str, Any]:
    from ehgo_control.experiment import scenarios
    from ehgo_control.experiment.runner import RunSpec, run_one

    scen = scenarios.load("nominal")
    out: dict[str, Any] = {}
    t0 = time.monotonic()
    folder, m = run_one(RunSpec(scen, "tuned", 4.0, "lockstep", out=tmp / "lockstep", progress=False))
    wall = time.monotonic() - t0
    span = _span_s(folder)
    cpu = json.loads((folder / "cpu.json").read_text())["cpu_share"]
    out["lockstep"] = {"steps_per_s": 2000 / span, "real_time_factor": 4.0 / span, "wall_incl_startup_s": wall,
                       **_latencies(folder), **{f"cpu_{k}": v for k, v in cpu.items()}}
    for rate in (500.0, 1000.0):
        extra = {"control_rate_hz": rate, "physics_rate_hz": 4 * rate}
        spec = RunSpec(scen, "tuned", 3.0, "wall", out=tmp / f"wall_{int(rate)}", progress=False, extra_sim=extra)
        spec.scenario = scenarios.Scenario(**{**scen.__dict__, "trajectory": {"control_rate_hz": rate}})
        folder, m = run_one(spec)
        steps = round(3.0 * rate)
        cpu = json.loads((folder / "cpu.json").read_text())["cpu_share"]
        out[f"wall_{int(rate)}hz"] = {"late_fraction": m["late_commands"] / steps, "late_commands": m["late_commands"],
                                      **_latencies(folder), **{f"cpu_{k}": v for k, v in cpu.items()}}
    return out


def bench_composition(seconds: float = 4.0) -> dict[str, float]:
    """Every node in one process and one executor (a composition users can choose), lockstep."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from ehgo_control.controller_node import EhgoControllerNode
    from ehgo_control.experiment.scenarios import config_dir
    from ehgo_control.trajectory_node import TrajectoryNode
    from qarm_sim.sim_node import QArmSimNode

    def params(file: str, node: str, **extra: Any) -> list[Parameter]:
        import yaml

        data = yaml.safe_load((config_dir() / file).read_text())[f"/**/{node}"]["ros__parameters"]
        return [Parameter(k, value=v) for k, v in {**data, **extra}.items()]

    rclpy.init()
    ex = SingleThreadedExecutor()
    sim = QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, max_sim_time=seconds, start_paused=True,
                             clock_mode="lockstep"))
    nodes = [sim, EhgoControllerNode(params("ehgo_tuned.yaml", "ehgo_controller", wait_for_reference=True)),
             TrajectoryNode(params("trajectory.yaml", "trajectory"))]
    for n in nodes:
        ex.add_node(n)
    end = time.monotonic() + 30
    while sim.pub_js.get_subscription_count() < 2 and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)
    sim.paused = False
    t0, c0 = time.monotonic(), time.process_time()
    sim._publish_state()
    while sim.twin.time < seconds - 1e-9 and time.monotonic() - t0 < 120:
        ex.spin_once(timeout_sec=0.1)
    wall, cpu = time.monotonic() - t0, time.process_time() - c0
    for n in nodes:
        ex.remove_node(n)
        n.destroy_node()
    rclpy.try_shutdown()
    return {"steps_per_s": seconds * 500 / wall, "real_time_factor": seconds / wall, "cpu_share": cpu / wall}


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
        proc = subprocess.Popen([sys.executable, "-m", "ehgo_control.experiment.recorder_node", "--ros-args",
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
        cpu = _proc_cpu(proc.pid)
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


def _proc_cpu(pid: int) -> float:
    from ehgo_control.experiment.runner import _cpu_seconds

    return _cpu_seconds(pid) or float("nan")


def _span_s(folder: Path) -> float:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        con = [c for c in reader.connections if c.topic == "/qarm/joint_effort_cmd"]
        times = [t for _c, t, _raw in reader.messages(connections=con)]
    return (max(times) - min(times)) * 1e-9


def bench_reading(folder: Path) -> dict[str, float]:
    """JointState/s into numpy: rosbags deserialisation against a fixed-offset raw view."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    t0 = time.perf_counter()
    rows = []
    with AnyReader([folder], default_typestore=store) as reader:
        con = [c for c in reader.connections if c.topic == "/qarm/joint_states"]
        for c, _t, raw in reader.messages(connections=con):
            rows.append(reader.deserialize(raw, c.msgtype).position)
    deser = len(rows) / (time.perf_counter() - t0)
    from ehgo_control.experiment.bag_reader import joint_state_arrays

    file = next(folder.glob("*.mcap"))
    joint_state_arrays(file)  # warm the page cache and imports, as rosbags' run did above
    t0 = time.perf_counter()
    _stamps, pos = joint_state_arrays(file)
    raw = len(pos) / (time.perf_counter() - t0)
    assert np.array_equal(pos[:, :4], np.array([list(r)[:4] for r in rows]))
    return {"rosbags_msgs_per_s": deser, "raw_view_msgs_per_s": raw}


def readme_table(b: dict[str, Any]) -> str:
    c, p, comp, rec, rd = b["cores"], b["processes"], b["composition"], b["recorder"], b["reading"]
    lk, w5, w1 = p["lockstep"], p["wall_500hz"], p["wall_1000hz"]
    rows = [
        ("controller compute, 4 joints (EHGO + law)", f"{c['controller_step_us']:.1f} us/step", "", "< 20 us"),
        ("sim step (4 MuJoCo substeps + sensors)", f"{c['sim_step_us']:.1f} us/step", "", ""),
        ("batch mode (sim + controller + reference, one loop, no DDS)",
         f"x{c['batch_real_time_factor']:.1f} real time", "", "x100"),
        ("lockstep, nodes as 4 processes (+ recorder)",
         f"{lk['steps_per_s']:.0f} steps/s, x{lk['real_time_factor']:.2f} real time",
         f"one process, one executor: {comp['steps_per_s']:.0f} steps/s, x{comp['real_time_factor']:.2f}", "x5"),
        ("lockstep command latency (state sent to command received)",
         f"median {lk['latency_ms_median']:.2f} ms, p99 {lk['latency_ms_p99']:.1f} ms", "", ""),
        ("CPU per node in lockstep (share of a core)",
         ", ".join(f"{k[4:]} {v:.2f}" for k, v in lk.items() if k.startswith("cpu_")), "", ""),
        ("wall clock 500 Hz, processes: late commands",
         f"{100 * w5['late_fraction']:.0f} % (latency median {w5['latency_ms_median']:.2f} ms, "
         f"p99 {w5['latency_ms_p99']:.1f} ms)",
         f"1 kHz: {100 * w1['late_fraction']:.0f} % late (median {w1['latency_ms_median']:.1f} ms)", "< 1 %"),
        ("recorder without loss", f"{rec['messages_recorded']:.0f} of {rec['messages_sent']:.0f} recorded "
         "(offered at 500, 2000 and 5000 msg/s)", "", "every message at 500 Hz"),
        ("reading JointState from MCAP into numpy", f"{rd['raw_view_msgs_per_s'] / 1000:.0f}k msg/s (raw view)",
         f"rosbags deserialisation: {rd['rosbags_msgs_per_s'] / 1000:.0f}k msg/s", "200k/s"),
    ]
    lines = ["| what | measured | baseline in the same run | target |", "|---|---|---|---|"]
    lines += [f"| {a} | {m} | {bl} | {t} |" for a, m, bl, t in rows]
    return "\n".join(lines)


def update_readme(b: dict[str, Any]) -> None:
    readme = Path(__file__).resolve().parents[2] / "README.md"
    text = readme.read_text()
    begin, end = "<!-- perf:begin -->", "<!-- perf:end -->"
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        _old, tail = rest.split(end, 1)
        readme.write_text(f"{head}{begin}\n{readme_table(b)}\n{end}{tail}")
        print(f"README performance table updated ({readme})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="benchmark", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/benchmark"))
    ap.add_argument("--quick", action="store_true", help="cores only, no process runs")
    ap.add_argument("--update-readme", action="store_true", help="rewrite the README's performance table")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    res: dict[str, Any] = {"cores": bench_cores()}
    if not args.quick:
        res["processes"] = bench_processes(args.out)
        res["composition"] = bench_composition()
        res["recorder"] = bench_recorder()
        res["reading"] = bench_reading(args.out / "lockstep")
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
    if args.update_readme and not args.quick:
        update_readme(res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
