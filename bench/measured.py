"""`make measured`: this machine's measured table, the one truth the READMEs and slides quote.

Writes docs/measured/<machine>.json and docs/measured/<machine>.md (<machine>: the CPU model
and the number of CPUs): every figure the lab READMEs, the overview and the slides show, each
with a key, its value, the text a page shows and what exactly was measured, and above them
the machine (CPU, compiler, kernel, load), the date and the command. `make quote-figures`
then copies the texts into the READMEs (`<!--m KEY-->TEXT<!--/m-->`, scripts/quote_figures.py)
and `make slides` reads the same file; tests/test_quotes.py fails when a page and the table
disagree.

What is measured (every timed set alternates its builds, pinned to one core, one warm-up
round, then --rounds rounds; the minimum of each build counts, in CPU time, user + system,
the grader's clock, and in the renderer's wall-clock `seconds`):
- the ladder: every stage on the grader's timing scenes and on a 371-object mixed scene;
- lab 3 and 4 by kind: stages 2, 3 and 4 on the single-kind scenes;
- lab 6 by size: stages 5 and 6 on mixed scenes of 11 and 91 objects;
- knobs: stage 4 without the step bound (-DNO_STEP_BOUND) and with the bound test before the
  transform (-DBOUND_BEFORE_TRANSFORM), beside stage 5; stage 6 in file order
  (-DSHAPES_IN_FILE_ORDER);
- the grader's own timing protocol repeated for lab 3, with a copy of the reference as the
  "student": how many speed points noise alone costs a perfect submission;
- work: every stage's counting build at the lab tests' size (48x27) and at the grader's
  (160x90, the work ratios of the grade), and on mixed_50 at the timed size (the slides);
- static: the march's calls (lab 2) and its 256-bit instructions (lab 6), as the grader
  counts them.

- lab 7 at the sizes of its targets: stages 6 and 7 on mixed_370 and mixed_10 at 960x540,
  all.json and scene0 at 1920x1080, and their bound tests per step at 320x180 and 960x540;
- lab 8's threads: stage 8 on 1 to N threads (at least 2) on mixed_370 at 960x540, not
  pinned, on the wall clock (bench/threads.py), each tile's cost, and two one-thread copies
  at once against one alone; its figures (the scaling, the tiles' heat map) are written
  beside the table.

--stage N measures only stage N's figures (beside stages 1 and N-1, whose own figures stay
the table's) and adds them to the quoted table, noting the command and date: for a stage
added after the table was made, in a few minutes instead of a full run.

usage: python -m bench.measured [--rounds N] [--cpu C] [--quick] [--out DIR] [--stage N]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

from bench import common
from bench.common import Build, rel, sig3

OUT = common.ROOT / "docs" / "measured"
BUILD_ROOT = common.ROOT / "build" / "measured"
SIZE = (320, 180)          # the grader's picture and timing size (tolerances.toml)
COUNT_SIZE = (48, 27)      # the lab tests' counting size
GRADER_COUNT_SIZE = (160, 90)
TIMING = ("mixed_50", "paper/cones", "tori_50")  # the grader's timing scenes
KINDS = ("spheres_50", "boxes_50", "tori_50", "cones_50", "octahedra_50")
FRACTION = 0.8             # tolerances.toml: reference_fraction and work_fraction

# Not measured here: the paper's own figures, and its published code measured on a machine
# like this one (../shared/reference/rendering-model.md).
PAPER = {
    "paper.x2": (3.9, "3.9x", "paper: grouping by kind and inlining, all.json 1920x1080"),
    "paper.x3": (1.08, "1.08x", "paper: sqrt avoidance with 3x3 matrices, all.json"),
    "paper.x4": (1.77, "1.77x", "paper: enclosing spheres (early termination), all.json"),
    "paper.x5": (1.46, "1.46x", "paper: object-space rays (MVM precompute), all.json"),
    "paper.x6": (3.1, "3.1x", "paper: AVX2 over shapes, all.json (about)"),
    "paper.total": (None, "35-43x", "paper: in total over its baseline (35x on large mixed "
                    "scenes, 43x on octahedra only)"),
    "paper.sqrt": (0.98, "98%", "paper: fewer square roots from early termination"),
    "published.mixed_370": (44.4, "44.4x", "the published code measured here: mixed 371 "
                            "objects, 960x540, 73.2 s to 1.65 s"),
    "published.all": (33.9, "33.9x", "the published code measured here: all.json 1920x1080, "
                      "104.5 s to 3.08 s"),
}


# ----------------------------------------------------------------------------- formats

def secs(v: float) -> str:
    return f"{sig3(v)} s"


def factor(v: float) -> str:
    return f"{v:.2f}x"


def pct(v: float) -> str:
    return f"{100 * v:.0f}%" if abs(v) >= 0.095 else f"{100 * v:.1f}%"


def ratio(v: float) -> str:
    return f"{v:.3f}"


def geomean(values: list[float]) -> float:
    return math.exp(sum(math.log(v) for v in values) / len(values))


class Table:
    """The figures, in the order they were made."""

    def __init__(self) -> None:
        self.figures: dict[str, dict[str, Any]] = {}

    def put(self, key: str, value: float | None, fmt: Callable[[float], str] | str,
            what: str) -> None:
        if key in self.figures:
            raise KeyError(f"figure {key} made twice")
        text = fmt if isinstance(fmt, str) else fmt(value)
        self.figures[key] = {"value": value, "text": text, "what": what}

    def value(self, key: str) -> float:
        return float(self.figures[key]["value"])


# ----------------------------------------------------------------------------- scenes, builds

def scene_path(name: str) -> Path:
    if name.startswith("paper/"):
        return common.PAPER_SCENES / f"{name[6:]}.json"
    path = common.SCENES_DIR / f"{name}.json"
    if path.exists():
        return path
    return common.ensure_sweep_scenes([name])[name]


def short(name: str) -> str:
    """A scene's name in a key: paper/cones -> cones."""
    return name.split("/")[-1]


KNOBS = {"4nsb": (4, "-DNO_STEP_BOUND"), "4bbt": (4, "-DBOUND_BEFORE_TRANSFORM"),
         "6fo": (6, "-DSHAPES_IN_FILE_ORDER")}


def binary(tag: str, count: bool = False) -> Path:
    """The build of a stage ('3') or of a knob ('4nsb'), normal or counting."""
    if tag in KNOBS:
        stage, flags = KNOBS[tag]
        return common.build(Build(stage, BUILD_ROOT / f"knob-{tag}", extra_cflags=flags,
                                  count=count))
    return common.build(Build(int(tag), BUILD_ROOT / "stages", count=count))


# ----------------------------------------------------------------------------- timing

def alternate(bins: dict[str, Path], scene: Path, size: tuple[int, int], rounds: int,
              log: Callable[[str], None]) -> dict[str, dict[str, Any]]:
    """One warm-up round, then `rounds` rounds of every build in turn; minima per build."""
    out: dict[str, dict[str, Any]] = {k: {"cpu": [], "wall": [], "cycles": []} for k in bins}
    w, h = size
    for k, b in bins.items():  # warm-up: caches, page cache, frequency
        common.render(b, scene, w, h, pin=True)
    for _ in range(rounds):
        for k, b in bins.items():
            r = common.render(b, scene, w, h, pin=True)
            out[k]["cpu"].append(r["cpu_seconds"])
            out[k]["wall"].append(r["seconds"])
            out[k]["cycles"].append(r["cycles"])
    for k, m in out.items():
        m["best_cpu"], m["best_wall"] = min(m["cpu"]), min(m["wall"])
        m["best_cycles"] = m["cycles"][m["wall"].index(m["best_wall"])]
    log(f"  {rel(scene)} {w}x{h}: " + ", ".join(
        f"{k} {m['best_cpu']:.4f}" for k, m in out.items()))
    return out


def how(rounds: int, size: tuple[int, int], builds: int) -> str:
    return (f"{size[0]}x{size[1]}, {builds} builds alternating, minimum of {rounds} rounds "
            "after one warm-up")


def time_set(t: Table, tags: list[str], scene: str, size: tuple[int, int], rounds: int,
             log: Callable[[str], None], put_times: bool | tuple[str, ...] = True
             ) -> dict[str, dict[str, Any]]:
    """Time the builds `tags` side by side on one scene; cpu.SCENE.TAG and wall.SCENE.TAG
    of each (put_times True) or of those named (a tuple)."""
    bins = {tag: binary(tag) for tag in tags}
    got = alternate(bins, scene_path(scene), size, rounds, log)
    s = short(scene)
    if put_times:
        for tag, m in got.items():
            if put_times is not True and tag not in put_times:
                continue
            what = f"{label(tag)} on {scene}, {how(rounds, size, len(tags))}"
            t.put(f"cpu.{s}.{tag}", m["best_cpu"], secs, f"minimum CPU time: {what}")
            t.put(f"wall.{s}.{tag}", m["best_wall"], secs, f"minimum `seconds`: {what}")
    return got


def label(tag: str) -> str:
    if tag in KNOBS:
        stage, flags = KNOBS[tag]
        return f"stage {stage} {flags}"
    return f"stage {tag}"


def put_overall(t: Table, got: dict[str, dict[str, Any]], scene: str, stages: list[int],
                note: str) -> None:
    """x.SCENE.1toN: stage N over stage 1, for the paper's last stage (6) and every later
    one."""
    for n in stages:
        if n >= 6 and "1" in got and str(n) in got:
            t.put(f"x.{short(scene)}.1to{n}", got["1"]["best_cpu"] / got[str(n)]["best_cpu"],
                  factor, f"stage {n} over stage 1, minimum CPU times, {scene}, {note}")


def put_steps(t: Table, got: dict[str, dict[str, Any]], scene: str, stages: list[int],
              note: str) -> None:
    """x.SCENE.N: stage N-1 over stage N in CPU time, xw.SCENE.N in `seconds`."""
    s = short(scene)
    for prev, n in zip(stages, stages[1:]):
        a, b = got[str(prev)], got[str(n)]
        t.put(f"x.{s}.{n}", a["best_cpu"] / b["best_cpu"], factor,
              f"stage {n} over stage {prev}, minimum CPU times, {scene}, {note}")
        t.put(f"xw.{s}.{n}", a["best_wall"] / b["best_wall"], factor,
              f"stage {n} over stage {prev}, minimum `seconds`, {scene}, {note}")


# ----------------------------------------------------------------------------- counting

def counts(tag: str, scene: str, size: tuple[int, int]) -> dict[str, Any]:
    return common.render(binary(tag, count=True), scene_path(scene), *size)


def per_step(line: dict[str, Any]) -> dict[str, float]:
    """The work metrics of one counting run, per step (and per pixel, per object)."""
    w, f = line["work"], line["flops"]
    steps = w["steps"]
    pixels = line["width"] * line["height"]
    objects = line["objects"]
    return {
        "steps_px": steps / pixels, "primary_px": line["primary_steps"] / pixels,
        "shadow_px": (steps - line["primary_steps"]) / pixels,
        "flops_step": f["march"]["total"] / steps, "sqrt_step": f["march"]["sqrt"] / steps,
        "sqrt_eval": f["march"]["sqrt"] / w["exact_evals"] if w["exact_evals"] else 0.0,
        "exact_step": w["exact_evals"] / steps, "exact_obj": w["exact_evals"] / steps / objects,
        "bound_step": w["bound_evals"] / steps, "mvm_step": w["mvm"] / steps,
        "mvm_obj": w["mvm"] / steps / objects, "shade_share": f["shade"]["total"] / f["total"],
        "evals_px": w["exact_evals"] / pixels,
    }


WORK_TEXT = {"steps_px": ("sig3", "march steps per pixel (primary and shadow rays)"),
             "primary_px": ("sig3", "primary-ray steps per pixel"),
             "shadow_px": ("sig3", "shadow-ray steps per pixel"),
             "flops_step": ("sig3", "march flops per step (weighted total)"),
             "sqrt_step": ("sig3", "square roots in the march per step"),
             "sqrt_eval": ("ratio", "square roots in the march per exact evaluation"),
             "exact_step": ("sig3", "exact distance evaluations per step"),
             "exact_obj": ("ratio", "exact evaluations per step and object"),
             "bound_step": ("sig3", "bound tests per step"),
             "mvm_step": ("sig3", "matrix-vector products per step"),
             "mvm_obj": ("ratio", "matrix-vector products per step and object"),
             "shade_share": ("pct", "share of the flops in shading"),
             "evals_px": ("sig3", "exact evaluations per pixel")}
FORMATS: dict[str, Callable[[float], str]] = {"sig3": sig3, "ratio": ratio, "pct": pct,
                                              "factor": factor, "secs": secs}


def put_work(t: Table, prefix: str, tag: str, scene: str, size: tuple[int, int],
             keys: tuple[str, ...] | None = None) -> dict[str, float]:
    m = per_step(counts(tag, scene, size))
    for k, v in m.items():
        if keys is None or k in keys:
            fmt, what = WORK_TEXT[k]
            t.put(f"{prefix}.{k}", v, FORMATS[fmt],
                  f"{what}: {label(tag)}, counting build, {scene} {size[0]}x{size[1]}")
    return m


# ----------------------------------------------------------------------------- the sets

def put_target(t: Table, n: int, prev: int, g: float) -> None:
    """xg.N, stage N over N-1 in CPU time on the timing scenes, and lab N's full-marks
    speedup from it. Not for a threaded stage: its gain is in wall-clock time on several
    cores, which one pinned core cannot show (bench/threads.py measures it), and its
    lab's target comes from the grader's own timing (grader/tolerances.toml)."""
    threaded = common.threaded_stage(n)
    t.put(f"xg.{n}", g, factor, f"stage {n} over stage {prev}: geometric mean over the "
          f"grader's timing scenes {', '.join(TIMING)} of the CPU-time speedups" + (
              " (a threaded stage: CPU time shows nothing of its threads)" if threaded
              else ""))
    if not threaded:
        t.put(f"target.{n}", 1 + FRACTION * (g - 1), factor,
              f"lab {n}'s full-marks speedup from xg.{n}: 1 + {FRACTION} x (xg - 1)")


def measure(rounds: int, quick: bool, log: Callable[[str], None]) -> Table:
    t = Table()
    stages = common.existing_stages()
    size = (64, 36) if quick else SIZE
    big = (32, 18) if quick else SIZE
    all_tags = [str(n) for n in stages]

    log("the ladder on the grader's timing scenes")
    ladder = {}
    for scene in TIMING:
        got = time_set(t, all_tags, scene, size, rounds, log)
        ladder[scene] = got
        note = how(rounds, size, len(all_tags))
        put_steps(t, got, scene, stages, note)
        put_overall(t, got, scene, stages, note)
    for prev, n in zip(stages, stages[1:]):
        put_target(t, n, prev, geomean([t.value(f"x.{short(s)}.{n}") for s in TIMING]))
    m50 = ladder["mixed_50"]
    for n in stages:
        c = m50[str(n)]
        t.put(f"cycles.mixed_50.{n}", c["best_cycles"], sig3,
              f"time-stamp cycles of stage {n}'s fastest run, mixed_50 {size[0]}x{size[1]}")

    log("the ladder on 371 objects")
    r370 = max(3, rounds // 2) if rounds > 1 else 1  # stage 1 takes seconds a run here
    got = time_set(t, all_tags, "mixed_370", big, r370, log)
    note = how(r370, big, len(all_tags))
    put_steps(t, got, "mixed_370", stages, note)
    put_overall(t, got, "mixed_370", stages, note)

    log("labs 3 and 4 by kind")
    for scene in KINDS:
        if scene in TIMING:
            continue
        got = time_set(t, ["2", "3", "4"], scene, size, rounds, log, put_times=False)
        put_steps(t, got, scene, [2, 3, 4], how(rounds, size, 3))

    log("lab 6 by scene size")
    for scene in ("mixed_10", "mixed_90"):
        got = time_set(t, ["5", "6"], scene, size, rounds, log, put_times=False)
        put_steps(t, got, scene, [5, 6], how(rounds, size, 2))

    log("knobs: the step bound and the order of lab 4, the shape order of lab 6")
    order_x, step_x, after_x = [], [], []
    for scene in TIMING:
        got = time_set(t, ["4", "4nsb", "4bbt", "5"], scene, size, rounds, log,
                       put_times=("4nsb", "4bbt") if scene == "mixed_50" else False)
        s, note = short(scene), how(rounds, size, 4)
        c = {k: v["best_cpu"] for k, v in got.items()}
        t.put(f"x.{s}.stepbound", c["4nsb"] / c["4"], factor,
              f"stage 4 over stage 4 -DNO_STEP_BOUND, CPU, {scene}, {note}")
        t.put(f"x.{s}.order", c["4"] / c["4bbt"], factor,
              f"stage 4 -DBOUND_BEFORE_TRANSFORM over stage 4, CPU, {scene}, {note}")
        t.put(f"x.{s}.5over4bbt", c["4bbt"] / c["5"], factor,
              f"stage 5 over stage 4 -DBOUND_BEFORE_TRANSFORM, CPU, {scene}, {note}")
        t.put(f"x.{s}.5over4", c["4"] / c["5"], factor,
              f"stage 5 over stage 4 in the same rounds, CPU, {scene}, {note}")
        t.put(f"share.{s}.order", math.log(c["4"] / c["4bbt"]) / math.log(c["4"] / c["5"]),
              pct, f"the share of lab 5's gain (log of the speedup) that stage 4 with the "
              f"bound test first already has, {scene}")
        order_x.append(c["4"] / c["4bbt"])
        step_x.append(c["4nsb"] / c["4"])
        after_x.append(c["4bbt"] / c["5"])
    t.put("xg.order", geomean(order_x), factor, "geometric mean over the timing scenes of "
          "x.SCENE.order")
    t.put("xg.5over4bbt", geomean(after_x), factor, "geometric mean over the timing scenes "
          "of x.SCENE.5over4bbt")
    t.put("xg.stepbound", geomean(step_x), factor, "geometric mean over the timing scenes of "
          "x.SCENE.stepbound")
    t.put("share.order", math.log(geomean(order_x)) / math.log(
        geomean(order_x) * geomean(after_x)), pct, "the share of lab 5's gain (log of the "
          "speedup, geometric mean over the timing scenes) that stage 4 with the bound test "
          "first already has")
    got = time_set(t, ["6", "6fo"], "mixed_370", big, rounds, log, put_times=False)
    t.put("x.mixed_370.order6", got["6fo"]["best_cpu"] / got["6"]["best_cpu"], factor,
          f"stage 6 over stage 6 -DSHAPES_IN_FILE_ORDER, CPU, mixed_370, "
          f"{how(rounds, big, 2)}")

    log("the grader's timing protocol, repeated, on lab 3")
    noise(t, quick, size, log)

    log("counting builds")
    for n in stages:
        put_work(t, f"w.{n}", str(n), "mixed_50", COUNT_SIZE)
    put_work(t, "w.4nsb", "4nsb", "mixed_50", COUNT_SIZE, ("exact_step", "exact_obj"))
    for n in (2, 3):
        put_work(t, f"w.spheres_50.{n}", str(n), "spheres_50", COUNT_SIZE, ("sqrt_eval",))
    for scene in KINDS:
        for n in (3, 4):
            put_work(t, f"w.{scene}.{n}", str(n), scene, COUNT_SIZE, ("exact_step",))
    for scene in ("mixed_10", "mixed_90"):
        for n in (5, 6):
            put_work(t, f"w.{scene}.{n}", str(n), scene, COUNT_SIZE,
                     ("exact_step", "bound_step"))
    for tag in ("6", "6fo"):
        put_work(t, f"w.mixed_370.{tag}", tag, "mixed_370", COUNT_SIZE, ("exact_step",))
    t.put("w.sqrt_fewer", 1 - t.value("w.4.sqrt_step") / t.value("w.2.sqrt_step"), pct,
          "fewer square roots in the march per step, stage 4 against stage 2, mixed_50 48x27")

    log("the grader's work ratios")
    grader_work(t, stages)
    log("the slides' counts on mixed_50 at the timed size")
    for n in stages:
        put_counts(t, n, size)

    log("static checks")
    static_figures(t, stages)
    if CULLING in stages:
        culling_figures(t, rounds, quick, log)
    if THREADS in stages:
        log("threads: stage 8 on 1 to N threads")
        threads_set(t, quick, rounds, log)
    for key, (v, text, what) in PAPER.items():
        t.put(key, v, text, what)
    return t


THREADS = 8  # the stage on many cores
THREADS_SIZE = (960, 540)  # the and the paper's size of mixed 371
FIGURES: dict[str, Path] = {}  # figures a set drew, to be written beside the table


def threads_set(t: Table, quick: bool, rounds: int, log: Callable[[str], None]) -> None:
    """Lab 8: stage 8's scaling, its tiles' costs and two copies at once (bench/threads.py),
    on the CPUs this process may use, not pinned: threads need more than one core."""
    from bench import threads as thr

    size = (64, 36) if quick else THREADS_SIZE
    timed = binary("8")
    knob = common.build(Build(8, BUILD_ROOT / "knob-tilecosts", extra_cflags="-DTILE_COSTS"))
    scene = scene_path("mixed_370")
    counts = list(range(1, max(2, thr.cpus()) + 1))
    load0 = os.getloadavg()[0]
    with thr.claimed_cores() as claim:
        rows = thr.scaling(timed, scene, size, counts, rounds, log)
        costs = thr.tile_costs(knob, scene, size)
        copies = thr.two_copies(timed, scene, size, max(1, rounds // 2), log)
    where = (f"stage 8 on mixed_370 {size[0]}x{size[1]}, threads {counts[0]} to {counts[-1]} "
             f"alternating, minimum wall-clock `seconds` of {rounds} rounds after one warm-up, "
             f"not pinned" + (", the session's CPU weight raised (autogroup nice -20)"
                              if claim.held else ", at the session's share of the machine"))
    for r in rows:
        n = r["threads"]
        t.put(f"wall.mixed_370.8t{n}", r["seconds"], secs, f"{n} thread(s): {where}")
        t.put(f"cpu.mixed_370.8t{n}", r["cpu_seconds"], secs,
              f"minimum CPU time (all threads) on {n} thread(s): {where}")
        if n > 1:
            t.put(f"xt.mixed_370.{n}", r["speedup"], factor, f"{n} threads over one: {where}")
            t.put(f"eff.mixed_370.{n}", r["efficiency"], pct,
                  f"parallel efficiency (speedup / threads) on {n} threads: {where}")
            t.put(f"kf.mixed_370.{n}", r["karp_flatt"], pct, f"Karp-Flatt serial fraction "
                  f"(n / speedup - 1) / (n - 1) on {n} threads: {where}")
    t.put("threads.cpus", thr.cpus(), lambda v: f"{v:.0f}", "the CPUs the measuring "
          "process may use (sched_getaffinity)")
    t.put("threads.load", load0, lambda v: f"{v:.1f}", f"the load average (1 minute) when "
          f"the threads set began: {where}")
    ordered = [costs[k] for k in sorted(costs, key=lambda k: (k[1], k[0]))]
    what = (f"each 16x16 tile's time-stamp cycles (the least of {thr.COST_RUNS} runs), stage 8 "
            f"-DTILE_COSTS on one thread, mixed_370 {size[0]}x{size[1]}")
    t.put("tiles.max_mean", max(ordered) / (sum(ordered) / len(ordered)), lambda v: f"{v:.0f}",
          f"the costliest tile over the mean tile: {what}")
    t.put("tiles.zero_share", sum(c < 0.1 * sum(ordered) / len(ordered) for c in ordered) /
          len(ordered), pct, f"the share of tiles that cost under a tenth of the mean: {what}")
    for n in (2, 16):
        sched = thr.schedule_speedups(ordered, n)
        for kind in ("static", "dynamic"):
            how_dealt = ("n equal runs of consecutive tiles, dealt out in advance" if
                         kind == "static" else "the next tile to the first thread free")
            t.put(f"tiles.{kind}.{n}", sched[kind], factor, f"the speedup on {n} threads that "
                  f"the tiles' costs alone allow with OpenMP's {kind} schedule ({how_dealt}): "
                  f"{what}")
    if copies:
        t.put("copies.mixed_370", copies["ratio"], ratio, f"two one-thread renders at once on "
              f"two cores (the slower of the two) over one alone, minima of "
              f"{max(1, rounds // 2)} rounds, stage 8 mixed_370 {size[0]}x{size[1]}")
    best = min(r["seconds"] for r in rows)
    written = size[0] * size[1] * (3 * 4 + 3 * 4 + 4 + 4 + 4)  # colour, normal, depth, id, steps
    t.put("fb.mb_s", written / best / 1e6, lambda v: f"{v:.0f} MB/s", f"the framebuffer's "
          f"bytes (36 per pixel) over the fastest render: {where}")
    t.put("cache.l2_kib", thr.cache_kib(2), lambda v: f"{v:.0f} KiB", "the level-2 cache of "
          "one core (/sys/devices/system/cpu/cpu0/cache; 0 where the system does not say)")
    t.put("cache.l3_kib", thr.cache_kib(3), lambda v: f"{v:.0f} KiB", "the level-3 cache, "
          "shared by the cores (/sys/devices/system/cpu/cpu0/cache)")
    data = {"rows": rows, "width": size[0], "height": size[1], "scene": "mixed_370",
            "rounds": rounds, "cpus": thr.cpus(), "load_before": [round(load0, 2)],
            "load_after": [round(os.getloadavg()[0], 2)]}
    tmp = BUILD_ROOT / "threads"
    FIGURES["scaling"] = thr.figure_scaling(rows, tmp / "scaling.png", f"stage 8, mixed_370 "
                                            f"{size[0]}x{size[1]}: minimum of {rounds} rounds, "
                                            f"load {data['load_before'][0]} -> "
                                            f"{data['load_after'][0]}")
    FIGURES["tile-costs"] = thr.figure_tiles(costs, size, tmp / "tile_costs.png",
                                             f"stage 8: each 16x16 tile's time on one "
                                             f"thread, mixed_370 {size[0]}x{size[1]}")


def noise(t: Table, quick: bool, size: tuple[int, int], log: Callable[[str], None]) -> None:
    """Lab 3 graded as the grader times it, with a copy of the reference as the student."""
    from grader import score

    repeats, warmup, rounds = (1, 1, 1) if quick else (5, 1, 5)
    starter, solution = binary("2"), binary("3")
    student = BUILD_ROOT / "noise" / "render"
    student.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy2(solution, student)
    fractions, speedups, targets = [], [], []
    for _ in range(repeats):
        per_scene = []
        for scene in TIMING:
            bins = {"starter": starter, "solution": solution, "student": student}
            best = {k: math.inf for k in bins}
            for r in range(warmup + rounds):
                for k, b in bins.items():
                    cpu = common.render(b, scene_path(scene), *size, pin=True)["cpu_seconds"]
                    if r >= warmup:
                        best[k] = min(best[k], cpu)
            per_scene.append((best["starter"] / best["student"],
                              best["starter"] / best["solution"]))
        g = geomean([a for a, _ in per_scene])
        target = geomean([1 + FRACTION * (b - 1) for _, b in per_scene])
        speedups.append(g)
        targets.append(target)
        fractions.append(score.linear(g, 1.0, target))
    log(f"  lab 3 under the grader's protocol: speedups {['%.3f' % s for s in speedups]}, "
        f"speed fractions {['%.2f' % f for f in fractions]}")
    what = (f"lab 3 graded {repeats} times with the grader's timing ({warmup} warm-up and "
            f"{rounds} rounds per scene on {', '.join(TIMING)}, {size[0]}x{size[1]}; the "
            "starter, the reference and a copy of the reference as the student in turn)")
    t.put("noise.3.n", repeats, lambda v: f"{v:.0f}", f"how many times: {what}")
    t.put("noise.3.speedup_min", min(speedups), factor, f"lowest speedup of the copy: {what}")
    t.put("noise.3.speedup_max", max(speedups), factor, f"highest speedup of the copy: {what}")
    t.put("noise.3.target", statistics.median(targets), factor, f"the median full-marks "
          f"target of those grades: {what}")
    t.put("noise.3.spread", (max(speedups) - min(speedups)) / (statistics.median(targets) - 1),
          pct, f"the spread of the copy's speedups (highest less lowest) as a share of the "
          f"way from the floor (1x) to the target: {what}")
    t.put("noise.3.fraction_min", min(fractions), pct, f"the lowest share of the speed points "
          f"the copy earned: {what}")
    t.put("noise.3.fraction_median", statistics.median(fractions), pct,
          f"the median share of the speed points the copy earned: {what}")


def put_counts(t: Table, n: int, size: tuple[int, int]) -> None:
    """The slides' counts of stage n on mixed_50 at the timed size (counting build), and its
    flops per time-stamp cycle over its fastest timed run (cycles.mixed_50.n, put before)."""
    line = counts(str(n), "mixed_50", size)
    f, w = line["flops"], line["work"]
    for key, v, what in (("flops", f["total"], "flops (weighted total)"),
                         ("march_flops", f["march"]["total"], "march flops"),
                         ("sqrt", f["sqrt"], "square roots"),
                         ("exact_evals", w["exact_evals"], "exact evaluations"),
                         ("bound_evals", w["bound_evals"], "bound tests"),
                         ("mvm", w["mvm"], "matrix-vector products"),
                         ("steps", w["steps"], "march steps")):
        t.put(f"c.{n}.{key}", v, sig3, f"{what}: stage {n}, counting build, mixed_50 "
              f"{size[0]}x{size[1]}")
    t.put(f"fpc.{n}", f["total"] / t.value(f"cycles.mixed_50.{n}"), lambda v: f"{v:.2f}",
          f"flops per time-stamp cycle: stage {n}'s count over its fastest run's cycles, "
          f"mixed_50 {size[0]}x{size[1]}")

def grader_work(t: Table, stages: list[int]) -> None:
    """Each lab's work metric from the counting build's counters where they count what the
    grader counts (the grader counts by valgrind, grader/work.py; instructions have no
    counter here): reference / starter per step."""
    from grader.config import load_rules
    from grader.grade import steps_of

    counters = {"sqrt_per_step": lambda d: d["flops"]["march"]["sqrt"]}
    rules = load_rules()
    for n in stages[1:]:
        metric = rules.lab(n).work_metric
        if metric not in counters:
            continue

        def per_step(data: dict, metric: str = metric) -> float:
            return float(counters[metric](data)) / steps_of(data)

        ratios = []
        for scene in TIMING:
            ref = per_step(counts(str(n), scene, GRADER_COUNT_SIZE))
            start = per_step(counts(str(n - 1), scene, GRADER_COUNT_SIZE))
            ratios.append(ref / start)
            t.put(f"gw.{n}.{short(scene)}", ref / start, ratio,
                  f"lab {n}'s {metric}, reference over starter, {scene} "
                  f"{GRADER_COUNT_SIZE[0]}x{GRADER_COUNT_SIZE[1]}")
        g = geomean(ratios)
        t.put(f"gw.{n}", g, ratio, f"lab {n}'s work ratio as graded: geometric mean over the "
              "timing scenes of gw.N.SCENE")
        t.put(f"gwt.{n}", 1 - FRACTION * (1 - g), ratio, f"lab {n}'s full-marks work ratio: "
              f"1 - {FRACTION} x (1 - gw.{n})")


def static_figures(t: Table, stages: list[int]) -> None:
    from grader import marchcalls, static

    common_fns = static.common_functions(common.ROOT / "common")
    for n in stages:
        dump = subprocess.run(["objdump", "-d", "--no-show-raw-insn", str(binary(str(n)))],
                              capture_output=True, text=True, check=True).stdout
        ymm = sum(static.ymm_by_function(dump, common_fns).values())
        t.put(f"ymm.{n}", ymm, lambda v: f"{v:.0f}", f"instructions with a %ymm operand in "
              f"stage {n}'s own functions (the grader's lab 6 check)")
        calls = marchcalls.calls_in_march(dump, common_fns)
        t.put(f"calls.{n}", len(calls), lambda v: f"{v:.0f}",
              f"calls left in stage {n}'s march (the grader's lab 2 check)")


# ----------------------------------------------------------------------------- lab 7

CULLING = 7  # the stage whose gain grows with the picture and the scene
# lab 7's sizes beyond the grader's: the issue's targets, stage 7 over stage 6
CULLING_SETS = (("mixed_370", (960, 540)), ("paper/all", (1920, 1080)),
                ("paper/scene0", (1920, 1080)), ("mixed_10", (960, 540)))


def culling_figures(t: Table, rounds: int, quick: bool, log: Callable[[str], None]) -> None:
    """Lab 7 at the sizes of its targets (x7.SCENE, growth.N), and its bound tests per
    step at 320x180 and 960x540 (a 16x16 tile of a 48x27 picture is a third of it)."""
    n, prev = CULLING, CULLING - 1
    log("lab 7 at the paper's sizes")
    best: dict[str, dict[str, float]] = {}
    for scene, size in CULLING_SETS:
        if scene.startswith("paper/") and not scene_path(scene).exists():
            continue
        size = (size[0] // 10, size[1] // 10) if quick else size
        got = time_set(t, [str(prev), str(n)], scene, size, max(3, rounds // 3), log,
                       put_times=False)
        best[scene] = {k: v["best_cpu"] for k, v in got.items()}
        s = short(scene)
        t.put(f"x7.{s}", best[scene][str(prev)] / best[scene][str(n)], factor,
              f"stage {n} over stage {prev}, minimum CPU times, {scene} {size[0]}x{size[1]}, "
              f"{how(max(3, rounds // 3), size, 2)}")
        for tag in (str(prev), str(n)):
            t.put(f"cpu7.{s}.{tag}", best[scene][tag], secs, f"minimum CPU time: stage {tag} "
                  f"on {scene} {size[0]}x{size[1]}, {how(max(3, rounds // 3), size, 2)}")
    for tag in (str(prev), str(n)):
        t.put(f"growth.{tag}", best["mixed_370"][tag] / best["mixed_10"][tag], factor,
              f"stage {tag}'s CPU time on mixed_370 over mixed_10, the same size (960x540)")
    for tag in (str(prev), str(n)):
        put_work(t, f"ws.{tag}", tag, "mixed_50", SIZE, ("bound_step", "exact_step"))
        put_work(t, f"wl.{tag}", tag, "mixed_370", (96, 54) if quick else (960, 540),
                 ("bound_step", "exact_step", "steps_px"))
    t.put("wl.bound_fewer", 1 - t.value(f"wl.{n}.bound_step") / t.value(f"wl.{prev}.bound_step"),
          pct, f"fewer bound tests per step, stage {n} against stage {prev}, mixed_370 960x540")


def stage_figures(n: int, rounds: int, quick: bool, log: Callable[[str], None]) -> Table:
    """The figures of stage n alone, beside stage n-1 (and stage 1): for a stage added to a
    table measured before it, without measuring every stage again."""
    t = Table()
    size = (64, 36) if quick else SIZE
    prev, tags = n - 1, ["1", str(n - 1), str(n)]
    log(f"stage {n} beside stages 1 and {prev} on the grader's timing scenes")
    for scene in TIMING:
        got = time_set(t, tags, scene, size, rounds, log, put_times=(str(n),))
        note = how(rounds, size, len(tags))
        put_steps(t, got, scene, [prev, n], note)
        put_overall(t, got, scene, [n], note)
        if scene == "mixed_50":
            t.put(f"cycles.mixed_50.{n}", got[str(n)]["best_cycles"], sig3,
                  f"time-stamp cycles of stage {n}'s fastest run, mixed_50 "
                  f"{size[0]}x{size[1]}")
    put_target(t, n, prev, geomean([t.value(f"x.{short(s)}.{n}") for s in TIMING]))
    r370 = max(3, rounds // 2) if rounds > 1 else 1
    got = time_set(t, tags, "mixed_370", size, r370, log, put_times=(str(n),))
    put_steps(t, got, "mixed_370", [prev, n], how(r370, size, len(tags)))
    put_overall(t, got, "mixed_370", [n], how(r370, size, len(tags)))
    put_work(t, f"w.{n}", str(n), "mixed_50", COUNT_SIZE)
    grader_work(t, [prev, n])
    put_counts(t, n, size)
    static_figures(t, [n])
    if n == CULLING:
        culling_figures(t, rounds, quick, log)
    if n == THREADS:
        threads_set(t, quick, rounds, log)
    return t


def merge(path: Path, added: Table, info: dict[str, Any], command: str) -> dict[str, Any]:
    """The table at `path` with the figures of `added` (new keys, or keys of the stage
    measured again), and a note of when and how they were measured."""
    data = common.read_json(path)
    for key, figure in added.figures.items():
        figure["what"] += f" ({command}, {time.strftime('%Y-%m-%d')})"
        data["figures"][key] = figure
    data.setdefault("added", []).append({"command": command, "date": time.strftime("%Y-%m-%d"),
                                         "machine": info, "figures": len(added.figures)})
    return data


# ----------------------------------------------------------------------------- output

def machine(args: argparse.Namespace, started: float, load0: tuple[float, ...]) -> dict:
    cc = subprocess.run([os.environ.get("CC", "cc"), "--version"], capture_output=True,
                        text=True, check=False).stdout.splitlines()
    return {"cpu": cpu_model(), "cpus": os.cpu_count(), "compiler": cc[0] if cc else "?",
            "kernel": platform.release(), "core": os.environ.get("BENCH_CPU"),
            "load_before": [round(x, 2) for x in load0],
            "load_after": [round(x, 2) for x in os.getloadavg()],
            "minutes": round((time.monotonic() - started) / 60, 1)}


def cpu_model() -> str:
    from grader import build
    return build.cpu_model() or platform.processor() or "unknown CPU"


def slug(model: str, cpus: int | None) -> str:
    words = re.sub(r"\((r|tm)\)|\bcpu\b|@", " ", model.lower())
    name = "-".join(re.findall(r"[a-z0-9.]+", words)).replace(".", "-")
    return f"{name}-{cpus or 1}cpu"


def markdown(data: dict[str, Any]) -> str:
    m = data["machine"]
    lines = [f"# Measured: {m['cpu']}, {m['cpus']} CPUs", "",
             f"Made by `{data['command']}` on {data['date']} ({m['compiler']}, Linux "
             f"{m['kernel']}; load average {m['load_before'][0]} before, "
             f"{m['load_after'][0]} after; {m['minutes']} minutes). The figures the READMEs "
             "and slides quote; `docs/measured/README.md` says how they are made and quoted.",
             "", "| key | figure | what |", "| --- | --- | --- |"]
    for key, f in data["figures"].items():
        lines.append(f"| `{key}` | {f['text']} | {f['what']} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=9, help="timed rounds per set (default 9)")
    ap.add_argument("--cpu", default=None, help="the core of the timed runs (default: the "
                    "last one)")
    ap.add_argument("--quick", action="store_true", help="tiny pictures, one round: checks "
                    "the tool, measures nothing worth quoting")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--stage", type=int, default=None, help="measure only this stage's "
                    "figures (beside the stage before) and add them to the quoted table")
    args = ap.parse_args(argv)
    os.environ["BENCH_CPU"] = args.cpu or str((os.cpu_count() or 1) - 1)
    started, load0 = time.monotonic(), os.getloadavg()
    con = common.console()

    def log(message: str) -> None:
        con.print(message, markup=False)

    if args.stage is not None:
        return add_stage(args, started, load0, log)
    table = measure(1 if args.quick else args.rounds, args.quick, log)
    info = machine(args, started, load0)
    command = "make measured" + (" QUICK=1" if args.quick else "") + (
        f" ROUNDS={args.rounds}" if args.rounds != 9 and not args.quick else "")
    data = {"machine": info, "date": time.strftime("%Y-%m-%d"), "command": command,
            "quick": args.quick, "figures": table.figures}
    name = slug(info["cpu"], info["cpus"]) + ("-quick" if args.quick else "")
    path = common.write_json(args.out / f"{name}.json", data)
    from grader import imageio
    imageio.atomic_write_bytes(args.out / f"{name}.md", markdown(data).encode())
    write_figures(args.out, name)
    con.print(f"measured: {rel(path)} and {rel(args.out / f'{name}.md')} "
              f"({len(table.figures)} figures, {info['minutes']} minutes)", markup=False)
    return 0


def write_figures(out: Path, name: str) -> None:
    """The figures a set drew, beside the table: NAME-scaling.png, NAME-tile-costs.png."""
    for what, path in FIGURES.items():
        shutil.copyfile(path, out / f"{name}-{what}.png")


def add_stage(args: argparse.Namespace, started: float, load0: tuple[float, ...],
              log: Callable[[str], None]) -> int:
    """--stage N: stage N's figures, added to the quoted table (--quick: to a copy)."""
    from bench import quotes

    table = stage_figures(args.stage, 1 if args.quick else args.rounds, args.quick, log)
    info = machine(args, started, load0)
    command = f"make measured STAGE={args.stage}" + (" QUICK=1" if args.quick else "")
    source = quotes.quoted_table(common.ROOT)
    data = merge(source, table, info, command)
    if f"target.{args.stage}" not in table.figures:  # a threaded stage has none (put_target)
        data["figures"].pop(f"target.{args.stage}", None)
    path = args.out / (source.stem + ("-quick" if args.quick else "") + ".json")
    if args.quick:
        data["quick"] = True
    common.write_json(path, data)
    from grader import imageio
    imageio.atomic_write_bytes(path.with_suffix(".md"), markdown(data).encode())
    write_figures(args.out, path.stem)
    log(f"measured: {len(table.figures)} figures of stage {args.stage} added to {rel(path)} "
        f"({info['minutes']} minutes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
