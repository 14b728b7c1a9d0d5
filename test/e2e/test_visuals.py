"""Seeing the arm: the URDF, robot_markers, robot_description, pwm_duty and sigma_true in a bag,
the Foxglove layout against a recorded run, and videos."""

from __future__ import annotations

import ctypes.util
import json
import math
import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml
from conftest import REPO
from rosbags.highlevel import AnyReader

from ehgo_control.analysis.measure import run_sigma
from ehgo_control.analysis.run import load
from ehgo_control.recording.bag_reader import load_run
from ehgo_control.viewing.video import VideoJob, frame_indices, render
from ehgo_control.viewing.video_options import VideoError, parse_size
from qarm_sim import kinematics
from qarm_sim.disturbance import Disturbance
from qarm_sim.models import model_path
from qarm_sim.scene import ArmScene
from qarm_sim.specs import ARM_JOINTS, GRIPPER_JOINT, JOINT_LOWER, JOINT_UPPER

VISUALS_RUN = pytest.mark.xdist_group("visuals_run")  # tests of the module's run: one worker, one run

URDF = REPO / "qarm_sim" / "models" / "qarm.urdf"
LAYOUT = REPO / "config" / "foxglove" / "qarm.json"


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    return _rot(np.array([0, 0, 1.0]), y) @ _rot(np.array([0, 1.0, 0]), p) @ _rot(np.array([1.0, 0, 0]), r)


def _attr(el: ET.Element, child: str, name: str) -> str:
    """`el`'s `child` element's attribute `name` (the URDF has it, or the test fails here)."""
    found = el.find(child)
    assert found is not None and found.get(name) is not None, (child, name)
    return str(found.get(name))


def urdf_fk(root: ET.Element, angles: dict[str, float], link: str) -> np.ndarray:
    """Origin of `link` in the root frame: URDF joint origins (xyz, rpy) and axes, read here."""
    by_child = {_attr(j, "child", "link"): j for j in root.iter("joint")}
    chain = []
    while link in by_child:
        chain.append(by_child[link])
        link = _attr(by_child[link], "parent", "link")
    pos, rot = np.zeros(3), np.eye(3)
    for joint in reversed(chain):
        xyz = np.array([float(v) for v in _attr(joint, "origin", "xyz").split()])
        rpy = [float(v) for v in _attr(joint, "origin", "rpy").split()]
        pos, rot = pos + rot @ xyz, rot @ _rpy(*rpy)
        if joint.get("type") == "revolute":
            axis = np.array([float(v) for v in _attr(joint, "axis", "xyz").split()])
            rot = rot @ _rot(axis, angles.get(str(joint.get("name")), 0.0))
    return pos


def test_the_urdf_has_quanser_s_joints_the_twin_s_limits_and_forward_kinematics():
    root = ET.parse(URDF).getroot()
    joints = {j.get("name"): j for j in root.iter("joint") if j.get("type") == "revolute"}
    assert list(joints) == [*ARM_JOINTS, GRIPPER_JOINT]
    for k, name in enumerate(ARM_JOINTS):
        limit = joints[name].find("limit")
        assert float(limit.get("lower")) == pytest.approx(JOINT_LOWER[k], abs=1e-5)
        assert float(limit.get("upper")) == pytest.approx(JOINT_UPPER[k], abs=1e-5)
    rng = np.random.default_rng(7)
    for _ in range(200):
        phi = rng.uniform(JOINT_LOWER, JOINT_UPPER)
        tool = urdf_fk(root, dict(zip(ARM_JOINTS, phi, strict=True)), "tool_link")
        np.testing.assert_allclose(tool, kinematics.forward(phi), rtol=0, atol=1e-9)


def test_mujoco_reads_the_urdf_with_the_mjcf_s_masses():
    urdf = mujoco.MjModel.from_xml_path(str(URDF))
    mjcf = mujoco.MjModel.from_xml_path(str(model_path()))
    names = [mujoco.mj_id2name(urdf, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(urdf.njnt)]
    assert names == [*ARM_JOINTS, GRIPPER_JOINT]
    for link in ("link1", "link2", "link3", "link4"):
        a = mujoco.mj_name2id(urdf, mujoco.mjtObj.mjOBJ_BODY, link)
        b = mujoco.mj_name2id(mjcf, mujoco.mjtObj.mjOBJ_BODY, link)
        assert urdf.body_mass[a] == pytest.approx(mjcf.body_mass[b], rel=1e-9), link


def test_the_scene_draws_the_mjcf_s_geoms_where_the_kinematics_put_them():
    scene = ArmScene()
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(JOINT_LOWER, JOINT_UPPER)
        shapes = scene.shapes(q)
        np.testing.assert_allclose(scene.tool_position(), kinematics.forward(q), atol=1e-12)
        # The upper arm's capsule starts at the shoulder, whatever the pose.
        starts = [s.position for s in shapes if s.kind == "sphere"]
        assert min(np.linalg.norm(np.subtract(p, (0, 0, 0.14))) for p in starts) < 1e-12
        for s in shapes:
            assert s.kind in ("cube", "sphere", "cylinder") and min(s.scale) > 0
            assert np.linalg.norm(s.quaternion) == pytest.approx(1.0)
    assert {s.kind for s in shapes} == {"cube", "sphere", "cylinder"}
    assert len(shapes) == 9  # base plate, base, two capsules (3 each), the wrist box


# -- one recorded run, with its video --------------------------------------------------------
SECONDS = 2.0
VIDEO = ("--video", "--size", "160x120", "--fps", "10")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("visuals") / "run"
    res = subprocess.run([str(REPO / "scripts" / "run_experiment"), "--no-progress", "--duration", str(SECONDS),
                          "--out", str(out), *VIDEO], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"video:     {out / 'video.mp4'}" in res.stdout
    return out


def messages(folder: Path, topic: str) -> list[tuple[int, object]]:
    with AnyReader([folder]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [(t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages(connections=conns)]


def stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@VISUALS_RUN
def test_robot_markers_draw_the_true_arm_at_30_hz_of_sim_time(run):
    markers = messages(run, "/qarm/robot_markers")
    truth = {stamp(m): np.array(m.points[0].positions) for _t, m in messages(run, "/qarm/ground_truth")}
    assert len(markers) == pytest.approx(SECONDS * 500 / 17, abs=2)  # every 17th state: 29.4 Hz
    scene = ArmScene()
    for _t, arr in markers:
        ns = {m.ns for m in arr.markers}
        assert {"links", "tool"} <= ns and all(m.header.frame_id == "world" for m in arr.markers)
        when = stamp(arr.markers[0])
        shapes = scene.shapes(truth[when])
        links = [m for m in arr.markers if m.ns == "links"]
        assert len(links) == len(shapes)
        for m, s in zip(links, shapes, strict=True):
            p, o = m.pose.position, m.pose.orientation
            np.testing.assert_allclose([p.x, p.y, p.z], s.position, atol=1e-12)
            np.testing.assert_allclose([o.w, o.x, o.y, o.z], s.quaternion, atol=1e-12)
        tool = next(m for m in arr.markers if m.ns == "tool").pose.position
        np.testing.assert_allclose([tool.x, tool.y, tool.z], kinematics.forward(truth[when]), atol=1e-12)
    last = markers[-1][1]
    trace = next(m for m in last.markers if m.ns == "trace")
    end = trace.points[-1]
    tool_path = np.array([kinematics.forward(q) for q in truth.values()])
    assert np.min(np.linalg.norm(tool_path - [end.x, end.y, end.z], axis=1)) < 1e-12
    reference = next(m for m in last.markers if m.ns == "reference")
    ref_path = np.array([kinematics.forward(r) for r in load_run(run).r])
    for p in reference.points:
        assert np.min(np.linalg.norm(ref_path - [p.x, p.y, p.z], axis=1)) < 1e-3  # a point of the reference


@VISUALS_RUN
def test_robot_description_is_the_urdf_recorded_latched(run):
    got = messages(run, "/qarm/robot_description")
    assert len(got) == 1 and got[0][1].data == URDF.read_text()
    meta = yaml.safe_load((run / "metadata.yaml").read_text())
    topics = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in
              meta["rosbag2_bagfile_information"]["topics_with_message_count"]}
    qos = topics["/qarm/robot_description"]["offered_qos_profiles"]
    qos = yaml.safe_load(qos) if isinstance(qos, str) else qos
    assert qos[0]["durability"] == "transient_local"


@VISUALS_RUN
def test_pwm_duty_is_xi_times_the_command_and_disturbance_of_the_period_and_sigma_true_is_eq_3(run):
    loaded = load(run)
    data = loaded.data
    sim = {fqn: p for fqn, p in data.parameters.items() if fqn.endswith("/qarm_sim")}
    params = next(iter(sim.values()))
    xi, delta = np.array(params["xi"]), Disturbance.from_params(params)
    assert delta.active  # the paper's disturbance: the duty carries xi delta too
    duty = {stamp(m): np.array(m.effort) for _t, m in messages(run, "/qarm/pwm_duty")}
    rows = [i for i in range(1, len(data.t)) if round(data.t[i] * 1e9) in duty]
    assert len(rows) > 0.9 * len(data.t)
    for i in rows:
        v = xi * (data.u[i - 1] + delta(data.t[i - 1]))
        np.testing.assert_allclose(duty[round(data.t[i] * 1e9)], np.clip(v, -1, 1), atol=1e-12)
    sigma = {stamp(m): np.array(m.effort) for _t, m in messages(run, "/qarm/sigma_true")}
    expected = run_sigma(loaded)
    checked = 0
    for i, t in enumerate(data.t):
        if np.isfinite(expected[i]).all() and round(t * 1e9) in sigma:
            np.testing.assert_allclose(sigma[round(t * 1e9)], expected[i], rtol=1e-12, atol=1e-9)
            checked += 1
    assert checked > 0.9 * len(data.t)


PATH_TOKEN = re.compile(r"\.(\w+)|\[(\d+)\]")


def layout_topics_and_paths(layout: dict) -> tuple[set[str], list[str]]:
    topics, paths = set(), []
    for panel_id, cfg in layout["configById"].items():
        if panel_id.startswith("3D!"):
            topics |= set(cfg["topics"])
        elif panel_id.startswith("Plot!"):
            paths += [p["value"] for p in cfg["paths"]]
        elif panel_id.startswith("DiagnosticSummary!"):
            topics.add(cfg["topicToRender"])
    return topics, paths


def panel_ids(node) -> set[str]:
    return {node} if isinstance(node, str) else panel_ids(node["first"]) | panel_ids(node["second"])


@VISUALS_RUN
def test_every_topic_and_message_path_of_the_foxglove_layout_is_in_a_recorded_run(run):
    layout = json.loads(LAYOUT.read_text())
    assert panel_ids(layout["layout"]) == set(layout["configById"])
    topics, paths = layout_topics_and_paths(layout)
    with AnyReader([run]) as reader:
        recorded = {c.topic: c for c in reader.connections}
        assert topics <= set(recorded), topics - set(recorded)
        first = {}
        for path in paths:
            topic = max((t for t in recorded if path.startswith(t + ".")), key=len, default=None)
            assert topic is not None, f"{path}: no recorded topic"
            if topic not in first:
                conn = recorded[topic]
                _c, _t, raw = next(iter(reader.messages(connections=[conn])))
                first[topic] = reader.deserialize(raw, conn.msgtype)
            value = first[topic]
            for field, index in PATH_TOKEN.findall(path[len(topic):]):
                value = getattr(value, field) if field else value[int(index)]
            assert isinstance(value, float | int | np.floating), f"{path} is {type(value).__name__}, not a number"
    assert {"/qarm/robot_markers", "/qarm/diagnostics"} <= topics
    for needed in ("controller_state.points[0].positions", "observer_state.effort", "sigma_true.effort",
                   "joint_effort_cmd.effort", "pwm_duty.effort"):
        assert any(needed in p for p in paths), needed


def video_frames(path: Path) -> tuple[dict, np.ndarray]:
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    return meta, np.array([np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader])


@VISUALS_RUN
def test_run_experiment_video_is_h264_of_every_frame_and_not_blank(run):
    meta, frames = video_frames(run / "video.mp4")
    assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p")
    assert meta["size"] == (160, 120) and meta["fps"] == 10
    assert len(frames) == SECONDS * 10 + 1
    for f in (frames[0], frames[-1]):
        assert f.std() > 10  # not one colour
    assert np.abs(frames[0].astype(int) - frames[-1]).mean() > 1


def test_the_arm_moves_in_the_video_without_any_path_drawn(tmp_path):
    q = np.array([[0.0, 0.0, 0.0, 0.0], [0.8, 0.5, -0.6, 0.0]])
    none = np.zeros((0, 3))
    job = VideoJob(str(tmp_path / "arm.mp4"), q, np.zeros((2, 3)), none, 10.0, 64, 48, 1, False)
    assert render(job, "egl") == "egl"
    _meta, frames = video_frames(tmp_path / "arm.mp4")
    assert len(frames) == 2 and frames[0].std() > 10
    changed = np.abs(frames[0].astype(int) - frames[1]).max(axis=2) > 30
    assert changed.mean() > 0.02  # the arm's pixels moved


def test_video_options_are_checked():
    assert parse_size("640x480") == (640, 480)
    for bad in ("641x480", "abc", "8x8"):
        with pytest.raises(VideoError, match="--size"):
            parse_size(bad)
    t = np.arange(0, 1.0005, 0.002)
    idx = frame_indices(t, 30.0)
    assert len(idx) == 31 and idx[0] == 0 and idx[-1] == len(t) - 1
    np.testing.assert_allclose(t[idx], np.arange(31) / 30.0, atol=0.002)
    with pytest.raises(VideoError, match="--fps"):
        frame_indices(t, 0.0)


@pytest.mark.skipif(ctypes.util.find_library("OSMesa") is not None, reason="OSMesa is installed here")
@VISUALS_RUN
def test_a_missing_gl_backend_is_one_line_naming_it(run):
    res = subprocess.run([str(REPO / "scripts" / "analyze_run"), str(run), "--no-figures", "--video", "--gl",
                          "osmesa", "--video-out", str(run / "none.mp4")], capture_output=True, text=True, timeout=120)
    assert res.returncode == 1
    lines = [ln for ln in res.stderr.splitlines() if "error:" in ln]
    assert len(lines) == 1 and "OSMESA" in lines[0] and "libosmesa6" in lines[0], res.stderr
    assert "Traceback" not in res.stderr and not (run / "none.mp4").exists()
