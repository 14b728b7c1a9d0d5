"""The last stage of the analysis: what a run's metrics say, as text (the claims table) and as
table rows (summaries of several runs side by side, the results matrix)."""

from __future__ import annotations

from typing import Any


def claims_table(metrics: dict[str, Any]) -> str:
    measured = metrics.get("errors_from", "true angles") != "true angles"
    source = "; errors from the MEASURED angles: no ground truth" if measured else ""
    lines = [f"Paper's claims vs this run ({metrics['scenario']}, gains {metrics['gains']}, after "
             f"{metrics['transient_s']:g} s{source}):",
             f"  {'claim':<24} {'paper':>10} {'measured':>12}  result"]
    for row in metrics["claims"]:
        verdict = "INCOMPLETE" if row["pass"] is None else "PASS" if row["pass"] else "FAIL"
        lines.append(f"  {row['claim']:<24} {'< ' + format(row['bound'], 'g'):>10} "
                     f"{row['measured']:>12.5f}  {verdict}")
    per = metrics["joint_error_max_rad"]
    lines.append(f"  per joint max |{'y' if measured else 'q'} - r| (rad): "
                 + ", ".join(f"{k} {v:.5f}" for k, v in per.items()))
    lines.append(f"  tool error max {metrics['ee_error_max_m'] * 1000:.3f} mm "
                 f"({metrics['ee_error_max_pct']:.2f} % of the radius), rms {metrics['ee_error_rms_m'] * 1000:.3f} mm")
    eff = metrics.get("effort")
    if eff:
        lines.append("  effort: total variation of u per s " + ", ".join(
            f"{k} {v:.0f}" for k, v in eff["u_tv_per_s"].items()) + f"; power above 20 Hz "
            f"{100 * eff['u_power_above_20hz']['total']:.0f} %; at a limit {100 * eff['limit_fraction']['any']:.1f} %")
    if not metrics.get("recording_complete", True):
        lost = ", ".join(f"{k} {v}" for k, v in metrics.get("lost_messages", {}).items()) or "none counted"
        tail = int(metrics.get("missing_tail_samples", 0))
        lines.append(f"  INCOMPLETE recording: messages lost per topic: {lost}; {metrics.get('missing_samples', 0)} "
                     f"samples missing{'; recovered from an unfinished bag' if metrics.get('recovered') else ''}"
                     + (f"; it stops {tail} periods before the run's end" if tail else ""))
    return "\n".join(lines)


def summary_row(m: dict[str, Any]) -> dict[str, Any]:
    return {
        "scenario": m["scenario"], "controller": m.get("controller", "ehgo"), "gains": m["gains"],
        "joint_err_max_rad": max(m["joint_error_max_rad"].values()),
        "joint_err_rms_rad": max(m["joint_error_rms_rad"].values()),
        "ee_err_max_mm": m["ee_error_max_m"] * 1000.0, "ee_err_rms_mm": m["ee_error_rms_m"] * 1000.0,
        "ee_err_max_pct": m["ee_error_max_pct"],
        "sigma_err_rms": max(v for k, v in m["sigma_estimate_error_rms"].items() if k != "wrist_joint"),
        "u_tv_per_s": eff["u_tv_per_s"]["total"] if (eff := m.get("effort")) else None,
        "u_hf_pct": 100.0 * eff["u_power_above_20hz"]["total"] if eff else None,
        "claims_pass": (all(r["pass"] for r in m["claims"]) if m.get("recording_complete", True) else "INCOMPLETE")
        if m["claims"] else None,
    }


def markdown_table(rows: list[dict[str, Any]]) -> str:
    if not rows:
        return ""
    keys = list(rows[0])
    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        cells = []
        for k in keys:
            v = r[k]
            cells.append(f"{v:.4g}" if isinstance(v, float) else ("-" if v is None else str(v)))
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)
