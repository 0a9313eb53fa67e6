"""The student package of lab N: build/handout/labN.tar.gz, one folder sphere-labN/.

It holds the checkout's files (those git tracks, or all but build outputs) minus:
solutions/ (all of it), labs/labM, tests/labM and slides/decks/labM.md for M > N,
grader/hidden.toml (the hidden scenes' seeds), grader/tests/ and .ci/. It adds labs/labN
when the checkout has none (stage N-1's solution, which is what the starter is),
grader/starter/labN/ (a pristine copy of the starter: the speed baseline of `make grade`,
with the lab's written questions, ANSWERS.md, which labs/labN holds for the student too),
the paper scenes the grade uses (scenes/paper/), and grader/refs/ with the reference
pictures of the public scenes at the grading size, rendered by solution 1. The grader runs
there unchanged: it takes references from grader/refs/ and speed and work targets from
tolerances.toml.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tarfile
import tempfile
from dataclasses import replace
from pathlib import Path

from grader import answers, build, refs
from grader.config import PACKAGE, Layout, Rules
from grader.scenes import copy_paper_scenes, public_scenes

SKIP_TOP = {".git", "build", ".venv", "node_modules", ".ci", ".pytest_cache"}


def _listed(layout: Layout) -> list[str]:
    """The checkout's files: git's view when it is a repository, else a walk."""
    run = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard",
                          "-z"], cwd=layout.root, capture_output=True, check=False)
    if run.returncode == 0 and run.stdout:
        return [n for n in run.stdout.decode().split("\0") if n]
    return [str(p.relative_to(layout.root)) for p in layout.root.rglob("*")
            if p.is_file() and p.relative_to(layout.root).parts[0] not in SKIP_TOP]


def excluded(name: str, lab: int) -> bool:
    """Whether a checkout file stays out of lab `lab`'s handout."""
    parts = Path(name).parts
    if not parts or parts[0] in SKIP_TOP or "__pycache__" in parts:
        return True
    if parts[0] == "solutions" or name == "grader/hidden.toml":
        return True
    if parts[:2] in (("grader", "tests"), ("grader", "refs"), ("grader", "starter")):
        return True
    if len(parts) > 1 and parts[0] in ("labs", "tests"):
        match = re.fullmatch(r"lab(\d+)", parts[1])
        if match and int(match.group(1)) > lab:
            return True
    if parts[:2] == ("slides", "decks"):  # the lectures of later labs
        match = re.fullmatch(r"lab(\d+)\.md", parts[-1])
        if match and int(match.group(1)) > lab:
            return True
    return False


def stage(layout: Layout, rules: Rules, lab: int, dest: Path,
          size: tuple[int, int] | None = None, scenes: list[str] | None = None,
          count_size: tuple[int, int] | None = None) -> Path:
    """Lay the handout out in dest; returns dest. size, scenes: of the shipped references;
    count_size: the size of the work runs, whose pictures are checked too (every scene is
    shipped at that size as well: any of them may be timed, --timing-scenes)."""
    root = layout.root
    for name in _listed(layout):
        if excluded(name, lab) or not (root / name).is_file():
            continue
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / name, target)
    if not (dest / "grader" / "__main__.py").is_file():  # grading another checkout
        shutil.copytree(PACKAGE, dest / "grader", dirs_exist_ok=True,
                        ignore=shutil.ignore_patterns("__pycache__", "tests", "refs", "starter",
                                                      "hidden.toml"))
    for name in ("requirements.txt", "pyproject.toml"):
        if not (dest / name).is_file() and (PACKAGE.parent / name).is_file():
            shutil.copy2(PACKAGE.parent / name, dest / name)
    starter = layout.starter_dir(lab)
    if starter is None:
        raise FileNotFoundError(f"lab {lab} has no starter")
    pristine = dest / "grader" / "starter" / f"lab{lab}"
    pristine.mkdir(parents=True)
    for path in build.read_sources(starter):
        shutil.copy2(starter / path, pristine / path)
    questions = layout.student_dir(lab) / answers.FILE
    if questions.is_file():
        shutil.copy2(questions, pristine / answers.FILE)
    if not (dest / "labs" / f"lab{lab}").is_dir():
        shutil.copytree(pristine, dest / "labs" / f"lab{lab}")
    chosen = public_scenes(layout, rules, scenes, size=size)
    copy_paper_scenes(layout, list(rules.public), dest)
    baseline_dir = layout.baseline_dir()
    if baseline_dir is None:
        raise FileNotFoundError("solutions/lab1 is needed to render the references")
    baseline = build.trusted(layout, layout.cache, "solutions/lab1", "solution1",
                             baseline_dir)
    width, height = count_size or rules.count_size
    chosen += [replace(s, width=width, height=height) for s in chosen]
    for scene in chosen:  # shipped references must be right as well
        picture = refs.cached_picture(layout.cache, baseline.key, baseline.render, scene)
        refs.check_baseline(layout, layout.cache, scene, picture, rules.tiers["tight"])
    refs.write_shipped(dest / "grader" / "refs", chosen, baseline.key, baseline.render)
    return dest


def package(layout: Layout, rules: Rules, lab: int, output: Path | None = None,
            size: tuple[int, int] | None = None, scenes: list[str] | None = None,
            count_size: tuple[int, int] | None = None) -> Path:
    """Write build/handout/labN.tar.gz (or output); returns its path."""
    output = output or layout.build / "handout" / f"lab{lab}.tar.gz"
    output.parent.mkdir(parents=True, exist_ok=True)
    top = f"sphere-lab{lab}"
    with tempfile.TemporaryDirectory() as tmp:
        folder = stage(layout, rules, lab, Path(tmp) / top, size, scenes, count_size)
        partial = output.with_name(f".{output.name}.tmp")
        with tarfile.open(partial, "w:gz") as archive:
            archive.add(folder, arcname=top)
        partial.replace(output)
    return output
