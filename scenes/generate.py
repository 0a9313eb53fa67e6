"""Generate seeded benchmark scenes in the course's JSON scene format.

usage:
  python scenes/generate.py mixed N [--seed S] [-o PATH]
  python scenes/generate.py KIND N [--seed S] [-o PATH]
  python scenes/generate.py sweep --out-dir DIR [--max-mixed N]

KIND is box, cone, octahedron, sphere or torus (the plural file names boxes, cones,
octahedra, spheres, tori are accepted too). Without -o the scene goes to standard output.

A mixed scene of N objects has N // 5 objects of each kind; when N is not a multiple of 5
the first N % 5 kinds in the order box, sphere, cone, torus, octahedron get one more. A
single-kind scene has N objects of one kind. Every scene also holds the ground plane
(normal (0, 1, 0), displacement -3), the camera at the origin with fov 30, and one light at
(0, 100, 0) with emission 200, as in the paper's scenes.

Each object draws, in this order: position x in [-8, 8), y in [-3, 3), z in [12.5, 17.5);
rotation x, y, z in [0, 30) degrees; reflection in [0, 1); colour r, g, b in [0, 1); then
its size: box extents x, y, z in [0, 1); sphere radius in [0, 0.75); cone r1, r2, h in
[0, 1); torus r2 in [0, 1) and r1 = r2 + [0, 1); octahedron s in [0, 1). Shininess is 15.
Sizes are raised to at least MIN_SIZE (0.001): the renderer rejects a size of zero, and an
object that small is already narrower than a pixel at 1920x1080.

Draws come from numpy.random.default_rng(seed), so a seed gives the same file, byte for
byte, on every machine. Objects are written grouped by kind, plane first, as in the
paper's all.json. `sweep` writes mixed_10 ... mixed_370 (step 40, seed = N) and the
single-kind scenes boxes_50 (seed 1), cones_50 (2), octahedra_50 (3), spheres_50 (4) and
tori_50 (5).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

KINDS = ("box", "sphere", "cone", "torus", "octahedron")  # the order of the paper's all.json
PLURALS = {"box": "boxes", "sphere": "spheres", "cone": "cones", "torus": "tori",
           "octahedron": "octahedra"}
MIN_SIZE = 1e-3  # smallest size written; the renderer rejects sizes of zero

POSITION_RANGE = ((-8.0, 8.0), (-3.0, 3.0), (12.5, 17.5))  # x, y, z
ROTATION_RANGE = (0.0, 30.0)  # degrees, each component
SHININESS = 15

MIXED_SWEEP_SIZES = tuple(range(10, 371, 40))  # 10, 50, ..., 370
SINGLE_KIND_SWEEP_SIZE = 50
SINGLE_KIND_SEEDS = {"box": 1, "cone": 2, "octahedron": 3, "sphere": 4, "torus": 5}

Scene = dict[str, Any]


def _vec(x: float, y: float, z: float) -> dict[str, float]:
    return {"x": x, "y": y, "z": z}


def _uniform(rng: np.random.Generator, low: float, high: float) -> float:
    return float(rng.uniform(low, high))


def _size(rng: np.random.Generator, high: float) -> float:
    return max(_uniform(rng, 0.0, high), MIN_SIZE)


def camera() -> dict[str, Any]:
    """The camera of the paper's scenes: at the origin, looking along +z, fov 30 degrees."""
    return {"fov": 30, "position": _vec(0, 0, 0), "rotation": _vec(0, 0, 0)}


def pointlight() -> dict[str, Any]:
    """The light of the paper's scenes: high above the objects, emission 200 per channel."""
    return {"position": _vec(0, 100, 0), "emission": _vec(200, 200, 200)}


def plane_object() -> dict[str, Any]:
    """The ground plane of the paper's scenes: y = -3, white, not reflective."""
    return {
        "kind": "plane", "position": _vec(0, 0, 0), "rotation": _vec(0, 0, 0),
        "reflection": 0, "shininess": SHININESS, "color": _vec(1, 1, 1),
        "params": {"normal": _vec(0, 1, 0), "displacement": -3},
    }


def _params(rng: np.random.Generator, kind: str) -> Any:
    if kind == "box":
        return {"extents": _vec(_size(rng, 1.0), _size(rng, 1.0), _size(rng, 1.0))}
    if kind == "sphere":
        return {"radius": _size(rng, 0.75)}
    if kind == "cone":
        return [_size(rng, 1.0), _size(rng, 1.0), _size(rng, 1.0)]  # r1, r2, h
    if kind == "torus":
        r2 = _size(rng, 1.0)
        return {"r1": r2 + _uniform(rng, 0.0, 1.0), "r2": r2}
    if kind == "octahedron":
        return {"s": _size(rng, 1.0)}
    raise ValueError(f"unknown kind {kind!r}; expected one of {', '.join(KINDS)}")


def random_object(rng: np.random.Generator, kind: str) -> dict[str, Any]:
    """One object of `kind` with every value drawn from the benchmark distributions."""
    if kind not in KINDS:
        raise ValueError(f"unknown kind {kind!r}; expected one of {', '.join(KINDS)}")
    position = _vec(*(_uniform(rng, low, high) for low, high in POSITION_RANGE))
    rotation = _vec(*(_uniform(rng, *ROTATION_RANGE) for _ in range(3)))
    reflection = _uniform(rng, 0.0, 1.0)
    color = _vec(*(_uniform(rng, 0.0, 1.0) for _ in range(3)))
    return {
        "kind": kind, "position": position, "rotation": rotation, "reflection": reflection,
        "shininess": SHININESS, "color": color, "params": _params(rng, kind),
    }


def mixed_counts(n: int) -> dict[str, int]:
    """How many objects of each kind a mixed scene of `n` objects holds."""
    if n < 0:
        raise ValueError(f"object count must not be negative, got {n}")
    base, extra = divmod(n, len(KINDS))
    return {kind: base + (1 if index < extra else 0) for index, kind in enumerate(KINDS)}


def scene_from_counts(counts: dict[str, int], seed: int) -> Scene:
    """A scene with counts[kind] random objects of each kind, plus the plane."""
    rng = np.random.default_rng(seed)
    objects = [plane_object()]
    for kind in KINDS:
        objects.extend(random_object(rng, kind) for _ in range(counts.get(kind, 0)))
    return {"camera": camera(), "pointlight": pointlight(), "objects": objects}


def mixed_scene(n: int, seed: int) -> Scene:
    """A mixed scene: `n` objects spread evenly over the five kinds, plus the plane."""
    return scene_from_counts(mixed_counts(n), seed)


def single_kind_scene(kind: str, n: int, seed: int) -> Scene:
    """A scene of `n` objects of one kind, plus the plane."""
    kind = normalize_kind(kind)
    if n < 0:
        raise ValueError(f"object count must not be negative, got {n}")
    return scene_from_counts({kind: n}, seed)


def normalize_kind(name: str) -> str:
    """Map a kind or its plural file name (spheres, tori, ...) to the kind."""
    for kind, plural in PLURALS.items():
        if name in (kind, plural):
            return kind
    raise ValueError(f"unknown kind {name!r}; expected one of {', '.join(KINDS)}")


def scene_to_json(scene: Scene) -> str:
    """The scene as text: 4-space indented JSON like the paper's files, ending in a newline."""
    return json.dumps(scene, indent=4) + "\n"


def write_scene(scene: Scene, path: str | os.PathLike[str]) -> Path:
    """Write the scene through a temporary file in the target's folder, then rename it.

    As grader.imageio.atomic_write_bytes does; this script runs alone (the grader runs it in
    checkouts that hold no grader/), so it keeps its own copy."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.",
                                    suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="ascii", newline="\n") as handle:
            handle.write(scene_to_json(scene))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_name, 0o666 & ~umask)  # a plain file's mode, not mkstemp's 0600
        os.replace(tmp_name, target)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        raise
    return target


def sweep_scenes(max_mixed: int | None = None) -> dict[str, Scene]:
    """The benchmark set by file stem: mixed_10 ... mixed_370, then boxes_50 ... tori_50.

    `max_mixed` leaves out the mixed scenes with more objects than that.
    """
    scenes: dict[str, Scene] = {}
    for n in MIXED_SWEEP_SIZES:
        if max_mixed is None or n <= max_mixed:
            scenes[f"mixed_{n}"] = mixed_scene(n, seed=n)
    for kind in sorted(SINGLE_KIND_SEEDS):
        name = f"{PLURALS[kind]}_{SINGLE_KIND_SWEEP_SIZE}"
        scenes[name] = single_kind_scene(kind, SINGLE_KIND_SWEEP_SIZE, SINGLE_KIND_SEEDS[kind])
    return scenes


def write_sweep(out_dir: str | os.PathLike[str], max_mixed: int | None = None) -> list[Path]:
    """Write the benchmark set into `out_dir` as <stem>.json; return the paths written."""
    folder = Path(out_dir)
    return [write_scene(scene, folder / f"{name}.json")
            for name, scene in sweep_scenes(max_mixed).items()]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="generate.py", description=__doc__.split("\n\n")[0],
        epilog="\n\n".join(__doc__.split("\n\n")[2:]),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("what", help="mixed, sweep, or a kind (box, cone, octahedron, "
                                     "sphere, torus)")
    parser.add_argument("n", nargs="?", type=int, help="number of objects besides the plane")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("-o", "--output", help="scene file to write (default: stdout)")
    parser.add_argument("--out-dir", help="folder for `sweep`")
    parser.add_argument("--max-mixed", type=int,
                        help="`sweep` only: leave out mixed scenes with more objects")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.what == "sweep":
        if not args.out_dir:
            parser.error("sweep needs --out-dir DIR")
        for path in write_sweep(args.out_dir, args.max_mixed):
            print(path)
        return 0
    if args.n is None:
        parser.error(f"{args.what} needs the number of objects N")
    if args.n < 0:
        parser.error(f"N must not be negative, got {args.n}")
    try:
        if args.what == "mixed":
            scene = mixed_scene(args.n, args.seed)
        else:
            scene = single_kind_scene(args.what, args.n, args.seed)
    except ValueError as error:
        parser.error(str(error))
    if args.output:
        write_scene(scene, args.output)
    else:
        sys.stdout.write(scene_to_json(scene))
    return 0


if __name__ == "__main__":
    sys.exit(main())
