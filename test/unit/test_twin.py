"""The twin's statics, motor model, sensors and configuration checks."""

import math

import numpy as np
import pytest

from qarm_sim.disturbance import Disturbance
from qarm_sim.motor import MotorArray
from qarm_sim.sensors import Encoder
from qarm_sim.specs import ENCODER_RESOLUTION
from qarm_sim.twin import QArmTwin, TwinConfig

G = 9.81
# DP table 1: masses and COM distances; COMs placed by the DH conventions (see the MJCF).
M2, LC2, M3, LC3, M4, LC4 = 0.4591, 0.1071, 0.269, 0.1561, 0.257, 0.0998
L2, L3, L4, L5 = 0.35, 0.05, 0.25, 0.15


def holding_torques(phi2, phi3):
    """Shoulder and elbow torques against gravity, from the mass table in the arm's plane."""
    # Planar positions in (x forward, z up) relative to the shoulder.
    def rot(v, a):  # pitch by a about +y: +a moves +z towards +x
        return np.array([v[0] * math.cos(a) + v[1] * math.sin(a), -v[0] * math.sin(a) + v[1] * math.cos(a)])

    elbow = rot(np.array([L3, L2]), phi2)
    u2 = elbow / np.linalg.norm(elbow)
    c2 = elbow - LC2 * u2
    fore = rot(np.array([1.0, 0.0]), phi2 + phi3)
    c3 = elbow + LC3 * fore
    c4 = elbow + (L4 + L5 - LC4) * fore
    # Gravity torque about +y of a mass at (x, z): tau_y = -(z F_x - x F_z) = -x m g with F_z = -m g.
    shoulder = sum(m * G * c[0] for m, c in ((M2, c2), (M3, c3), (M4, c4)))
    elbow_t = sum(m * G * (c[0] - elbow[0]) for m, c in ((M3, c3), (M4, c4)))
    return -shoulder, -elbow_t


@pytest.mark.parametrize("pose", [(0.0, 0.0), (0.5, -0.3), (-0.4, 0.8), (0.2, 0.6)])
def test_gravity_holding_torque_matches_mass_table(pose):
    twin = QArmTwin()
    tau = twin.gravity_torque(np.array([0.3, pose[0], pose[1], 0.1]))
    sh, el = holding_torques(*pose)
    assert tau[0] == pytest.approx(0.0, abs=1e-9)
    assert tau[3] == pytest.approx(0.0, abs=1e-9)
    assert tau[1] == pytest.approx(sh, rel=1e-4)
    assert tau[2] == pytest.approx(el, rel=1e-4)


def test_motor_torque_speed_line_and_two_motor_shoulder():
    m = MotorArray.from_specs()
    duty = np.array([1.0, 1.0, 1.0, 1.0])
    stall = m.torque(duty, np.zeros(4))
    assert stall == pytest.approx([10.6, 21.2, 10.6, 4.1])
    no_load = m.no_load_speed
    assert m.torque(duty, no_load) == pytest.approx([0, 0, 0, 0], abs=1e-12)
    assert no_load[0] == pytest.approx(30 * 2 * math.pi / 60)
    half = m.torque(0.5 * duty, 0.25 * no_load)
    assert half == pytest.approx(stall * 0.25)
    assert m.current(duty, np.zeros(4)) == pytest.approx([4.4, 8.8, 4.4, 2.3])


def test_duty_is_clipped_and_reported():
    clipped, flags = MotorArray.clip_duty(np.array([1.5, -2.0, 0.3, -1.0]))
    assert clipped.tolist() == [1.0, -1.0, 0.3, -1.0]
    assert flags.tolist() == [True, True, False, False]


def test_pwm_scaling_and_clipping_in_a_step():
    twin = QArmTwin(TwinConfig(xi=[0.085, 0.065, 0.075, 0.1]))
    twin.set_u(np.array([10.0, 20.0, -2.0, 0.0]))
    truth = twin.step()
    assert truth.duty == pytest.approx([0.85, 1.0, -0.15, 0.0])
    assert truth.duty_clipped.tolist() == [False, True, False, False]


def test_encoder_quantises_to_4096_counts():
    enc = Encoder()
    q = np.array([0.1, -0.2, 1.234567, 0.0])
    y = enc.read(q)
    assert np.all(np.abs(y - q) <= ENCODER_RESOLUTION / 2 + 1e-15)
    assert np.allclose(np.round(y / ENCODER_RESOLUTION), y / ENCODER_RESOLUTION)


def test_encoder_noise_is_seeded():
    a = Encoder(0.01, seed=3).read(np.zeros(4))
    b = Encoder(0.01, seed=3).read(np.zeros(4))
    c = Encoder(0.01, seed=4).read(np.zeros(4))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_physics_rate_must_be_a_multiple():
    with pytest.raises(ValueError, match="integer multiple"):
        TwinConfig(control_rate_hz=500.0, physics_rate_hz=1250.0)


def test_joint_limits_are_hard_stops():
    twin = QArmTwin()
    peak = 0.0
    for _ in range(1500):
        twin.set_u(np.array([0.0, 0.0, 12.0, 0.0]))  # drive the elbow forward, past +75 deg
        twin.step()
        peak = max(peak, float(twin.q[2]))
    limit = math.radians(75.0)
    assert limit - 0.02 < twin.q[2] < limit + 0.02  # it got there and stays at the stop
    assert peak < limit + 0.02  # and never went through it


def test_disturbance_enters_as_control_signal():
    dist = Disturbance(amplitude=[1.0, 0, 0, 0], frequency=[0.0, 0, 0, 0], phase=[math.pi / 2, 0, 0, 0],
                       enabled=[True, False, False, False])
    twin = QArmTwin(TwinConfig(disturbance=dist))
    truth = twin.step()
    assert truth.duty[0] == pytest.approx(0.085 * 1.0)
    assert truth.disturbance[0] == pytest.approx(1.0)


def test_same_config_gives_bit_identical_motion():
    def run():
        twin = QArmTwin(TwinConfig(encoder_noise_std=0.001, seed=7))
        ys = []
        for k in range(200):
            twin.set_u(np.array([math.sin(k * 0.01), 2.0, -1.0, 0.1]))
            twin.step()
            ys.append(twin.measure().position)
        return np.array(ys)

    assert np.array_equal(run(), run())


def test_the_speed_reading_is_the_servo_s_filtered_delayed_difference():
    """sensors.ServoSpeed against an independent computation: scipy's lfilter of the 12-bit angle's
    difference, shifted by the delay, in 0.229 rev/min steps."""
    from scipy.signal import lfilter

    from qarm_sim.sensors import ServoSpeed, dynamixel_velocity, quantise
    from qarm_sim.specs import ENCODER_RESOLUTION

    period, f, delay = 0.002, 100.0, 2
    t = np.arange(1, 401) * period
    q = np.stack([0.3 * np.sin(2 * np.pi * 1.5 * t), 1.2 * t, np.zeros_like(t), -0.5 * t**2], axis=1)
    sensor = ServoSpeed(4, period, f, delay)
    got = np.array([sensor.update(qk).copy() for qk in q])
    angle = quantise(np.vstack([np.zeros(4), q]), ENCODER_RESOLUTION)
    raw = np.diff(angle, axis=0) / period
    a = np.exp(-2 * np.pi * f * period)
    filtered = lfilter([1 - a], [1, -a], raw, axis=0)
    want = dynamixel_velocity(np.vstack([np.zeros((delay, 4)), filtered[:-delay]]))
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert abs(got[-100:, 1].mean() - 1.2) < 0.03  # a constant 1.2 rad/s reads as itself on average
    with pytest.raises(ValueError, match="speed_filter_hz"):
        ServoSpeed(4, period, -1.0, 0)


def test_the_twin_reports_the_modelled_speed_and_a_bad_setting_is_named():
    twin = QArmTwin(TwinConfig(speed_filter_hz=0.0, speed_delay_steps=0))
    twin.set_u(np.array([0.0, 0.0, 0.0, 0.0]))
    before = twin.q.copy()
    twin.step()
    from qarm_sim.sensors import dynamixel_velocity, quantise
    from qarm_sim.specs import ENCODER_RESOLUTION

    raw = (quantise(twin.q, ENCODER_RESOLUTION) - quantise(before, ENCODER_RESOLUTION)) / twin.period_s
    np.testing.assert_allclose(twin.measure().velocity, dynamixel_velocity(raw), atol=1e-12)
    with pytest.raises(ValueError, match="speed_delay_steps"):
        TwinConfig(speed_delay_steps=-1)
    assert TwinConfig.from_params({"speed_filter_hz": 50, "speed_delay_steps": 2}).speed_delay_steps == 2


def test_the_tool_point_is_the_one_of_the_angles_now_not_of_the_last_substep():
    """After a step, tool_position is MuJoCo's tool site with the kinematics brought up to the end state
    (mj_kinematics), where the site as mj_step leaves it is half a millisecond old; a bank reports the same."""
    import mujoco

    from qarm_sim.twin_bank import TwinBank

    u = np.array([8.0, -6.0, 5.0, 0.0])
    twin = QArmTwin(TwinConfig())
    bank = TwinBank([QArmTwin(TwinConfig())])
    twin.set_u(u)
    for _ in range(50):
        twin.step()
        bank.step(u[None, :])
    reported, banked = twin.tool_position(), bank.tool_positions()[0]
    stale = twin.data.site("tool").xpos.copy()
    mujoco.mj_kinematics(twin.model, twin.data)
    now = twin.data.site("tool").xpos.copy()
    assert np.linalg.norm(now - stale) > 1e-5  # the arm moves: the stale site is measurably behind
    np.testing.assert_allclose(reported, now, atol=1e-12)
    np.testing.assert_allclose(banked, now, atol=1e-12)


def test_a_state_measured_again_reads_the_same_and_the_noise_stream_does_not_advance():
    """measure() draws the encoder noise once per state: a lockstep state published again (nobody answered
    it in time, on a busy machine) carries the same angles, and the run's later draws are unchanged."""
    cfg = TwinConfig(encoder_noise_std=3 * ENCODER_RESOLUTION, seed=5)
    once, twice = QArmTwin(cfg), QArmTwin(cfg)
    u = np.array([3.0, -2.0, 1.0, 0.0])
    for tw in (once, twice):
        tw.set_u(u)
    first, again = [], []
    for k in range(20):
        first.append(once.measure().position.copy())
        a = twice.measure().position.copy()
        if k % 3 == 0:  # published again before the step
            np.testing.assert_array_equal(twice.measure().position, a)
        again.append(a)
        once.step()
        twice.step()
    np.testing.assert_array_equal(np.array(first), np.array(again))
    assert len({tuple(p) for p in first}) > 10  # the states differ, and so do their draws
    twice.reset(np.zeros(4))
    assert not np.array_equal(twice.measure().position, again[-1])  # a reset is a new state


def test_the_twin_parameters_are_the_sim_node_s_and_each_reaches_the_config():
    """qarm_sim.twin.TWIN_PARAMS (what duty_step and the robustness draws accept) are sim parameters, and
    TwinConfig.from_params reads each of them (a changed value changes the config)."""
    from qarm_sim.settings import PARAMS
    from qarm_sim.twin import TWIN_PARAMS

    assert set(TWIN_PARAMS) <= set(PARAMS)
    base = TwinConfig.from_params({})
    changed = {"control_rate_hz": 250.0, "physics_rate_hz": 1000.0, "mass_scale": 1.1, "payload_mass": 0.1,
               "encoder_noise_std": 1.0, "seed": 7, "command_delay_steps": 1, "speed_filter_hz": 33.0,
               "speed_delay_steps": 2, "xi": [1.0, 1.0, 1.0, 1.0], "initial_pose": [0.1, 0.0, 0.0, 0.0],
               "coulomb_scale": [1.1] * 4, "viscous_scale": [1.1] * 4, "armature_scale": [1.1] * 4,
               "joint_modes": ["position"] * 4, "disturbance_amplitude": [0.5] * 4,
               "disturbance_frequency": [1.0] * 4, "disturbance_phase": [0.1] * 4,
               "disturbance_enabled": [True] * 4}
    assert set(changed) == set(TWIN_PARAMS)
    for name, value in changed.items():
        assert TwinConfig.from_params({name: value}) != base, name
