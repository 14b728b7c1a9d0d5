"""The experiment runner's pieces that need no processes: params merging, scenarios, overrides."""


import pytest
import yaml
from conftest import REPO

from ehgo_control import scenarios
from ehgo_control.experiment.run.procs import ExperimentError, find_executable
from ehgo_control.experiment.run.runner import controller_overrides, node_params
from qarm_ros.transport import isolated_env

CONFIG = REPO / "config"


def test_every_scenario_file_loads_and_names_only_sim_parameters():
    from qarm_sim.settings import PARAMS as SIM_PARAMS

    names = scenarios.available()
    assert {"nominal", "disturbance", "disturbance-joint-1", "disturbance-joint-2", "disturbance-joint-3",
            "payload", "mass-plus-30", "mass-minus-30", "encoder-noise", "command-delay"} <= set(names)
    for name in names:
        scen = scenarios.load(name)
        assert scen.description
        assert set(scen.sim) <= set(SIM_PARAMS), (name, set(scen.sim) - set(SIM_PARAMS))


def test_disturbance_joint_k_disturbs_joint_k_only():
    for k in (1, 2, 3):
        sim = scenarios.load(f"disturbance-joint-{k}").sim
        assert [bool(v) for v in sim["disturbance_enabled"]] == [i == k - 1 for i in range(4)]


def test_bad_scenario_files_are_named(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("sim: {x: 1}\nwhat: 2\n")
    with pytest.raises(scenarios.ScenarioError, match="unknown key"):
        scenarios.load(str(bad))
    with pytest.raises(scenarios.ScenarioError, match="unknown scenario 'nope'"):
        scenarios.load("nope")


def test_node_params_merge_the_scenario_over_the_config():
    merged = node_params(CONFIG / "qarm_sim.yaml", "qarm_sim", {"payload_mass": 0.35, "record": False})
    params = merged["/**/qarm_sim"]["ros__parameters"]
    assert params["payload_mass"] == 0.35 and params["record"] is False
    assert params["control_rate_hz"] == 500.0
    assert yaml.safe_load(yaml.safe_dump(merged)) == merged  # writable as the node's params file, as is


def test_the_oracle_is_told_what_the_twin_is():
    over = controller_overrides("computed_torque", {"mass_scale": 1.3, "disturbance_enabled": [True] * 4,
                                                    "record": True})
    assert over == {"mode": "computed_torque", "oracle_mass_scale": 1.3, "oracle_disturbance_enabled": [True] * 4}
    assert controller_overrides("pid", {"mass_scale": 1.3}) == {"mode": "pid"}
    with pytest.raises(ExperimentError, match="--controller"):
        controller_overrides("lqr", {})


def test_find_executable_uses_the_ament_index():
    path = find_executable("qarm_sim")
    assert path.name == "qarm_sim" and path.parent.name == "qarm_ehgo"
    with pytest.raises(ExperimentError, match="not found"):
        find_executable("no_such_node")


def test_isolate_env_gives_a_private_domain_on_localhost_and_keeps_a_chosen_one():
    domains = {isolated_env({})["ROS_DOMAIN_ID"] for _ in range(20)}
    assert all(110 <= int(d) <= 200 for d in domains) and len(domains) > 1  # random, off the default 0
    env = isolated_env({})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert isolated_env({"ROS_DOMAIN_ID": "42"})["ROS_DOMAIN_ID"] == "42"


def test_each_xdist_worker_gets_its_own_domain_apart_from_the_session_s():
    from qarm_ros.transport import worker_domain

    for base in (1, 50, 99, 100):
        ids = [worker_domain(base, f"gw{k}", 1, 100) for k in range(8)]
        assert len({base, *ids}) == 9 and all(1 <= d <= 100 for d in ids)
