"""Stage 7's pictures: culling skips work, never a pixel.

Every scene is rendered by stage 7, by its starting point stage 6 and by the baseline
(stage 1); stage 7 must be within the `culled` tier of grader/tolerances.toml against stage
6 (at most 0.5% of pixels with |dR| + |dG| + |dB| > 5) and within the standard tier against
the baseline (1%), with no NaN or infinity. The scenes: the paper's, the committed ones,
the stress scenes, scenes generated afresh for this run (their seeds are printed), and
degenerate tiles: a 1x1 image, widths and heights that are no multiple of the tile, a
camera inside a shape, a light inside a shape, and thousands of shapes.

Stage 7's lists are exact (a step searches its slice's list and finds the nearest
distance that stage 6 finds), so its pictures are stage 6's bytes; the last test checks
that on the committed scenes, as the lesson's strongest claim.
"""

from __future__ import annotations

import json
import os
import random
import tomllib
from pathlib import Path

import numpy as np
import pytest

from grader import compare, imageio
from renderkit import (BUILD, COMMITTED_SCENES, PAPER_SCENES, REPO, Renderer, json_line,
                       run_render, skip_unless_runs_here)
from scenes import generate

STAGES = ("solution1", "solution6", "solution7")
RULES = tomllib.loads((REPO / "grader" / "tolerances.toml").read_text())["picture"]
STRESS = sorted((REPO / "scenes" / "stress").glob("*.json"))
PAPER = sorted(PAPER_SCENES.glob("*.json")) if PAPER_SCENES.is_dir() else []

# a fresh draw each run, printed so that a failure can be replayed (LAB7_SEED=...)
SEED = int(os.environ.get("LAB7_SEED") or random.SystemRandom().randrange(1, 2**31))


def renderers() -> dict[str, Renderer]:
    if not (REPO / "solutions" / "lab7").is_dir():
        pytest.skip("no solutions/lab7 here (a student handout)")
    found = {name: Renderer(name, BUILD / name / "render") for name in STAGES}
    missing = [r.name for r in found.values() if not r.path.is_file()]
    if "solution7" in missing:
        skip_unless_runs_here(7)
    if missing:
        pytest.fail(f"not built: {missing}; run `make solutions` (or `make test`)")
    return found


def render(r: Renderer, scene: Path, size: tuple[int, int], out: Path) -> np.ndarray:
    info = json_line(run_render(r, scene, "-W", str(size[0]), "-H", str(size[1]), "-o", out))
    assert info["nonfinite"] == 0, f"{r.name}: {info['nonfinite']} non-finite pixels"
    image = imageio.read_pfm(out)
    assert compare.nonfinite_count(image) == 0, f"{r.name}: NaN or Inf in {out.name}"
    return compare.to_u8(image)


def check(scene: Path, size: tuple[int, int], tmp_path: Path) -> bool:
    """Stage 7 against stage 6 (culled tier) and stage 1 (standard tier, or as far as
    stage 6 itself is where it is farther: the far-translated stress scenes lose float
    precision at every stage); True if the same bytes as stage 6."""
    got = {r.name: render(r, scene, size, tmp_path / f"{r.name}.pfm")
           for r in renderers().values()}
    for against, tier in (("solution6", "culled"), ("solution1", "standard")):
        rule = dict(RULES[tier])
        if against == "solution1":
            stage6, _, _ = compare.pixel_rule(got[against], got["solution6"], rule["threshold"])
            rule["max_bad_fraction"] = max(rule["max_bad_fraction"], stage6)
        fraction, count, first = compare.pixel_rule(got[against], got["solution7"],
                                                    rule["threshold"])
        assert fraction <= rule["max_bad_fraction"], (
            f"{scene.name} at {size[0]}x{size[1]}: stage 7 has {count} pixels "
            f"({100 * fraction:.2f}%) over the rule against {against} ({tier} tier allows "
            f"{100 * rule['max_bad_fraction']:g}%); first at {first}")
    return bool(np.array_equal(got["solution6"], got["solution7"]))


def stress_size(path: Path) -> tuple[int, int]:
    """The size the stress suite renders a stress scene at (small ones only)."""
    from bench import stress_cases
    case = next((c for c in stress_cases.CASES if c.name == path.stem), None)
    return case.size if case and case.size[0] * case.size[1] <= 200 * 120 else (97, 55)


@pytest.mark.parametrize("scene", PAPER, ids=[p.stem for p in PAPER])
def test_paper_scene(scene: Path, tmp_path: Path) -> None:
    check(scene, (160, 90), tmp_path)


@pytest.mark.parametrize("scene", COMMITTED_SCENES, ids=[p.stem for p in COMMITTED_SCENES])
def test_committed_scene(scene: Path, tmp_path: Path) -> None:
    check(scene, (160, 90), tmp_path)


@pytest.mark.parametrize("scene", STRESS, ids=[p.stem for p in STRESS])
def test_stress_scene(scene: Path, tmp_path: Path) -> None:
    check(scene, stress_size(scene), tmp_path)


@pytest.mark.parametrize("draw", range(4))
def test_unseen_scene(draw: int, tmp_path: Path) -> None:
    """Scenes no one has rendered before: mixed ones of 20 to 250 objects, and one kind."""
    rng = random.Random(SEED + draw)
    if draw % 2:
        kind = rng.choice(generate.KINDS)
        scene = generate.single_kind_scene(kind, rng.randrange(10, 80), rng.randrange(2**31))
    else:
        scene = generate.mixed_scene(rng.randrange(20, 251), rng.randrange(2**31))
    path = generate.write_scene(scene, tmp_path / "unseen.json")
    print(f"unseen scene {draw}: LAB7_SEED={SEED}")
    check(path, (128, 72), tmp_path)


def _with(scene: dict, **changes) -> dict:
    out = json.loads(json.dumps(scene))
    out.update(changes)
    return out


def degenerate_cases() -> list[tuple[str, dict, tuple[int, int]]]:
    base = generate.mixed_scene(50, 7)
    sphere = next(o for o in base["objects"] if o["kind"] == "sphere")
    box = next(o for o in base["objects"] if o["kind"] == "box")
    inside_sphere = _with(base, camera={**base["camera"], "position": sphere["position"]})
    inside_box = _with(base, camera={**base["camera"], "position": box["position"]})
    light_inside = _with(base, pointlight={**base["pointlight"], "position": box["position"]})
    lights = _with(base, pointlight=[base["pointlight"], {"position": sphere["position"],
                                                          "emission": {"x": 50, "y": 80,
                                                                       "z": 20}}])
    many = generate.mixed_scene(3000, 3000)
    return [("1x1", base, (1, 1)), ("17x9", base, (17, 9)), ("33x1", base, (33, 1)),
            ("1x35", base, (1, 35)), ("camera_inside_a_sphere", inside_sphere, (67, 37)),
            ("camera_inside_a_box", inside_box, (67, 37)),
            ("light_inside_a_box", light_inside, (67, 37)),
            ("a_light_inside_a_sphere_and_one_above", lights, (67, 37)),
            ("3000_shapes", many, (64, 36))]


@pytest.mark.parametrize("name,scene,size", degenerate_cases(),
                         ids=[c[0] for c in degenerate_cases()])
def test_degenerate_tile(name: str, scene: dict, size: tuple[int, int],
                         tmp_path: Path) -> None:
    check(generate.write_scene(scene, tmp_path / f"{name}.json"), size, tmp_path)


def test_stage7_renders_the_bytes_of_stage6(tmp_path: Path) -> None:
    """Exact lists change no step, so no pixel: the same bytes as stage 6."""
    r = renderers()
    for scene in COMMITTED_SCENES:
        images = []
        for name in ("solution6", "solution7"):
            out = tmp_path / f"{name}-{scene.stem}.ppm"
            json_line(run_render(r[name], scene, "-W", "203", "-H", "117", "-o", out))
            images.append(out.read_bytes())
        assert images[0] == images[1], f"{scene.name}: stage 7 renders other bytes than stage 6"
