"""The command line: help, errors, the lab built last, and one full `grade` with unit tests."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import fakes
import pytest
from fakes import quick_args

from bench import common
from grader.__main__ import main
from grader.config import Layout


def test_help_is_the_module_docstring(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "python -m grader grade" in out and "Statuses:" in out


def test_no_command_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    assert main(["frobnicate"]) == 2


def test_unknown_lab_is_an_error(fake_lab: fakes.FakeLab,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["grade", "--root", str(fake_lab.root), "--lab", "99"]) == 2
    assert "labs.99" in capsys.readouterr().out


def test_lab_built_last_is_the_default(tmp_path: Path) -> None:
    for n, age in ((2, 30), (3, 10), (4, 20)):
        render = tmp_path / "build" / f"lab{n}" / "render"
        render.parent.mkdir(parents=True)
        render.write_text("")
        stamp = time.time() - age
        os.utime(render, (stamp, stamp))
    (tmp_path / "build" / "solution6").mkdir()
    assert Layout(tmp_path).last_lab() == 3
    assert Layout(tmp_path / "nothing").last_lab() is None


def test_make_lab_records_the_lab_even_when_it_is_up_to_date(tmp_path: Path) -> None:
    """`make lab2 && make grade`: lab 2 was built before lab 4, yet it is the one named."""
    for n, age in ((2, 30), (4, 10)):
        render = tmp_path / "build" / f"lab{n}" / "render"
        render.parent.mkdir(parents=True)
        render.write_text("")
        stamp = time.time() - age
        os.utime(render, (stamp, stamp))
    (tmp_path / "build" / "last-lab").write_text("2\n")
    assert Layout(tmp_path).last_lab() == 2
    (tmp_path / "build" / "last-lab").write_text("7\n")  # not built: fall back to the newest
    assert Layout(tmp_path).last_lab() == 4


def test_the_makefile_records_the_lab_named_last() -> None:
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run(["make", "-n", "-C", str(root), "lab3"], capture_output=True,
                         text=True, check=True).stdout
    assert "> build/last-lab" in out and "echo 3" in out


def test_grade_names_the_failed_unit_test(fake_lab: fakes.FakeLab, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    subs = fakes.make_submissions(fake_lab, tmp_path / "subs", only={"bad_distance"})
    if "bad_distance" not in subs:
        pytest.skip("this stage's sphere distance has another form")
    layout = Layout(fake_lab.root)
    from grader import build

    if not build.unit_tests_available(layout, f"lab{fake_lab.lab}"):
        pytest.skip("no unit-labN rule (mk/test.mk) in this checkout")
    out = tmp_path / "report"
    code = main(["grade", "--root", str(fake_lab.root), "--lab", str(fake_lab.lab),
                 "--submission", str(subs["bad_distance"]), "--out", str(out),
                 "--no-hidden", "--json", "-", *quick_args()])
    text = capsys.readouterr().out
    assert code == 1
    assert "INCORRECT" in text and "unit test failed: " in text
    assert "bad px" in text and "PSNR" in text  # the table
    rep = json.loads((out / "report.json").read_text())
    assert rep["status"] == "INCORRECT"
    assert rep["unit_tests"]["failed"] and "::" in rep["unit_tests"]["failed"][0]
    assert rep["points"]["speed"] == 0.0
    assert text.rstrip().endswith("}")  # --json - printed the report last


def _real_lab_with_tests() -> int | None:
    for n in range(2, 7):
        if (fakes.REPO / "labs" / f"lab{n}").is_dir() and any(
                (fakes.REPO / "tests" / f"lab{n}").glob("*.c")) and (
                common.runs_here(n)):
            return n
    return None


def test_untouched_starter_fails_its_lab_tests_and_is_slow(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lab = _real_lab_with_tests()
    if lab is None:
        pytest.skip("no labs/labN with tests/labN in this checkout")
    out = tmp_path / "report"
    code = main(["grade", "--lab", str(lab), "--submission", str(fakes.REPO / "labs" /
                 f"lab{lab}"), "--out", str(out), "--no-hidden", "--size", "160x90",
                 "--count-size", "64x36", "--scenes", "mixed_10", "--timing-scenes",
                 "mixed_10", "--rounds", "2", "--reruns", "0"])
    text = capsys.readouterr().out
    rep = json.loads((out / "report.json").read_text())
    assert code == 0 and rep["status"] == "SLOW", rep["messages"]
    assert rep["unit_tests"]["lesson"]["failed"] and not rep["unit_tests"]["failed"]
    assert rep["points"]["correctness"] == rep["max_points"]["correctness"]
    assert rep["points"]["speed"] == rep["points"]["work"] == 0.0
    assert "lab test failed: " in text


def test_grade_refuses_a_scene_whose_baseline_float_cannot_hold(
        fake_lab: fakes.FakeLab, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """mixed_10 moved 1e4 from the origin: in float the baseline's normals lose bits there
    (bench/README.md, "Scale and offset"), so its picture leaves the tight tier of the
    double-precision reference, and preparing the lab stops with one line that names the
    scene file and the fraction of bad pixels. The same scene at the origin is graded."""
    from bench import stress_cases

    # a view of the fake checkout with two more scenes; the trusted builds are shared
    root = tmp_path / "root"
    root.mkdir()
    for name in ("Makefile", "common", "mk", "tests", "solutions", "labs"):
        if (fake_lab.root / name).exists():
            (root / name).symlink_to(fake_lab.root / name)
    (fake_lab.root / "build").mkdir(exist_ok=True)
    (root / "build").symlink_to(fake_lab.root / "build")
    (root / "scenes").mkdir()
    near = json.loads((fake_lab.root / "scenes" / "mixed_10.json").read_text())
    far = root / "scenes" / "far_1e4.json"
    far.write_text(stress_cases.scene_text(stress_cases.moved(near, (1e4, 0.0, 1e4))))
    (root / "scenes" / "near.json").write_text(stress_cases.scene_text(near))
    options = ["--root", str(root), "--lab", str(fake_lab.lab), "--no-hidden", "--size",
               "160x90", "--count-size", "64x36", "--timing-scenes", "near"]
    code = main(["grade", "--scenes", "near,far_1e4", "--no-unit-tests", *options])
    lines = [line for line in capsys.readouterr().out.splitlines() if "refused" in line]
    assert code == 2
    assert len(lines) == 1, lines
    assert str(far) in lines[0] and "double-precision reference" in lines[0]
    pct = float(lines[0].split("% of the pixels")[0].rsplit(" ", 1)[1])
    assert pct > 0.25, lines[0]
    # the preparation alone (what `grade` does first, and Gradescope's setup) at the origin
    code = main(["refs", "--scenes", "near", *options])
    text = capsys.readouterr().out
    assert code == 0 and "refused" not in text and "reference pictures ready" in text


def test_lab2_is_graded_on_the_calls_left_in_the_march(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Lab 2's work check on real submissions: the starter keeps its indirect call and
    earns no work points, the reference leaves none and earns them all; both hand in the
    lab's questions unanswered."""
    if not (fakes.REPO / "labs" / "lab2").is_dir():
        pytest.skip("no labs/lab2 in this checkout")
    got = {}
    for name, folder in (("starter", fakes.REPO / "labs" / "lab2"),
                         ("reference", fakes.REPO / "solutions" / "lab2")):
        out = tmp_path / name
        code = main(["grade", "--lab", "2", "--submission", str(folder), "--out", str(out),
                     "--no-hidden", "--no-unit-tests", "--size", "96x54", "--count-size",
                     "48x27", "--scenes", "mixed_10", "--timing-scenes", "mixed_10",
                     "--rounds", "1", "--reruns", "0", "--warmup", "0"])
        got[name] = (code, json.loads((out / "report.json").read_text()),
                     capsys.readouterr().out)
    code, rep, text = got["starter"]
    assert code == 0 and rep["work"]["count"] == 1 and rep["points"]["work"] == 0.0
    assert "call   *" in rep["work"]["calls"][0] and "1 call left in the march" in text
    assert "answers: 0/" in text
    code, rep, text = got["reference"]
    assert code == 0 and rep["work"]["count"] == 0
    assert rep["points"]["work"] == rep["max_points"]["work"] > 0
