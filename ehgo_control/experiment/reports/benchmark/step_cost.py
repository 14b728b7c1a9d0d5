"""Benchmark: a lockstep step's CPU split by topic and by wake-up, from the run's graph and the costs
bench_delivery measured in the same benchmark (issue 28, item 2).

Each per-step message costs its publisher `publish_us_base` plus `publish_us_per_reader` per subscription,
and each subscription `take_us_per_message`; each reader process wakes once per step for each node whose
messages it takes (one node's messages of a step come together), `take_us_per_wake` each. The model's sum
against the CPU per step the same run measured leaves the nodes' own work (the physics, the law, the
reference, the bag) and Python beyond a bare take. The critical path (the state out, its command back:
two messages, two wake-ups, the controller's and the sim's steps) bounds the loop's rate on any number
of cores; the CPU per step over the cores bounds it on these. No rclpy here: arithmetic on the
benchmark's JSON.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from qarm_ros import interface
from qarm_ros.interface import CLOCK, RECORDER, full_name


def analysis_only(t: interface.Topic) -> bool:
    """A per-step topic no node of the loop needs for a step: only the recording reads it by the table
    (sim time, /clock, is the nodes' clock)."""
    return t.per_step and t.layout != CLOCK and set(t.readers) <= {RECORDER}


def split(subscriptions: Mapping[str, list[str]], costs: Mapping[str, float], cpu_share: Mapping[str, float],
          steps_per_s: float, controller_step_us: float, sim_step_us: float, cores: int,
          namespace: str = "/qarm") -> dict[str, Any]:
    """The model of one lockstep step (processes layout) against what the run measured."""
    base, per_reader = costs["publish_us_base"], costs["publish_us_per_reader"]
    take, wake = costs["take_us_per_message"], costs["take_us_per_wake"]
    rows: list[dict[str, Any]] = []
    pairs: set[tuple[str, str]] = set()
    for t in interface.TOPICS:
        readers = list(subscriptions.get(full_name(t.name, namespace), []))
        if not t.per_step or not readers:
            continue
        n = len(readers)
        rows.append({"topic": t.name, "publisher": t.publisher, "readers": readers,
                     "send_us": base + per_reader * n, "take_us": take * n, "analysis_only": analysis_only(t)})
        pairs.update((t.publisher, r) for r in readers)
    wakes = len(pairs)
    messages_us = sum(r["send_us"] + r["take_us"] for r in rows)
    measured = 1e6 * sum(cpu_share.values()) / steps_per_s
    modelled = messages_us + wakes * wake
    path = (2 * base + per_reader * (_count(rows, "joint_states") + _count(rows, "joint_effort_cmd"))
            + 2 * (take + wake) + controller_step_us + sim_step_us)
    return {"rows": rows, "wakes": wakes, "wake_us": wake, "messages_us": messages_us, "modelled_us": modelled,
            "measured_us": measured, "rest_us": measured - modelled,
            "analysis_only_us": sum(r["send_us"] + r["take_us"] for r in rows if r["analysis_only"]),
            "critical_path_us": path, "steps_per_s": steps_per_s, "max_steps_per_s": 1e6 / path,
            "cores": cores, "cpu_bound_steps_per_s": cores * 1e6 / measured}


def _count(rows: list[dict[str, Any]], topic: str) -> int:
    return next((len(r["readers"]) for r in rows if r["topic"] == topic), 0)


def table(s: Mapping[str, Any], floor_per_s: float | None = None) -> str:
    """The split as a Markdown table, then what it says about the lockstep targets."""
    lines = ["| per-step message | publisher | subscriptions | send (us) | take (us) | CPU per step (us) |",
             "|---|---|---|---|---|---|"]
    for r in s["rows"]:
        mark = " (analysis only)" if r["analysis_only"] else ""
        lines.append(f"| {r['topic']}{mark} | {r['publisher']} | {len(r['readers'])}: {', '.join(r['readers'])} | "
                     f"{r['send_us']:.0f} | {r['take_us']:.0f} | {r['send_us'] + r['take_us']:.0f} |")
    lines += [f"| wake-ups (a reader process, once per publishing node) | | {s['wakes']} | | "
              f"{s['wakes'] * s['wake_us']:.0f} | {s['wakes'] * s['wake_us']:.0f} |",
              f"| **the model** (messages + wake-ups) | | | | | **{s['modelled_us']:.0f}** |",
              f"| measured in the same benchmark (every process's CPU / steps) | | | | | {s['measured_us']:.0f} |",
              f"| the rest: the nodes' own work and Python beyond a bare take | | | | | {s['rest_us']:.0f} |"]
    text = "\n".join(lines)
    text += (f"\n\nThe analysis-only messages cost {s['analysis_only_us']:.0f} us of the "
             f"{s['measured_us']:.0f} us a step takes in CPU. The critical path alone (the state and its "
             f"command, two wake-ups, the controller's and the sim's steps) is {s['critical_path_us']:.0f} us: "
             f"at most {s['max_steps_per_s']:.0f} steps/s on any number of cores")
    text += (f". The CPU per step over {s['cores']} cores allows at most {s['cpu_bound_steps_per_s']:.0f} steps/s, "
             f"were every core busy with the loop all the time; the loop reached {s['steps_per_s']:.0f}")
    if floor_per_s:
        need = 0.4 * floor_per_s
        text += (f". As shares of the echo floor ({floor_per_s:.0f} round trips/s): the critical path "
                 f"{s['max_steps_per_s'] / floor_per_s:.2f}, the CPU {s['cpu_bound_steps_per_s'] / floor_per_s:.2f}, "
                 f"the loop {s['steps_per_s'] / floor_per_s:.2f}; 0.4 of it ({need:.0f} steps/s) needs at most "
                 f"{s['cores'] * 1e6 / need:.0f} us of CPU per step on {s['cores']} cores, all of them the loop's")
    return text + "."

