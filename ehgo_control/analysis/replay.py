"""`scripts/replay_run RUN`: republish a recording with its sim timing, or re-run the observer.

Replay publishes every recorded topic (or a chosen subset) with the recorded CDR bytes,
paced by the recorded /clock: one sim second takes 1/rate wall seconds. Subscribers with
use_sim_time follow the republished /clock, so ehgo_controller itself can run against a
recording: `--exclude joint_effort_cmd observer_state controller_state` leaves those to it.

`--observer-only` runs the EHGO offline on the recorded y (joint_states positions) and u
(joint_effort_cmd), with the recorded gains or `--gains FILE`, and compares the new
estimates with the recorded ones and with the ground truth.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from mcap.reader import make_reader
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

from ehgo_control.analysis.metrics import rms, true_sigma
from ehgo_control.analysis.run import load
from ehgo_control.control.controller import MODES as OBSERVER_MODES
from ehgo_control.control.controller import EhgoController
from ehgo_control.control.controllers import make_controller
from ehgo_control.control.gain_files import file_values
from ehgo_control.control.kalman import KalmanObserver
from ehgo_control.recording.mcap_files import RunReadError, readable_bag
from qarm_ros.topics import msg_class


def _wait_for_subscribers(node: Any, pubs: dict[str, Any], wait_s: float, settle_s: float = 0.3) -> None:
    """Wait (up to wait_s) until every subscriber the graph knows of is matched to our publishers.

    Discovery reports one topic's subscribers before another's, so the match must also hold
    for `settle_s` with no new subscriber appearing.
    """
    end = time.monotonic() + wait_s
    last: dict[str, int] = {}
    since = time.monotonic()
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
        known = {t: node.count_subscribers(p.topic_name) for t, p in pubs.items()}
        if known != last:
            last, since = known, time.monotonic()
        matched = all(p.get_subscription_count() >= known[t] for t, p in pubs.items())
        if any(known.values()) and matched and time.monotonic() - since >= settle_s:
            return


def replay(path: Path, rate: float = 1.0, topics: list[str] | None = None, exclude: list[str] | None = None,
           namespace: str | None = None, quiet: bool = False, wait_s: float = 3.0) -> dict[str, int]:
    """Republish; return the count published per topic."""
    if rate <= 0:
        raise ValueError(f"--rate must be > 0, got {rate}")
    files = readable_bag(path)[0]
    exclude = exclude or []
    started = not rclpy.ok()
    if started:
        rclpy.init()
    node = Node("replay")
    pubs: dict[str, Any] = {}
    counts: dict[str, int] = {}
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)

    def keep(topic: str) -> bool:
        short = topic.rsplit("/", 1)[-1]
        if topic == "/clock":
            return True
        if topics and short not in topics and topic not in topics:
            return False
        return short not in exclude and topic not in exclude

    wall0 = sim0 = None
    try:
        summaries = []
        for file in files:
            with open(file, "rb") as f:
                summary = make_reader(f).get_summary()
            assert summary is not None
            summaries.append(summary)
        for summary in summaries:
            for channel in summary.channels.values():
                schema = summary.schemas.get(channel.schema_id)
                if schema is None or channel.topic in pubs or not keep(channel.topic):
                    continue
                out_topic = channel.topic
                if namespace and out_topic != "/clock" and out_topic.count("/") >= 2:
                    out_topic = namespace.rstrip("/") + "/" + out_topic.split("/", 2)[2]
                try:
                    cls = msg_class(schema.name)
                except (ImportError, AttributeError, ValueError):
                    print(f"replay_run: skipping {channel.topic}: unknown message type {schema.name}",
                          file=sys.stderr)
                    continue
                pubs[channel.topic] = node.create_publisher(cls, out_topic, qos)
                counts[channel.topic] = 0
        _wait_for_subscribers(node, pubs, wait_s)
        for file in files:  # a split bag's files follow one another in time
            with open(file, "rb") as f:
                for _schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
                    topic = channel.topic
                    if topic not in pubs:
                        continue
                    if topic == "/clock":
                        stamp = deserialize_message(message.data, Clock).clock
                        sim = stamp.sec + stamp.nanosec * 1e-9
                        if wall0 is None:
                            wall0, sim0 = time.monotonic(), sim
                        delay = wall0 + (sim - sim0) / rate - time.monotonic()
                        if delay > 0:
                            time.sleep(delay)
                    pubs[topic].publish(message.data)
                    counts[topic] += 1
        # Reliable delivery of the last messages before the publishers go. Readers acknowledge
        # on the writer's heartbeat (Fast DDS: every 3 s), hence the generous deadline.
        deadline = time.monotonic() + 5.0
        for pub in pubs.values():
            pub.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic())))
    finally:
        node.destroy_node()
        if started:
            rclpy.try_shutdown()
    if not quiet:
        for topic, n in sorted(counts.items()):
            print(f"  {topic}: {n}")
    return counts


def observer_only(path: Path, gains_file: Path | None = None) -> dict[str, Any]:
    """Re-run the recorded mode's observer offline (the EHGO, the cascade ESO, the model-assisted EHGO with its
    gravity input, or the Kalman filter on the recorded speed reading) on the recorded y and u, built as the
    controller builds it (controllers.make_controller); compare with recorded and true values."""
    loaded = load(path)
    run, params = loaded.data, loaded.controller_params
    if gains_file is not None:  # the controller's own section only, as ros2 would apply it
        params = {**params, **file_values(gains_file)}
    mode = str(params.get("mode", "ehgo"))
    ctl = make_controller(mode if mode in OBSERVER_MODES else "ehgo", {"observer_hold": "foh", **params})
    assert isinstance(ctl, EhgoController)
    mu = np.array([g.mu for g in ctl.gains])
    speed = run.signals.get("joint_states", {}).get("speed") if ctl.uses_speed else None
    est = np.zeros((len(run.t), 3, len(run.joints)))
    stamps = np.round(run.t * 1e9).astype(np.int64)
    for k in range(len(stamps)):
        phi = ctl.nominal.phi0(run.y[k - 1]) if ctl.nominal is not None and k > 0 else np.zeros(len(run.joints))
        for j, obs in enumerate(ctl.observers):
            v = float(speed[k, j]) if speed is not None else None
            if k == 0:
                if isinstance(obs, KalmanObserver):
                    obs.reset(float(run.y[0, j]), v)
                else:
                    obs.reset(float(run.y[0, j]))
                est[k, :, j] = obs.estimates()
                continue
            # the same propagation the controller did, with the u it recorded as sent (and its gravity input)
            h, u_in, y0, y1 = int(stamps[k] - stamps[k - 1]), float(run.u[k - 1, j] + mu[j] * phi[j]), \
                float(run.y[k - 1, j]), float(run.y[k, j])
            if isinstance(obs, KalmanObserver):
                obs.propagate(h, u_in, y0, y1, v)
            else:
                obs.propagate(h, u_in, y0, y1)
            est[k, :, j] = obs.estimates()
    sigma = true_sigma(run.t, run.qdd_prev, run.u, mu, run.period_s)

    pairs = {"eta2_vs_recorded_rms": est[:, 1] - run.eta2, "sigma_vs_recorded_rms": est[:, 2] - run.sigma_hat,
             "eta2_vs_truth_rms": est[:, 1] - run.qd, "sigma_vs_truth_rms": est[:, 2] - sigma,
             "recorded_sigma_vs_truth_rms": run.sigma_hat - sigma}
    result: dict[str, Any] = {k: rms(v).tolist() for k, v in pairs.items()}
    return {"gains": "recorded" if gains_file is None else str(gains_file), **result, "joints": run.joints}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="replay_run", description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="run folder or .mcap file")
    ap.add_argument("--rate", type=float, default=1.0, help="sim seconds per wall second (default 1)")
    ap.add_argument("--topics", nargs="*", default=None, help="only these topics (/clock always)")
    ap.add_argument("--exclude", nargs="*", default=None, help="leave these topics out")
    ap.add_argument("--namespace", default=None, help="republish under this namespace instead")
    ap.add_argument("--wait", type=float, default=3.0, help="seconds to wait for subscribers before starting")
    ap.add_argument("--observer-only", action="store_true", help="re-run the observer offline and compare")
    ap.add_argument("--gains", type=Path, default=None, help="with --observer-only: a params YAML")
    args = ap.parse_args(argv)
    try:
        if args.observer_only:
            res = observer_only(args.run, args.gains)
            print(f"observer re-run on {args.run} with {res['gains']} gains (rms per joint {res['joints']}):")
            for key in ("eta2_vs_recorded_rms", "sigma_vs_recorded_rms", "eta2_vs_truth_rms", "sigma_vs_truth_rms",
                        "recorded_sigma_vs_truth_rms"):
                print(f"  {key:<28} " + "  ".join(f"{v:9.4g}" for v in res[key]))
            return 0
        print(f"replaying {args.run} at x{args.rate:g}")
        replay(args.run, args.rate, args.topics, args.exclude, args.namespace, wait_s=args.wait)
        return 0
    except (RunReadError, ValueError, OSError) as exc:
        print(f"replay_run: error: {exc}".splitlines()[0], file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
