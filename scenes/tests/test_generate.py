"""Tests of scenes/generate.py: determinism, distributions, and the paper's file format."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from scenes import generate

REPO = Path(__file__).resolve().parents[2]
SCENES = REPO / "scenes"
SHARED = REPO.parent / "shared"
PAPER_SCENES = SHARED / "paper-scenes"
needs_paper_scenes = pytest.mark.skipif(
    not (PAPER_SCENES / "all.json").is_file(),
    reason=f"paper scenes not found at {PAPER_SCENES} (shared/ sits beside the repository)")

COMMITTED = ("mixed_10", "mixed_50", "mixed_90", "boxes_50", "cones_50", "octahedra_50",
             "spheres_50", "tori_50")


def objects_of(scene: dict, kind: str) -> list[dict]:
    return [o for o in scene["objects"] if o["kind"] == kind]


def key_shape(value):
    """The structure of a JSON value with the numbers left out: keys, lengths, types."""
    if isinstance(value, dict):
        return {key: key_shape(item) for key, item in value.items()}
    if isinstance(value, list):
        return [key_shape(item) for item in value]
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return "number"
    return type(value).__name__


def test_same_seed_gives_the_same_bytes() -> None:
    first = generate.scene_to_json(generate.mixed_scene(55, seed=7))
    second = generate.scene_to_json(generate.mixed_scene(55, seed=7))
    assert first == second


def test_different_seeds_give_different_scenes() -> None:
    a = generate.mixed_scene(10, seed=1)
    b = generate.mixed_scene(10, seed=2)
    assert a["objects"][0] == b["objects"][0]  # the plane is fixed
    assert a["objects"][1:] != b["objects"][1:]


def test_seeded_values_do_not_drift() -> None:
    # Pinned numbers: a change of draw order or of numpy's stream shows up here first.
    box = generate.mixed_scene(5, seed=370)["objects"][1]
    expected_x = float(np.random.default_rng(370).uniform(-8.0, 8.0))
    assert box["kind"] == "box"
    assert box["position"]["x"] == expected_x


def test_committed_scenes_are_what_the_generator_writes() -> None:
    scenes = generate.sweep_scenes(max_mixed=90)
    assert tuple(scenes) == COMMITTED
    for name, scene in scenes.items():
        path = SCENES / f"{name}.json"
        assert path.read_text(encoding="ascii") == generate.scene_to_json(scene), (
            f"{path} is stale: regenerate it with "
            f"`python scenes/generate.py sweep --out-dir scenes --max-mixed 90`")


def test_sweep_covers_the_paper_sizes_with_fixed_seeds() -> None:
    scenes = generate.sweep_scenes()
    assert [n for n in generate.MIXED_SWEEP_SIZES] == [10, 50, 90, 130, 170, 210, 250, 290,
                                                       330, 370]
    assert sorted(scenes) == sorted([f"mixed_{n}" for n in generate.MIXED_SWEEP_SIZES]
                                    + ["boxes_50", "cones_50", "octahedra_50", "spheres_50",
                                       "tori_50"])
    assert scenes["mixed_370"] == generate.mixed_scene(370, seed=370)
    assert scenes["tori_50"] == generate.single_kind_scene("torus", 50, seed=5)
    assert len(scenes["mixed_370"]["objects"]) == 371


@pytest.mark.parametrize("n, expected", [
    (0, [0, 0, 0, 0, 0]),
    (10, [2, 2, 2, 2, 2]),
    (370, [74, 74, 74, 74, 74]),
    (13, [3, 3, 3, 2, 2]),  # remainder goes to the first kinds: box, sphere, cone
    (4, [1, 1, 1, 1, 0]),
])
def test_mixed_counts_split_evenly_with_remainder_to_the_first_kinds(n: int,
                                                                    expected: list) -> None:
    counts = generate.mixed_counts(n)
    assert [counts[kind] for kind in generate.KINDS] == expected
    scene = generate.mixed_scene(n, seed=0)
    seen = Counter(o["kind"] for o in scene["objects"])
    assert seen["plane"] == 1
    assert all(seen[kind] == counts[kind] for kind in generate.KINDS)


def test_every_scene_holds_the_paper_plane_camera_and_light() -> None:
    for scene in (generate.mixed_scene(10, 3), generate.single_kind_scene("cone", 4, 3)):
        assert scene["objects"][0] == {
            "kind": "plane", "position": {"x": 0, "y": 0, "z": 0},
            "rotation": {"x": 0, "y": 0, "z": 0}, "reflection": 0, "shininess": 15,
            "color": {"x": 1, "y": 1, "z": 1},
            "params": {"normal": {"x": 0, "y": 1, "z": 0}, "displacement": -3}}
        assert len(objects_of(scene, "plane")) == 1
        assert scene["camera"] == {"fov": 30, "position": {"x": 0, "y": 0, "z": 0},
                                   "rotation": {"x": 0, "y": 0, "z": 0}}
        assert scene["pointlight"] == {"position": {"x": 0, "y": 100, "z": 0},
                                       "emission": {"x": 200, "y": 200, "z": 200}}


def test_single_kind_scene_holds_only_that_kind() -> None:
    for name in ("sphere", "spheres", "tori", "octahedron"):
        kind = generate.normalize_kind(name)
        scene = generate.single_kind_scene(name, 12, seed=9)
        assert Counter(o["kind"] for o in scene["objects"]) == {"plane": 1, kind: 12}
    with pytest.raises(ValueError, match="unknown kind"):
        generate.single_kind_scene("cube", 3, seed=0)


def check_range(values: list[float], low: float, high: float, what: str) -> None:
    """All values in [low, high), spread over the whole range, mean near the middle."""
    array = np.asarray(values)
    span = high - low
    assert array.min() >= low and array.max() < high, what
    assert array.min() < low + 0.02 * span and array.max() > high - 0.02 * span, what
    # Mean of n uniform draws: standard deviation span / sqrt(12 n); allow five of them.
    tolerance = 5 * span / np.sqrt(12 * len(array))
    assert abs(array.mean() - (low + high) / 2) < tolerance, what


@pytest.fixture(scope="module")
def large_mixed() -> dict:
    return generate.mixed_scene(5000, seed=12345)


def test_positions_rotations_and_colours_follow_the_paper(large_mixed: dict) -> None:
    objects = large_mixed["objects"][1:]
    assert len(objects) == 5000
    for axis, (low, high) in zip("xyz", [(-8, 8), (-3, 3), (12.5, 17.5)]):
        check_range([o["position"][axis] for o in objects], low, high, f"position {axis}")
        check_range([o["rotation"][axis] for o in objects], 0, 30, f"rotation {axis}")
        check_range([o["color"][axis] for o in objects], 0, 1, f"colour {axis}")
    check_range([o["reflection"] for o in objects], 0, 1, "reflection")
    assert {o["shininess"] for o in objects} == {15}


def test_sizes_follow_the_paper_and_stay_positive(large_mixed: dict) -> None:
    minimum = generate.MIN_SIZE
    boxes = objects_of(large_mixed, "box")
    for axis in "xyz":
        check_range([b["params"]["extents"][axis] for b in boxes], minimum, 1,
                    f"box extent {axis}")
    check_range([s["params"]["radius"] for s in objects_of(large_mixed, "sphere")],
                minimum, 0.75, "sphere radius")
    cones = objects_of(large_mixed, "cone")
    for index, what in enumerate(("r1", "r2", "h")):
        check_range([c["params"][index] for c in cones], minimum, 1, f"cone {what}")
    tori = objects_of(large_mixed, "torus")
    check_range([t["params"]["r2"] for t in tori], minimum, 1, "torus r2")
    check_range([t["params"]["r1"] - t["params"]["r2"] for t in tori], 0, 1, "torus r1 - r2")
    check_range([o["params"]["s"] for o in objects_of(large_mixed, "octahedron")],
                minimum, 1, "octahedron s")


def test_tiny_draws_are_raised_to_the_minimum_size() -> None:
    class TinyRng:
        def uniform(self, low: float, high: float) -> float:
            return low  # the smallest value a draw can give

    for kind in generate.KINDS:
        params = generate.random_object(TinyRng(), kind)["params"]  # type: ignore[arg-type]
        sizes = params if isinstance(params, list) else [
            v for value in params.values()
            for v in (value.values() if isinstance(value, dict) else [value])]
        assert min(sizes) == generate.MIN_SIZE, kind


def test_cone_params_are_a_bare_array_of_three() -> None:
    cone = objects_of(generate.single_kind_scene("cone", 1, seed=4), "cone")[0]
    assert isinstance(cone["params"], list) and len(cone["params"]) == 3


@needs_paper_scenes
@pytest.mark.parametrize("kind", ["plane", *generate.KINDS])
def test_objects_have_the_structure_of_the_paper_scenes(kind: str) -> None:
    paper = json.loads((PAPER_SCENES / "all.json").read_text())
    ours = generate.mixed_scene(5, seed=0)
    assert list(ours) == list(paper)
    assert key_shape(ours["camera"]) == key_shape(paper["camera"])
    assert key_shape(ours["pointlight"]) == key_shape(paper["pointlight"])
    paper_object = objects_of(paper, kind)[0]
    our_object = objects_of(ours, kind)[0]
    assert list(our_object) == list(paper_object)  # same keys in the same order
    assert key_shape(our_object) == key_shape(paper_object)


@needs_paper_scenes
def test_constants_match_the_paper_scenes() -> None:
    paper = json.loads((PAPER_SCENES / "all.json").read_text())
    ours = generate.mixed_scene(5, seed=0)
    assert ours["camera"] == paper["camera"]
    assert ours["pointlight"] == paper["pointlight"]
    assert objects_of(ours, "plane") == objects_of(paper, "plane")
    assert [o["kind"] for o in paper["objects"]][:2] == ["plane", "box"]


@needs_paper_scenes
@pytest.mark.parametrize("name", ["all", "boxes", "cones", "octahedra", "spheres", "tori"])
def test_text_layout_matches_the_paper_benchmark_files(name: str) -> None:
    # Re-serialising a paper scene gives its exact text (bar the final newline), so the
    # layout is the same. scene0.json is left out: it was written by hand with 2 spaces.
    paper_text = (PAPER_SCENES / f"{name}.json").read_text()
    paper = json.loads(paper_text)
    assert generate.scene_to_json(paper).rstrip("\n") == paper_text.rstrip("\n")


def test_write_scene_is_atomic_and_leaves_no_temporary_file(tmp_path: Path,
                                                            monkeypatch) -> None:
    target = tmp_path / "nested" / "scene.json"
    generate.write_scene(generate.mixed_scene(5, seed=1), target)
    assert [p.name for p in target.parent.iterdir()] == ["scene.json"]
    assert json.loads(target.read_text()) == generate.mixed_scene(5, seed=1)

    def failing_replace(src: str, dst: str) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(generate.os, "replace", failing_replace)
    with pytest.raises(OSError, match="disk full"):
        generate.write_scene(generate.mixed_scene(5, seed=2), target)
    assert [p.name for p in target.parent.iterdir()] == ["scene.json"]
    assert json.loads(target.read_text()) == generate.mixed_scene(5, seed=1)


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCENES / "generate.py"), *args],
                          capture_output=True, text=True, cwd=REPO, check=False)


def test_cli_writes_the_same_scene_as_the_functions(tmp_path: Path) -> None:
    out = tmp_path / "m.json"
    done = run_cli("mixed", "15", "--seed", "370", "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert out.read_text() == generate.scene_to_json(generate.mixed_scene(15, 370))
    done = run_cli("sphere", "3", "--seed", "1")
    assert done.returncode == 0, done.stderr
    assert done.stdout == generate.scene_to_json(generate.single_kind_scene("sphere", 3, 1))


def test_cli_sweep_writes_every_scene(tmp_path: Path) -> None:
    done = run_cli("sweep", "--out-dir", str(tmp_path), "--max-mixed", "50")
    assert done.returncode == 0, done.stderr
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(["mixed_10.json", "mixed_50.json", "boxes_50.json", "cones_50.json",
                            "octahedra_50.json", "spheres_50.json", "tori_50.json"])


@pytest.mark.parametrize("args, message", [
    (("cube", "3"), "unknown kind"),
    (("mixed",), "needs the number of objects"),
    (("sweep",), "needs --out-dir"),
    (("mixed", "-5"), "must not be negative"),
])
def test_cli_rejects_bad_arguments(args: tuple, message: str) -> None:
    done = run_cli(*args)
    assert done.returncode == 2
    assert message in done.stderr
