"""The example's tests: what a user writes with the qarm_ehgo pytest plugin (no copying, no set-up).

Run them with `python -m pytest docs/examples/pd_gravity` once qarm_ehgo is installed.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from pd_gravity import PdGravity, PdGravityNode

from ehgo_control.control.batch import run_batch
from ehgo_control.experiment.studies import monte_carlo as mc
from qarm_sim.twin import QArmTwin


def test_it_tracks_the_paper_s_circle_within_a_few_millimetres(qarm_loop):
    res = qarm_loop(PdGravityNode, scenario="nominal", seconds=3.0)
    assert res.metrics["ee_error_max_m"] < 0.02
    assert res.metrics["effort"]["limit_fraction"]["any"] < 0.05  # it does not live at its limits


def test_under_the_paper_s_disturbance_it_degrades_without_diverging(qarm_loop):
    res = qarm_loop(PdGravityNode, scenario="disturbance", seconds=3.0)
    assert res.metrics["ee_error_max_m"] < 0.05
    assert np.all(np.isfinite(res.run.u))


def test_batch_mode_gives_what_the_ros_loop_gives_bit_for_bit(qarm_loop):
    res = qarm_loop(PdGravityNode, scenario="nominal", seconds=1.0)
    batch = run_batch(QArmTwin(), PdGravity(), mc.reference_for(1.0), 1.0)
    n = len(batch.u)
    np.testing.assert_array_equal(res.run.u[:n], batch.u)
    np.testing.assert_array_equal(res.run.q[:n], batch.q)
