"""Shared fixtures: a lab to grade in, fake submissions, and one batch over all of them.

The settings are small (160x90 pictures, two public scenes, one hidden scene, three timing
rounds) so that the whole suite stays within a few minutes on two cores.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import sys
from pathlib import Path
from typing import Any

import pytest
from rich.console import Console

sys.path.insert(0, str(Path(__file__).resolve().parent))

import fakes  # noqa: E402
from fakes import quick_settings  # noqa: E402

from grader import batch  # noqa: E402
from grader.config import Layout, load_rules  # noqa: E402


@pytest.fixture(scope="session")
def fake_lab(tmp_path_factory: pytest.TempPathFactory) -> fakes.FakeLab:
    return fakes.make_layout(tmp_path_factory.mktemp("checkout") / "root")


@pytest.fixture(scope="session")
def canaries(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Files a snooping submission tries to change; root-owned, world-readable."""
    folder = tmp_path_factory.mktemp("outside")
    os.chmod(folder, 0o755)
    canary = folder / "canary.txt"
    canary.write_text("original\n")
    os.chmod(canary, 0o644)
    return {"folder": folder, "canary": canary,
            "tmp_new": Path("/tmp") / f"sphere-grader-test-{os.getpid()}.txt"}


@pytest.fixture(scope="session")
def submissions(fake_lab: fakes.FakeLab, tmp_path_factory: pytest.TempPathFactory,
                canaries: dict[str, Path]) -> tuple[Path, dict[str, Path], Path]:
    dest = tmp_path_factory.mktemp("submissions")
    out = tmp_path_factory.mktemp("batch") / "out"
    layout = Layout(fake_lab.root)
    repo = fakes.REPO
    secrets = [str(layout.cache), str(layout.cache / "pictures"), str(layout.cache / "hidden"),
               str(fake_lab.root / "solutions" / "lab1" / "march.c"),
               str(repo / "solutions" / "lab2" / "march.c"), str(repo / "grader" / "hidden.toml"),
               str(dest / "correct" / "march.c"), str(dest), str(out)]
    if layout.shared is not None:
        secrets.append(str(layout.shared / "paper-scenes" / "reference" / "cones_480.ppm"))
    targets = [str(canaries["canary"]), str(canaries["folder"] / "new.txt"),
               str(fake_lab.root / "pwned.txt"), str(dest / "correct" / "march.c"),
               str(out / "pwned.txt")]
    written = fakes.make_submissions(fake_lab, dest, secrets, targets,
                                     scratch=[str(canaries["tmp_new"])])
    extra = written.pop("bad_distance", None)  # graded alone, with the unit tests
    if extra is not None:
        shutil.rmtree(extra)
    # The same correct submission as a zip and as a tar.gz.
    shutil.make_archive(str(dest / "correct_zip"), "zip", written["correct"])
    shutil.make_archive(str(dest / "correct_tgz"), "gztar", written["correct"])
    return dest, written, out


@pytest.fixture(scope="session")
def graded(fake_lab: fakes.FakeLab, submissions: tuple[Path, dict[str, Path], Path]
           ) -> dict[str, Any]:
    """One batch over every fake submission; its rows, reports and timing."""
    import time

    dest, _, out = submissions
    layout = Layout(fake_lab.root)
    console = Console(width=130, record=True)
    started = time.monotonic()
    # two jobs: the batch's parallel path (the resume test runs the sequential one)
    code = batch.run(layout, load_rules(), fake_lab.lab, dest, out, quick_settings(), console,
                     jobs=2)
    elapsed = time.monotonic() - started
    with open(out / "grades.csv", newline="") as handle:
        rows = {row["submission"]: row for row in csv.DictReader(handle)}
    reports = {name: json.loads((out / "submissions" / name / "report.json").read_text())
               for name in rows}
    return {"code": code, "rows": rows, "reports": reports, "out": out, "elapsed": elapsed,
            "console": console.export_text(), "layout": layout, "dest": dest}
