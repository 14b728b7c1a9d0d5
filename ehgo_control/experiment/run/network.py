"""`python -m ehgo_control.experiment.run.network`: the sim and the controller on two hosts joined by a link.

The sim (with its recorder) runs in one network namespace, the controller and the trajectory
in another, joined by a veth pair (10.78.0.1 <-> 10.78.0.2). DDS discovery is limited to
that link (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, ROS_STATIC_PEERS the other end); the loop
runs on the wall clock at 500 Hz, as on the hardware. The link is impaired per setting:
packet loss with nftables (random drop on each side's output), delay with `tc netem` where
the kernel has it, and a total outage by taking the link down for a while. Namespaces,
links and rules are made and removed here; only addresses inside them are used. Needs root
and `ip netns` (iproute2); loss needs `nft`, delay the sch_netem qdisc.

    sudo python -m ehgo_control.experiment.run.network --table        # every setting, a Markdown table
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import yaml

from ehgo_control.analysis.measure import measure
from ehgo_control.analysis.run import load
from ehgo_control.experiment.reports.docs_blocks import replace_block
from ehgo_control.experiment.run.graph import GraphWatcher, recorder_holds_the_end
from ehgo_control.experiment.run.procs import ExperimentError, find_executable
from qarm_ros import interface
from qarm_ros.files import config_dir, params_file
from qarm_ros.provenance import docs_dir, generated_by
from qarm_ros.transport import isolated_env

SIM_IP, CTL_IP = "10.78.0.1", "10.78.0.2"
DELAYS_MS = (0.0, 1.0, 2.0, 5.0)
LOSSES_PCT = (0.0, 1.0, 5.0)


class NetworkUnavailable(RuntimeError):
    """What this machine lacks for the experiment (root, ip netns, nft, netem); one line."""


def missing_tools(loss: bool = False, delay: bool = False) -> str | None:
    """Why the experiment cannot run here, or None."""
    if os.geteuid() != 0:
        return "needs root (network namespaces)"
    if shutil.which("ip") is None:
        return "needs iproute2's ip"
    if loss and shutil.which("nft") is None:
        return "packet loss needs nftables' nft"
    if delay and not netem_available():
        return "delay needs the sch_netem qdisc, which this kernel lacks (tc: 'Specified qdisc kind is unknown')"
    return None


def netem_available() -> bool:
    with namespaces() as link:
        return subprocess.run(["ip", "netns", "exec", link.sim_ns, "tc", "qdisc", "add", "dev", link.sim_dev, "root",
                               "netem", "delay", "1ms"], capture_output=True).returncode == 0


def _ip(*args: str) -> None:
    res = subprocess.run(["ip", *args], capture_output=True, text=True)
    if res.returncode != 0:
        raise NetworkUnavailable(f"ip {' '.join(args)}: {res.stderr.strip()}")


@dataclass
class Link:
    sim_ns: str
    ctl_ns: str
    sim_dev: str
    ctl_dev: str

    def run_in(self, ns: str, cmd: list[str], **kw: Any) -> subprocess.CompletedProcess[str]:
        return subprocess.run(["ip", "netns", "exec", ns, *cmd], capture_output=True, text=True, **kw)

    def loss(self, pct: float) -> None:
        """Drop pct % of the packets each side sends (nftables, random)."""
        for ns in (self.sim_ns, self.ctl_ns):
            rules = [["nft", "add", "table", "inet", "qarm_link"],
                     ["nft", "add", "chain", "inet", "qarm_link", "out",
                      "{ type filter hook output priority 0; policy accept; }"],
                     ["nft", "add", "rule", "inet", "qarm_link", "out", "oifname", "qv*",
                      "numgen", "random", "mod", "10000", "<", str(round(pct * 100)), "drop"]]
            for rule in rules:
                res = self.run_in(ns, rule)
                if res.returncode != 0:
                    raise NetworkUnavailable(f"{' '.join(rule)}: {res.stderr.strip()}")

    def delay(self, ms: float) -> None:
        for ns, dev in ((self.sim_ns, self.sim_dev), (self.ctl_ns, self.ctl_dev)):
            res = self.run_in(ns, ["tc", "qdisc", "replace", "dev", dev, "root", "netem", "delay", f"{ms}ms"])
            if res.returncode != 0:
                raise NetworkUnavailable(f"tc netem delay: {res.stderr.strip()}")

    def down(self) -> None:
        _ip("-n", self.ctl_ns, "link", "set", self.ctl_dev, "down")

    def up(self) -> None:
        _ip("-n", self.ctl_ns, "link", "set", self.ctl_dev, "up")
        _ip("-n", self.ctl_ns, "route", "replace", "default", "dev", self.ctl_dev)


@contextmanager
def namespaces() -> Iterator[Link]:
    """Two namespaces joined by a veth pair, with loopback and a default route on the link; removed after."""
    tag = f"{os.getpid() % 10000}{random.randint(0, 99)}"
    link = Link(f"qarm_sim_{tag}", f"qarm_ctl_{tag}", f"qv_s{tag}", f"qv_c{tag}")
    made: list[str] = []
    try:
        for ns in (link.sim_ns, link.ctl_ns):
            _ip("netns", "add", ns)
            made.append(ns)
        _ip("link", "add", link.sim_dev, "type", "veth", "peer", "name", link.ctl_dev)
        for ns, dev, addr in ((link.sim_ns, link.sim_dev, SIM_IP), (link.ctl_ns, link.ctl_dev, CTL_IP)):
            _ip("link", "set", dev, "netns", ns)
            _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "route", "add", "default", "dev", dev)  # DDS multicast goes out on the link
        yield link
    finally:
        for ns in made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


@dataclass
class Setting:
    delay_ms: float = 0.0
    loss_pct: float = 0.0
    outage_s: float = 0.0
    loop_qos: str = "sensor_data"  # interface.LOOP_QOS of every node

    @property
    def label(self) -> str:
        link = (f"{self.outage_s:g} s outage" if self.outage_s else
                f"delay {self.delay_ms:g} ms, loss {self.loss_pct:g} %")
        return f"{self.loop_qos}: {link}"


def run(setting: Setting, out: Path, duration: float = 8.0, outage_at_s: float = 4.0) -> dict[str, Any]:
    """One wall-clock run across the link; the analysed metrics with the setting."""
    reason = missing_tools(loss=setting.loss_pct > 0, delay=setting.delay_ms > 0)
    if reason:
        raise NetworkUnavailable(reason)
    out.mkdir(parents=True, exist_ok=True)
    env = dict(isolated_env(dict(os.environ), 120, 200, keep_domain=False, discovery="SUBNET"))
    cfg = config_dir()
    sim_params = out / "qarm_sim.yaml"
    sim_params.write_text(yaml.safe_dump(params_file("qarm_sim", {
        "clock_mode": "wall", "max_sim_time": duration, "start_paused": True, "record": True,
        "record_dir": str(out), "scenario": "disturbance", "loop_qos": setting.loop_qos,
        "disturbance_amplitude": [1.0, 1.0, 1.0, 0.0], "disturbance_enabled": [True, True, True, False]})))
    qos_files = {}
    for node in ("ehgo_controller", "trajectory"):
        qos_files[node] = out / f"{node}.yaml"
        qos_files[node].write_text(yaml.safe_dump(params_file(node, {"loop_qos": setting.loop_qos})))
    procs: list[subprocess.Popen[bytes]] = []
    with namespaces() as link:
        if setting.loss_pct:
            link.loss(setting.loss_pct)
        if setting.delay_ms:
            link.delay(setting.delay_ms)

        def start(ns: str, peer: str, exe: str, *files: Path, name: str) -> None:
            cmd = ["ip", "netns", "exec", ns, "env", f"ROS_STATIC_PEERS={peer}", str(find_executable(exe)),
                   "--ros-args", "-r", "__ns:=/qarm"]
            for f in files:
                cmd += ["--params-file", str(f)]
            log = open(out / f"{name}.log", "wb")  # noqa: SIM115 - owned by the child
            procs.append(subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env))

        try:
            start(link.ctl_ns, SIM_IP, "ehgo_controller", cfg / "ehgo_tuned.yaml", qos_files["ehgo_controller"],
                  name="ehgo_controller")
            start(link.ctl_ns, SIM_IP, "trajectory", cfg / "trajectory.yaml", qos_files["trajectory"],
                  name="trajectory")
            start(link.sim_ns, CTL_IP, "qarm_sim", cfg / "qarm_sim.yaml", sim_params, name="qarm_sim")
            follower = subprocess.Popen(["ip", "netns", "exec", link.sim_ns, "env", f"ROS_STATIC_PEERS={CTL_IP}",
                                         sys.executable, "-m", "ehgo_control.experiment.run.network", "--follow",
                                         str(duration)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
            procs.append(follower)
            assert follower.stdout is not None
            if follower.stdout.readline().decode().strip() != STARTED:  # it says so once the loop runs
                raise NetworkUnavailable(f"the loop did not come up across the link: "
                                         f"{follower.communicate(timeout=30)[1].decode().strip()[-300:]}")
            if setting.outage_s:
                time.sleep(outage_at_s)  # the fault: the link goes down at a chosen time, for a while
                link.down()
                time.sleep(setting.outage_s)
                link.up()
            follower.wait(timeout=duration + FOLLOW_SLACK_S + 30.0)  # until the recorder holds the run
        finally:
            for p in procs:
                if p.poll() is None:
                    p.send_signal(signal.SIGINT)
            for p in procs:
                try:
                    p.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    p.kill()
    whole = load(out)  # read once: the whole run, then its last 2 s (after any outage: the recovery)
    metrics = measure(whole).values
    last = measure(replace(whole, transient_s=duration - 2.0)).values
    row = {"setting": setting.label, "delay_ms": setting.delay_ms, "loss_pct": setting.loss_pct,
           "outage_s": setting.outage_s, "loop_qos": setting.loop_qos, "late_commands": metrics["late_commands"],
           "unanswered_states": metrics["unanswered_states"],
           "late_share_pct": 100.0 * metrics["late_commands"] / (duration * 500.0),
           "watchdog_trips": metrics["watchdog_trips"], "torque_off_s": metrics["torque_off_steps"] / 500.0,
           "ee_error_max_mm": 1000.0 * metrics["ee_error_max_m"],
           "ee_error_last_2s_mm": 1000.0 * last["ee_error_max_m"],
           "published_joint_states": metrics["sim_published"].get("joint_states", 0),
           "recording_complete": metrics["recording_complete"]}
    (out / "network.json").write_text(json.dumps(row, indent=1))
    return row


STARTED = "started"
FOLLOW_SLACK_S = 60.0  # wall seconds past the run's sim time the follower waits for the recorder


def follow(duration: float, timeout: float = 60.0) -> int:
    """Inside the sim's namespace: wait until the loop matched across the link (the wire interface's
    readers of joint_states, the controller's command), un-pause, say STARTED, then follow the run
    until the sim reached its end and the recorder holds it all (as the runner does before it stops
    the nodes); 1 if the loop never came up."""
    watcher = GraphWatcher("/qarm")
    readers = set(interface.topic("joint_states").readers)
    try:
        def ready() -> bool:
            return readers <= watcher.readers("joint_states") and watcher.has_publisher("joint_effort_cmd")

        try:
            watcher.spin_until(ready, timeout, "the controller, trajectory and recorder across the link")
            watcher.unpause()
        except ExperimentError as exc:
            print(exc, file=sys.stderr)
            return 1
        print(STARTED, flush=True)
        end = time.monotonic() + duration + FOLLOW_SLACK_S
        while time.monotonic() < end:
            watcher.spin(0.2)
            if float(watcher.sim.get("sim_time", "0")) >= duration - 1e-9 and recorder_holds_the_end(
                    watcher.sim, watcher.recorder, "/qarm"):
                break
        return 0
    finally:
        watcher.close()


def table(rows: list[dict[str, Any]]) -> str:
    lines = ["| loop QoS: link | late commands: periods held (share) | states unanswered | watchdog trips | "
             "torque off (s) | max tool error (mm) | in the last 2 s (mm) | recording complete |",
             "|---|---|---|---|---|---|---|---|"]
    said: set[str] = set()
    for r in rows:
        if "unavailable" in r:
            if r["unavailable"] in said:
                continue
            said.add(r["unavailable"])
            alike = [x["setting"] for x in rows if x.get("unavailable") == r["unavailable"]]
            where = alike[0] if len(alike) == 1 else f"{len(alike)} settings ({alike[0]} ... {alike[-1]})"
            lines.append(f"| {where} | not measured: {r['unavailable']} | | | | | | |")
            continue
        lines.append(f"| {r['setting']} | {r['late_commands']} ({r['late_share_pct']:.1f} %) | "
                     f"{r.get('unanswered_states', '')} | {r['watchdog_trips']} | "
                     f"{r['torque_off_s']:.2f} | {r['ee_error_max_mm']:.2f} | {r['ee_error_last_2s_mm']:.2f} | "
                     f"{'yes' if r['recording_complete'] else 'no'} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="network", description=__doc__.splitlines()[0])
    ap.add_argument("--table", action="store_true", help="every delay x loss setting and a 1 s outage")
    ap.add_argument("--delay", type=float, default=0.0, help="ms, one way, each side")
    ap.add_argument("--loss", type=float, default=0.0, help="%% of packets dropped, each side")
    ap.add_argument("--outage", type=float, default=0.0, help="seconds the link is down, 4 s into the run")
    ap.add_argument("--duration", type=float, default=8.0)
    ap.add_argument("--loop-qos", choices=interface.LOOP_QOS, default="sensor_data",
                    help="the loop's streams on every node (default sensor_data: BEST_EFFORT, the link's choice); "
                    "--table runs both")
    ap.add_argument("--out", type=Path, default=Path("runs") / "network")
    ap.add_argument("--update-docs", action="store_true", help="write the table into docs/network.md")
    ap.add_argument("--follow", type=float, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.follow is not None:
        return follow(args.follow)
    settings = ([Setting(d, loss, loop_qos=q) for q in interface.LOOP_QOS for d in DELAYS_MS for loss in LOSSES_PCT]
                + [Setting(outage_s=1.0, loop_qos=q) for q in interface.LOOP_QOS]
                if args.table else [Setting(args.delay, args.loss, args.outage, args.loop_qos)])
    rows = []
    args.out.mkdir(parents=True, exist_ok=True)
    for s in settings:
        folder = args.out / s.label.replace(" ", "_").replace(",", "").replace("%", "pct").replace(":", "")
        try:
            rows.append(run(s, folder, args.duration))
        except NetworkUnavailable as exc:
            rows.append({"setting": s.label, "unavailable": str(exc)})
        print(table(rows[-1:]).splitlines()[-1], flush=True)
    text = table(rows)
    (args.out / "network.md").write_text(text + "\n")
    print(text)
    if args.update_docs:
        replace_block(docs_dir() / "network.md", "<!-- network:begin -->", "<!-- network:end -->",
                      f"\n{generated_by('network --table --update-docs')}, on {os.cpu_count()} cores; "
                      f"{args.duration:g} s per setting, the paper's disturbance, wall clock at 500 Hz.\n\n{text}\n")
    return 0 if all("unavailable" not in r for r in rows) else 2


if __name__ == "__main__":
    sys.exit(main())
