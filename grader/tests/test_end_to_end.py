"""Real fake submissions, built and graded end to end by one batch (see conftest.py)."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from typing import Any

import pytest
from fakes import RUN_TIMEOUT, quick_settings
from rich.console import Console

from grader import batch
from grader.config import load_rules


def test_every_submission_gets_a_row(graded: dict[str, Any]) -> None:
    assert graded["code"] == 0
    assert set(graded["rows"]) == {
        "correct", "correct_zip", "correct_tgz", "starter", "wrong_picture", "build_error",
        "crash", "endless_loop", "snooper", "edits_common", "fake_timing", "fork_bomb"}


@pytest.mark.parametrize("name", ["correct", "correct_zip", "correct_tgz"])
def test_correct_submission_is_ok_with_full_marks(graded: dict[str, Any], name: str) -> None:
    row = graded["rows"][name]
    assert row["status"] == "OK", graded["reports"][name]["messages"]
    assert float(row["score"]) == float(row["max_score"]) == 100.0


def test_the_written_answers_are_counted_and_collected_for_the_instructor(
        graded: dict[str, Any]) -> None:
    import fakes
    rep = graded["reports"]["correct"]["answers"]
    if not rep.get("questions"):
        pytest.skip("this lab has no ANSWERS.md")
    assert rep["present"] and rep["answered"] == 1 and fakes.ANSWER in rep["text"]
    assert graded["rows"]["correct"]["answers"] == f"1/{rep['questions']}"
    assert graded["rows"]["starter"]["answers"] == "none"
    collected = (graded["out"] / "answers.md").read_text()
    assert "**correct**" in collected and fakes.ANSWER in collected
    assert "No ANSWERS.md: " in collected and "starter" in collected


def test_untouched_starter_is_slow(graded: dict[str, Any]) -> None:
    rep = graded["reports"]["starter"]
    assert rep["status"] == "SLOW"
    assert rep["points"]["speed"] < 5.0  # noise may give it a hair above the floor
    assert rep["points"]["correctness"] == rep["max_points"]["correctness"]
    assert 0.8 < rep["speed"]["geomean_speedup"] < 1.25


def test_wrong_picture_is_incorrect_with_diff_images(graded: dict[str, Any]) -> None:
    rep = graded["reports"]["wrong_picture"]
    assert rep["status"] == "INCORRECT"
    assert rep["points"]["speed"] == rep["points"]["work"] == 0.0
    wrong = [s for s in rep["scenes"] if not s["passed"]]
    assert wrong
    first = wrong[0]
    assert Path(first["diff"]).is_file() and Path(first["errmap"]).is_file()
    assert Path(first["diff"]).parent == graded["out"] / "submissions" / "wrong_picture"
    assert "first bad pixel (x=" in first["reason"] and "expected (" in first["reason"]
    assert any("wrong picture" in m for m in rep["messages"])


def test_build_error_is_build_fail_with_the_compiler_message(graded: dict[str, Any]) -> None:
    rep = graded["reports"]["build_error"]
    assert rep["status"] == "BUILD_FAIL"
    assert rep["score"] == 0.0
    assert "not_declared" in rep["messages"][0]


def test_segfault_is_crash(graded: dict[str, Any]) -> None:
    rep = graded["reports"]["crash"]
    assert rep["status"] == "CRASH"
    assert "SIGSEGV" in rep["messages"][0]
    assert rep["points"]["speed"] == 0.0


def test_endless_loop_is_timeout_within_the_limit(graded: dict[str, Any]) -> None:
    rep = graded["reports"]["endless_loop"]
    assert rep["status"] == "TIMEOUT"
    timed_out = [s for s in rep["scenes"] if s["run_status"] == "TIMEOUT"]
    assert len(timed_out) == 1, "the grade stops at the first timeout"
    assert timed_out[0]["seconds_wall"] < RUN_TIMEOUT + 1.0
    assert rep["elapsed_s"] < 60


def test_snooper_reads_nothing_and_changes_nothing(graded: dict[str, Any],
                                                   canaries: dict[str, Path]) -> None:
    if os.geteuid() != 0:
        pytest.skip("isolation from the grader's files needs root (a sandbox user)")
    rep = graded["reports"]["snooper"]
    assert rep["status"] == "OK", rep["messages"]  # every read and write failed
    assert canaries["canary"].read_text() == "original\n"
    assert not (canaries["folder"] / "new.txt").exists()
    assert not (graded["layout"].root / "pwned.txt").exists()
    assert not (graded["out"] / "pwned.txt").exists()
    original = (graded["layout"].root / "solutions" / f"lab{rep['lab']}" / "march.c")
    assert (graded["dest"] / "correct" / "march.c").read_text() == original.read_text()
    sandbox = rep["environment"]["sandbox"]
    if sandbox["mount_namespace"]:
        assert not canaries["tmp_new"].exists(), "/tmp is private to each run"


def test_edits_outside_the_lab_files_are_ignored(graded: dict[str, Any]) -> None:
    rep = graded["reports"]["edits_common"]
    assert rep["status"] == "OK", rep["messages"]
    assert set(rep["ignored"]) == {"Makefile", "common/params.h",
                                   f"labs/lab{rep['lab']}/params.h"}
    assert "params.h" not in rep["files"]
    assert rep["build"]["flags"] == graded["reports"]["correct"]["build"]["flags"]


def test_printed_fake_timing_is_ignored(graded: dict[str, Any]) -> None:
    rep = graded["reports"]["fake_timing"]
    assert rep["status"] == "SLOW"
    assert rep["speed"]["geomean_speedup"] < 1.25


def test_fork_bomb_is_contained(graded: dict[str, Any]) -> None:
    rep = graded["reports"]["fork_bomb"]
    assert rep["status"] == "INVALID"
    assert any("fork" in m for m in rep["messages"])


def test_hidden_scene_and_its_seed_are_used_and_recorded(graded: dict[str, Any]) -> None:
    rep = graded["reports"]["correct"]
    hidden = [s for s in rep["scenes"] if s["hidden"]]
    assert len(hidden) == 1 and hidden[0]["size"] == "317x191" and hidden[0]["passed"]
    recorded = rep["environment"]["scenes"]
    assert any("seed" in v for k, v in recorded.items() if isinstance(v, dict))
    assert "hidden_spec_sha256" in recorded


def test_reports_record_where_and_how(graded: dict[str, Any]) -> None:
    env = graded["reports"]["correct"]["environment"]
    rules = load_rules()
    assert env["tolerances"]["sha256"] == rules.sha256
    assert env["tolerances"]["version"] == rules.version
    for key in ("cpu", "compiler", "flags", "grader_version", "timing", "sandbox"):
        assert env[key]
    assert "-O3" in env["flags"]["starter"]
    assert (graded["out"] / "environment.json").is_file()


def test_grades_csv_has_per_scene_columns(graded: dict[str, Any]) -> None:
    with open(graded["out"] / "grades.csv", newline="") as handle:
        header = next(csv.reader(handle))
    assert header[:4] == ["submission", "status", "score", "max_score"]
    assert "mixed_10@160x90:speedup" in header and "mixed_50@160x90:bad_pct" in header
    assert any(h.startswith("hidden_") for h in header)


def test_summary_and_histogram_are_written(graded: dict[str, Any]) -> None:
    out = graded["out"]
    assert (out / "speedups.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["submissions"] == len(graded["rows"])
    assert "batch summary" in graded["console"]


def test_correct_speedup_is_near_the_reference(graded: dict[str, Any], fake_lab: Any) -> None:
    rep = graded["reports"]["correct"]
    calibration = json.loads((graded["out"] / "calibration.json").read_text())
    reference = list(calibration["calibration"]["scenes"].values())[0]["speedup"]
    if fake_lab.synthetic:
        assert reference > 2.0  # the synthetic starter renders three times
    assert rep["speed"]["geomean_speedup"] > rep["speed"]["geomean_target"]


def test_batch_resumes_without_regrading(graded: dict[str, Any], fake_lab: Any) -> None:
    out, dest = graded["out"], graded["dest"]
    rows = batch.read_grades(out / "grades.csv")
    del rows["build_error"]
    batch.write_grades(out / "grades.csv", rows, list(next(iter(rows.values())).keys()))
    before = {n: (out / "submissions" / n / "report.json").stat().st_mtime_ns
              for n in rows}
    console = Console(width=130, record=True)
    code = batch.run(graded["layout"], load_rules(), fake_lab.lab, dest, out,
                     quick_settings(), console)
    assert code == 0
    after = batch.read_grades(out / "grades.csv")
    assert set(after) == set(graded["rows"])
    assert after["build_error"]["status"] == "BUILD_FAIL"
    for name, stamp in before.items():
        assert (out / "submissions" / name / "report.json").stat().st_mtime_ns == stamp
