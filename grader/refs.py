"""Reference pictures, and pictures of trusted builds, cached by scene content and size.

The baseline (solution 1) defines every scene's picture. Where its sources are here (the
instructor's checkout), the grader renders the reference itself and caches it under
build/grade/cache/pictures/<build>/; a handout ships them instead (grader/refs/, with a
manifest keyed by scene hash and size); the paper's published 480x270 pictures are the last
resort for a paper scene at that size. The starter's own pictures (the tight tier) are always
rendered here, by the trusted starter build.

The baseline's picture must itself be right: check_baseline compares it with the
double-precision reference (stage 2 in double, analytic normals, as the stress suite's) and
refuses a scene where float is not enough for the baseline (one far from the origin, say).
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
import threading
from pathlib import Path
from typing import Any

import numpy as np

from grader import build, files, imageio
from grader.compare import compare
from grader.config import Layout, Tier
from grader.scenes import Scene

MANIFEST = "manifest.json"


# The double-precision reference: stage 2 (analytic normals) with PRECISION=double and a
# step cap of 100000, as bench/stress_cases.reference_build.
DOUBLE_STAGE = 2
DOUBLE_FLAGS = "-DMAX_STEPS=100000"


class MissingReference(Exception):
    """No reference picture can be had for a scene at a size."""


class BadBaseline(ValueError):
    """A scene whose baseline picture is not the double-precision one: not gradable."""


def render_trusted(render: Path, scene: Scene, out: Path, timeout: float = 600) -> None:
    """Render a scene with a trusted build into out (a .ppm). The temporary file is the
    process's own, so that two graders sharing a cache never collide."""
    tmp = out.with_name(f".{out.name}.{os.getpid()}.{threading.get_ident()}.tmp.ppm")
    run = subprocess.run([str(render), str(scene.path), "-W", str(scene.width), "-H",
                          str(scene.height), "-o", str(tmp)], capture_output=True, text=True,
                         timeout=timeout, check=False)
    if run.returncode != 0:
        raise RuntimeError(f"{render} failed on {scene.label}: {run.stderr.strip()}")
    tmp.replace(out)


def cached_picture(cache: Path, build_key: str, render: Path, scene: Scene) -> np.ndarray:
    """The picture of a trusted build for a scene, rendered once and kept."""
    folder = cache / "pictures" / build_key
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{scene.key}.ppm"
    if not path.is_file():
        render_trusted(render, scene, path)
    return imageio.read_ppm(path)


def _manifest(folder: Path) -> dict[str, dict[str, str]]:
    path = folder / MANIFEST
    if not path.is_file():
        return {}
    return dict(json.loads(path.read_text()).get("images", {}))


def reference(layout: Layout, scene: Scene, cache: Path,
              baseline: tuple[str, Path] | None) -> tuple[np.ndarray, str]:
    """The baseline picture of a scene and where it came from.

    baseline: (build key, render binary) of solution 1 when its sources are here.
    """
    if baseline is not None:
        key, render = baseline
        return cached_picture(cache, key, render, scene), f"rendered by solution1 ({key})"
    entry = _manifest(layout.handout_refs).get(scene.key)
    if entry is not None:
        return imageio.read_ppm(layout.handout_refs / entry["file"]), "shipped reference"
    published = layout.published_refs()
    paper = layout.paper_dir()
    if (published is not None and paper is not None and scene.path.parent == paper
            and (scene.width, scene.height) == (480, 270)):
        path = published / f"{scene.path.stem}_480.ppm"
        if path.is_file():
            return imageio.read_ppm(path), "published reference"
    raise MissingReference(f"no reference picture for {scene.label} "
                           "(no solutions/lab1 here and none shipped)")


def write_shipped(dest: Path, scenes: list[Scene], key: str, render: Path) -> None:
    """Render references for `scenes` into dest with a manifest (for a handout)."""
    dest.mkdir(parents=True, exist_ok=True)
    images: dict[str, dict[str, str]] = {}
    for scene in scenes:
        name = f"{scene.name.replace('/', '_')}_{scene.size}.ppm"
        render_trusted(render, scene, dest / name)
        images[scene.key] = {"file": name, "scene": scene.name, "size": scene.size}
    (dest / MANIFEST).write_text(json.dumps({"renderer": f"solution1 {key}",
                                             "images": images}, indent=2) + "\n")


def double_reference(layout: Layout, cache: Path) -> tuple[str, Path] | None:
    """(key, render) of the double-precision reference, built once into the cache (keyed by
    a hash of its sources); None where solutions/lab2 is not here."""
    source = layout.solution_dir(DOUBLE_STAGE)
    if source is None:
        return None
    inputs = [layout.root / "Makefile", *sorted((layout.root / "common").iterdir()),
              *sorted(source.glob("*.[ch]"))]
    key = "double-" + files.digest_files(inputs, f"{DOUBLE_FLAGS}|{build.compiler_version()}"
                                         )[:24]
    folder = cache / "builds" / key
    binary = Path(f"solution{DOUBLE_STAGE}-double") / "render"
    if not (folder / binary).is_file():
        # built aside and moved into place, so that two graders never share a half build
        (cache / "builds").mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{key}-", dir=cache / "builds"))
        try:
            run = subprocess.run(["make", "--no-print-directory", "-C", str(layout.root),
                                  f"solution{DOUBLE_STAGE}", "PRECISION=double",
                                  f"EXTRA_CFLAGS={DOUBLE_FLAGS}", f"BUILD={tmp}",
                                  f"CC={build.compiler()}"], capture_output=True, text=True,
                                 check=False)
            if run.returncode != 0 or not (tmp / binary).is_file():
                raise RuntimeError(f"building the double-precision reference failed:\n"
                                   f"{run.stdout[-2000:]}{run.stderr[-4000:]}")
            if not (folder / binary).is_file():
                if folder.exists():
                    files.remove_tree(folder)
                tmp.rename(folder)
        finally:
            if tmp.exists():
                files.remove_tree(tmp)
    return key, folder / binary


def check_baseline(layout: Layout, cache: Path, scene: Scene, baseline: np.ndarray,
                   tier: Tier) -> dict[str, Any] | None:
    """Refuse a scene (BadBaseline, one line naming the file and the fraction of bad pixels)
    whose baseline picture is not within `tier` of the double-precision reference's; the
    comparison, or None where there is no reference to check against (no solutions/lab2)."""
    double = double_reference(layout, cache)
    if double is None:
        return None
    result = compare(cached_picture(cache, *double, scene), baseline, tier.threshold,
                     tier.max_bad_fraction, with_flip=False)
    if not result["passed"]:
        bad = result["bad_fraction"]
        raise BadBaseline(
            f"{scene.path}: refused: at {scene.size} the baseline (solution 1) differs from "
            f"the double-precision reference (stage {DOUBLE_STAGE}, analytic normals) on "
            + (f"{100 * bad:.2f}% of the pixels (the {tier.name} tier allows "
               f"{100 * tier.max_bad_fraction:g}%)" if bad is not None else result["reason"])
            + ": float is not enough for the baseline here (a scene far from the origin?)")
    return result
