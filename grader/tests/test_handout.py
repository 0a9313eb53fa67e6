"""The student handout: what it leaves out, what it adds, and grading inside it."""

from __future__ import annotations

import json
import subprocess
import sys
import tarfile
from pathlib import Path

import fakes
from fakes import quick_args

from grader import handout
from grader.config import Layout, load_rules


def test_handout_contents_and_grading_in_it(fake_lab: fakes.FakeLab, tmp_path: Path) -> None:
    layout = Layout(fake_lab.root)
    rules = load_rules()
    lab = fake_lab.lab
    archive = handout.package(layout, rules, lab, tmp_path / "handout.tar.gz",
                              size=(160, 90), scenes=["mixed_10", "mixed_50"],
                              count_size=(64, 36))
    top = f"sphere-lab{lab}"
    with tarfile.open(archive) as tar:
        names = tar.getnames()
        tar.extractall(tmp_path / "x")
    rel = {n.removeprefix(top + "/") for n in names if n.startswith(top + "/")}
    assert not any(n.startswith("solutions") for n in rel)
    assert "grader/hidden.toml" not in rel and not any(n.startswith("grader/tests") for n in rel)
    assert not any(n.startswith(f"labs/lab{lab + 1}") for n in rel)
    assert "grader/refs/manifest.json" in rel and f"labs/lab{lab}/render.c" in rel
    assert f"grader/starter/lab{lab}/render.c" in rel and "grader/tolerances.toml" in rel
    if (fake_lab.root / "labs" / f"lab{lab}" / "ANSWERS.md").is_file():  # the questions
        assert {f"labs/lab{lab}/ANSWERS.md", f"grader/starter/lab{lab}/ANSWERS.md"} <= rel

    root = tmp_path / "x" / top
    sub = fakes.make_submissions(fake_lab, tmp_path / "subs", only={"correct"})["correct"]
    out = tmp_path / "report"
    run = subprocess.run([sys.executable, "-m", "grader", "grade", "--lab", str(lab),
                          "--submission", str(sub), "--out", str(out), "--no-unit-tests",
                          *quick_args()], cwd=root, capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    rep = json.loads((out / "report.json").read_text())
    assert rep["status"] in ("OK", "SLOW")
    assert rep["scenes"][0]["reference"] == "shipped reference"
    assert rep["speed"]["target_from"] == "table"
    assert rep["environment"]["tolerances"]["sha256"] == rules.sha256

    missing = subprocess.run([sys.executable, "-m", "grader", "grade", "--lab", str(lab),
                              "--submission", str(sub), "--out", str(out), "--size", "48x27",
                              "--no-unit-tests", "--scenes", "mixed_10"], cwd=root,
                             capture_output=True, text=True, timeout=600)
    assert missing.returncode == 2 and "no reference picture" in missing.stdout
