"""The second stage of the analysis: a Run's metrics (what metrics.json holds) and the true sigma.

Everything is computed from the Run alone (analysis.run): the tracking and estimation errors
after the transient and over the whole run, the effort, the sim's counters, and whether the
recording is complete (on an incomplete one no claim passes or fails).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ehgo_control.analysis.metrics import (
    check_claims,
    effort_metrics,
    lost_messages,
    missing_samples,
    tracking_metrics,
    true_sigma,
)
from ehgo_control.analysis.run import Run

COUNTERS = ("late_commands", "ticks_before_first_command", "missed_commands", "watchdog_trips",
            "duty_clipped_steps", "torque_off_steps")


@dataclass
class Measured:
    values: dict[str, Any]  # what metrics.json holds
    sigma: np.ndarray  # the true sigma (eq. 3) of every sample


def run_sigma(run: Run) -> np.ndarray:
    """The true sigma of every sample (eq. 3), with the controller's mu."""
    d = run.data
    return true_sigma(d.t, d.qdd_prev, d.u, run.mu, d.period_s)


def measure(run: Run) -> Measured:
    d = run.data
    sigma = run_sigma(run)
    t = d.t - d.t[0]
    args = (d.joints, t, d.q, d.r, d.qd, d.eta2, sigma, d.sigma_hat, d.u, d.u_raw, run.saturation)
    after = tracking_metrics(*args, from_t=run.transient_s, radius=run.radius)
    whole = tracking_metrics(*args, from_t=0.0, radius=run.radius)
    effort = (None if run.controller == "position" else
              effort_metrics(d.joints, t, d.u, d.u_raw, run.saturation, run.xi, d.period_s, run.transient_s))
    counted = {k: int(d.diagnostics.get(k, 0)) for k in COUNTERS}
    m: dict[str, Any] = {
        "scenario": run.scenario,
        "gains": run.gains_name,
        "controller": run.controller,
        "gain_values": run.gain_values,
        "transient_s": run.transient_s,
        **after,
        "effort": effort,
        "whole_run": whole,
        # In lockstep every step answers a command, so a step without one in the bag was lost;
        # on the wall clock the sim steps before the controller is up (counted by the sim apart).
        "missing_samples": max(missing_samples(d.t, d.period_s), d.unaligned + (
            d.unaligned_before if run.clock_mode == "lockstep" else 0)),
        **counted,
        "messages": d.counts,
        "missing_topics": sorted(d.missing),
        "sim_published": {k[len("published_"):]: int(v) for k, v in d.diagnostics.items()
                          if k.startswith("published_")},
        "duration_s": float(d.t[-1] - d.t[0]),
        "recovered": d.recovered,
        "segments": d.segments,
        "analysed_segment": ("the whole run" if d.segments == 1 else
                             f"the last of {d.segments} (the sim was reset {d.segments - 1} time(s))"),
        "parameter_changes": d.parameter_changes,
        "run_info": d.run_info,
    }
    m["lost_messages"] = lost_messages(m["sim_published"], d.counts)
    m["recording_complete"] = not (m["lost_messages"] or m["missing_samples"] or d.recovered)
    m["claims"] = check_claims(after, run.claims, m["recording_complete"])
    return Measured(m, sigma)
