"""The renderer's command line on bad input, for every renderer.

Each bad run must exit 2 (command line) or 1 (scene or output), without a crash signal,
print exactly one line on stderr, "render: ...", that names the file or option and the
field, print nothing on stdout, and leave no output file and no temporary file behind.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from renderkit import SMALL_SCENE, Renderer, json_line, run_render

SMALL = ["-W", "16", "-H", "9"]


def _bad_scene(tmp: Path, edit) -> Path:
    """SMALL_SCENE with `edit` applied to its parsed JSON, written into tmp."""
    scene = json.loads(SMALL_SCENE.read_text())
    edit(scene)
    path = tmp / "edited.json"
    path.write_text(json.dumps(scene))
    return path


def _set(path: list, value):
    def edit(scene):
        node = scene
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return edit


# id: (arguments, expected exit status, words the stderr line must hold). In arguments,
# "SCENE" is a good scene, "OUT" the output folder (empty, and must stay empty).
CLI_CASES = {
    "width-0": (["SCENE", "-W", "0"], 2, ["--width", '"0"']),
    "width-negative": (["SCENE", "-W", "-1"], 2, ["--width", '"-1"']),
    "width-12abc": (["SCENE", "--width", "12abc"], 2, ["--width", '"12abc"']),
    "width-99999": (["SCENE", "-W", "99999"], 2, ["--width", '"99999"']),
    "width-empty": (["SCENE", "-W", ""], 2, ["--width"]),
    "width-missing": (["SCENE", "-W"], 2, ["--width"]),
    "height-0": (["SCENE", "-H", "0"], 2, ["--height", '"0"']),
    "height-negative": (["SCENE", "--height", "-1"], 2, ["--height", '"-1"']),
    "height-12abc": (["SCENE", "-H", "12abc"], 2, ["--height", '"12abc"']),
    "height-99999": (["SCENE", "-H", "99999"], 2, ["--height", '"99999"']),
    "height-missing": (["SCENE", "-H"], 2, ["--height"]),
    "unknown-option": (["SCENE", "--frobnicate"], 2, ["--frobnicate"]),
    "no-scene": (SMALL, 2, ["scene"]),
    "two-scenes": (["SCENE", "second.json"], 2, ["second.json"]),
    "aov-unknown": (["SCENE", "--aov", "albedo"], 2, ["--aov", '"albedo"']),
    "aov-missing": (["SCENE", "--aov"], 2, ["--aov"]),
    "output-png": (["SCENE", "-o", "OUT/image.png"], 2, ["--output", "image.png"]),
    "output-no-extension": (["SCENE", "-o", "OUT/image"], 2, ["--output", "image"]),
    "output-missing": (["SCENE", "-o"], 2, ["--output"]),
    "threads-0": (["SCENE", "--threads", "0"], 2, ["--threads", '"0"']),
    "threads-negative": (["SCENE", "--threads", "-2"], 2, ["--threads", '"-2"']),
    "threads-2x": (["SCENE", "--threads", "2x"], 2, ["--threads", '"2x"']),
    "threads-5000": (["SCENE", "--threads", "5000"], 2, ["--threads", '"5000"']),
    "threads-missing": (["SCENE", "--threads"], 2, ["--threads"]),
}

# id: (arguments, words) for runs that must exit 1; "BAD" is the scene made by `scene`.
SCENE_CASES = {
    "scene-missing": (lambda tmp: tmp / "missing.json", ["missing.json", "file"]),
    "scene-directory": (lambda tmp: tmp, ["file"]),
    "scene-empty": (lambda tmp: _write(tmp / "empty.json", ""), ["empty.json", "file"]),
    "scene-malformed": (lambda tmp: _write(tmp / "malformed.json", '{"camera": '),
                        ["malformed.json", "JSON"]),
    "scene-top-level-array": (lambda tmp: _write(tmp / "array.json", "[]"),
                              ["array.json", "JSON"]),
    "scene-fov-200": (lambda tmp: _bad_scene(tmp, _set(["camera", "fov"], 200)),
                      ["edited.json", "camera.fov"]),
    "scene-negative-extent": (
        lambda tmp: _bad_scene(tmp, _set(["objects", 1, "params", "extents", "x"], -1)),
        ["edited.json", "objects[1].params.extents.x"]),
    "scene-unknown-kind": (
        lambda tmp: _bad_scene(tmp, _set(["objects", 2, "kind"], "cylinder")),
        ["edited.json", "objects[2].kind", "cylinder"]),
    "scene-no-objects": (
        lambda tmp: _bad_scene(tmp, lambda s: s.pop("objects")), ["edited.json", "objects"]),
}


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _check_failure(result, status: int, words: list[str], out: Path, cwd: Path,
                   before: list[str]) -> None:
    rc = result.returncode
    assert 0 < rc < 128, f"exit status {rc}: a crash or a signal, stderr: {result.stderr!r}"
    assert rc == status, f"exit status {rc}, expected {status}; stderr: {result.stderr!r}"
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and result.stderr.endswith("\n"), (
        f"expected exactly one line on stderr, got {result.stderr!r}")
    line = lines[0]
    assert line.startswith("render: "), f"stderr line {line!r} does not start with 'render: '"
    for word in words:
        assert word in line, f"stderr line {line!r} does not name {word!r}"
    assert result.stdout == "", f"stdout should be empty on failure, got {result.stdout!r}"
    assert _listing(out) == [], f"files left in the output folder: {_listing(out)}"
    assert _listing(cwd) == before, "the run created files in its working folder"


@pytest.mark.parametrize("case", list(CLI_CASES), ids=list(CLI_CASES))
def test_bad_command_line(renderer: Renderer, case: str, tmp_path: Path) -> None:
    args, status, words = CLI_CASES[case]
    out = tmp_path / "out"
    out.mkdir()
    argv = [str(SMALL_SCENE) if a == "SCENE" else a.replace("OUT", str(out)) for a in args]
    before = _listing(tmp_path)
    result = run_render(renderer, *argv, cwd=tmp_path, timeout=60)
    _check_failure(result, status, words, out, tmp_path, before)


@pytest.mark.parametrize("case", list(SCENE_CASES), ids=list(SCENE_CASES))
def test_bad_scene(renderer: Renderer, case: str, tmp_path: Path) -> None:
    make, words = SCENE_CASES[case]
    scene = make(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    before = _listing(tmp_path)
    result = run_render(renderer, scene, *SMALL, "-o", out / "image.ppm", cwd=tmp_path,
                        timeout=60)
    _check_failure(result, 1, words, out, tmp_path, before)
    assert result.stderr.startswith(f"render: {scene}: "), (
        f"the stderr line should start with the scene's path: {result.stderr!r}")


@pytest.mark.parametrize("ext", ["ppm", "pfm"])
def test_output_in_a_missing_folder(renderer: Renderer, ext: str, tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    target = out / "no" / "such" / f"image.{ext}"
    before = _listing(tmp_path)
    result = run_render(renderer, SMALL_SCENE, *SMALL, "-o", target, cwd=tmp_path, timeout=60)
    _check_failure(result, 1, [str(target), "output"], out, tmp_path, before)


def test_output_over_a_directory(renderer: Renderer, tmp_path: Path) -> None:
    """An output path that is a folder ending in .ppm: the rename fails, nothing is left."""
    out = tmp_path / "out"
    out.mkdir()
    target = out / "folder.ppm"
    target.mkdir()
    result = run_render(renderer, SMALL_SCENE, *SMALL, "-o", target, cwd=tmp_path, timeout=60)
    assert 0 < result.returncode < 128 and result.returncode == 1, result.stderr
    assert len(result.stderr.splitlines()) == 1 and str(target) in result.stderr
    assert _listing(out) == ["folder.ppm"], f"left behind: {_listing(out)}"


def test_good_run_writes_one_file(renderer: Renderer, tmp_path: Path) -> None:
    """The positive control of the tests above: a good run leaves exactly its image."""
    out = tmp_path / "out"
    out.mkdir()
    result = run_render(renderer, SMALL_SCENE, *SMALL, "-o", out / "image.ppm", cwd=tmp_path,
                        timeout=60)
    json_line(result)
    assert result.stderr == ""
    assert _listing(out) == ["image.ppm"]
    assert os.stat(out / "image.ppm").st_mode & 0o044 == 0o044, "the image is not readable"


def test_help(renderer: Renderer) -> None:
    result = run_render(renderer, "--help", timeout=60)
    assert result.returncode == 0
    assert "usage" in result.stdout and result.stderr == ""


def test_threads_option(renderer: Renderer) -> None:
    """--threads N is accepted by every stage: a threaded stage (8 on; lab N's starter is
    stage N - 1) reports N threads, every other stage renders on one and reports 1;
    without it a threaded stage uses every CPU the process may use."""
    stage = int(renderer.name.lstrip("solutionlab")) - renderer.name.startswith("lab")
    threaded = stage >= 8
    for n in (1, 3):
        info = json_line(run_render(renderer, SMALL_SCENE, *SMALL, "--threads", str(n),
                                    timeout=60))
        assert info["threads"] == (n if threaded else 1), info
    info = json_line(run_render(renderer, SMALL_SCENE, *SMALL, timeout=60))
    assert info["threads"] == (len(os.sched_getaffinity(0)) if threaded else 1), info
