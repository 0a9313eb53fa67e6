"""Gradescope: the autograder archive, and the run that writes results/results.json.

`package` writes build/gradescope/labN.zip holding setup.sh (Debian packages, a virtual
environment, the reference pictures), run_autograder, and repo/: the harness, the scenes, the
grader, the lab's starter and the solutions it needs (baseline, stage N, and stage 2 for the
double-precision check of the baseline). Gradescope unpacks it into /autograder/source.
`autograde` grades /autograder/submission with public and hidden scenes and writes
/autograder/results/results.json in Gradescope's format: a test per public scene, one per
hidden scene (shown after the due date), the unit tests, speed and work, each with its
points, and a leaderboard of speedups. SPHERE_AUTOGRADER_ROOT (or --autograder-root)
replaces /autograder, for a local run with a fake layout.

Gradescope runs the autograder as root in Docker, without CAP_SYS_ADMIN: no namespaces. So
before any student code runs, the autograder makes its own folders (the source with the
solutions and hidden scene seeds, the submission, the results) root-only (0700), probes what
the sandbox really has, and names every protection it lacks in the results' output.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
import zipfile
from pathlib import Path
from typing import Any

from rich.console import Console

from grader import extract, refs, sandbox
from grader import report as reports
from grader.batch import NOT_ROOT, hidden_paths
from grader.config import PACKAGE, Layout, Rules
from grader.grade import Session, Settings, environment, shadowing_names
from grader.scenes import copy_paper_scenes

SETUP = """#!/usr/bin/env bash
# Gradescope runs this once, as root, when it builds the autograder image.
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
apt-get update
apt-get install -y --no-install-recommends build-essential pkg-config libcjson-dev \\
    libcriterion-dev binutils libseccomp2 python3 python3-venv
python3 -m venv /autograder/venv
/autograder/venv/bin/pip install -r /autograder/source/repo/requirements.txt
cd /autograder/source/repo
/autograder/venv/bin/python -m grader refs --lab {lab} --hidden
"""

RUN = """#!/usr/bin/env bash
# Gradescope runs this for every submission; it writes $ROOT/results/results.json.
ROOT="${{SPHERE_AUTOGRADER_ROOT:-/autograder}}"
PY="${{SPHERE_AUTOGRADER_PYTHON:-$ROOT/venv/bin/python}}"
cd "$ROOT/source/repo" || exit 1
exec "$PY" -m grader autograde --lab {lab} --autograder-root "$ROOT" "$@"
"""

REPO_PARTS = ("Makefile", "requirements.txt", "pyproject.toml", "common", "mk", "tests",
              "scenes", "grader")


def _copy_repo(layout: Layout, lab: int, dest: Path, public: list[str]) -> None:
    root = layout.root
    dest.mkdir(parents=True, exist_ok=True)
    for part in REPO_PARTS:
        src = root / part
        if part == "grader" or not src.exists():  # the grader that runs this, always
            src = PACKAGE if part == "grader" else PACKAGE.parent / part
        if src.is_dir():
            shutil.copytree(src, dest / part, ignore=shutil.ignore_patterns(
                "__pycache__", ".pytest_cache", "refs", "starter"))
        elif src.is_file():
            shutil.copy2(src, dest / part)
    shutil.rmtree(dest / "grader" / "tests", ignore_errors=True)
    starter = layout.starter_dir(lab)
    if starter is None:
        raise FileNotFoundError(f"lab {lab} has no starter")
    shutil.copytree(starter, dest / "labs" / f"lab{lab}")
    # the baseline, the lab's solution, and the double-precision reference's stage
    for folder in {layout.baseline_dir(), layout.solution_dir(lab),
                   layout.solution_dir(refs.DOUBLE_STAGE)}:
        if folder is not None:
            shutil.copytree(folder, dest / "solutions" / folder.name)
    copy_paper_scenes(layout, public, dest)


def package(layout: Layout, rules: Rules, lab: int, output: Path | None = None) -> Path:
    """Write the autograder zip; returns its path."""
    output = output or layout.build / "gradescope" / f"lab{lab}.zip"
    output.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        stage = Path(tmp)
        _copy_repo(layout, lab, stage / "repo", list(rules.public))
        (stage / "setup.sh").write_text(SETUP.format(lab=lab))
        (stage / "run_autograder").write_text(RUN.format(lab=lab))
        partial = output.with_name(f".{output.name}.tmp")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
            for path in sorted(stage.rglob("*")):
                if path.is_file():
                    info = zipfile.ZipInfo.from_file(path, str(path.relative_to(stage)))
                    mode = 0o755 if path.name in ("setup.sh", "run_autograder") else 0o644
                    info.external_attr = (0o100000 | mode) << 16
                    info.compress_type = zipfile.ZIP_DEFLATED
                    archive.writestr(info, path.read_bytes())
        partial.replace(output)
    return output


def _test(name: str, score: float, max_score: float, passed: bool, output: str,
          visibility: str = "visible") -> dict[str, Any]:
    return {"name": name, "score": round(score, 3), "max_score": round(max_score, 3),
            "status": "passed" if passed else "failed", "output": output,
            "visibility": visibility}


def results(rep: dict[str, Any], elapsed: float, sandbox_lines: list[str] | None = None
            ) -> dict[str, Any]:
    """Gradescope's results.json for a grader report; the tests' scores add up to score.

    sandbox_lines: what the sandbox lacked here, shown after the status line."""
    points, maximum = rep["points"], rep["max_points"]
    checks = rep.get("checks", {"pictures": [0, 0], "unit_tests": [0, 0]})
    parts = 1 + (1 if checks["unit_tests"][1] else 0)
    scenes = rep["scenes"]
    n = max(1, checks["pictures"][1])
    per_scene = maximum["correctness"] / parts / n
    tests: list[dict[str, Any]] = []
    build = rep.get("build", {})
    tests.append(_test("Build and static checks", 0, 0, rep["status"] not in (
        "BUILD_FAIL", "INVALID"), "\n".join(rep["messages"][:5]) if rep["status"] in (
        "BUILD_FAIL", "INVALID") else f"built with: {build.get('flags', '')}"))
    hidden_count = 0
    for entry in scenes:
        passed = bool(entry.get("passed"))
        if entry.get("hidden"):
            hidden_count += 1
            name, visibility = f"Hidden scene {hidden_count}", "after_due_date"
        else:
            name, visibility = f"Picture: {entry['scene']} {entry['size']}", "visible"
        text = "matches the reference" if passed else entry.get("reason", "not run")
        tests.append(_test(name, per_scene if passed else 0, per_scene, passed, text,
                           visibility))
    missing = n - len(scenes)
    if missing > 0:
        tests.append(_test("Pictures not rendered", 0, per_scene * missing, False,
                           "the grade stopped before these scenes"))
    unit = checks["unit_tests"]
    if unit[1]:
        share = maximum["correctness"] / parts
        failed = rep["unit_tests"].get("failed", [])
        tests.append(_test(f"Unit tests ({unit[0]}/{unit[1]})", share * unit[0] / unit[1],
                           share, not failed, "\n".join(failed[:20]) or "all passed"))
    lab = checks.get("lab_tests", [0, 0])
    for m in rep.get("milestones") or []:  # a lab in milestones: its tests earn points
        tests.append(_test(f"Milestone {m['suite']}: {m['title']}", m["earned"], m["points"],
                           bool(m["earned"]), "\n".join(m["failed"][:20]) or "all passed"))
    if lab[1] and not rep.get("milestones"):
        failed = rep["unit_tests"].get("lesson", {}).get("failed", [])
        tests.append(_test(f"Lab tests ({lab[0]}/{lab[1]}): they gate speed and work", 0, 0,
                           not failed, "\n".join(failed[:20]) or "all passed"))
    lines = reports.summary_lines(rep)
    if maximum.get("speed"):
        tests.append(_test("Speed", points["speed"], maximum["speed"],
                           points["speed"] >= maximum["speed"] - 1e-9,
                           next((x for x in lines if x.startswith("speed")), "")))
    if maximum.get("work"):
        tests.append(_test("Work metric", points["work"], maximum["work"],
                           points["work"] >= maximum["work"] - 1e-9,
                           next((x for x in lines if x.startswith("work")), "")))
    speedup = (rep.get("speed") or {}).get("geomean_speedup") or 0.0
    output = "\n".join([f"{rep['status']}: {rep['score']:.1f} / {rep['max_score']:g}",
                        *(sandbox_lines or []), *lines, *(f"- {m}" for m in rep["messages"]
                                  if not m.startswith("hidden"))])
    return {"score": round(rep["score"], 3), "execution_time": int(elapsed),
            "output": output, "visibility": "visible", "stdout_visibility": "hidden",
            "tests": tests,
            "leaderboard": [{"name": "speedup", "value": round(float(speedup), 3),
                             "order": "desc"},
                            {"name": "score", "value": rep["score"], "order": "desc"}]}


def _root_only(root: Path, paths: list[Path]) -> None:
    """Make the autograder's own folders root-only: the sandbox user then cannot read the
    solutions, the hidden scenes' seeds or the results, even without a mount namespace.
    Only folders inside the autograder's root are changed (a local run from a checkout
    leaves the checkout as it is)."""
    top = root.resolve()
    for path in paths:
        path = path.resolve()
        if path != top and top not in path.parents:
            continue
        if path.is_dir() and not path.is_symlink() and path.stat().st_uid == 0:
            os.chmod(path, 0o700)


def protection_lines(missing: list[str]) -> list[str]:
    if not missing:
        return ["Sandbox: every protection is in place (namespaces, capped tmpfs, "
                "dedicated user)."]
    return ["Sandbox: these protections are missing here:", *(f"  - {m}" for m in missing)]


def autograde(layout: Layout, rules: Rules, lab: int, root: Path, settings: Settings,
              console: Console, allow_unsandboxed: bool = False) -> int:
    """Grade root/submission into root/results/results.json."""
    started = time.monotonic()
    out = root / "results"
    out.mkdir(parents=True, exist_ok=True)
    submission = root / "submission"
    try:
        if os.geteuid() != 0 and not allow_unsandboxed:
            raise PermissionError(NOT_ROOT)
        if os.geteuid() == 0:
            _root_only(root, [root / "source", layout.root, PACKAGE.parent, out, submission])
        sub = extract.load(submission, lab, shadowing_names(layout))
        sub.name = "submission"
        # what batch grading hides, the same way: the checkouts, ../shared, in and out
        with sandbox.acquire(hidden_paths(layout, out, submission)) as box:
            missing = box.missing()
            for line in protection_lines(missing):
                console.print(line, highlight=False, markup=False)
            session = Session(layout, rules, lab, settings, box, joint=True)
            try:
                session.prepare()
                rep = session.grade(sub, out / "details")
                rep["environment"] = environment(session)
            finally:
                session.close()
    except Exception as error:  # the student must still get a results.json
        failure = {"score": 0, "execution_time": int(time.monotonic() - started),
                   "output": f"The autograder failed: {error}. Please tell the staff.",
                   "visibility": "visible", "tests": []}
        reports.write_json(out / "results.json", failure)
        raise
    reports.write_json(out / "report.json", rep)
    reports.write_json(out / "results.json", results(rep, time.monotonic() - started,
                                                     protection_lines(missing)))
    reports.print_report(rep, console)
    return 0
