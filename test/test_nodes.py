"""The nodes in one rclpy executor in the test process: closed loop, determinism, safety, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import Probe, closed_loop, overrides, running, spin_until, wait_matched, wall_sim_and_commander
from sensor_msgs.msg import JointState

from ehgo_control.nodes.controller_node import EhgoControllerNode
from ehgo_control.nodes.trajectory_node import TrajectoryNode
from qarm_ros.errors import UserError
from qarm_ros.stamps import set_stamp
from qarm_sim.node.sim_node import QArmSimNode
from qarm_sim.specs import ARM_JOINTS


@pytest.fixture
def ros():
    with running(SingleThreadedExecutor) as (executor, add):
        yield executor, add


def test_closed_loop_tracks_the_circle_in_lockstep(ros):
    sim, probe = closed_loop(ros, 3.0)
    stamps = sorted(set(probe.truth) & set(probe.ref))
    assert len(stamps) >= 1400
    late = [s for s in stamps if s >= 2_000_000_000]
    err = np.max([np.abs(np.subtract(probe.truth[s], probe.ref[s])) for s in late], axis=0)
    assert np.all(err[:3] < 0.003), err  # the tuned gains keep every joint within 3 mrad
    assert sim.counters["missed_commands"] == 0
    assert sim.counters["watchdog_trips"] == 0
    # The controller's status, 10 Hz in sample time: what run_experiment's progress line shows.
    spin_until(ros[0], lambda: len(probe.ctl_status) >= 28, 10, "controller_status")
    samples = [int(st["samples"]) for st in probe.ctl_status]
    assert samples == sorted(samples) and samples[-1] >= 1400
    assert float(probe.ctl_status[-1]["e1_max_abs_rad"]) < 0.003


def test_lockstep_is_deterministic(ros):
    _sim, probe = closed_loop(ros, 1.0)
    first = sorted(set((s, tuple(c)) for s, c in probe.cmds))  # the float commands, not quantised states
    executor, _add = ros
    # Second run: fresh nodes in the same process, after the first ones are gone.
    for n in list(executor.get_nodes()):
        executor.remove_node(n)
        n.destroy_node()
    _sim2, probe2 = closed_loop(ros, 1.0)
    second = sorted(set((s, tuple(c)) for s, c in probe2.cmds))
    assert len(first) == len(second) > 400
    assert first == second


def test_watchdog_turns_the_torque_off_once(ros):
    executor, add = ros
    sim, pub = wall_sim_and_commander(executor, add, command_timeout_s=0.02)
    spin_until(executor, lambda: sim.counters["steps"] > 5, 10, "steps")
    # No controller yet: those ticks are counted apart, not as late commands.
    assert sim.counters["late_commands"] == 0 and sim.counters["ticks_before_first_command"] >= 5
    msg = JointState(name=list(ARM_JOINTS), effort=[0.0, -1.0, -1.0, 0.0])
    set_stamp(msg.header.stamp, sim.twin.time_ns)  # answers the latest state
    pub.publish(msg)
    spin_until(executor, lambda: sim.counters["commands"] >= 1, 10, "the command")
    assert sim.twin.torque_enabled
    spin_until(executor, lambda: not sim.twin.torque_enabled, 10, "the watchdog")
    spin_until(executor, lambda: sim.counters["steps"] > 100, 10, "more steps")
    assert sim.counters["watchdog_trips"] == 1  # said once, not on every tick
    assert sim.twin.u.tolist() == [0.0] * 4


@pytest.mark.parametrize(
    ("names", "effort", "kind"),
    [(list(ARM_JOINTS), [0.0, math.nan, 0.0, 0.0], "not_finite"),
     (list(ARM_JOINTS), [0.0, 1.0], "bad_length"),
     (["base_joint", "shoulder_joint", "elbow", "wrist_joint"], [0.0, 1.0, 1.0, 0.0], "unknown_joint"),
     (["base_joint", "shoulder_joint", "arm_joint"], [0.0, 1.0, 1.0], "missing_joint")],
)
def test_sim_rejects_bad_commands_and_keeps_running(ros, names, effort, kind):
    executor, add = ros
    # A long watchdog: only the bad command may leave u as it was, not a torque-off in between.
    sim, pub = wall_sim_and_commander(executor, add, command_timeout_s=1000.0)
    good = JointState(name=list(ARM_JOINTS), effort=[0.5, 0.5, 0.5, 0.0])
    set_stamp(good.header.stamp, sim.twin.time_ns)  # answers the latest state
    pub.publish(good)
    spin_until(executor, lambda: sim.counters["commands"] >= 1, 10, "the good command")
    before = sim.twin.u.copy()
    pub.publish(JointState(name=names, effort=effort))
    spin_until(executor, lambda: sim.commands.problems.counts[kind] >= 1, 10, f"the {kind} count")
    assert np.array_equal(sim.twin.u, before)
    steps = sim.counters["steps"]
    spin_until(executor, lambda: sim.counters["steps"] > steps + 10, 10, "the sim to keep stepping")


def controller_outputs(ros, messages):
    executor, add = ros
    ctl = add(EhgoControllerNode(overrides("ehgo_tuned.yaml", "ehgo_controller")))
    probe = add(Probe())
    pub = probe.create_publisher(JointState, "joint_states", 10)
    wait_matched(executor, pub, 1)
    wait_matched(executor, probe.sub_cmd, 1)
    for i, msg in enumerate(messages):
        pub.publish(msg)
        spin_until(executor, lambda i=i: len(probe.cmds) >= i + 1 or ctl.problems.counts.total() > 0, 10, "a cmd")
    return ctl, probe


def js(stamp_ns, names, pos, vel=None, eff=None):
    m = JointState(name=names, position=pos, velocity=vel or [], effort=eff or [])
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return m


def test_controller_ignores_velocity_and_effort_and_matches_by_name(ros):
    pos = [[0.01 * k, -0.02 * k, 0.03 * k, 0.0] for k in range(6)]
    plain = [js(k * 2_000_000, list(ARM_JOINTS), p) for k, p in enumerate(pos)]
    _c, probe = controller_outputs(ros, plain)
    base = [c for _s, c in probe.cmds]
    executor, _add = ros
    for n in list(executor.get_nodes()):
        executor.remove_node(n)
        n.destroy_node()
    order = [3, 1, 0, 2]
    noisy = [js(k * 2_000_000, [ARM_JOINTS[i] for i in order] + ["gripper_joint"],
                [p[i] for i in order] + [0.3], [99.0] * 5, [-7.0] * 5) for k, p in enumerate(pos)]
    _c2, probe2 = controller_outputs(ros, noisy)
    assert [c for _s, c in probe2.cmds] == base


def test_controller_holds_on_nan_and_missing_joint(ros):
    msgs = [js(0, list(ARM_JOINTS), [0.0] * 4), js(2_000_000, list(ARM_JOINTS), [0.0, math.nan, 0.0, 0.0]),
            js(4_000_000, list(ARM_JOINTS)[:3], [0.0] * 3), js(6_000_000, list(ARM_JOINTS), [0.0] * 4)]
    ctl, probe = controller_outputs(ros, msgs)
    executor, _ = ros
    spin_until(executor, lambda: len(probe.cmds) >= 4, 10, "four commands")
    assert ctl.problems.counts["not_finite"] == 1
    assert ctl.problems.counts["missing_joint"] == 1
    stamps = [s for s, _c in probe.cmds]
    assert stamps == [0, 2_000_000, 4_000_000, 6_000_000]  # held commands answer each state
    assert probe.cmds[1][1] == probe.cmds[0][1] == probe.cmds[2][1]


def test_runtime_gain_change_is_validated(ros):
    _executor, add = ros
    ctl = add(EhgoControllerNode(overrides("ehgo_tuned.yaml", "ehgo_controller")))
    from rclpy.parameter import Parameter

    bad = ctl.set_parameters([Parameter("arm_joint.gamma2", value=0.1)])[0]
    assert not bad.successful
    assert "arm_joint.gamma2" in bad.reason and "Hurwitz" in bad.reason
    assert ctl.core.gains[2].gamma2 == 3.0
    good = ctl.set_parameters([Parameter("arm_joint.epsilon", value=0.01)])[0]
    assert good.successful
    assert ctl.core.gains[2].epsilon == 0.01
    assert ctl.core.gains[1].epsilon == pytest.approx(1 / 150)


def call(executor, node, srv_type, name, request):
    cli = node.create_client(srv_type, name)
    assert cli.wait_for_service(timeout_sec=10.0)
    fut = cli.call_async(request)
    spin_until(executor, fut.done, 10, f"the {name} service")
    return fut.result()


def test_pause_step_and_reset_services(ros):
    from std_msgs.msg import Float64
    from std_srvs.srv import SetBool, Trigger

    executor, add = ros
    sim = add(QArmSimNode(overrides("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="wall",
                                    start_paused=True, step_count=5, reset_pose=[0.1, 0.2, -0.1, 0.0])))
    probe = add(Probe())
    assert sim.twin.time_ns == 0
    res = call(executor, probe, Trigger, "step", Trigger.Request())
    assert res.success and sim.twin.time_ns == 5 * 2_000_000
    res = call(executor, probe, Trigger, "reset", Trigger.Request())
    assert res.success and sim.twin.time_ns == 0
    assert np.allclose(sim.twin.q, [0.1, 0.2, -0.1, 0.0])
    res = call(executor, probe, SetBool, "pause", SetBool.Request(data=False))
    assert res.success and not sim.paused
    res = call(executor, probe, Trigger, "step", Trigger.Request())
    assert not res.success  # only while paused
    pub = probe.create_publisher(Float64, "gripper_cmd", 10)
    wait_matched(executor, pub, 1)
    pub.publish(Float64(data=1.0))
    spin_until(executor, lambda: bool(probe.states) and probe.states[-1][1][4] > 3.0, 10, "the gripper to close")


def test_position_mode_follows_the_reference_like_quanser_s_driver(ros):
    executor, add = ros
    sim = add(QArmSimNode(overrides("qarm_sim.yaml", "qarm_sim", record=False, max_sim_time=3.0,
                                    clock_mode="lockstep", joint_modes=["position"] * 4)))
    add(EhgoControllerNode(overrides("ehgo_tuned.yaml", "ehgo_controller", mode="position",
                                     wait_for_reference=True)))
    add(TrajectoryNode(overrides("trajectory.yaml", "trajectory")))
    probe = add(Probe())
    wait_matched(executor, sim.pub_js, 3)
    spin_until(executor, lambda: sim.twin.time >= 3.0 - 1e-9, 120, "the end")
    late = [s for s in probe.truth if s >= 2_000_000_000 and s in probe.ref]
    err = np.max([np.abs(np.subtract(probe.truth[s], probe.ref[s])) for s in late], axis=0)
    # The servo's own profile and P loop lag the moving target: 0.078 rad in the results' nominal run.
    assert np.all(err[:3] < 0.1)
    assert sim.counters["commands"] >= 1400


def test_trajectory_refuses_runtime_changes_by_name(ros):
    from rclpy.parameter import Parameter

    _executor, add = ros
    traj = add(TrajectoryNode(overrides("trajectory.yaml", "trajectory")))
    res = traj.set_parameters([Parameter("circle_radius", value=0.2)])[0]
    assert not res.successful and "circle_radius" in res.reason


def test_the_recorder_runs_at_a_lower_priority_than_the_loop(ros, tmp_path):
    import os

    executor, add = ros
    sim = add(QArmSimNode(overrides("qarm_sim.yaml", "qarm_sim", record=True, record_dir=str(tmp_path / "bag"),
                                    clock_mode="lockstep", recorder_nice=7)))
    try:
        spin_until(executor, lambda: sim.recorder.process is not None, 10, "the recorder to start")
        assert sim.recorder.process is not None
        mine = os.getpriority(os.PRIO_PROCESS, 0)
        assert os.getpriority(os.PRIO_PROCESS, sim.recorder.process.pid) == min(19, mine + 7)
    finally:
        sim.close()
    with pytest.raises(UserError, match="recorder_nice"):
        QArmSimNode(overrides("qarm_sim.yaml", "qarm_sim", record=False, recorder_nice=25))


def test_the_wall_clock_ticks_at_the_control_rate_times_the_real_time_factor(ros):
    _executor, add = ros
    for rtf, rate in ((4.0, 500.0), (0.5, 1000.0)):
        sim = add(QArmSimNode(overrides("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="wall",
                                        real_time_factor=rtf, control_rate_hz=rate, physics_rate_hz=4 * rate),
                              namespace=f"rtf{int(rtf * 10)}"))
        assert sim.sim_clock.tick_period == pytest.approx(1.0 / (rate * rtf))
        assert sim.sim_clock.wall_timer.timer_period_ns == round(1e9 / (rate * rtf))


def test_a_wall_tick_without_the_answer_to_the_latest_state_counts_a_late_command(ros, monkeypatch):
    executor, add = ros
    sim, pub = wall_sim_and_commander(executor, add, command_timeout_s=10.0)
    spin_until(executor, lambda: sim.counters["steps"] > 3, 10, "steps")
    sim.sim_clock.wall_timer.cancel()  # tick by hand from here on
    monkeypatch.setattr(sim.sim_clock.wall_timer, "reset", lambda: None)
    before = dict(sim.counters)
    sim.sim_clock.wall_tick()  # no controller yet: not late, counted apart
    assert sim.counters["ticks_before_first_command"] == before["ticks_before_first_command"] + 1
    assert sim.counters["late_commands"] == 0

    def answer() -> None:
        msg = JointState(name=list(ARM_JOINTS), effort=[0.0] * 4)
        set_stamp(msg.header.stamp, sim.twin.time_ns)
        pub.publish(msg)
        spin_until(executor, lambda: sim.commands.last_cmd_stamp == sim.twin.time_ns, 10, "the answer")

    answer()
    sim.sim_clock.wall_tick()  # answered in time
    assert sim.counters["late_commands"] == 0
    sim.sim_clock.wall_tick()  # the answer to the state of the last tick never came
    assert sim.counters["late_commands"] == 1


def test_a_late_wall_tick_restarts_the_period_instead_of_catching_up(ros, monkeypatch):
    executor, add = ros
    sim = add(QArmSimNode(overrides("qarm_sim.yaml", "qarm_sim", record=False, clock_mode="wall")))
    spin_until(executor, lambda: sim.counters["steps"] > 3, 10, "steps")
    executor.remove_node(sim)  # tick by hand from here on
    resets: list[bool] = []
    monkeypatch.setattr(sim.sim_clock.wall_timer, "reset", lambda: resets.append(True))
    clock = [1000.0]
    monkeypatch.setattr("qarm_sim.node.clock.time.monotonic", lambda: clock[0])
    sim.sim_clock.last_tick = clock[0]
    before = sim.counters["overrun_ticks"]
    clock[0] += 1.2 * sim.sim_clock.tick_period  # on time, give or take
    sim.sim_clock.wall_tick()
    assert resets == [] and sim.counters["overrun_ticks"] == before
    clock[0] += 10 * sim.sim_clock.tick_period  # the sim was not scheduled for 10 periods
    sim.sim_clock.wall_tick()
    assert resets == [True] and sim.counters["overrun_ticks"] == before + 1
