"""The nodes in one rclpy executor in the test process: closed loop, determinism, safety, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from ehgo_control.nodes.controller_node import EhgoControllerNode
from ehgo_control.nodes.trajectory_node import TrajectoryNode
from ehgo_control.testing.harness import Samples, closed_loop, params
from qarm_ros.errors import UserError
from qarm_ros.stamps import set_stamp
from qarm_sim.node.sim_node import QArmSimNode
from qarm_sim.specs import ARM_JOINTS


def wall_sim_and_commander(ros, **sim_params):
    """An unrecorded wall-clock sim and a joint_effort_cmd publisher matched to it."""
    sim = ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="wall", **sim_params)))
    pub = ros.add(Node("commander", namespace="qarm")).create_publisher(JointState, "joint_effort_cmd", 10)
    ros.wait_matched(pub, 1)
    return sim, pub


def test_closed_loop_tracks_the_circle_in_lockstep(ros):
    res = closed_loop(ros, seconds=3.0)
    run, sim = res.run, res.sim
    assert len(run.t) >= 1400
    late = run.t >= 2.0
    err = np.max(np.abs(run.q[late] - run.r[late]), axis=0)
    assert np.all(err[:3] < 0.003), err  # the tuned gains keep every joint within 3 mrad
    assert sim.clock.counters.missed_commands == 0
    assert sim.loop.counters.watchdog_trips == 0
    # The controller's status, 10 Hz in sample time: what run_experiment's progress line shows.
    status = res.samples.controller_status
    ros.spin_until(lambda: len(status) >= 28, 10, "controller_status")
    samples = [int(st["samples"]) for st in status]
    assert samples == sorted(samples) and samples[-1] >= 1400
    assert float(status[-1]["e1_max_abs_rad"]) < 0.003


def test_the_cascade_mode_closes_the_loop_in_the_node(ros):
    """mode: cascade, one parameter: the node runs eq. 11 on the cascade ESO (with the hand-tuned gains as its
    level 1, level 2 at twice their bandwidth) and tracks; its sigma_hat is published as the EHGO's is."""
    res = closed_loop(ros, "cascade", seconds=2.0)
    run = res.run
    late = run.t >= 1.0
    err = np.max(np.abs(run.q[late] - run.r[late]), axis=0)
    assert np.all(err[:3] < 0.01), err  # the paper's claim; these gains were not tuned for it
    sigma = run.sigma_hat[late, :3]
    answered = np.all(np.isfinite(sigma), axis=1)  # the last state's answer may come after the harness stops
    assert answered.sum() >= len(sigma) - 1 and np.any(sigma[answered] != 0.0)
    assert res.controller.get_parameter("mode").value == "cascade"


@pytest.mark.parametrize("mode", ["model", "kalman"])
def test_the_model_and_kalman_modes_close_the_loop_in_the_node(ros, mode):
    """One parameter each: mode model loads config/nominal_model.yaml (scripts/identify's output), mode kalman
    its filter with the default noise levels; both track."""
    res = closed_loop(ros, mode, seconds=2.0)
    run = res.run
    late = run.t >= 1.0
    err = np.max(np.abs(run.q[late] - run.r[late]), axis=0)
    assert np.all(err[:3] < 0.01), err
    assert res.controller.get_parameter("mode").value == mode


def test_the_internal_model_finds_the_disturbance_s_frequency_and_says_it_in_the_status(ros):
    """mode kalman with kalman_tone_rate (config/tone_robust.yaml) under the paper's 0.75 Hz disturbance: the
    filter's frequency estimate reaches controller_status for each disturbed joint, and the loop tracks."""
    res = closed_loop(ros, "kalman", scenario="disturbance", gains="tone_robust.yaml", seconds=3.0)
    run = res.run
    late = run.t >= 2.0
    err = np.max(np.abs(run.q[late] - run.r[late]), axis=0)
    assert np.all(err[:3] < 0.01), err
    status = res.samples.controller_status
    ros.spin_until(lambda: len(status) >= 28, 10, "controller_status")
    last = status[-1]
    assert all(abs(float(last[f"tone_hz_{j}"]) / 0.75 - 1.0) < 0.1 for j in ARM_JOINTS[:3]), last
    assert f"tone_hz_{ARM_JOINTS[3]}" not in last  # the wrist has no tone in that file


def test_lockstep_is_deterministic(ros):
    stamps, u = closed_loop(ros, seconds=1.0).samples.commands()  # the float commands, not quantised states
    first = sorted({(s, tuple(c)) for s, c in zip(stamps.tolist(), u.tolist(), strict=True)})
    ros.reset()  # second run: fresh nodes in the same process, after the first ones are gone
    stamps, u = closed_loop(ros, seconds=1.0).samples.commands()
    second = sorted({(s, tuple(c)) for s, c in zip(stamps.tolist(), u.tolist(), strict=True)})
    assert len(first) == len(second) > 400
    assert first == second


def test_watchdog_turns_the_torque_off_once(ros):
    sim, pub = wall_sim_and_commander(ros, command_timeout_s=0.02)
    loop, clock = sim.loop.counters, sim.clock.counters
    ros.spin_until(lambda: loop.steps > 5, 10, "steps")
    # No controller yet: those ticks are counted apart, not as late commands.
    assert clock.late_commands == 0 and clock.ticks_before_first_command >= 5
    msg = JointState(name=list(ARM_JOINTS), effort=[0.0, -1.0, -1.0, 0.0])
    set_stamp(msg.header.stamp, sim.twin.time_ns)  # answers the latest state
    pub.publish(msg)
    ros.spin_until(lambda: loop.commands >= 1, 10, "the command")
    assert sim.twin.torque_enabled
    ros.spin_until(lambda: not sim.twin.torque_enabled, 10, "the watchdog")
    ros.spin_until(lambda: loop.steps > 100, 10, "more steps")
    assert loop.watchdog_trips == 1  # said once, not on every tick
    assert sim.twin.u.tolist() == [0.0] * 4


@pytest.mark.parametrize(
    ("names", "effort", "kind"),
    [(list(ARM_JOINTS), [0.0, math.nan, 0.0, 0.0], "not_finite"),
     (list(ARM_JOINTS), [0.0, 1.0], "bad_length"),
     (["base_joint", "shoulder_joint", "elbow", "wrist_joint"], [0.0, 1.0, 1.0, 0.0], "unknown_joint"),
     (["base_joint", "shoulder_joint", "arm_joint"], [0.0, 1.0, 1.0], "missing_joint")],
)
def test_sim_rejects_bad_commands_and_keeps_running(ros, names, effort, kind):
    # A long watchdog: only the bad command may leave u as it was, not a torque-off in between.
    sim, pub = wall_sim_and_commander(ros, command_timeout_s=1000.0)
    good = JointState(name=list(ARM_JOINTS), effort=[0.5, 0.5, 0.5, 0.0])
    set_stamp(good.header.stamp, sim.twin.time_ns)  # answers the latest state
    pub.publish(good)
    ros.spin_until(lambda: sim.loop.counters.commands >= 1, 10, "the good command")
    before = sim.twin.u.copy()
    pub.publish(JointState(name=names, effort=effort))
    ros.spin_until(lambda: sim.problems.counts[kind] >= 1, 10, f"the {kind} count")
    assert np.array_equal(sim.twin.u, before)
    steps = sim.loop.counters.steps
    ros.spin_until(lambda: sim.loop.counters.steps > steps + 10, 10, "the sim to keep stepping")


def controller_fed(ros, **overrides):
    """The tuned controller node, its commands as (stamp, msg) in arrival order, and a joint_states writer."""
    ctl = ros.add(EhgoControllerNode(params("ehgo_tuned.yaml", "ehgo_controller", **overrides)))
    samples = ros.add(Samples())
    pub = samples.create_publisher(JointState, "joint_states", 100)
    ros.wait_matched(pub, 1)
    ros.wait_matched(samples.subs["joint_effort_cmd"], 1)
    return ctl, samples.arrived["joint_effort_cmd"], pub


def controller_outputs(ros, messages, **overrides):
    """The controller's commands for `messages` sent on joint_states, as (stamp, u) in arrival order."""
    ctl, cmds, pub = controller_fed(ros, **overrides)
    for i, msg in enumerate(messages):  # one at a time: a reader that answers keeps only the newest
        before = ctl.problems.counts.total()
        pub.publish(msg)
        ros.spin_until(lambda i=i, b=before: len(cmds) >= i + 1 or (ctl.problems.counts.total() > b
                                                                    and ctl.last_out is None), 10, "a cmd")
    return ctl, cmds


def js(stamp_ns, names, pos, vel=None, eff=None):
    m = JointState(name=names, position=pos, velocity=vel or [], effort=eff or [])
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return m


def test_controller_ignores_velocity_and_effort_and_matches_by_name(ros):
    pos = [[0.01 * k, -0.02 * k, 0.03 * k, 0.0] for k in range(6)]
    plain = [js(k * 2_000_000, list(ARM_JOINTS), p) for k, p in enumerate(pos)]
    _c, cmds = controller_outputs(ros, plain)
    base = [list(c.effort) for _s, c in cmds]
    ros.reset()
    order = [3, 1, 0, 2]
    noisy = [js(k * 2_000_000, [ARM_JOINTS[i] for i in order] + ["gripper_joint"],
                [p[i] for i in order] + [0.3], [99.0] * 5, [-7.0] * 5) for k, p in enumerate(pos)]
    _c2, cmds2 = controller_outputs(ros, noisy)
    assert [list(c.effort) for _s, c in cmds2] == base


def test_the_kalman_mode_fuses_the_speed_reading_and_does_without_it_where_absent(ros):
    """mode kalman reads joint_states' velocity by joint name; a message without one (an empty field, or a
    NaN for a joint) is answered from the angle alone, not refused."""
    pos = [[0.01 * k, -0.02 * k, 0.03 * k, 0.0] for k in range(6)]
    runs = {}
    for name, vel in (("none", None), ("zero", [0.0] * 4), ("moving", [5.0, -10.0, 15.0, 0.0]),
                      ("nan", [float("nan")] * 4)):
        ctl, cmds = controller_outputs(ros, [js(k * 2_000_000, list(ARM_JOINTS), p, vel) for k, p in enumerate(pos)],
                                       mode="kalman")
        assert ctl.uses_speed and ctl.problems.counts.total() == 0
        runs[name] = [list(c.effort) for _s, c in cmds]
        ros.reset()
    assert runs["none"] == runs["nan"]  # no reading: the same angle-only answers
    assert runs["zero"] != runs["moving"] != runs["none"]
    reordered = [3, 1, 0, 2]  # by name, as the angles
    moving = [5.0, -10.0, 15.0, 0.0]
    msgs = [js(k * 2_000_000, [ARM_JOINTS[i] for i in reordered], [p[i] for i in reordered],
               [moving[i] for i in reordered]) for k, p in enumerate(pos)]
    ctl, cmds = controller_outputs(ros, msgs, mode="kalman")
    assert [list(c.effort) for _s, c in cmds] == runs["moving"]


def test_a_controller_behind_answers_the_newest_state_not_a_queue_of_old_ones(ros):
    """States that came while the controller was busy: it answers the newest and bridges the rest
    (qarm_ros.qos.reader_qos latest), rather than answering each in turn ever later."""
    ctl, cmds, pub = controller_fed(ros)
    pub.publish(js(0, list(ARM_JOINTS), [0.0] * 4))
    ros.spin_until(lambda: len(cmds) >= 1, 10, "the first command")
    for k in range(1, 31):  # the controller's executor does not run: it is busy
        pub.publish(js(k * 2_000_000, list(ARM_JOINTS), [0.001 * k, 0.0, 0.0, 0.0]))
    assert pub.wait_for_all_acked(Duration(seconds=10))
    ros.spin_until(lambda: any(s == 30 * 2_000_000 for s, _c in cmds), 10, "the newest state's answer")
    pub.publish(js(31 * 2_000_000, list(ARM_JOINTS), [0.031, 0.0, 0.0, 0.0]))
    ros.spin_until(lambda: any(s == 31 * 2_000_000 for s, _c in cmds), 10, "the next state's answer")
    assert [s for s, _c in cmds] == [0, 30 * 2_000_000, 31 * 2_000_000]
    assert ctl.bridged == 29


def test_controller_holds_on_nan_and_missing_joint(ros):
    msgs = [js(0, list(ARM_JOINTS), [0.0] * 4), js(2_000_000, list(ARM_JOINTS), [0.0, math.nan, 0.0, 0.0]),
            js(4_000_000, list(ARM_JOINTS)[:3], [0.0] * 3), js(6_000_000, list(ARM_JOINTS), [0.0] * 4)]
    ctl, cmds = controller_outputs(ros, msgs)
    ros.spin_until(lambda: len(cmds) >= 4, 10, "four commands")
    assert ctl.problems.counts["not_finite"] == 1
    assert ctl.problems.counts["missing_joint"] == 1
    stamps = [s for s, _c in cmds]
    assert stamps == [0, 2_000_000, 4_000_000, 6_000_000]  # held commands answer each state
    assert list(cmds[1][1].effort) == list(cmds[0][1].effort) == list(cmds[2][1].effort)


def test_runtime_gain_change_is_validated(ros):
    ctl = ros.add(EhgoControllerNode(params("ehgo_tuned.yaml", "ehgo_controller")))
    bad = ctl.set_parameters([Parameter("arm_joint.gamma2", value=0.1)])[0]
    assert not bad.successful
    assert "arm_joint.gamma2" in bad.reason and "Hurwitz" in bad.reason
    assert ctl.core.gains[2].gamma2 == 3.0
    good = ctl.set_parameters([Parameter("arm_joint.epsilon", value=0.01)])[0]
    assert good.successful
    assert ctl.core.gains[2].epsilon == 0.01
    assert ctl.core.gains[1].epsilon == pytest.approx(1 / 150)


def test_pause_step_and_reset_services(ros):
    sim = ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="wall",
                                     start_paused=True, step_count=5, reset_pose=[0.1, 0.2, -0.1, 0.0])))
    samples = ros.add(Samples())
    states = samples.arrived["joint_states"]
    assert sim.twin.time_ns == 0
    res = ros.call(samples, Trigger, "step", Trigger.Request())
    assert res.success and sim.twin.time_ns == 5 * 2_000_000
    res = ros.call(samples, Trigger, "reset", Trigger.Request())
    assert res.success and sim.twin.time_ns == 0
    assert np.allclose(sim.twin.q, [0.1, 0.2, -0.1, 0.0])
    res = ros.call(samples, SetBool, "pause", SetBool.Request(data=False))
    assert res.success and not sim.loop.paused
    res = ros.call(samples, Trigger, "step", Trigger.Request())
    assert not res.success  # only while paused
    pub = samples.create_publisher(Float64, "gripper_cmd", 10)
    ros.wait_matched(pub, 1)
    pub.publish(Float64(data=1.0))
    ros.spin_until(lambda: bool(states) and states[-1][1].position[4] > 3.0, 10, "the gripper to close")


def test_position_mode_follows_the_reference_like_quanser_s_driver(ros):
    res = closed_loop(ros, "position", seconds=3.0, sim_params={"joint_modes": ["position"] * 4})
    late = res.run.t >= 2.0
    err = np.max(np.abs(res.run.q[late] - res.run.r[late]), axis=0)
    # The servo's own profile and P loop lag the moving target: 0.078 rad in the results' nominal run.
    assert np.all(err[:3] < 0.1)
    assert res.sim.loop.counters.commands >= 1400


def test_trajectory_refuses_runtime_changes_by_name(ros):
    traj = ros.add(TrajectoryNode(params("trajectory.yaml", "trajectory")))
    res = traj.set_parameters([Parameter("circle_radius", value=0.2)])[0]
    assert not res.successful and "circle_radius" in res.reason


def test_the_recorder_runs_at_a_lower_priority_than_the_loop(ros, tmp_path):
    import os

    sim = ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=True, record_dir=str(tmp_path / "bag"),
                                     clock_mode="lockstep", recorder_nice=7)))
    try:
        ros.spin_until(lambda: sim.recorder.process is not None, 10, "the recorder to start")
        assert sim.recorder.process is not None
        pid, mine = sim.recorder.process.pid, os.getpriority(os.PRIO_PROCESS, 0)
        assert os.getpriority(os.PRIO_PROCESS, pid) == mine  # it comes up at the sim's priority (nothing taken yet)
        ros.spin_until(lambda: sim.loop.ready, 30, "the recorder to match and the first state to go out")
        ros.spin_until(lambda: os.getpriority(os.PRIO_PROCESS, pid) == min(19, mine + 7), 30,
                       "the recorder to lower its priority once it has the first state")
    finally:
        sim.close()
    with pytest.raises(UserError, match="recorder_nice"):
        QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, recorder_nice=25))


def test_the_wall_clock_ticks_at_the_control_rate_times_the_real_time_factor(ros):
    for rtf, rate in ((4.0, 500.0), (0.5, 1000.0)):
        sim = ros.add(QArmSimNode(params("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="wall",
                                         real_time_factor=rtf, control_rate_hz=rate, physics_rate_hz=4 * rate),
                                  namespace=f"rtf{int(rtf * 10)}"))
        assert sim.clock.tick_period == pytest.approx(1.0 / (rate * rtf))
        assert sim.clock.wall_timer.timer_period_ns == round(1e9 / (rate * rtf))
