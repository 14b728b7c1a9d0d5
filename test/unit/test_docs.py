"""The generated parts of the docs: current, and written where they say they are."""

from __future__ import annotations

import re
import shutil

import pytest
from conftest import REPO

from ehgo_control.control.controllers import FAMILY, compared, display_name
from ehgo_control.control.gain_files import gains_mode
from ehgo_control.experiment.reports import matrix
from ehgo_control.experiment.reports.parameter_docs import (
    COLUMNS_BEGIN,
    COLUMNS_END,
    PARAMS_BEGIN,
    PARAMS_END,
    columns_table,
    parameter_tables,
)


def test_the_reference_lists_every_parameter_as_the_nodes_declare_it():
    text = (REPO / "docs" / "reference.md").read_text()
    block = text.split(PARAMS_BEGIN, 1)[1].split(PARAMS_END, 1)[0].strip()
    assert block == parameter_tables().strip(), "run: python -m ehgo_control.experiment.reports.parameter_docs"
    block = text.split(COLUMNS_BEGIN, 1)[1].split(COLUMNS_END, 1)[0].strip()
    assert block == columns_table().strip(), "run: python -m ehgo_control.experiment.reports.parameter_docs"


def test_the_readme_is_a_front_page_that_links_the_docs():
    text = (REPO / "README.md").read_text()
    assert len(text.encode()) < 10_500
    for page in ("reference", "results", "design", "performance"):
        assert f"docs/{page}.md" in text and (REPO / "docs" / f"{page}.md").is_file()


def _row(scenario, controller, gains, ee_mm, joint_rad=0.002, tv=None):
    return {"scenario": scenario, "controller": controller, "gains": gains, "ee_err_max_mm": ee_mm,
            "joint_err_max_rad": joint_rad, "u_tv_per_s": tv}


def test_update_docs_writes_the_results_block_and_the_readme_headline(tmp_path):
    (tmp_path / "docs").mkdir()
    shutil.copy(REPO / "README.md", tmp_path / "README.md")
    shutil.copy(REPO / "docs" / "results.md", tmp_path / "docs" / "results.md")
    rows = [_row("disturbance", "ehgo", "tuned", 1.5, 0.0031), _row("disturbance", "pid", "tuned", 3.0),
            _row("nominal", "ehgo", "tuned", 0.5, tv=3000.0), _row("nominal", "pid", "tuned", 0.4, tv=1000.0),
            _row("nominal", "ehgo", "paper", 40.0), _row("disturbance", "ehgo", "paper", 60.0)]
    matrix.add_ratios(rows)
    table = matrix.markdown_table(rows)
    matrix.update_docs(tmp_path / "matrix_x", table, {}, rows, docs=tmp_path / "docs")
    results = (tmp_path / "docs" / "results.md").read_text()
    # The run is named by its UTC time and commit, not by a label given by hand.
    assert re.search(r"at \d{8}T\d{6}Z \(commit [0-9a-f]{12}|unknown\)", results) and "matrix_x" not in results
    assert "| disturbance | pid | tuned |" in results
    assert ("- nominal: EHGO 0.50 mm at TV(u) 3000/s, PID 0.40 mm at TV(u) 1000/s (PID more accurate, x1.2; "
            "the EHGO's u varies x3.0 as much)") in results
    readme = (tmp_path / "README.md").read_text()
    assert "every joint within 3.1 mrad, the tool within 1.50 mm" in readme
    assert "a smaller tool error in 1 of 2 scenarios (x2.0 to x2.0); the PID wins in nominal" in readme
    assert "The paper's own gains give 40-60 mm" in readme
    # Everything outside the markers is kept.
    assert readme.split("<!-- headline:begin -->")[0] == (REPO / "README.md").read_text().split(
        "<!-- headline:begin -->")[0]


def test_with_the_tuner_s_gains_the_verdict_sets_robust_yaml_s_variant_against_its_pid():
    """config/robust.yaml selects its variant (mode); the verdicts, the headline and the ratios follow it,
    and fall back to the hand-tuned pair where it did not run."""
    variant = gains_mode("robust")
    assert variant in FAMILY and variant != "ehgo"  # the best EHGO-family variant, not the paper's observer
    name = display_name(variant)
    rows = [_row("nominal", variant, "robust", 0.9, tv=800.0), _row("nominal", "pid", "robust", 1.8, tv=900.0),
            _row("nominal", "ehgo", "tuned", 0.5, tv=3000.0), _row("nominal", "pid", "tuned", 0.4, tv=1000.0),
            _row("nominal", "ehgo", "ehgo_robust", 0.7, tv=700.0),
            _row("disturbance", variant, "robust", 1.2, 0.002, tv=810.0),
            _row("disturbance", "pid", "robust", 2.4, tv=905.0)]
    assert matrix.main_pair(rows) == (variant, "robust")
    lines = matrix.verdicts(rows)
    assert lines[0] == (f"- nominal: {name} 0.90 mm at TV(u) 800/s, PID 1.80 mm at TV(u) 900/s ({name} more "
                        "accurate, x2.0; the PID's u varies x1.1 as much), the tuner's EHGO 0.70 mm, hand-tuned "
                        "EHGO 0.50 mm, hand-tuned PID 0.40 mm")
    text = matrix.headline(rows)
    assert f"eq. 11 on the {name}: every joint within 2.0 mrad" in text
    assert "Gains: config/robust.yaml (from scripts/tune)" in text
    assert "a PID tuned the same way and as informed, at matched effort: a smaller tool error in 2 of 2" in text
    assert "u varies no more than the PID's in 2 of 2" in text
    matrix.add_ratios(rows)
    assert rows[1]["ee_ratio_vs_main"] == pytest.approx(2.0)
    assert rows[4]["ee_ratio_vs_main"] == pytest.approx(0.7 / 0.9)
    assert matrix.main_pair(rows[2:4]) == ("ehgo", "tuned")
    assert (variant, "robust") == compared()[0] and compared()[1] == ("pid", "robust")


@pytest.mark.parametrize("record_name,writer", [("latest.json", "write_table"), ("targets.json", "write_targets")])
def test_the_performance_tables_are_written_from_the_committed_benchmark_records(tmp_path, record_name, writer):
    """docs/performance.md's figures (latest.json, a --full run) and targets (targets.json, issue 28) come
    from their records alone, with their provenance."""
    import json

    from ehgo_control.experiment.reports import benchmark_report

    (tmp_path / "benchmarks").mkdir()
    record = json.loads((REPO / "docs" / "benchmarks" / record_name).read_text())
    (tmp_path / "benchmarks" / record_name).write_text(json.dumps(record))
    shutil.copy(REPO / "docs" / "performance.md", tmp_path / "performance.md")
    getattr(benchmark_report, writer)(tmp_path)
    page = (tmp_path / "performance.md").read_text()
    assert f"commit {record['provenance']['git_commit'][:12]}" in page
    if writer == "write_table":
        assert benchmark_report.performance_table(record["results"]) in page
    assert page == (REPO / "docs" / "performance.md").read_text()  # the committed page is that file's table


def test_every_page_and_figure_the_docs_link_is_in_the_repository():
    """What a fresh clone has: each relative link of README.md and docs/*.md names a file git tracks."""
    import subprocess  # only this test asks git

    tracked = set(subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True,
                                 check=True).stdout.splitlines()) if (REPO / ".git").exists() else None
    missing = []
    for page in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]:
        for target in re.findall(r"\]\(([^)#\s]+)", page.read_text()):
            if re.match(r"[a-z]+:", target):
                continue
            path = (page.parent / target).resolve()
            rel = path.relative_to(REPO.resolve()).as_posix() if path.is_relative_to(REPO.resolve()) else None
            if not path.exists() or (tracked is not None and rel is not None and path.is_file() and rel not in tracked):
                missing.append(f"{page.name}: {target}")
    assert not missing, missing
