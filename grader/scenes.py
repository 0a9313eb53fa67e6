"""The scenes a lab is graded on: public ones by name, hidden ones drawn from seeds.

Public scenes are named in tolerances.toml: `paper/NAME` is the paper's scene NAME.json
(../shared/paper-scenes, or scenes/paper in a handout), any other name scenes/NAME.json.
Hidden scenes come from grader/hidden.toml: scenes/generate.py draws the objects from a seed,
then the grader gives the scene its own camera; they are written into the private cache.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from grader import imageio
from grader.config import HIDDEN, Layout, Rules, sha256_file


@dataclass(frozen=True)
class Scene:
    """One scene at one size; `key` names its reference picture (content hash and size)."""

    name: str
    path: Path
    width: int
    height: int
    timing: bool
    hidden: bool = False
    seed: int | None = None

    @property
    def size(self) -> str:
        return f"{self.width}x{self.height}"

    @cached_property
    def digest(self) -> str:
        """SHA-256 of the scene file, read once: `key` names every cached picture by it."""
        return sha256_file(self.path)

    @property
    def key(self) -> str:
        return f"{self.digest[:20]}_{self.size}"

    @property
    def label(self) -> str:
        return f"{self.name} {self.size}"


def resolve(layout: Layout, name: str) -> Path:
    """The file of a public scene name; FileNotFoundError when it is not here."""
    if name.startswith("paper/"):
        paper = layout.paper_dir()
        if paper is None:
            raise FileNotFoundError(f"{name}: no paper scenes (../shared/paper-scenes)")
        path = paper / f"{name.removeprefix('paper/')}.json"
    else:
        path = layout.root / "scenes" / f"{name}.json"
    if not path.is_file():
        raise FileNotFoundError(f"scene {name}: {path} does not exist")
    return path


def public_scenes(layout: Layout, rules: Rules, names: list[str] | None = None,
                  timing: list[str] | None = None, size: tuple[int, int] | None = None
                  ) -> list[Scene]:
    """The public scenes (default: the rules' list), skipping paper scenes that are absent."""
    chosen = list(rules.public if names is None else names)
    timed = set(rules.timing_scenes if timing is None else timing)
    width, height = size or rules.size
    scenes = []
    for name in chosen:
        if name.startswith("paper/") and layout.paper_dir() is None:
            continue
        scenes.append(Scene(name, resolve(layout, name), width, height, name in timed))
    return scenes


def copy_paper_scenes(layout: Layout, names: list[str], dest: Path) -> None:
    """Copy the paper scenes among `names` (paper/NAME) into dest/scenes/paper/NAME.json."""
    paper = [name for name in names if name.startswith("paper/")]
    if not paper or layout.paper_dir() is None:
        return
    (dest / "scenes" / "paper").mkdir(parents=True, exist_ok=True)
    for name in paper:
        shutil.copy2(resolve(layout, name), dest / "scenes" / "paper")


def hidden_spec(path: Path = HIDDEN) -> dict[str, Any]:
    return tomllib.loads(path.read_text()) if path.is_file() else {"scene": []}


def _vec(values: list[float]) -> dict[str, float]:
    return {"x": float(values[0]), "y": float(values[1]), "z": float(values[2])}


def hidden_scenes(layout: Layout, out_dir: Path, spec_path: Path = HIDDEN,
                  limit: int | None = None) -> list[Scene]:
    """Generate the hidden scenes of spec_path into out_dir (kept when already there)."""
    spec = hidden_spec(spec_path)
    generator = layout.root / "scenes" / "generate.py"
    scenes = []
    for entry in spec.get("scene", [])[:limit]:
        target = out_dir / f"{entry['name']}.json"
        if not target.is_file():
            result = subprocess.run(
                [sys.executable, str(generator), *entry["generator"], "--seed",
                 str(entry["seed"])], capture_output=True, text=True, check=False)
            if result.returncode != 0:
                raise RuntimeError(f"scenes/generate.py failed for {entry['name']}: "
                                   f"{result.stderr.strip()}")
            scene = json.loads(result.stdout)
            camera = entry.get("camera", {})
            if camera:
                scene["camera"] = {"fov": camera.get("fov", 30),
                                   "position": _vec(camera.get("position", [0, 0, 0])),
                                   "rotation": _vec(camera.get("rotation", [0, 0, 0]))}
            imageio.atomic_write_bytes(target, (json.dumps(scene, indent=4) + "\n").encode())
        width, height = entry["size"]
        scenes.append(Scene(entry["name"], target, int(width), int(height),
                            bool(entry.get("timing", False)), True, int(entry["seed"])))
    return scenes


def seeds(scenes: list[Scene], spec_path: Path = HIDDEN) -> dict[str, Any]:
    """What a report records about the scenes: hidden seeds and the spec's hash."""
    info: dict[str, Any] = {s.label: {"sha256": s.digest, **({"seed": s.seed}
                                                              if s.seed is not None else {})}
                            for s in scenes}
    if any(s.hidden for s in scenes) and spec_path.is_file():
        info["hidden_spec_sha256"] = sha256_file(spec_path)
    return info
