"""The wire interface is the one list of topics: a row added to it is published and counted by the arm,
recorded, waited for by the runner, and read back by meaning, with no other change."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from ehgo_control.analysis.run import load
from ehgo_control.experiment.run.graph import recorder_holds_the_end
from ehgo_control.nodes.controller_node import EhgoControllerNode
from ehgo_control.nodes.trajectory_node import TrajectoryNode
from ehgo_control.recording.recorder_node import RecorderNode
from ehgo_control.testing.harness import params
from qarm_ros import interface
from qarm_ros.interface import ARM, JOINT_STATE, STAMP_KEY, Topic
from qarm_ros.services import set_paused
from qarm_ros.topics import recorder_unmatched
from qarm_sim.node.sim_node import QArmSimNode

NEW = Topic("true_speed", "sensor_msgs/msg/JointState", ARM, "the true joint speed qd (rad/s)", per_step=True,
            stamped=True, layout=JOINT_STATE, fields={"qd": "velocity"})


@pytest.fixture
def with_new_topic(monkeypatch):
    at = [t.name for t in interface.TOPICS].index("pwm_duty") + 1
    monkeypatch.setattr(interface, "TOPICS", (*interface.TOPICS[:at], NEW, *interface.TOPICS[at:]))
    return NEW


def test_a_row_added_to_the_interface_is_published_counted_recorded_waited_for_and_read_back(
        ros, tmp_path, with_new_topic):
    name = f"/qarm/{with_new_topic.name}"
    rec = ros.add(RecorderNode([Parameter("output_dir", value=str(tmp_path / "bag"))]))
    sim = ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="lockstep",
                                     start_paused=True, max_sim_time=0.5)))
    assert "true_speed" in sim.outbox.pubs  # the arm publishes it: nothing in the node names it
    ros.spin_until(lambda: rec.mirror.matched().get(name, 0) >= 1 and rec.mirror.matched().get(
        "/qarm/ground_truth", 0) >= 1, 20, "the recorder to match the new topic")
    ros.add(TrajectoryNode(params("trajectory.yaml", "trajectory")))
    ros.add(EhgoControllerNode(params("ehgo_tuned.yaml", "ehgo_controller")))
    set_paused(ros.add(Node("starter", namespace="qarm")), ros.spin_until, paused=False)
    ros.spin_until(lambda: sim.loop.at_end(), 60, "the end of the run")
    published = sim.outbox.counts["true_speed"]
    assert published == sim.outbox.counts["ground_truth"] == 251  # counted like every per-step topic
    ros.spin_until(lambda: rec.writer is not None and rec.writer.counts().get(name) == published, 20,
                   "the recorder to hold every message of it")
    # The runner waits for it: matched before the start, and its last state's message before the stop.
    status = {f"{interface.MATCHED_KEY}/qarm/{t}": "1" for t in ("joint_states", "ground_truth")}
    assert name in recorder_unmatched(rec, status)
    diag = {f"published_{t}": str(n) for t, n in sim.outbox.counts.items()} | {"sim_time": "0.5"}

    def status() -> dict[str, str]:  # what the recorder says on recorder_status
        assert rec.writer is not None
        return {**{k: str(n) for k, n in rec.writer.counts().items()},
                **{f"{STAMP_KEY}{t}": str(s) for t, s in rec.newest.items()}}

    ros.spin_until(lambda: recorder_holds_the_end(diag, status(), "/qarm"), 20, "the recorder to hold the end")
    behind = {**status(), f"{STAMP_KEY}{name}": str(rec.newest[name] - 2_000_000)}
    assert not recorder_holds_the_end(diag, behind, "/qarm")  # one state short on the new topic: not yet
    rec.close()
    run = load(tmp_path / "bag").data
    assert run.counts[name] == published
    np.testing.assert_array_equal(run.signals["true_speed"]["qd"], run.qd)  # read back by its meaning


def test_the_interface_table_is_consistent():
    names = [t.name for t in interface.TOPICS]
    assert len(names) == len(set(names))
    assert interface.progress_topics() == ("joint_states", "/clock", "ground_truth", "pwm_duty")
    for t in interface.TOPICS:
        assert t.qos in ("loop", "answer", "latched", "status"), t
        assert not t.fields or t.layout != interface.OTHER, t
        assert t.publisher in (interface.ARM, interface.CONTROLLER, interface.TRAJECTORY, interface.RECORDER,
                               interface.ANY), t
    spec = replace(interface.topic("ground_truth"))
    assert interface.short_name("/qarm/ground_truth") == "ground_truth" and interface.short_name("/clock") == "/clock"
    assert spec.fields["qdd_mean"] == "accelerations"


def test_the_sensor_data_choice_takes_every_node_of_the_loop_and_the_bag_says_so(ros, tmp_path):
    """loop_qos sensor_data on every node: the loop's streams BEST_EFFORT (ROS 2's sensor-data profile)
    and matched end to end, the latched and status topics as before, the recorder's channels offered
    as the publishers offer them."""
    from mcap.reader import make_reader

    qos = [Parameter("loop_qos", value="sensor_data")]
    rec = ros.add(RecorderNode([Parameter("output_dir", value=str(tmp_path / "bag")), *qos]))
    sim = ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="wall",
                                     start_paused=True, max_sim_time=0.5, loop_qos="sensor_data")))
    ros.add(TrajectoryNode(params("trajectory.yaml", "trajectory", loop_qos="sensor_data")))
    ctl = ros.add(EhgoControllerNode(params("ehgo_tuned.yaml", "ehgo_controller", loop_qos="sensor_data")))
    offered = {t: [i.qos_profile.reliability.name for i in sim.get_publishers_info_by_topic(f"/qarm/{t}")]
               for t in ("joint_states", "ground_truth", "joint_effort_cmd", "reference", "robot_description")}
    assert offered["joint_states"] == offered["ground_truth"] == ["BEST_EFFORT"]
    assert offered["robot_description"] == ["RELIABLE"]  # latched: late joiners still get it
    ros.spin_until(lambda: rec.mirror.matched().get("/qarm/joint_states", 0) >= 1 and all(
        sim.count_publishers(f"/qarm/{t}") for t in ("joint_effort_cmd", "reference")), 20, "the loop to match")
    set_paused(ros.add(Node("starter", namespace="qarm")), ros.spin_until, paused=False)
    ros.spin_until(lambda: sim.loop.at_end(), 60, "the end of the run")
    assert sim.loop.counters.commands > 0 and ctl.samples > 0  # answered across best-effort readers
    assert sim.get_publishers_info_by_topic("/qarm/joint_effort_cmd")[0].qos_profile.reliability.name == "BEST_EFFORT"
    ros.spin_until(lambda: rec.writer is not None and rec.writer.counts().get("/qarm/joint_states", 0) > 0, 20,
                   "the recorder to take joint_states")
    rec.close()
    with open(next((tmp_path / "bag").glob("*.mcap")), "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    channels = {c.topic: c.metadata["offered_qos_profiles"] for c in summary.channels.values()}
    assert "reliability: best_effort" in channels["/qarm/joint_states"]
    assert "reliability: reliable" in channels["/qarm/robot_description"]


def test_a_lockstep_arm_refuses_the_sensor_data_choice_and_a_bad_choice_is_named():
    from qarm_sim.settings import PARAMS, start_problem

    values = {n: d for n, (d, _h) in PARAMS.items()}
    assert start_problem({**values, "clock_mode": "wall", "loop_qos": "sensor_data"}) is None
    assert "lockstep" in (start_problem({**values, "clock_mode": "lockstep", "loop_qos": "sensor_data"}) or "")
    assert "loop_qos must be one of" in (start_problem({**values, "loop_qos": "fast"}) or "")
