"""The numerical stress suite: its cases, their scenes, and the table in scenes/stress/.

Each case is a small scene in the course format that probes one numerical hazard of the
renderer, with the image size it is rendered at and what the tests may expect of it. The
committed files scenes/stress/*.json and scenes/stress/README.md are written by this
module, and bench/tests/test_stress.py checks that they still are:

  python -m bench.stress_cases            # rewrite scenes/stress/ from the table below
"""

from __future__ import annotations

import copy
import json
import math
import os
import sys
import threading
import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parent.parent
STRESS_DIR = ROOT / "scenes" / "stress"
HIT_EPS = 1e-3  # the default relative hit threshold, for placing near misses

Scene = dict[str, Any]


# ----------------------------------------------------------------------------- builders

def vec(x: float, y: float, z: float) -> dict[str, float]:
    return {"x": x, "y": y, "z": z}


def camera(pos=(0.0, 0.0, 0.0), rot=(0.0, 0.0, 0.0), fov: float = 30) -> dict[str, Any]:
    return {"fov": fov, "position": vec(*pos), "rotation": vec(*rot)}


def light(pos=(0.0, 100.0, 0.0), emission=(200.0, 200.0, 200.0)) -> dict[str, Any]:
    return {"position": vec(*pos), "emission": vec(*emission)}


def obj(kind: str, pos, params: Any, rot=(0.0, 0.0, 0.0), color=(0.8, 0.5, 0.3),
        reflection: float = 0.5, shininess: float = 15) -> dict[str, Any]:
    return {"kind": kind, "position": vec(*pos), "rotation": vec(*rot),
            "reflection": reflection, "shininess": shininess, "color": vec(*color),
            "params": params}


def plane(d: float = -3.0, normal=(0.0, 1.0, 0.0), color=(1.0, 1.0, 1.0)) -> dict[str, Any]:
    return obj("plane", (0, 0, 0), {"normal": vec(*normal), "displacement": d},
               color=color, reflection=0)


def sphere(pos, r, **kw):
    return obj("sphere", pos, {"radius": r}, **kw)


def box(pos, ext, **kw):
    return obj("box", pos, {"extents": vec(*ext)}, **kw)


def torus(pos, r1, r2, **kw):
    return obj("torus", pos, {"r1": r1, "r2": r2}, **kw)


def cone(pos, r1, r2, h, **kw):
    return obj("cone", pos, [r1, r2, h], **kw)


def octahedron(pos, s, **kw):
    return obj("octahedron", pos, {"s": s}, **kw)


def scene(objects: list, cam: dict | None = None, lights: Any = None) -> Scene:
    return {"camera": cam or camera(), "pointlight": lights or light(), "objects": objects}


def one_of_each(z: float = 15.0) -> list:
    """The plane and one object of each kind, spread across the view at depth z."""
    return [
        plane(),
        box((-4, 0, z), (0.8, 0.6, 0.7), rot=(10, 20, 5), color=(0.9, 0.3, 0.2)),
        sphere((-2, 1, z), 0.7, color=(0.2, 0.7, 0.3)),
        cone((0, 0, z), 0.6, 0.2, 0.8, rot=(15, 0, 10), color=(0.3, 0.4, 0.9)),
        torus((2, -1, z), 0.8, 0.3, rot=(30, 10, 0), color=(0.9, 0.8, 0.2)),
        octahedron((4, 1, z), 0.9, rot=(0, 25, 15), color=(0.7, 0.2, 0.8)),
    ]


def pixel_dir(px: int, py: int, w: int, h: int, fov: float) -> tuple[float, float, float]:
    """The world direction of pixel (px, py) for an unrotated camera (the course model)."""
    th = math.tan(math.radians(fov) / 2)
    x = (2 * (px + 0.5) / w - 1) * (w / h) * th
    y = (1 - 2 * (py + 0.5) / h) * th
    n = math.sqrt(x * x + y * y + 1)
    return (x / n, y / n, 1 / n)


# ----------------------------------------------------------------------------- scenes

def s_cone_degenerate(which: str) -> Scene:
    r1, r2 = {"r1_0": (0.0, 0.8), "r2_0": (0.8, 0.0), "r1_eq_r2": (0.6, 0.6)}[which]
    objs = [plane()]
    for i, rot in enumerate([(0, 0, 0), (180, 0, 0), (90, 0, 0), (0, 0, 90), (35, 20, 10)]):
        objs.append(cone((-4 + 2 * i, 0, 12), r1, r2, 0.8, rot=rot,
                         color=(0.2 + 0.15 * i, 0.5, 0.9 - 0.15 * i)))
    return scene(objs)


def s_torus_fat() -> Scene:
    objs = [plane()]
    for i, (r1, r2) in enumerate([(0.5, 0.5), (0.4, 0.7), (0.1, 0.9), (0.0, 0.8)]):
        objs.append(torus((-3.3 + 2.2 * i, 0, 12), r1, r2, rot=(60, 0, 20),
                          color=(0.9, 0.3 + 0.2 * i, 0.2)))
    return scene(objs)


def s_thin() -> Scene:
    return scene([
        plane(),
        torus((-3, 0.5, 12), 1.2, 1e-3, rot=(70, 0, 0), color=(0.9, 0.9, 0.2)),
        torus((0, 0.5, 12), 1.2, 1e-4, rot=(70, 0, 0), color=(0.2, 0.9, 0.9)),
        box((3, 0.5, 12), (1.0, 1e-4, 1.0), rot=(80, 0, 0), color=(0.9, 0.2, 0.9)),
        cone((-2, -2, 12), 0.9, 0.9, 1e-4, rot=(10, 0, 0), color=(0.3, 0.3, 0.9)),
        octahedron((2, -2, 12), 1e-3, color=(0.9, 0.4, 0.1)),
        box((0, -2, 12), (2.0, 1e-3, 1e-3), rot=(0, 0, 10), color=(0.4, 0.9, 0.4)),
    ])


def s_box_zero() -> Scene:
    return scene([
        plane(),
        box((-3, 0, 12), (1.0, 0.0, 1.0), rot=(60, 0, 0), color=(0.9, 0.3, 0.3)),
        box((0, 0, 12), (0.0, 1.0, 1.0), rot=(0, 50, 0), color=(0.3, 0.9, 0.3)),
        box((3, 0, 12), (1.0, 1.0, 0.0), color=(0.3, 0.3, 0.9)),
        box((0, -2, 12), (0.0, 0.0, 0.0), color=(1, 1, 1)),  # a point: invisible
    ])


def s_tiny_sphere() -> Scene:
    objs = [plane()]
    for i, r in enumerate([1e-2, 1e-3, 1e-4, 1e-6]):
        objs.append(sphere((-3 + 2 * i, 0, 10), r, color=(1, 0.8, 0.2)))
    return scene(objs)


def s_singular(which: str) -> Scene:
    """One object centred on the optical axis, so the central pixel's ray is the axis."""
    o = {
        "torus_axis": torus((0, 0, 8), 1.0, 0.4, rot=(90, 0, 0)),
        "cone_apex": cone((0, 0, 8), 1.0, 0.0, 1.0, rot=(-90, 0, 0)),
        "cone_cap": cone((0, 0, 8), 0.5, 1.0, 1.0, rot=(90, 0, 0)),
        "octahedron_vertex": octahedron((0, 0, 8), 1.0),
        "box_corner": box((0, 0, 8), (0.8, 0.8, 0.8), rot=(35.26439, 45, 0)),
        "sphere_centre": sphere((0, 0, 8), 1.0),
    }[which]
    return scene([plane(), o], lights=light((3, 50, -10)))


def s_rotations(kind: str) -> Scene:
    rots = {"90": [(90, 0, 0), (-90, 0, 0), (0, 90, 0), (0, -90, 0), (0, 0, 90),
                   (90, 90, 90)],
            "360": [(360, 0, 0), (-360, 0, 0), (0, 360, 0), (0, -720, 0), (0, 0, 360),
                    (360, 360, -360)],
            "0": [(0, 0, 0)] * 6}[kind]
    makers = [lambda p, r: box(p, (0.9, 0.5, 0.3), rot=r),
              lambda p, r: cone(p, 0.7, 0.2, 0.8, rot=r),
              lambda p, r: torus(p, 0.8, 0.25, rot=r),
              lambda p, r: octahedron(p, 0.9, rot=r)]
    objs = [plane()]
    for i, r in enumerate(rots):
        for j, make in enumerate(makers):
            o = make((-5 + 2 * i, 2 - 1.8 * j, 16), r)
            o["color"] = vec(0.3 + 0.1 * i, 0.9 - 0.2 * j, 0.5)
            objs.append(o)
    return scene(objs)


def s_grazing(angle: float) -> Scene:
    """Camera 1e-3 above the plane y = 0, pitched down by `angle` radians, fov = angle."""
    deg = math.degrees(angle)
    h = 1e-3
    return scene([plane(0.0), sphere((0, 0.5, 60), 0.5, color=(0.9, 0.3, 0.2)),
                  box((0.002, 0.0005, 5), (0.001, 0.0005, 0.001), color=(0.2, 0.9, 0.2))],
                 cam=camera((0, h, 0), (deg, 0, 0), fov=deg * 1.5),
                 lights=light((10, 100, 30)))


def s_near_miss(w: int = 97, h: int = 55, fov: float = 30) -> Scene:
    """Spheres grazed by central-row pixel rays at k * HIT_EPS * t from their surface."""
    objs = [plane()]
    ks = [0.25, 0.5, 0.9, 0.99, 1.01, 1.1, 2, 4, 8]
    t0, r = 14.0, 0.45
    cy = (h - 1) // 2
    for i, k in enumerate(ks):
        px = 8 + i * 10
        d = pixel_dir(px, cy, w, h, fov)
        # u: unit vector perpendicular to d in the plane of d and +y
        up = (0.0, 1.0, 0.0)
        dot = sum(a * b for a, b in zip(up, d))
        u = [a - dot * b for a, b in zip(up, d)]
        n = math.sqrt(sum(a * a for a in u))
        u = [a / n for a in u]
        gap = r + k * HIT_EPS * t0
        c = [t0 * a + gap * b for a, b in zip(d, u)]
        objs.append(sphere(tuple(c), r, color=(0.9, 0.2 + 0.08 * i, 0.3)))
    return scene(objs)


def s_translated(offset: float) -> Scene:
    o = (offset, offset, offset)
    objs = []
    for ob in one_of_each():
        ob = json.loads(json.dumps(ob))
        if ob["kind"] == "plane":
            ob["params"]["displacement"] += offset  # n = (0, 1, 0)
        else:
            p = ob["position"]
            ob["position"] = vec(p["x"] + o[0], p["y"] + o[1], p["z"] + o[2])
        objs.append(ob)
    return scene(objs, cam=camera(o), lights=light((o[0], o[1] + 100, o[2])))


def s_acne(angle: float) -> Scene:
    """The light `angle` radians above the plane's horizon: n.l -> 0 on the whole plane."""
    dist = 60.0
    y = -3 + dist * math.sin(angle)
    return scene([plane(), sphere((0, -2, 14), 1.0), box((3, -2.5, 16), (0.5, 0.5, 0.5))],
                 lights=light((dist * math.cos(angle), y, 15), (800, 800, 800)))


def s_coincident() -> Scene:
    """Exact duplicates (same everything: ties everywhere on them) and shared faces."""
    a = sphere((-2.5, 0, 12), 1.0, color=(0.9, 0.3, 0.2))
    b = box((1.5, 0, 12), (1.0, 0.8, 0.6), rot=(10, 30, 0), color=(0.2, 0.8, 0.4))
    return scene([plane(), a, json.loads(json.dumps(a)), b, json.loads(json.dumps(b)),
                  # two different boxes with coplanar front faces (z = 11), overlapping;
                  # one material, so that the picture does not depend on who wins a tie
                  box((-1.0, -2.0, 12), (1.0, 0.5, 1.0), color=(0.9, 0.9, 0.2)),
                  box((0.0, -2.2, 11.5), (1.0, 0.5, 0.5), color=(0.9, 0.9, 0.2))])


# object indices that tie: exact duplicates, and distinct objects sharing a face
COINCIDENT_GROUPS = {"duplicate": [[1, 2], [3, 4]], "shared_face": [[5, 6]]}


def s_touching() -> Scene:
    """Objects that touch: spheres in a row, a box resting on the plane, a stack."""
    objs = [plane()]
    for i in range(4):
        objs.append(sphere((-3 + 1.0 * i, -2.5, 12), 0.5, color=(0.9, 0.2 + 0.2 * i, 0.3)))
    objs.append(box((2, -2.5, 12), (0.5, 0.5, 0.5), rot=(0, 30, 0), color=(0.3, 0.8, 0.3)))
    objs.append(box((2, -1.5, 12), (0.5, 0.5, 0.5), rot=(0, 30, 0), color=(0.3, 0.3, 0.8)))
    objs.append(octahedron((0, -0.5, 12), 1.0, color=(0.8, 0.3, 0.8)))
    objs.append(sphere((0, 1.0, 12), 0.5, color=(0.9, 0.9, 0.3)))
    objs.append(torus((-2, 0.5, 12), 0.6, 0.2, rot=(90, 0, 0), color=(0.4, 0.9, 0.9)))
    objs.append(cone((-2, 0.5, 12.0), 0.4, 0.4, 0.3, rot=(90, 0, 0), color=(0.9, 0.6, 0.2)))
    return scene(objs)


def s_inside(which: str) -> Scene:
    o = {"box": box((1.0, 0.5, 2.0), (5.0, 5.0, 5.0), color=(0.7, 0.6, 0.5)),
         "sphere_centre": sphere((0, 0, 0), 5.0, color=(0.6, 0.7, 0.5))}[which]
    return scene([plane(), o, sphere((0, 0, 3), 0.5)], lights=light((1, 2, 1)))


def s_count(n: int) -> Scene:
    """n objects: 0 (nothing to hit), 1, 7 and 9 (either side of an 8-wide vector), 371."""
    if n == 0:
        return scene([])
    if n == 1:
        return scene([sphere((0, 0, 10), 2.0)])
    if n in (7, 9):
        makers = {7: lambda p, i: box(p, (0.5, 0.4, 0.3), rot=(10 * i, 20, 0)),
                  9: lambda p, i: sphere(p, 0.5)}
        objs = []
        for i in range(n):
            o = makers[n]((-4 + 8 * i / (n - 1), math.sin(i), 12 + (i % 3)), i)
            o["color"] = vec(0.2 + 0.08 * i, 0.5, 0.9 - 0.08 * i)
            objs.append(o)
        return scene(objs)
    # 371: the plane and 74 of each kind on a lattice, each touching its neighbours' bounds
    objs = [plane()]
    kinds = [lambda p, i: box(p, (0.2, 0.15, 0.2), rot=(i % 30, 2 * i % 30, 0)),
             lambda p, i: sphere(p, 0.2),
             lambda p, i: cone(p, 0.2, 0.05, 0.2, rot=(i % 30, 0, 0)),
             lambda p, i: torus(p, 0.15, 0.06, rot=(60, i % 30, 0)),
             lambda p, i: octahedron(p, 0.22, rot=(0, i % 45, 0))]
    k = 0
    for kind, make in enumerate(kinds):
        for i in range(74):
            row, col = divmod(k, 20)
            o = make((-7.6 + 0.8 * col, -2.5 + 0.55 * row, 14 + 0.3 * (row % 3)), i)
            o["color"] = vec((col % 5) / 5 + 0.1, (row % 4) / 4 + 0.1, 0.2 * kind)
            objs.append(o)
            k += 1
    return scene(objs)


# ----------------------------------------------------------------------------- cases

@dataclass(frozen=True)
class Case:
    """One stress case: its file, what it probes, and what may be expected of it."""

    name: str
    probes: str
    make: Callable[[], Scene]
    size: tuple[int, int] = (96, 54)
    heavy: bool = False  # only under `make stress` (STRESS_HEAVY=1)
    # None: within the image tolerance of the high-accuracy reference. Otherwise the
    # documented reason why a stage cannot be (the other checks still apply).
    no_reference: str | None = None
    # a looser bound on the percentage of pixels over the rule, with its reason
    loose_pct: tuple[float, str] | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    # A family member (FAMILIES): its scene is derived from `source` and written where the
    # tests run, not committed; `units` scales the model's world-unit constants with it
    # (model_cflags); `tight`: held to the tight tier of the reference, not the standard.
    source: Path | None = None
    units: float = 1.0
    tight: bool = False


FLOAT_AT_1E5 = ("at 1e5 a float's spacing is 0.0078, half the hit threshold at t = 15, so "
                "distances are quantised to a sizeable fraction of the threshold; the double "
                "reference does not see this")

CASES: list[Case] = [
    Case("cone_r1_zero", "capped cone with r1 = 0: apex at y = -h, seen from five angles",
         lambda: s_cone_degenerate("r1_0")),
    Case("cone_r2_zero", "capped cone with r2 = 0: apex at y = +h", lambda:
         s_cone_degenerate("r2_0")),
    Case("cone_cylinder", "cone with r1 = r2 (a cylinder: the slant edge is vertical)",
         lambda: s_cone_degenerate("r1_eq_r2")),
    Case("torus_fat", "tori with r2 = r1 (horn), r2 > r1 (spindle) and r1 = 0 (a sphere-like "
         "spindle)", s_torus_fat),
    Case("thin_features", "tube radius 1e-3 and 1e-4, boxes and cones 1e-4 thick, a 1e-3 "
         "octahedron: features far below a pixel", s_thin,
         loose_pct=(3.0, "sub-pixel features are hit or missed by single pixels; float and "
                         "double disagree on which")),
    Case("box_zero_thickness", "boxes with one extent 0 (flat rectangles) and all extents 0",
         s_box_zero),
    Case("tiny_sphere", "spheres of radius 1e-2 down to 1e-6", s_tiny_sphere),
    Case("singular_torus_axis", "camera on the torus axis: the central ray runs along the "
         "axis through the hole", lambda: s_singular("torus_axis"), size=(33, 33)),
    Case("singular_cone_apex", "cone apex (r2 = 0) on the optical axis: the central ray hits "
         "the apex", lambda: s_singular("cone_apex"), size=(33, 33)),
    Case("singular_cone_cap", "the centre of a cone's cap on the optical axis (radial "
         "length 0 in the normal)", lambda: s_singular("cone_cap"), size=(33, 33)),
    Case("singular_octahedron_vertex", "an octahedron vertex on the optical axis",
         lambda: s_singular("octahedron_vertex"), size=(33, 33)),
    Case("singular_box_corner", "a box corner turned towards the camera on the axis",
         lambda: s_singular("box_corner"), size=(33, 33)),
    Case("singular_sphere_centre", "the central ray through a sphere's centre",
         lambda: s_singular("sphere_centre"), size=(33, 33)),
    Case("rotation_90", "rotations of +-90 degrees about each axis (sin and cos near 0 and 1)",
         lambda: s_rotations("90")),
    Case("rotation_360", "rotations of 360, -360 and 720 degrees: must look like rotation_0",
         lambda: s_rotations("360"), extra={"equivalent_to": "rotation_0"}),
    Case("rotation_0", "the unrotated twin of rotation_360", lambda: s_rotations("0")),
    Case("grazing_1e-2", "camera 1e-3 above the plane, rays 5e-3 to 1.5e-2 rad below the "
         "horizon", lambda: s_grazing(1e-2)),
    Case("grazing_1e-3", "rays 5e-4 to 1.5e-3 rad below the horizon: about 1 / (angle + EPS) "
         "steps each", lambda: s_grazing(1e-3)),
    Case("grazing_1e-4", "rays 5e-5 to 1.5e-4 rad below the horizon: near the step cap",
         lambda: s_grazing(1e-4)),
    Case("near_miss", "rays passing spheres at 0.25 to 8 times the hit threshold",
         lambda: s_near_miss(), size=(97, 55)),
    Case("translated_1e2", "the scene and camera moved by 1e2 on every axis",
         lambda: s_translated(1e2), extra={"equivalent_to": "translated_0"}),
    Case("translated_1e3", "moved by 1e3", lambda: s_translated(1e3),
         extra={"equivalent_to": "translated_0"}),
    Case("translated_1e4", "moved by 1e4 (float spacing 1e-3, a tenth of the hit threshold "
         "at t = 10)", lambda: s_translated(1e4)),
    Case("translated_1e5", "moved by 1e5 (float spacing 7.8e-3)", lambda: s_translated(1e5),
         loose_pct=(6.0, FLOAT_AT_1E5)),
    Case("translated_0", "the untranslated twin of translated_*", lambda: s_translated(0.0)),
    Case("shadow_acne_1e-2", "light 1e-2 rad above the horizon: n.l -> 0 on the plane",
         lambda: s_acne(1e-2)),
    Case("shadow_acne_1e-4", "light 1e-4 rad above the horizon", lambda: s_acne(1e-4)),
    Case("coincident", "exact duplicate objects (distance ties) and two boxes with a shared "
         "front face", s_coincident, extra={"tie_groups": COINCIDENT_GROUPS}),
    Case("touching", "objects touching at points, along faces and on the plane", s_touching,
         extra={"tie_groups": {}}),
    Case("camera_inside_box", "the camera inside a box, off its centre: every ray starts "
         "inside (d < 0 at t = 0)", lambda: s_inside("box")),
    Case("camera_inside_sphere_centre", "the camera at a sphere's centre: the gradient of "
         "the distance is 0 where every ray hits", lambda: s_inside("sphere_centre"),
         no_reference="the hit point is the sphere's centre, where the surface normal is "
                      "undefined; the reference has no normal there to compare with, only "
                      "finiteness and the other checks apply"),
    Case("image_1x1", "a 1x1 image: one ray, aspect 1", lambda: scene(one_of_each()),
         size=(1, 1)),
    Case("image_odd", "193x109: sizes that are no multiple of anything",
         lambda: scene(one_of_each()), size=(193, 109)),
    Case("image_1921x1081", "1921x1081, just over full HD", lambda: scene(one_of_each()),
         size=(1921, 1081), heavy=True),
    Case("objects_0", "no objects at all: every ray misses at once", lambda: s_count(0)),
    Case("objects_1", "a single sphere, no plane", lambda: s_count(1)),
    Case("objects_7", "7 boxes: less than one 8-wide vector", lambda: s_count(7)),
    Case("objects_9", "9 spheres: one vector and one left over", lambda: s_count(9)),
    Case("objects_371", "371 objects on a lattice, 74 of each kind and the plane",
         lambda: s_count(371), size=(64, 36)),
    Case("objects_371_large", "the 371-object lattice at 480x270", lambda: s_count(371),
         size=(480, 270), heavy=True, extra={"scene": "objects_371"}),
]


def numeric_normals(stage: int) -> bool:
    """A stage whose normals are always numerical (stage 1): it has no NORMALS_NUMERIC knob."""
    from bench import common
    return (common.stage_uses_macro(stage, "normal_by_differences")
            and not common.stage_uses_macro(stage, "NORMALS_NUMERIC"))

# (case, check) -> (which stages, reason). Checks: "finite", "reference", "equivalent",
# "ties". None open: a renderer bug found goes here, with the stages it breaks.
KNOWN_BUGS: dict[tuple[str, str], tuple[Callable[[int], bool], str]] = {}


def known_bug(case_name: str, stage: int, check: str | None = None) -> str | None:
    """The known renderer bug that makes this stage fail `check` (default: any check) of
    this case, if any."""
    for (name, what), (applies, reason) in KNOWN_BUGS.items():
        if name == case_name and check in (None, what) and applies(stage):
            return reason
    return None


# ----------------------------------------------------------------------------- families

# Every committed scene and every paper scene, scaled about the origin and moved away from
# it: each stage must render there the picture the double-precision reference renders
# there. Their scenes are derived when the tests run, not committed.
PAPER_SCENES = ROOT.parent / "shared" / "paper-scenes"
SCALES = (1e-3, 1e-2, 1e2, 1e3)
OFFSETS = (1e3, 1e4)
AXES = "xyz"
FAMILY_SIZE = (96, 54)
# What `make test` runs of the families (all of them: `make stress`): every stage on the
# smallest committed scene with every kind, at both ends of the scales and 1e4 along
# each axis.
FAST_BASE = "mixed_10"
FAST_MEMBERS = ("scaled_1e-3", "scaled_1e3", "moved_x_1e4", "moved_y_1e4", "moved_z_1e4")


def short(x: float) -> str:
    """1e-3, 1e2, 1e4: a power of ten as the tables write it."""
    return f"{x:.0e}".replace("e-0", "e-").replace("e+0", "e").replace("e+", "e")


def _lights(sc: Scene) -> list[dict[str, Any]]:
    lights = sc["pointlight"]
    return lights if isinstance(lights, list) else [lights]


def _map(v: dict[str, float], f: Callable[[int, float], float]) -> dict[str, float]:
    return {k: f(i, v[k]) for i, k in enumerate("xyz")}


def scaled(sc: Scene, s: float) -> Scene:
    """The scene scaled by s about the origin: every position and size and each plane's
    displacement; each light's emission by s^2, so that the radiance arriving at a point
    (emission / 4 pi r^2) stays. Angles (rotations, the field of view) stay."""
    out = copy.deepcopy(sc)
    mul = lambda _i, x: x * s  # noqa: E731
    out["camera"]["position"] = _map(out["camera"]["position"], mul)
    for lt in _lights(out):
        lt["position"] = _map(lt["position"], mul)
        lt["emission"] = _map(lt["emission"], lambda _i, x: x * s * s)
    for ob in out["objects"]:
        ob["position"] = _map(ob["position"], mul)
        params, kind = ob["params"], ob["kind"]
        if kind == "cone":
            ob["params"] = [x * s for x in params]
        elif kind == "box":
            params["extents"] = _map(params["extents"], mul)
        else:
            for key in {"plane": ("displacement",), "sphere": ("radius",),
                        "torus": ("r1", "r2"), "octahedron": ("s",)}[kind]:
                params[key] *= s
    return out


def moved(sc: Scene, offset: tuple[float, float, float]) -> Scene:
    """The scene moved by `offset`: camera, lights and objects together; a plane
    n.p = d becomes n.p = d + n.offset (n normalised, as the loader does)."""
    out = copy.deepcopy(sc)
    add = lambda i, x: x + offset[i]  # noqa: E731
    out["camera"]["position"] = _map(out["camera"]["position"], add)
    for lt in _lights(out):
        lt["position"] = _map(lt["position"], add)
    for ob in out["objects"]:
        ob["position"] = _map(ob["position"], add)
        if ob["kind"] == "plane":
            n = ob["params"]["normal"]
            length = math.sqrt(sum(n[k] ** 2 for k in "xyz"))
            ob["params"]["displacement"] += sum(n[k] / length * offset[i]
                                                for i, k in enumerate("xyz"))
    return out


def model_cflags(units: float) -> str:
    """Build flags that scale the model's world-unit constants (common/params.h) with a
    scene scaled by `units`: the distance at which a ray gives up (MAX_DISTANCE = 100) and
    the fog's density (FOG_SIGMA, per unit cubed). Without them a scene scaled by 1e2 lies
    beyond MAX_DISTANCE and renders black, and one scaled by 1e-3 loses its fog and sees
    its plane to the horizon. The hit threshold and the normals' step are relative to t
    already; the shadow ray's start, HIT_EPS world units off the hit point, is not scaled
    (it is the hit threshold's macro too), so the model's own picture changes with scale
    in the soft-shadow terminators, alike at every stage and in the reference."""
    if units == 1:
        return ""
    from bench import common
    d = common.params_defaults()
    return (f"-DMAX_DISTANCE={d['MAX_DISTANCE'] * units:e}f "
            f"-DFOG_SIGMA={d['FOG_SIGMA'] / units ** 3:e}f")


def case_build(stage: int, units: float = 1.0, precision: str | None = None):
    """The build a case is rendered by: the stage's own (under build/bench/test-stages,
    apart from the benchmark's builds, so that a test never rebuilds a binary a benchmark
    is timing), with the world-unit constants scaled by `units`."""
    from bench import common
    b = common.Build(stage, common.stage_build_root("test-stages"), precision=precision)
    return common.with_cflags(b, model_cflags(units), f"units-{short(units)}")


def reference_build(units: float = 1.0):
    """The reference a case is measured against: stage 2 in double precision with analytic
    normals and no step cap to speak of (bench.common.reference_build("analytic"))."""
    from bench import common
    return common.with_cflags(common.reference_build("analytic"), model_cflags(units),
                              f"units-{short(units)}")


def family_bases() -> list[tuple[str, Path]]:
    """(name, file) of the scenes the families derive from: scenes/*.json, and the paper's
    scenes as paper_NAME where ../shared/paper-scenes is here."""
    bases = [(p.stem, p) for p in sorted((ROOT / "scenes").glob("*.json"))]
    if PAPER_SCENES.is_dir():
        bases += [(f"paper_{p.stem}", p) for p in sorted(PAPER_SCENES.glob("*.json"))]
    return bases


def _load(path: Path) -> Scene:
    return json.loads(path.read_text(encoding="utf-8"))


def family_cases() -> list[Case]:
    cases = []
    for base, path in family_bases():
        members: list[tuple[str, str, Callable[[], Scene], float, dict[str, Any]]] = [
            (f"scaled_{short(s)}", f"scaled by {short(s)}",
             lambda p=path, s=s: scaled(_load(p), s), s, {"family": "scaled", "by": s})
            for s in SCALES]
        for off in OFFSETS:
            # along each axis, and along all three at once (every coordinate that large)
            for axis in [*AXES, AXES]:
                vector = tuple(off if a in axis else 0.0 for a in AXES)
                members.append((f"moved_{axis}_{short(off)}", f"moved by {short(off)} along "
                                f"{' '.join(axis)}", lambda p=path, v=vector: moved(_load(p), v),
                                1.0, {"family": "moved", "by": off, "axis": axis}))
        for tag, probes, make, units, extra in members:
            fast = base == FAST_BASE and tag in FAST_MEMBERS
            cases.append(Case(f"{base}.{tag}", f"{base} {probes}", make, size=FAMILY_SIZE,
                              heavy=not fast, source=path, units=units, tight=True,
                              extra={**extra, "base": base}))
    return cases


FAMILY_CASES = family_cases()


# ----------------------------------------------------------------------------- limits

def moved_by(amount: float, axes: int = 1) -> Callable[[Case], bool]:
    """The family members moved by `amount` along one axis (axes=1) or all three (3)."""
    return lambda case: (case.extra.get("family") == "moved" and case.extra.get("by") == amount
                         and len(case.extra.get("axis", "")) == axes)


def named(name: str) -> Callable[[Case], bool]:
    return lambda case: case.name == name


def analytic_normals(stage: int) -> bool:
    return not numeric_normals(stage)


FAR_NORMALS_1E3 = (
    "stage 1's numerical normals in float 1e3 from the origin: each distance there is off "
    "by a few units in the last place of the point's coordinates, 6e-5 each (its 4x4 "
    "transform sums products of all three, then cancels the object's position), so the "
    "difference step is its rounding floor, 32 such units of |x| + |y| + |z| (3.8e-3 along "
    "one axis, 0.011 along three, not 3e-5 t), and the normal carries a rounding error of a "
    "few percent: within the standard tier along one axis, not the tight one, and not "
    "within the standard along all three, where three coordinates round")
FAR_NORMALS_1E4 = (
    "stage 1's numerical normals in float 1e4 and more from the origin: a float's spacing "
    "is 1e-3 there (7.8e-3 at 1e5), each distance is off by a few of them, and no step "
    "makes central differences of such distances a good normal: the floor of 32 units in "
    "the last place (0.04 along one axis, 0.11 along three), the smallest worst case of 16 "
    "to 64 measured, still leaves a few percent of rounding error (smaller steps are "
    "noisier, larger ones blur edges); the analytic normals of the later stages do not "
    "have it")
FAR_SHADOWS_1E4 = (
    "float 1e4 from the origin: the hit point and every distance along the shadow ray "
    "carry about a float's spacing there, 1e-3, as much as the shadow ray's start (HIT_EPS "
    "= 1e-3 world units) and a fifteenth of the hit threshold at t = 15; the soft shadow's "
    "k d / t near its start amplifies it, and soft-shadow terminators and penumbrae move, "
    "more when all three coordinates round")


@dataclass(frozen=True)
class Limit:
    """Where a stage in float cannot hold a case's tier against the double-precision
    reference: the most pixels over the rule it may have there (percent), and why."""

    cases: str  # which cases, in words
    matches: Callable[[Case], bool]
    stages: str  # which stages, in words
    applies: Callable[[int], bool]
    pct: float
    reason: str


# Each bound is about 1.5 times the worst measured at the case's size (bench/README.md,
# "Scale and offset"), so that a stage that loses more than float must still fails.
NUMERIC, ANALYTIC = "stage 1 (numerical normals)", "the stages with analytic normals"
PRECISION_LIMITS = [
    Limit("the families moved by 1e3 along one axis", moved_by(1e3), NUMERIC, numeric_normals,
          1.0, FAR_NORMALS_1E3),
    Limit("the families moved by 1e3 along x, y and z", moved_by(1e3, 3), NUMERIC,
          numeric_normals, 2.5, FAR_NORMALS_1E3),
    Limit("the families moved by 1e4 along one axis", moved_by(1e4), NUMERIC, numeric_normals,
          10.0, FAR_NORMALS_1E4),
    Limit("the families moved by 1e4 along x, y and z", moved_by(1e4, 3), NUMERIC,
          numeric_normals, 18.0, FAR_NORMALS_1E4),
    Limit("`translated_1e4`", named("translated_1e4"), NUMERIC, numeric_normals, 3.0,
          FAR_NORMALS_1E4),
    Limit("`translated_1e5`", named("translated_1e5"), NUMERIC, numeric_normals, 12.0,
          FAR_NORMALS_1E4),
    Limit("the families moved by 1e4 along one axis", moved_by(1e4), ANALYTIC,
          analytic_normals, 2.5, FAR_SHADOWS_1E4),
    Limit("the families moved by 1e4 along x, y and z", moved_by(1e4, 3), ANALYTIC,
          analytic_normals, 4.0, FAR_SHADOWS_1E4),
]


def precision_limit(case: Case, stage: int) -> Limit | None:
    """The limit where float is known not to be enough for this stage in this case."""
    return next((lim for lim in PRECISION_LIMITS if lim.matches(case) and lim.applies(stage)),
                None)


def tier_pct(name: str) -> float:
    """A picture tier's bound in percent of pixels, from grader/tolerances.toml."""
    import tomllib
    rules = tomllib.loads((ROOT / "grader" / "tolerances.toml").read_text(encoding="utf-8"))
    return 100 * float(rules["picture"][name]["max_bad_fraction"])


def reference_limit(case: Case, stage: int) -> tuple[float, str | None]:
    """The most pixels over the rule (percent) that `stage` may have against the reference
    in `case`, and the reason where it is not the case's tier."""
    limit = precision_limit(case, stage)
    if limit is not None:
        return limit.pct, limit.reason
    if case.loose_pct:
        return case.loose_pct
    return tier_pct("tight" if case.tight else "standard"), None


def case_scene_path(case: Case, folder: Path | None = None) -> Path:
    """The scene file of a case: its committed file, or for a family member the derived
    scene, written into `folder` the first time it is asked for."""
    if case.source is None:
        return STRESS_DIR / f"{case.extra.get('scene', case.name)}.json"
    if folder is None:
        raise ValueError(f"{case.name} is derived from {case.source}: give a folder")
    path = folder / f"{case.name}.json"
    if not path.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
        tmp.write_text(scene_text(case.make()), encoding="ascii")
        tmp.replace(path)
    return path


def scene_text(sc: Scene) -> str:
    return json.dumps(sc, indent=4) + "\n"


HAZARDS = [("cone_", "degenerate shape"), ("torus_", "degenerate shape"),
           ("box_", "degenerate shape"), ("tiny_", "degenerate shape"),
           ("thin_", "thin feature"), ("singular_", "ray through a singular point"),
           ("rotation_", "rotation"), ("grazing_", "grazing ray"), ("near_", "near miss"),
           ("translated_", "far from the origin"), ("shadow_", "shadow acne"),
           ("coincident", "ties"), ("touching", "ties"), ("camera_", "camera inside"),
           ("image_", "image size"), ("objects_", "object count")]


def hazard(name: str) -> str:
    return next(h for prefix, h in HAZARDS if name.startswith(prefix))


def readme_text() -> str:
    lines = [
        "# Stress scenes",
        "",
        "Small scenes in the course format (`scenes/README.md`), each probing one numerical",
        "hazard of the renderer. `bench/tests/test_stress.py` renders every case with every",
        "stage that exists and checks that it finishes within `pixels * MAX_STEPS` primary",
        "steps and a wall-clock limit, has no NaN or Inf (the PFM and the JSON's `nonfinite`),",
        "renders the same bytes twice, and stays within the image tolerance (at most 1% of",
        "pixels with |dR|+|dG|+|dB| > 5) of the high-accuracy reference: stage 2 in double",
        "precision (analytic normals) with the default `HIT_EPS` and `MAX_STEPS=100000`.",
        "Where it cannot, the table says why. Heavy cases run only under `make stress`, which",
        "also builds the compiler matrix. The files are written by",
        "`python -m bench.stress_cases`; a test checks that they still match it. Besides",
        "these cases, the scale and offset families (below) derive their scenes from every",
        "committed and paper scene when the tests run.",
        "",
        "| case | image | hazard | against the reference |",
        "| --- | --- | --- | --- |",
    ]
    for c in CASES:
        if c.no_reference:
            check = "not compared (below)"
        elif c.loose_pct:
            check = f"at most {c.loose_pct[0]:g}% over (below)"
        else:
            check = "within tolerance"
        for limit in PRECISION_LIMITS:
            if limit.matches(c):
                check += f"; {limit.stages.split(' (')[0]} at most {limit.pct:g}% (below)"
        if c.heavy:
            check += ", heavy"
        lines.append(f"| `{c.name}` | {c.size[0]}x{c.size[1]} | {hazard(c.name)} | {check} |")
    lines += ["", "## What each case probes", ""]
    for c in CASES:
        extra = []
        if "equivalent_to" in c.extra:
            extra.append(f"also within tolerance of `{c.extra['equivalent_to']}`")
        if "tie_groups" in c.extra:
            extra.append("also rendered with its objects reversed")
        text = f"- `{c.name}`: {c.probes}" + (f" ({'; '.join(extra)})" if extra else "") + "."
        lines += textwrap.wrap(text, 96, subsequent_indent="  ")
    lines += [
        "",
        "## Ties and object order",
        "",
        "`scene_distance` gives a tie to the lower object index, so the object a pixel",
        "names on a tie depends on the order of the file; the picture must not. For",
        "`coincident` and `touching` the tests render the scene and the same scene with its",
        "objects reversed (an id `j` there is object `n - 1 - j` here). The pictures must be",
        "within the image tolerance of each other (objects that tie share a material), and",
        "the id AOVs are consistent when:",
        "",
        "- wherever the two disagree, both name members of one tie group, the forward render",
        "  its lowest index and the reversed render its highest (the lowest in reversed",
        "  order): each followed the rule. Tie groups of `coincident`: exact duplicates",
        "  (objects 1 and 2, 3 and 4) and two boxes that share a front face (5 and 6);",
        "- an exact duplicate's higher index never appears in the forward render;",
        "- outside the tie groups at most 1% of the pixels disagree: distinct objects that",
        "  touch tie only on seams, where each distance is rounded on its own (and a tie",
        "  between kinds goes to the lower index in stage 1 but to the kind first in",
        "  `shape_kind` in the stages that group shapes by kind, see `common/stage.h`).",
        "",
        "## Cases that are not held to the reference",
        "",
    ]
    for c in CASES:
        if c.no_reference or c.loose_pct:
            why = c.no_reference or c.loose_pct[1]
            lines += textwrap.wrap(f"- `{c.name}`: {why}.", 96, subsequent_indent="  ")
    tight, standard = tier_pct("tight"), tier_pct("standard")
    w, h = FAMILY_SIZE
    wrap = lambda text: textwrap.wrap(text, 92)  # noqa: E731
    item = lambda text: textwrap.wrap(text, 92, subsequent_indent="  ")  # noqa: E731
    lines += ["", "## Scale and offset families", ""]
    lines += wrap("Every scene in `scenes/*.json`, and the paper's scenes as `paper_NAME` "
                  "where `../shared/paper-scenes` is present, gives a family of cases named "
                  "`BASE.MEMBER`:")
    lines += [""]
    lines += item(f"- `scaled_S`, S in {', '.join(short(x) for x in SCALES)}: every position "
                  "and size and each plane's displacement times S, each light's emission "
                  "times S^2 (so the radiance arriving stays), rendered by builds whose "
                  "world-unit constants are scaled too (`MAX_DISTANCE * S`, `FOG_SIGMA / "
                  "S^3`: `model_cflags`), the reference's alike;")
    lines += item(f"- `moved_A_D`, A in {', '.join(AXES)} and {AXES} (all three at once), D "
                  f"in {', '.join(short(x) for x in OFFSETS)}: camera, lights and objects "
                  "moved by D along A, each plane's displacement by its normal's share of it.")
    lines += [""]
    lines += wrap(f"Each is rendered at {w}x{h} by every stage and held to the tight tier "
                  f"({tight:g}% of the pixels over the rule; the standard tier is "
                  f"{standard:g}%) of the reference at the same scale and offset, except "
                  "where float is not enough (below). The model is not scale-invariant on "
                  "its own: the shadow ray starts `HIT_EPS` world units off the hit point, so "
                  "the soft-shadow terminators of a scaled scene differ from the original's; "
                  "every stage and the reference share that. `make test` runs the members "
                  f"{', '.join(f'`{m}`' for m in FAST_MEMBERS)} of `{FAST_BASE}` (every "
                  "stage), `make stress` all of them; `python -m bench.scale_table` renders "
                  "them all into the table of `bench/README.md`.")
    lines += ["", "## Where float is not enough", ""]
    lines += wrap("Bounds on the pixels over the rule where a stage in float cannot hold "
                  "the tier, each about 1.5 times the worst measured, so that a stage that "
                  "loses more still fails:")
    lines += [""]
    by_reason: dict[str, list[str]] = {}
    for limit in PRECISION_LIMITS:
        by_reason.setdefault(limit.reason, []).append(
            f"{limit.cases}, {limit.stages}: at most {limit.pct:g}%")
    for reason, bounds in by_reason.items():
        lines += item(f"- {reason[0].upper()}{reason[1:]}. Bounds: {'; '.join(bounds)}.")
    lines += ["", "## Known renderer bugs", "",
              "A check that one of these breaks is reported as an expected failure (xfail) "
              "until", "the renderer is fixed; then it passes.", ""]
    if not KNOWN_BUGS:
        lines += ["None open."]
    bugs: dict[str, list[str]] = {}
    for (name, what), (_, reason) in KNOWN_BUGS.items():
        bugs.setdefault(reason, []).append(f"`{name}` ({what})")
    for reason, where in bugs.items():
        text = reason[len("renderer bug: "):]
        lines += textwrap.wrap(f"- {text[0].upper()}{text[1:]}. Cases: {', '.join(where)}.", 96,
                               subsequent_indent="  ")
    return "\n".join(lines) + "\n"


def expected_files() -> dict[Path, str]:
    files = {STRESS_DIR / "README.md": readme_text()}
    for c in CASES:
        path = case_scene_path(c)
        if path not in files:
            files[path] = scene_text(c.make())
    return files


def write_all() -> list[Path]:
    STRESS_DIR.mkdir(parents=True, exist_ok=True)
    out = []
    for path, text in expected_files().items():
        path.write_text(text, encoding="ascii")
        out.append(path)
    return out


def reversed_scene(sc: Scene) -> Scene:
    """The same scene with its objects in reverse order."""
    return {**sc, "objects": list(reversed(sc["objects"]))}


def main(argv: list[str] | None = None) -> int:
    for path in write_all():
        print(path.relative_to(ROOT))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
