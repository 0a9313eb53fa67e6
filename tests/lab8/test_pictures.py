"""Stage 8's pictures: threads change no byte.

Stage 8 renders every committed scene and a fresh random one on 1, 2, 3 and 7 threads at
sizes that are no multiple of the tile (16), through the command line; every picture
(8-bit and float, and the id and steps AOVs) must be the bytes of stage 7's, its starting
point, and the JSON line must say how many threads ran. Its counting build counts what
stage 7's counts.
"""

from __future__ import annotations

import random
from pathlib import Path

import pytest

from renderkit import (BUILD, COMMITTED_SCENES, REPO, Renderer, json_line, run_render,
                       skip_unless_runs_here)
from scenes import generate

THREADS = (1, 2, 3, 7)
SIZES = ((203, 117), (17, 9), (1, 35))


def renderer(name: str) -> Renderer:
    if not (REPO / "solutions" / "lab8").is_dir():
        pytest.skip("no solutions/lab8 here (a student handout)")
    skip_unless_runs_here(8)  # and stage 7, which it compares with: both need AVX2
    path = BUILD / name / "render"
    if not path.is_file() and name.endswith("-count"):
        # make test builds the solutions, not their counting builds: this test makes them
        from bench.common import Build, build
        path = build(Build(int(name[len("solution"):-len("-count")]), BUILD, count=True))
    if not path.is_file():
        pytest.fail(f"{path} not built; run `make solutions` (or `make test`)")
    return Renderer(name, path)


def picture(r: Renderer, scene: Path, size: tuple[int, int], out: Path, *args: str) -> bytes:
    info = json_line(run_render(r, scene, "-W", str(size[0]), "-H", str(size[1]), "-o", out,
                                *args))
    assert info["nonfinite"] == 0
    return out.read_bytes()


def expect_stage7_bytes(scene: Path, tmp_path: Path) -> None:
    s7, s8 = renderer("solution7"), renderer("solution8")
    for size in SIZES:
        for ext, aov in (("ppm", "shaded"), ("pfm", "shaded"), ("pfm", "id"),
                         ("pfm", "steps")):
            want = picture(s7, scene, size, tmp_path / f"s7.{ext}", "--aov", aov)
            for n in THREADS:
                out = tmp_path / f"s8-{n}.{ext}"
                info = json_line(run_render(s8, scene, "-W", str(size[0]), "-H", str(size[1]),
                                            "-o", out, "--aov", aov, "--threads", str(n)))
                assert info["threads"] == n, info
                assert out.read_bytes() == want, (
                    f"{scene.name} {size[0]}x{size[1]} --aov {aov} .{ext}: stage 8 on {n} "
                    "threads renders other bytes than stage 7")


@pytest.mark.parametrize("scene", COMMITTED_SCENES, ids=[p.stem for p in COMMITTED_SCENES])
def test_stage8_renders_stage7_s_bytes_on_any_number_of_threads(scene: Path,
                                                                tmp_path: Path) -> None:
    expect_stage7_bytes(scene, tmp_path)


def test_a_scene_never_rendered_before(tmp_path: Path) -> None:
    seed = random.SystemRandom().randrange(1, 2**31)
    print(f"mixed scene of 120 objects, seed {seed}")
    path = generate.write_scene(generate.mixed_scene(120, seed), tmp_path / "fresh.json")
    expect_stage7_bytes(path, tmp_path)


def test_the_counting_build_counts_what_stage7_counts() -> None:
    scene = REPO / "scenes" / "mixed_50.json"
    lines = [json_line(run_render(renderer(name), scene, "-W", "97", "-H", "55",
                                  "--threads", "3"))
             for name in ("solution7-count", "solution8-count")]
    assert lines[1]["threads"] == 1, "a counting build renders on one thread"
    assert lines[0]["flops"] == lines[1]["flops"] and lines[0]["work"] == lines[1]["work"]
