"""Pictures and outputs of every renderer.

- The paper's scenes at 480x270 against the published renderer's images
  (../shared/paper-scenes/reference/NAME_480.ppm): at most 1% of the pixels may have
  |dR| + |dG| + |dB| > 5 (grader.compare.pixel_rule, the published rule).
- Float output (PFM) of the shaded image and of every AOV holds no NaN or Inf, and the
  AOVs agree with each other (ids are -1 or object indices, misses have depth 100, ...).
- Two runs give the same bytes; the JSON line reports a real render.
- Every committed scene (scenes/*.json) renders without a non-finite pixel.
- Skipped work changes no byte: stage 4 renders stage 3's bytes, and the stages with a
  knob that turns a skip off (-DNO_STEP_BOUND, -DSHAPES_IN_FILE_ORDER) render the same
  bytes with it.

The paper renders are started together, as many at a time as there are cores, the first
time one of them is needed, so the whole file takes well under a minute on two cores.
"""

from __future__ import annotations

import os
import subprocess
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from bench.common import params_defaults
from grader import compare, imageio
from renderkit import (BUILD, COMMITTED_SCENES, PAPER_SCENES, REFERENCES, RENDERER_NAMES,
                       REPO, SMALL_SCENE, Renderer, json_line, renderer_for, run_render,
                       scene_object_count)

PAPER = sorted(PAPER_SCENES.glob("*.json")) if PAPER_SCENES.is_dir() else []
PAPER_IDS = [p.stem for p in PAPER] or ["absent"]
PAPER_W, PAPER_H = 480, 270
SMALL_W, SMALL_H = 160, 90
AOVS = ["shaded", "depth", "normal", "id", "steps"]
PARAMS = params_defaults(REPO / "common" / "params.h")
MAX_DISTANCE = PARAMS["MAX_DISTANCE"]  # the depth of a miss
MAX_STEPS = PARAMS["MAX_STEPS"]        # the step cap of a march


def _small(renderer: Renderer, scene: Path, out: Path, *extra: str):
    return run_render(renderer, scene, "-W", str(SMALL_W), "-H", str(SMALL_H), "-o", out,
                      *extra)


@pytest.fixture(scope="module")
def small_ppm(tmp_path_factory: pytest.TempPathFactory):
    """The bytes of a renderer's small PPM of a scene, rendered once per module: the byte
    tests below compare one build against several others on the same scenes."""
    folder = tmp_path_factory.mktemp("small")
    done: dict[tuple[str, Path], bytes] = {}

    def get(renderer: Renderer, scene: Path) -> bytes:
        if (renderer.name, scene) not in done:
            out = folder / f"{renderer.name}-{scene.stem}.ppm"
            json_line(_small(renderer, scene, out))
            done[(renderer.name, scene)] = out.read_bytes()
        return done[(renderer.name, scene)]

    return get


# ---- the paper scenes against the published renderer ----

@pytest.fixture(scope="session")
def paper_renders(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory):
    """{(renderer name, scene): Future of (CompletedProcess, image path)} for every
    paper-scene test this session runs, all submitted at once."""
    wanted = []
    for item in request.session.items:
        params = getattr(getattr(item, "callspec", None), "params", {})
        if item.originalname == "test_paper_scene_matches_reference" and "scene" in params:
            wanted.append((params["renderer"], params["scene"]))
    folder = tmp_path_factory.mktemp("paper")
    scenes = {p.stem: p for p in PAPER}
    pool = ThreadPoolExecutor(max_workers=os.cpu_count() or 2)
    futures: dict[tuple[str, str], Future] = {}

    def render(name: str, scene: str):
        out = folder / f"{name}-{scene}.ppm"
        result = run_render(renderer_for(name), scenes[scene], "-W", str(PAPER_W), "-H",
                            str(PAPER_H), "-o", out)
        return result, out

    for name, scene in sorted(set(wanted), key=lambda pair: pair[0] != "solution1"):
        if scene in scenes and (BUILD / name / "render").is_file():
            futures[(name, scene)] = pool.submit(render, name, scene)
    yield futures
    pool.shutdown(cancel_futures=True)


@pytest.mark.parametrize("scene", PAPER_IDS)
def test_paper_scene_matches_reference(renderer: Renderer, scene: str, paper_renders) -> None:
    if not PAPER:
        pytest.skip(f"paper scenes not found: {PAPER_SCENES} is absent (they live beside "
                    "the repository, in ../shared/paper-scenes, not in it)")
    reference = REFERENCES / f"{scene}_{PAPER_W}.ppm"
    if not reference.is_file():
        pytest.skip(f"no reference image for {scene}: {reference} is absent")
    result, out = paper_renders[(renderer.name, scene)].result()
    info = json_line(result)
    assert info["nonfinite"] == 0, f"{info['nonfinite']} pixels are NaN or infinite"
    ref, img = imageio.read_ppm(reference), imageio.read_ppm(out)
    fraction, count, first = compare.pixel_rule(ref, img)
    assert fraction <= compare.MAX_BAD_FRACTION, (
        f"{renderer} on {scene}: {count} pixels ({100 * fraction:.3f}%) differ by more than "
        f"{compare.DEFAULT_THRESHOLD} (|dR|+|dG|+|dB|), allowed "
        f"{100 * compare.MAX_BAD_FRACTION:g}%; first at ({first.x}, {first.y}): expected "
        f"{first.expected}, got {first.got}")


# ---- float outputs ----

def test_float_outputs_are_finite_and_agree(renderer: Renderer, tmp_path: Path) -> None:
    objects = scene_object_count(SMALL_SCENE)
    img = {}
    for aov in AOVS:
        out = tmp_path / f"{aov}.pfm"
        info = json_line(_small(renderer, SMALL_SCENE, out, "--aov", aov))
        assert info["nonfinite"] == 0, f"--aov {aov}: the JSON line counts non-finite pixels"
        img[aov] = imageio.read_pfm(out)
        assert img[aov].shape == (SMALL_H, SMALL_W, 3), f"--aov {aov}: {img[aov].shape}"
        bad = compare.nonfinite_count(img[aov])
        assert bad == 0, f"--aov {aov}: {bad} pixels are NaN or infinite"
    for aov in ("depth", "id", "steps"):
        channels = img[aov]
        assert np.array_equal(channels[..., 0], channels[..., 1]) and np.array_equal(
            channels[..., 0], channels[..., 2]), f"--aov {aov}: the channels differ"
    ids, depth, steps = img["id"][..., 0], img["depth"][..., 0], img["steps"][..., 0]
    assert np.array_equal(ids, np.round(ids)), "--aov id: values that are not integers"
    wrong = sorted(set(ids[(ids < -1) | (ids >= objects)].tolist()))
    assert not wrong, f"--aov id: values {wrong[:10]} are neither -1 nor an index < {objects}"
    hit = ids >= 0
    assert hit.any(), "nothing was hit"
    assert np.all(depth[~hit] == MAX_DISTANCE), "a miss whose depth is not MAX_DISTANCE"
    assert np.all((depth[hit] > 0) & (depth[hit] < MAX_DISTANCE)), "a hit outside (0, 100)"
    length = np.linalg.norm(img["normal"].astype(np.float64), axis=2)
    assert np.all(np.abs(length[hit] - 1) < 1e-3), "a hit whose normal is not unit length"
    assert np.all(img["normal"][~hit] == 0), "a miss with a normal"
    # a ray with nothing it could reach takes no step (stage 7 culls it); a hit takes one
    assert np.array_equal(steps, np.round(steps)) and np.all(
        (steps >= 0) & (steps <= MAX_STEPS)), "--aov steps: values outside 0..MAX_STEPS"
    assert np.all(steps[hit] >= 1), "--aov steps: a hit that took no step"
    shaded = img["shaded"]
    assert np.all(shaded >= 0), "negative radiance"
    assert np.all(shaded[~hit] == 0), "a miss that is not black"
    # the 8-bit image is the float image encoded (within one step of rounding)
    ppm = tmp_path / "shaded.ppm"
    json_line(_small(renderer, SMALL_SCENE, ppm))
    diff = np.abs(imageio.read_ppm(ppm).astype(int) - compare.to_u8(shaded).astype(int))
    assert diff.max() <= 1, f"PPM and PFM of one render differ by {diff.max()} somewhere"


def test_two_runs_give_the_same_bytes(renderer: Renderer, tmp_path: Path) -> None:
    for ext in ("pfm", "ppm"):
        first, second = tmp_path / f"a.{ext}", tmp_path / f"b.{ext}"
        json_line(_small(renderer, SMALL_SCENE, first))
        json_line(_small(renderer, SMALL_SCENE, second))
        assert first.read_bytes() == second.read_bytes(), f"two {ext} renders differ"


def test_json_line_reports_the_render(renderer: Renderer) -> None:
    info = json_line(run_render(renderer, SMALL_SCENE, "-W", str(SMALL_W), "-H", str(SMALL_H)))
    for key in ("stage", "scene", "objects", "width", "height", "precision", "threads",
                "seconds", "cpu_seconds", "cycles", "hits", "primary_steps", "nonfinite"):
        assert key in info, f"the JSON line has no {key!r}: {info}"
    pixels = SMALL_W * SMALL_H
    assert info["stage"] == renderer.name, "the JSON line names another build"
    assert info["scene"] == str(SMALL_SCENE)
    assert (info["width"], info["height"]) == (SMALL_W, SMALL_H)
    assert info["objects"] == scene_object_count(SMALL_SCENE)
    assert info["precision"] == "float"
    assert info["seconds"] > 0 and info["cycles"] > 0, f"no time measured: {info}"
    # CPU time of the render alone: never more than its wall time per thread, plus the
    # clocks' granularity; a stage on one thread reports 1 whatever --threads says
    assert 1 <= info["threads"] <= max(1, len(os.sched_getaffinity(0))), f"threads: {info}"
    assert 0 < info["cpu_seconds"] <= info["threads"] * info["seconds"] + 2e-3, (
        f"CPU time: {info}")
    assert 0 < info["hits"] <= pixels, f"hits {info['hits']} of {pixels} pixels"
    assert info["primary_steps"] >= info["hits"], "fewer primary steps than hits"
    assert info["nonfinite"] == 0


@pytest.mark.parametrize("scene", COMMITTED_SCENES, ids=[p.stem for p in COMMITTED_SCENES])
def test_committed_scene_renders_finite(renderer: Renderer, scene: Path, tmp_path: Path) -> None:
    out = tmp_path / "image.pfm"
    info = json_line(_small(renderer, scene, out))
    assert info["nonfinite"] == 0, f"{info['nonfinite']} non-finite pixels"
    assert info["hits"] > 0, "nothing was hit"
    bad = compare.nonfinite_count(imageio.read_pfm(out))
    assert bad == 0, f"{bad} pixels of the PFM are NaN or infinite"


# ---- skipped work never changes a byte ----

# Knobs that turn a stage's skipping off (-D...), and the stages that have them: the step
# bound (common/step_bound.h, stages 4 and up) and stage 6's order of shapes in blocks.
# Early termination only skips shapes that cannot be nearest, so with and without it the
# pictures must be the same bytes, as must stage 4's and stage 3's.
SKIP_KNOBS = [(stage, knob) for stage, knob in [
    ("solution4", "NO_STEP_BOUND"), ("solution5", "NO_STEP_BOUND"),
    ("solution6", "NO_STEP_BOUND"), ("solution6", "SHAPES_IN_FILE_ORDER"),
    ("solution7", "NO_STEP_BOUND")]
    if stage in RENDERER_NAMES]
SKIP_SCENES = [REPO / "scenes" / "mixed_90.json", REPO / "scenes" / "tori_50.json"] + (
    [PAPER_SCENES / "all.json"] if (PAPER_SCENES / "all.json").is_file() else [])


@pytest.fixture(scope="module")
def knob_build(tmp_path_factory: pytest.TempPathFactory):
    root = tmp_path_factory.mktemp("knobs")

    def build(stage: str, knob: str) -> Renderer:
        folder = root / knob
        result = subprocess.run(["make", "-s", stage, f"BUILD={folder}",
                                 f"EXTRA_CFLAGS=-D{knob}"], cwd=REPO, text=True,
                                capture_output=True, timeout=300, check=False)
        assert result.returncode == 0, f"make {stage} -D{knob} failed: {result.stderr}"
        return Renderer(f"{stage}-{knob}", folder / stage / "render")

    return build


@pytest.mark.parametrize("stage,knob", SKIP_KNOBS, ids=[f"{s}-{k}" for s, k in SKIP_KNOBS])
def test_skipping_work_changes_no_byte(knob_build, small_ppm, stage: str, knob: str) -> None:
    without = knob_build(stage, knob)
    for scene in SKIP_SCENES:
        assert small_ppm(renderer_for(stage), scene) == small_ppm(without, scene), (
            f"{stage} with -D{knob} renders {scene.name} differently: skipping work "
            "changed the picture")


def test_stage4_renders_the_bytes_of_stage3(small_ppm) -> None:
    for scene in COMMITTED_SCENES + PAPER:
        ppm = {stage: small_ppm(renderer_for(stage), scene)
               for stage in ("solution3", "solution4")}
        assert ppm["solution3"] == ppm["solution4"], (
            f"{scene.name}: stage 4 (enclosing spheres, step bound) differs from stage 3")
