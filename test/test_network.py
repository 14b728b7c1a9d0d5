"""A real link between the sim and the controller: two network namespaces joined by a veth pair.

Needs root and `ip netns`; delay needs the kernel's sch_netem. Each test makes and removes its
own namespaces, links and rules, and skips with the reason where the machine lacks them.
"""

from __future__ import annotations

import subprocess

import pytest

from ehgo_control.experiment import network


def _need(**kw):
    reason = network.missing_tools(**kw)
    if reason:
        pytest.skip(reason)


def test_the_loop_runs_across_the_link_and_the_namespaces_are_removed(tmp_path):
    _need()
    before = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    row = network.run(network.Setting(), tmp_path / "link", duration=5.0)
    assert row["watchdog_trips"] == 0 and row["recording_complete"]
    assert row["ee_error_last_2s_mm"] < 10.0  # wall clock on a shared machine: late commands cost a little
    after = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert after == before


def test_an_outage_ends_in_one_torque_off_and_a_clean_recovery(tmp_path):
    _need()
    row = network.run(network.Setting(outage_s=1.0), tmp_path / "outage", duration=8.0, outage_at_s=3.0)
    assert row["watchdog_trips"] == 1  # the torque went off once, when the commands stopped
    log = (tmp_path / "outage" / "qarm_sim.log").read_text()
    assert log.count("torque off") == 1 and "valid commands again: torque on" in log
    assert row["ee_error_last_2s_mm"] < 10.0  # tracking again after the outage


def test_a_delayed_link(tmp_path):
    _need(delay=True)
    row = network.run(network.Setting(delay_ms=2.0), tmp_path / "delay", duration=6.0)
    assert row["ee_error_last_2s_mm"] < 10.0


def test_where_a_tool_is_missing_the_reason_is_one_line(monkeypatch):
    monkeypatch.setattr(network.os, "geteuid", lambda: 1000)
    reason = network.missing_tools()
    assert reason == "needs root (network namespaces)"
