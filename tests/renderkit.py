"""What the renderer tests (test_cli.py, test_render.py) share: the renderers to test, the
scenes, and running them. conftest.py puts this folder on sys.path.

The renderers are every build/solutionN/render and build/labN/render (N >= 2; lab 1's
starter cannot render) that exists, under $BUILD when it is set. build/solution1/render
must exist: without it the tests fail and say to run make.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BUILD = Path(os.environ.get("BUILD") or REPO / "build")
if not BUILD.is_absolute():
    BUILD = REPO / BUILD
SHARED = REPO.parent / "shared"
PAPER_SCENES = SHARED / "paper-scenes"
REFERENCES = PAPER_SCENES / "reference"
COMMITTED_SCENES = sorted((REPO / "scenes").glob("*.json"))
SMALL_SCENE = REPO / "scenes" / "mixed_10.json"

REQUIRED = "solution1"
RENDER_TIMEOUT_S = 300


@dataclass(frozen=True)
class Renderer:
    name: str  # solution3, lab4
    path: Path

    def __str__(self) -> str:
        return self.name


def _build_names() -> list[str]:
    """solutionN and labN (N >= 2) with a render binary, solutions first, by stage."""
    found = []
    if BUILD.is_dir():
        for entry in BUILD.iterdir():
            m = re.fullmatch(r"(solution|lab)(\d+)", entry.name)
            if m and (entry / "render").is_file():
                if m.group(1) == "lab" and int(m.group(2)) < 2:
                    continue
                found.append((m.group(1) != "solution", int(m.group(2)), entry.name))
    names = [name for _, _, name in sorted(found)]
    if REQUIRED not in names:
        names.insert(0, REQUIRED)  # its test fails and says how to build it
    return names


RENDERER_NAMES = _build_names()


def renderer_for(name: str) -> Renderer:
    path = BUILD / name / "render"
    if not path.is_file():
        pytest.fail(f"{path} not found: build the renderers first with `make solutions labs` "
                    "(or run the whole suite with `make test`)", pytrace=False)
    return Renderer(name, path)


def skip_unless_runs_here(stage: int) -> None:
    """A skip where this CPU cannot run stage N (it needs AVX2): make builds it nowhere else."""
    from bench import common
    if not common.runs_here(stage):
        pytest.skip(f"stage {stage} needs a CPU with AVX2 and FMA")


def solution_render(stage: int) -> Path:
    """build/solutionN/render: a skip where this CPU cannot run stage N, otherwise a
    failure where it was not built (`make test` builds it)."""
    skip_unless_runs_here(stage)
    return renderer_for(f"solution{stage}").path


def run_render(renderer: Renderer, *args: str | os.PathLike[str], cwd: Path | None = None,
               timeout: float = RENDER_TIMEOUT_S) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(renderer.path), *map(str, args)], cwd=cwd, text=True,
                          capture_output=True, timeout=timeout, check=False)


def json_line(result: subprocess.CompletedProcess[str]) -> dict:
    """The one JSON line of a successful run; fails the test on anything else."""
    assert result.returncode == 0, (
        f"exit status {result.returncode}, stderr: {result.stderr.strip()}")
    lines = result.stdout.splitlines()
    assert len(lines) == 1, f"expected one line on stdout, got {len(lines)}: {result.stdout!r}"
    return json.loads(lines[0])


def scene_object_count(path: Path) -> int:
    return len(json.loads(path.read_text())["objects"])
