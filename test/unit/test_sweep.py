"""Batch sweeps: run_sweep (TwinBank + EhgoBank) against run_batch, run by run."""

import math
from dataclasses import fields

import numpy as np
import pytest
from conftest import REPO

from ehgo_control.control.batch import BatchResult, run_batch, run_sweep, sampled_circle
from ehgo_control.control.controller import EhgoBank, EhgoController
from ehgo_control.control.gains import DEFAULT_MU, DEFAULT_SATURATION, JointGains
from qarm_sim.disturbance import Disturbance
from qarm_sim.twin import QArmTwin, TwinConfig
from qarm_sim.twin_bank import TwinBank

SECONDS = 1.0
SAT = DEFAULT_SATURATION
QUANTUM = 2 * math.pi / 4096

# Runs that differ in everything a bank handles per run.
RUNS = [  # (twin config, epsilon, saturated, mode)
    (dict(), 0.01, True, "ehgo"),
    (dict(disturbance=Disturbance(amplitude=[1.0, 0.5, 1.0, 0.0], enabled=[True] * 3 + [False])), 0.002, False,
     "ehgo"),
    (dict(encoder_resolution=0.0, mass_scale=1.3, payload_mass=0.2), 0.05, True, "ehgo"),
    (dict(encoder_noise_std=2 * QUANTUM, seed=7), 0.01, True, "ehgo"),
    (dict(command_delay_steps=3), 0.02, True, "ehgo"),
    (dict(disturbance=Disturbance(amplitude=[1.0, 1.0, 1.0, 0.0], frequency=[3.0] * 4, enabled=[True] * 4)), 0.01,
     True, "no_sigma"),
]


def gains(eps, saturated):
    return [JointGains(10, 10, eps, 3, 3, 1, mu, s if saturated else math.inf) for mu, s in zip(DEFAULT_MU, SAT,
                                                                                               strict=True)]


def reference():
    return sampled_circle(2_000_000, round(SECONDS * 500))


def test_a_sweep_gives_each_run_exactly_what_run_batch_gives():
    twins = [QArmTwin(TwinConfig(**cfg)) for cfg, *_ in RUNS]
    swept = run_sweep(twins, [gains(e, s) for _c, e, s, _m in RUNS], reference(), SECONDS, hold="foh",
                      modes=[m for *_, m in RUNS])
    assert len(swept) == len(RUNS)
    for (cfg, eps, sat, mode), res, twin in zip(RUNS, swept, twins, strict=True):
        alone_twin = QArmTwin(TwinConfig(**cfg))
        alone = run_batch(alone_twin, EhgoController(gains(eps, sat), hold="foh", mode=mode), reference(), SECONDS)
        for f in fields(BatchResult):
            a, b = getattr(alone, f.name), getattr(res, f.name)
            if a is None:
                assert b is None
            else:
                assert np.array_equal(a, b), f"{cfg}: {f.name} differs"
        # The twins are handed back in step: same time, same state, same last duty.
        assert twin.time_ns == alone_twin.time_ns == round(SECONDS * 1e9)
        assert np.array_equal(twin.q, alone_twin.q)
        assert np.array_equal(twin.measure().current, alone_twin.measure().current)
    # The runs really differ: the sweep did not give one run's result to all.
    assert len({float(np.max(np.abs(r.q - r.r))) for r in swept}) == len(RUNS)


def test_the_sweep_results_track_the_circle():
    twins = [QArmTwin() for _ in range(3)]
    res = run_sweep(twins, [gains(e, True) for e in (0.05, 0.02, 0.01)], reference(), SECONDS, hold="foh")
    late = res[0].t >= 0.5
    errors = [float(np.max(np.abs(r.q - r.r)[late][:, :3])) for r in res]
    assert errors[2] < 0.01
    assert errors[0] > errors[1] > errors[2]  # a smaller epsilon tracks better (performance recovery)


def test_banks_refuse_what_they_cannot_step():
    with pytest.raises(ValueError, match="position mode"):
        TwinBank([QArmTwin(), QArmTwin(TwinConfig(modes=["position"] * 4))])
    with pytest.raises(ValueError, match="rates"):
        TwinBank([QArmTwin(), QArmTwin(TwinConfig(control_rate_hz=1000.0, physics_rate_hz=4000.0))])
    late = QArmTwin()
    late.step()
    with pytest.raises(ValueError, match="same time"):
        TwinBank([QArmTwin(), late])
    with pytest.raises(ValueError, match="at least one"):
        TwinBank([])
    with pytest.raises(ValueError, match="modes"):
        EhgoBank([gains(0.01, True)], 2_000_000, modes=["pid"])
    with pytest.raises(ValueError, match="one gains list and one mode per twin"):
        run_sweep([QArmTwin()], [gains(0.01, True)] * 2, reference(), SECONDS)
    with pytest.raises(ValueError, match="one gains list and one mode per twin"):
        run_sweep([], [], reference(), SECONDS)


def test_the_documented_batch_example_runs(monkeypatch, capsys):
    root = REPO
    text = (root / "docs" / "reference.md").read_text()
    section = text[text.index("## Batch mode and sweeps"):]
    start = section.index("```python\n") + len("```python\n")
    code = section[start:section.index("\n```", start)]
    monkeypatch.chdir(root)
    scope: dict = {}
    exec(compile(code, "docs/reference.md", "exec"), scope)
    assert len(scope["many"]) == 3
    errors = eval(capsys.readouterr().out)
    assert all(e < 0.01 for e in errors)  # every mass case tracks the circle within 10 mrad
