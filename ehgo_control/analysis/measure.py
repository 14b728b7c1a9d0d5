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
from ehgo_control.recording.run_data import TRUTH

COUNTERS = ("late_commands", "ticks_before_first_command", "missed_commands", "watchdog_trips",
            "duty_clipped_steps", "torque_off_steps", "skipped_periods", "estops", "speed_trips", "board_errors")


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
    seen = tracking_metrics(d.joints, t, d.y, *args[3:], from_t=run.transient_s, radius=run.radius)
    whole = tracking_metrics(*args, from_t=0.0, radius=run.radius)
    effort = (None if run.controller == "position" else
              effort_metrics(d.joints, t, d.u, d.u_raw, run.saturation, run.xi, d.period_s, run.transient_s))
    counted = {k: int(d.diagnostics.get(k, 0)) for k in COUNTERS}
    gaps = missing_samples(d.t, d.period_s) - counted["skipped_periods"]
    unanswered = max(gaps, d.unaligned + (d.unaligned_before if run.clock_mode == "lockstep" else 0))
    # A recording that stops before the run's end (max_sim_time; a full disk, a recorder gone): its tail.
    end = float(d.arm_param("max_sim_time", 0.0) or 0.0)
    tail = max(0, round((end - d.last_state_s) / d.period_s)) if end > 0 and d.segments == 1 else 0
    m: dict[str, Any] = {
        "scenario": run.scenario,
        "gains": run.gains_name,
        "controller": run.controller,
        "gain_values": run.gain_values,
        "transient_s": run.transient_s,
        # A twin's errors are of its true angles; a real arm's (no ground truth) of the measured ones.
        "errors_from": "true angles" if d.angles == TRUTH else "measured angles (no ground truth)",
        **after,
        # The same from the encoders' angles: what a real arm's run can say, to set a twin's run beside it.
        "measured_angles": {k: seen[k] for k in ("joint_error_max_rad", "ee_error_max_m", "ee_error_rms_m")},
        "effort": effort,
        "whole_run": whole,
        # In lockstep every step answers a command, so a step without one in the bag was lost. On the wall
        # clock a state may go unanswered (the controller late or not yet up, a lossy link): counted as
        # `unanswered_states`, not as lost from the recording (the arm's counts say what the recorder lost).
        # A real arm's late host skips periods (`skipped_periods`): never published, neither lost nor unanswered.
        "missing_samples": unanswered if run.clock_mode == "lockstep" else 0,
        "unanswered_states": unanswered,
        "missing_tail_samples": tail,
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
    m["recording_complete"] = not (m["lost_messages"] or m["missing_samples"] or tail or d.recovered)
    m["claims"] = check_claims(after, run.claims, m["recording_complete"])
    return Measured(m, sigma)
