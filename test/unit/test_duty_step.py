"""scripts/duty_step's twin side: the twin it sets beside the arm, with the sim parameters asked for."""

from __future__ import annotations

import numpy as np
import pytest

from ehgo_control.experiment.run.duty_step import Response, StepPlan, twin_param_values, twin_response

PERIOD = 0.002


def _elbow_step(n: int = 150, duty: float = 0.2) -> Response:
    """What an arm would report for an elbow duty step from home: the applied duty by stamp."""
    got = Response()
    for k in range(n):
        stamp = k * round(PERIOD * 1e9)
        got.t.append(k * PERIOD)
        got.stamps.append(stamp)
        got.angle.append([0.0, 0.0, 0.0, 0.0])
        got.speed.append(0.0)
        got.duty[stamp] = [0.0, 0.0, duty, 0.0]
    return got


def test_the_twin_compared_takes_the_sim_parameters_given():
    """The elbow at the datasheet's reflected inertia (armature_scale x2) answers the same duty step more
    slowly than at Quanser's: the comparison that settles the twin's elbow inertia on a real arm."""
    plan, got = StepPlan(joint=2, duty=0.2), _elbow_step()
    modes = ["position", "position", "pwm", "position"]
    quanser, _ = twin_response(plan, got, modes, PERIOD)
    datasheet, _ = twin_response(plan, got, modes, PERIOD, twin_param_values(["armature_scale=[1, 1, 2, 1]"]))
    assert quanser[-1] - quanser[0] > 0.01  # the step moves the elbow
    early = 20  # 40 ms: the inertia, not the back-EMF, sets the motion (0.61 as far at x2)
    assert datasheet[early] - datasheet[0] < 0.7 * (quanser[early] - quanser[0])
    np.testing.assert_array_equal(twin_response(plan, got, modes, PERIOD, {})[0], quanser)


@pytest.mark.parametrize(("items", "named"), [
    (["armature_scale"], "NAME=VALUE"),
    (["no_such=1"], "no_such"),
    (["armature_scale=[1, 0, 1, 1]"], "armature_scale"),
    (["armature_scale=[1, 1"], "not YAML"),
    (["clock_mode=wall"], "clock_mode' is not a twin parameter"),  # the sim node's, which the twin would ignore
])
def test_a_bad_twin_parameter_is_refused_naming_it(items, named):
    with pytest.raises(ValueError, match=named):
        twin_param_values(items)
