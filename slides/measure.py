"""measure.py: the numbers and pictures of the slides, made at build time.

usage: python slides/measure.py --out build/slides [--build build] [--stages "1 2 3 4 5 6"]
           [--numbers auto|bench|measure] [--scene scenes/mixed_50.json] [--size 240x135]
           [--picture-size 480x270] [--rounds 5] [--cpu N] [--jobs 2]

Writes OUT/data/metrics.json and OUT/img/*.png. Pictures always come from the renderers
just built (BUILD/solutionN/render): each stage's picture of the scene, its difference from
the stage before under the image tolerance, and the step heat map. Numbers (time, flops,
work) come from BUILD/bench/results.csv when --numbers is bench, or auto and the file is
newer than every source of the stages; otherwise they are measured here, small and fast:
the counting build (BUILD/solutionN-count/render) for flops and work, and the minimum of
--rounds alternating runs (stage 1, 2, ..., 6, then again), pinned with taskset, for time.
Nothing is redone while the binaries, the scene, results.csv and these settings are the
same (a fingerprint in metrics.json).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

import figures  # noqa: E402  (beside this file)

TOLERANCES = ROOT / "grader" / "tolerances.toml"
# Work counters of a counting build's JSON line ("work") and of results.csv ("work_*").
WORK_KEYS = ("steps", "exact_evals", "bound_evals", "mvm", "normals")


class MeasureError(RuntimeError):
    pass


def log(message: str) -> None:
    print(f"slides: {message}", flush=True)


def render(binary: Path, scene: Path, w: int, h: int, out: Path | None = None,
           aov: str | None = None, cpu: str | None = None) -> dict[str, Any]:
    """One run of a renderer: its JSON line."""
    cmd = [str(binary), str(scene), "-W", str(w), "-H", str(h)]
    if out is not None:
        cmd += ["-o", str(out)]
    if aov:
        cmd += ["--aov", aov]
    if cpu is not None:
        cmd = ["taskset", "-c", cpu, *cmd]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise MeasureError(f"{' '.join(cmd)}: exit {proc.returncode}: {proc.stderr.strip()}")
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if len(lines) != 1:
        raise MeasureError(f"{' '.join(cmd)}: expected one JSON line, got {proc.stdout!r}")
    return json.loads(lines[0])


def tolerance() -> tuple[int, float]:
    """(threshold, max bad fraction) of the standard picture tier, from the grader."""
    rule = tomllib.loads(TOLERANCES.read_text(encoding="utf-8"))["picture"]["standard"]
    return int(rule["threshold"]), float(rule["max_bad_fraction"])


def to_png(ppm: Path, png: Path) -> np.ndarray:
    """The picture of a PPM file saved as PNG; returns its pixels."""
    with Image.open(ppm) as im:
        rgb = im.convert("RGB")
    rgb.save(png)
    return np.asarray(rgb, dtype=np.int16)


def difference(x: np.ndarray, y: np.ndarray, what: str) -> np.ndarray:
    """|dR| + |dG| + |dB| of every pixel of two pictures."""
    if x.shape != y.shape:
        raise MeasureError(f"{what} differ in size")
    return np.abs(x - y).sum(axis=2)


def compare(total: np.ndarray, threshold: int) -> dict[str, Any]:
    """The image tolerance's count: pixels with |dR| + |dG| + |dB| > threshold."""
    return {"bad": int((total > threshold).sum()), "changed": int((total > 0).sum()),
            "pixels": int(total.size), "max_diff": int(total.max())}


def diff_map(total: np.ndarray, y: np.ndarray, threshold: int, out: Path) -> None:
    """y dimmed to grey; pixels that changed at all in amber, beyond the threshold in red."""
    grey = (y.mean(axis=2) * 0.35).astype(np.uint8)
    img = np.stack([grey, grey, grey], axis=2)
    img[total > 0] = (255, 190, 0)
    img[total > threshold] = (230, 20, 20)
    Image.fromarray(img, "RGB").save(out)


def fingerprint(paths: list[Path], settings: dict[str, Any]) -> str:
    h = hashlib.sha256(json.dumps(settings, sort_keys=True).encode())
    for p in paths:
        h.update(str(p).encode())
        h.update(p.read_bytes() if p.exists() else b"-")
    return h.hexdigest()


def newest_source() -> float:
    files = [p for d in ("solutions", "common") for p in (ROOT / d).rglob("*") if p.is_file()]
    return max((p.stat().st_mtime for p in files), default=0.0)


# ------------------------------------------------------------------------- numbers

def from_counts(line: dict[str, Any]) -> dict[str, Any]:
    """The slide metrics of a counting build's JSON line."""
    flops, work = line["flops"], line["work"]
    m: dict[str, Any] = {k: int(work[k]) for k in WORK_KEYS}
    m["flops"] = int(flops["total"])
    m["march_flops"] = int(flops["march"]["total"])
    m["sqrt"] = int(flops["sqrt"])
    return m


def numbers_from_csv(path: Path, stages: list[int]) -> dict[str, Any] | None:
    """The metrics of the largest mixed scene that results.csv has for every stage."""
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    by_point: dict[tuple[str, str, str], dict[int, dict[str, str]]] = {}
    for row in rows:
        try:
            key = (row["scene"], row["width"], row["height"])
            by_point.setdefault(key, {})[int(row["stage"])] = row
        except (KeyError, ValueError):
            continue
    complete = [(k, v) for k, v in by_point.items() if all(s in v for s in stages)]
    if not complete:
        return None

    def size(item: tuple[tuple[str, str, str], dict[int, dict[str, str]]]) -> tuple:
        (scene, w, h), got = item
        return (scene.startswith("mixed"), int(got[stages[0]].get("objects") or 0),
                int(w) * int(h))

    (scene, w, h), got = max(complete, key=size)

    def num(row: dict[str, str], col: str) -> float | None:
        try:
            return float(row[col])
        except (KeyError, TypeError, ValueError):
            return None

    out: dict[str, Any] = {}
    for s in stages:
        row = got[s]
        m: dict[str, Any] = {"seconds": num(row, "seconds"), "runs": num(row, "runs")}
        g, mg = num(row, "gflops"), num(row, "march_gflops")
        m["flops"] = round(g * 1e9) if g is not None else None
        m["march_flops"] = round(mg * 1e9) if mg is not None else None
        m["sqrt"] = num(row, "flops_sqrt")
        m["flops_per_cycle"] = num(row, "flops_per_cycle")
        for k in WORK_KEYS:
            m[k] = num(row, f"work_{k}")
        out[str(s)] = m
    objects = got[stages[0]].get("objects")
    return {"scene": scene, "objects": int(objects) if objects else None, "width": int(w),
            "height": int(h), "stages": out}


def measure_numbers(bins: dict[int, Path], counts: dict[int, Path], scene: Path, w: int,
                    h: int, rounds: int, cpu: str | None, jobs: int) -> dict[str, Any]:
    """Counting builds for flops and work (in parallel), then the alternating timed runs."""
    stages = sorted(bins)
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        lines = dict(zip(stages, pool.map(lambda s: render(counts[s], scene, w, h), stages)))
    out = {str(s): from_counts(lines[s]) for s in stages}
    best: dict[int, dict[str, Any]] = {}
    for _ in range(rounds):
        for s in stages:  # one run of every stage per round: drift hits all alike
            line = render(bins[s], scene, w, h, cpu=cpu)
            if s not in best or line["seconds"] < best[s]["seconds"]:
                best[s] = line
    for s in stages:
        m = out[str(s)]
        m["seconds"] = best[s]["seconds"]
        m["runs"] = rounds
        m["cycles"] = best[s]["cycles"]
        m["flops_per_cycle"] = m["flops"] / best[s]["cycles"] if best[s]["cycles"] else None
    return {"scene": scene.stem, "objects": lines[stages[0]]["objects"], "width": w,
            "height": h, "stages": out}


# ------------------------------------------------------------------------- pictures

def pictures(bins: dict[int, Path], scene: Path, w: int, h: int, img: Path, jobs: int,
             threshold: int) -> dict[str, Any]:
    """Every stage's picture, the step map of the fastest, and each stage's differences."""
    stages = sorted(bins)
    tmp = img / "ppm"
    tmp.mkdir(parents=True, exist_ok=True)

    def shaded(s: int) -> tuple[dict[str, Any], np.ndarray]:
        line = render(bins[s], scene, w, h, out=tmp / f"stage{s}.ppm")
        return line, to_png(tmp / f"stage{s}.ppm", img / f"stage{s}.png")

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        steps_job = pool.submit(render, bins[stages[-1]], scene, w, h, tmp / "steps.ppm",
                                "steps")
        done = dict(zip(stages, pool.map(shaded, stages)))
        steps_line = steps_job.result()
    to_png(tmp / "steps.ppm", img / "steps.png")
    first = stages[0]

    def against(a: int, b: int) -> np.ndarray:
        return difference(done[a][1], done[b][1], f"the pictures of stages {a} and {b}")

    out: dict[str, Any] = {"scene": scene.stem, "width": w, "height": h,
                           "steps_stage": stages[-1], "stages": {}}
    for s in stages:
        line = done[s][0]
        p: dict[str, Any] = {"nonfinite": line["nonfinite"], "hits": line["hits"],
                             "primary_steps": line["primary_steps"]}
        if s - 1 in done:
            total = against(s - 1, s)
            p["vs_prev"] = compare(total, threshold)
            diff_map(total, done[s][1], threshold, img / f"diff{s}.png")
        if s != first:
            same = s - 1 == first  # then vs_prev compared this pair already
            p["vs_first"] = p["vs_prev"] if same else compare(against(first, s), threshold)
        out["stages"][str(s)] = p
    out["primary_steps"] = steps_line["primary_steps"]
    out["hits"] = steps_line["hits"]
    out["objects"] = steps_line["objects"]
    shutil.rmtree(tmp)
    return out


# ------------------------------------------------------------------------- main

def parse_size(text: str) -> tuple[int, int]:
    w, _, h = text.lower().partition("x")
    return int(w), int(h)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--build", type=Path, default=ROOT / "build")
    ap.add_argument("--stages", default="1 2 3 4 5 6",
                    help="the stages whose renderers are built and run on this machine")
    ap.add_argument("--all-stages", default=None,
                    help="every stage of the ladder (default: --stages)")
    ap.add_argument("--numbers", choices=("auto", "bench", "measure"), default="auto")
    ap.add_argument("--scene", type=Path, default=ROOT / "scenes" / "mixed_50.json")
    ap.add_argument("--size", type=parse_size, default=(240, 135))
    ap.add_argument("--picture-size", type=parse_size, default=(480, 270))
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--cpu", default=None, help="core of the timed runs ('none': no pinning)")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)

    start = time.monotonic()
    stages = [int(s) for s in args.stages.split()]
    ladder = [int(s) for s in (args.all_stages or args.stages).split()]
    if not stages:
        raise SystemExit("slides: no stage can run on this machine")
    bins = {s: args.build / f"solution{s}" / "render" for s in stages}
    counts = {s: args.build / f"solution{s}-count" / "render" for s in stages}
    for p in [*bins.values(), *counts.values()]:
        if not p.exists():
            raise SystemExit(f"slides: {p} is missing (make slides builds it)")
    cpu = args.cpu
    if cpu is None:
        cpu = str((os.cpu_count() or 1) - 1)
    if cpu.lower() == "none" or not shutil.which("taskset"):
        cpu = None
    csv_path = args.build / "bench" / "results.csv"
    threshold, max_bad = tolerance()

    use_csv = False
    note = ""
    if args.numbers != "measure" and csv_path.exists():
        fresh = csv_path.stat().st_mtime >= newest_source()
        if args.numbers == "bench" or fresh:
            use_csv = True
        else:
            note = f"{csv_path} is older than the sources: measuring instead"
    elif args.numbers == "bench":
        raise SystemExit(f"slides: --numbers bench, but {csv_path} does not exist")

    settings = {"stages": stages, "ladder": ladder, "scene": str(args.scene),
                "size": args.size, "picture": args.picture_size, "rounds": args.rounds,
                "cpu": cpu, "use_csv": use_csv, "tolerance": [threshold, max_bad]}
    inputs = [*bins.values(), *counts.values(), args.scene, TOLERANCES, Path(__file__),
              Path(figures.__file__)] + ([csv_path] if use_csv else [])
    key = fingerprint(inputs, settings)
    data_path = args.out / "data" / "metrics.json"
    img = args.out / "img"
    if data_path.exists():
        try:
            old = json.loads(data_path.read_text(encoding="utf-8"))
        except ValueError:
            old = {}
        if old.get("fingerprint") == key and all(
                (img / f"stage{s}.png").exists() for s in stages):
            log(f"{data_path} is up to date")
            return 0

    img.mkdir(parents=True, exist_ok=True)
    data_path.parent.mkdir(parents=True, exist_ok=True)
    if note:
        log(note)
    log(f"pictures of {args.scene.name} at {args.picture_size[0]}x{args.picture_size[1]}")
    pics = pictures(bins, args.scene, *args.picture_size, img, args.jobs, threshold)
    figures.sphere_tracing(img / "sphere-tracing.png")
    figures.enclosing_sphere(img / "enclosing-sphere.png")

    model = cpu_model()
    numbers = None
    if use_csv:  # every stage of the ladder when the file has them, else those run here
        numbers = numbers_from_csv(csv_path, ladder) or numbers_from_csv(csv_path, stages)
        if numbers is None:
            log(f"{csv_path} has no scene with every stage {stages}: measuring instead")
    if numbers is not None:
        numbers["source"] = "bench"
        written = time.strftime("%Y-%m-%d", time.localtime(csv_path.stat().st_mtime))
        numbers["how"] = f"make bench of {written} (build/bench/results.csv), {model}"
    else:
        w, h = args.size
        log(f"numbers: counting builds and {args.rounds} alternating timed rounds of "
            f"{args.scene.name} at {w}x{h}" + (f", pinned to core {cpu}" if cpu else ""))
        numbers = measure_numbers(bins, counts, args.scene, w, h, args.rounds, cpu, args.jobs)
        numbers["source"] = "measured"
        numbers["how"] = (f"make slides, minimum of {args.rounds} alternating runs"
                          + (f" on core {cpu}" if cpu else "") + f", {model}")
    numbers["cpu"] = model
    numbers["when"] = time.strftime("%Y-%m-%d")
    data = {"fingerprint": key, "ladder": ladder, "stages": stages, "numbers": numbers,
            "pictures": pics, "tolerance": {"threshold": threshold, "max_bad_fraction": max_bad}}
    tmp = data_path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    tmp.replace(data_path)
    log(f"wrote {data_path} and {img}/ in {time.monotonic() - start:.1f} s")
    return 0


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


if __name__ == "__main__":
    try:
        sys.exit(main())
    except MeasureError as error:
        print(f"slides: {error}", file=sys.stderr)
        sys.exit(1)
