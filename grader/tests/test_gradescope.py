"""Gradescope: the archive, and run_autograder on a fake /autograder layout."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fakes
import pytest
from fakes import quick_args
from rich.console import Console

from grader import batch, gradescope
from grader.config import PACKAGE, Layout, load_rules
from grader.grade import Settings


def test_archive_and_a_local_autograder_run(fake_lab: fakes.FakeLab, tmp_path: Path) -> None:
    layout = Layout(fake_lab.root)
    archive = gradescope.package(layout, load_rules(), fake_lab.lab, tmp_path / "lab.zip")
    with zipfile.ZipFile(archive) as zf:
        names = set(zf.namelist())
        modes = {i.filename: (i.external_attr >> 16) & 0o777 for i in zf.infolist()}
    assert {"setup.sh", "run_autograder", "repo/Makefile", "repo/grader/__main__.py",
            "repo/grader/tolerances.toml", "repo/solutions/lab1/march.c",
            "repo/solutions/lab2/march.c"} <= names  # lab 2: the baseline's check
    assert modes["run_autograder"] & 0o111 and modes["setup.sh"] & 0o111
    assert not any(n.startswith("repo/grader/tests/") for n in names)
    assert any(n.startswith(f"repo/labs/lab{fake_lab.lab}/") for n in names)

    root = tmp_path / "autograder"
    with zipfile.ZipFile(archive) as zf:
        zf.extractall(root / "source")
    shutil.copytree(fakes.make_submissions(fake_lab, tmp_path / "subs",
                                           only={"correct"})["correct"], root / "submission")
    env = {**os.environ, "SPHERE_AUTOGRADER_ROOT": str(root),
           "SPHERE_AUTOGRADER_PYTHON": sys.executable}
    run = subprocess.run(["bash", str(root / "source" / "run_autograder"), *quick_args(),
                          "--no-unit-tests", "--hidden-limit", "1"], env=env,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    results = json.loads((root / "results" / "results.json").read_text())
    assert results["score"] == 100.0
    assert isinstance(results["execution_time"], int) and results["output"].startswith("OK")
    assert results["visibility"] == "visible"
    for test in results["tests"]:
        assert set(test) == {"name", "score", "max_score", "status", "output", "visibility"}
        assert test["status"] in ("passed", "failed")
        assert test["visibility"] in ("visible", "hidden", "after_due_date", "after_published")
    assert abs(sum(t["score"] for t in results["tests"]) - results["score"]) < 0.01
    hidden = [t for t in results["tests"] if t["name"].startswith("Hidden scene")]
    assert hidden and all(t["visibility"] == "after_due_date" for t in hidden)
    board = results["leaderboard"]
    assert board[0]["name"] == "speedup" and board[0]["order"] == "desc"
    assert board[0]["value"] > 1.5


def test_results_of_a_build_failure_add_up() -> None:
    rep = {"status": "BUILD_FAIL", "score": 0.0, "max_score": 100.0, "messages": ["boom"],
           "points": {"correctness": 0.0, "speed": 0.0, "work": 0.0},
           "max_points": {"correctness": 40.0, "speed": 45.0, "work": 15.0},
           "checks": {"pictures": [0, 3], "unit_tests": [0, 0]}, "scenes": [], "build": {},
           "unit_tests": {}, "speed": {}, "work": {}}
    results = gradescope.results(rep, 3.2)
    assert results["score"] == 0.0 and results["execution_time"] == 3
    assert sum(t["max_score"] for t in results["tests"]) == 100.0
    assert results["tests"][0]["status"] == "failed" and "boom" in results["tests"][0]["output"]


def test_autograde_hides_what_batch_grading_hides(fake_lab: fakes.FakeLab, tmp_path: Path,
                                                   monkeypatch) -> None:
    """Student code must not see the checkouts (solutions, hidden seeds), ../shared or the
    results, under Gradescope as in batch grading."""
    layout = Layout(fake_lab.root)
    root = tmp_path / "autograder"
    shutil.copytree(fakes.make_submissions(fake_lab, tmp_path / "subs",
                                           only={"correct"})["correct"], root / "submission")
    seen: dict[str, list[Path]] = {}

    class Stop(Exception):
        pass

    def acquire(hidden=(), pin=True):
        seen["hidden"] = [Path(p) for p in hidden]
        raise Stop

    monkeypatch.setattr(gradescope.sandbox, "acquire", acquire)
    with pytest.raises(Stop), open(os.devnull, "w") as sink:
        gradescope.autograde(layout, load_rules(), fake_lab.lab, root, Settings(),
                             Console(file=sink))
    hidden = seen["hidden"]
    assert hidden == batch.hidden_paths(layout, root / "results", root / "submission")
    assert {layout.root, PACKAGE.parent, root / "results", root / "submission"} <= set(hidden)
    assert json.loads((root / "results" / "results.json").read_text())["score"] == 0
