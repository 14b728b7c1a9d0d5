"""Benchmark: the transport alone, a bare JointState echo between two processes (the floor under
any lockstep loop), what one message costs its sender and each reader (bench_delivery), and the
recorder taking messages from another process."""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from ehgo_control.experiment.run.procs import cpu_ns, cpu_seconds
from qarm_ros.executors import make_executor, spin
from qarm_ros.qos import reliable_qos


def _message() -> JointState:
    """The message every part of this module sends: a JointState the size of the arm's (five joints)."""
    return JointState(name=["a", "b", "c", "d", "e"], position=[0.1] * 5, velocity=[0.0] * 5, effort=[0.0] * 5)


def _echo_server() -> None:
    """The far end of bench_echo: send every JointState on `ping` straight back on `pong`."""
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


def _reader() -> None:
    """A reader process of bench_delivery: takes every JointState on `delivery` (EventsExecutor, as the
    loop's nodes), says `ready` once subscribed, runs until SIGINT."""
    rclpy.init()
    node = Node("bench_delivery_reader")
    node.create_subscription(JointState, "delivery", lambda _m: None, reliable_qos())
    executor = make_executor()
    executor.add_node(node)
    print("ready", flush=True)
    try:
        spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()


def bench_delivery(max_readers: int = 3, periods: int = 2000, period_s: float = 0.001,
                   burst: int = 4) -> dict[str, float]:
    """What a message costs in CPU, its sender and each reader, as a lockstep loop sends them.

    The publisher's `publish()` with 0..max_readers reader processes (the calling thread's CPU: Fast DDS
    sends to each reader from it), one message every `period_s`; then, with max_readers, `burst`
    messages back to back every period. Each reader's cost (its process: the DDS receive thread, the
    executor's wake-up, the take and the callback) per period with one message and with `burst` splits
    into a wake-up and a message: reader(B) = wake_us + B x message_us. Returns the fits, publish = base
    + per_reader x readers, and every point measured.
    """
    rclpy.init()
    out: dict[str, float] = {}
    readers: list[subprocess.Popen[str]] = []
    try:
        node = Node("bench_delivery_publisher")
        pub = node.create_publisher(JointState, "delivery", reliable_qos())
        msg = _message()

        def send(per_period: int) -> tuple[float, float]:
            """(publisher CPU us per message, mean reader CPU us per period)."""
            for _ in range(300):  # warm-up: matched both ways, histories allocated
                pub.publish(msg)
                time.sleep(period_s)
            before = [cpu_ns(r.pid) for r in readers]
            spent = 0.0
            for _ in range(periods):
                c = time.thread_time()
                for _ in range(per_period):
                    pub.publish(msg)
                spent += time.thread_time() - c
                time.sleep(period_s)
            time.sleep(0.2)  # the last ones taken
            took = [(cpu_ns(r.pid) - b) * 1e-3 / periods for r, b in zip(readers, before, strict=True)]
            return 1e6 * spent / (periods * per_period), float(np.mean(took)) if took else 0.0

        for k in range(max_readers + 1):
            end = time.monotonic() + 30
            while pub.get_subscription_count() < k and time.monotonic() < end:
                time.sleep(0.02)
            if pub.get_subscription_count() < k:
                raise RuntimeError(f"bench_delivery: {k} readers did not match within 30 s")
            out[f"publish_us_{k}_readers"], reader = send(1)
            if k:
                out[f"reader_us_per_period_{k}_readers"] = reader
            if k < max_readers:
                readers.append(subprocess.Popen([sys.executable, "-m", __name__, "reader"], stdout=subprocess.PIPE,
                                                stderr=subprocess.DEVNULL, text=True))
                assert readers[-1].stdout is not None
                readers[-1].stdout.readline()
        _, out[f"reader_us_per_period_burst_{burst}"] = send(burst)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
        for r in readers:
            r.send_signal(2)
        for r in readers:
            r.wait(timeout=30)
    ks = np.arange(max_readers + 1, dtype=float)
    per_reader, base = np.polyfit(ks, [out[f"publish_us_{int(k)}_readers"] for k in ks], 1)
    one = float(np.mean([out[f"reader_us_per_period_{k}_readers"] for k in range(1, max_readers + 1)]))
    message = (out[f"reader_us_per_period_burst_{burst}"] - one) / (burst - 1)
    out.update(publish_us_base=float(base), publish_us_per_reader=float(per_reader),
               take_us_per_message=message, take_us_per_wake=one - message)
    return out


def bench_echo(round_trips: int = 3000) -> dict[str, float]:
    """The floor under any lockstep loop of two processes: a bare JointState echo, no work, no recorder.

    One lockstep step is at least one such round trip (state out, command back).
    """
    proc = subprocess.Popen([sys.executable, "-m", "ehgo_control.experiment.reports.benchmark.transport"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    try:
        node = Node("bench_echo_client")
        pub = node.create_publisher(JointState, "ping", reliable_qos())
        got = [0]
        node.create_subscription(JointState, "pong", lambda _m: got.__setitem__(0, got[0] + 1), reliable_qos())
        executor = make_executor()
        executor.add_node(node)
        msg = _message()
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
            msg = _message()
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
        cpu = cpu_seconds(proc.pid) or float("nan")
        proc.send_signal(2)
        proc.wait(timeout=30)
        with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            got = sum(c.msgcount for c in reader.connections if c.topic == "/qarm/joint_states")
        sent = sum(int(min(count, r * 2)) for r in (500.0, 2000.0, 5000.0))
        out["messages_sent"] = float(sent)
        out["messages_recorded"] = float(got)
        out["recorder_cpu_s_total"] = cpu
    return out


if __name__ == "__main__":
    _reader() if sys.argv[1:] == ["reader"] else _echo_server()
