"""Reference pictures, and pictures of trusted builds, cached by scene content and size.

The baseline (solution 1) defines every scene's picture. Where its sources are here (the
instructor's checkout), the grader renders the reference itself and caches it under
build/grade/cache/pictures/<build>/; a handout ships them instead (grader/refs/, with a
manifest keyed by scene hash and size); the paper's published 480x270 pictures are the last
resort for a paper scene at that size. The starter's own pictures (the tight tier) are always
rendered here, by the trusted starter build.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np

from grader import imageio
from grader.config import Layout
from grader.scenes import Scene

MANIFEST = "manifest.json"


class MissingReference(Exception):
    """No reference picture can be had for a scene at a size."""


def render_trusted(render: Path, scene: Scene, out: Path, timeout: float = 600) -> None:
    """Render a scene with a trusted build into out (a .ppm)."""
    tmp = out.with_name(f".{out.name}.tmp.ppm")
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
