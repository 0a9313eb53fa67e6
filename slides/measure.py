"""measure.py: the numbers and pictures of the slides, made at build time.

usage: python slides/measure.py --out build/slides [--build build] [--stages "1 2 3 4 5 6"]
           [--table docs/measured/NAME.json] [--scene scenes/mixed_50.json]
           [--picture-size 480x270] [--jobs 2]

Writes OUT/data/metrics.json and OUT/img/*.png. Pictures come from the renderers just built
(BUILD/solutionN/render): each stage's picture of the scene, its difference from the stage
before under the image tolerance, and the step heat map. Numbers (time, flops, work) come
from the measured table the READMEs quote (docs/measured/QUOTED names it; `make measured`
makes one for this machine), so that a slide and a README never disagree: its CPU times of
every stage on mixed_50 at the grading size and its counts of the same runs. Nothing is
redone while the binaries, the scene, the table and these settings are the same (a
fingerprint in metrics.json).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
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


class MeasureError(RuntimeError):
    pass


def log(message: str) -> None:
    print(f"slides: {message}", flush=True)


def render(binary: Path, scene: Path, w: int, h: int, out: Path | None = None,
           aov: str | None = None) -> dict[str, Any]:
    """One run of a renderer: its JSON line."""
    cmd = [str(binary), str(scene), "-W", str(w), "-H", str(h)]
    if out is not None:
        cmd += ["-o", str(out)]
    if aov:
        cmd += ["--aov", aov]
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


# ------------------------------------------------------------------------- numbers

def numbers_from_table(path: Path, stages: list[int]) -> dict[str, Any]:
    """The slides' numbers of every stage, from a measured table (bench/measured.py)."""
    data = json.loads(path.read_text(encoding="utf-8"))
    figures = data["figures"]

    def fig(key: str) -> float | None:
        f = figures.get(key)
        return None if f is None or f["value"] is None else float(f["value"])

    out: dict[str, Any] = {}
    for s in stages:
        if fig(f"cpu.mixed_50.{s}") is None:
            continue  # not measured where the table was made (no AVX2 there)
        m: dict[str, Any] = {"seconds": fig(f"cpu.mixed_50.{s}"),
                             "flops_per_cycle": fig(f"fpc.{s}")}
        for key in ("flops", "march_flops", "sqrt", "exact_evals", "bound_evals", "mvm",
                    "steps"):
            m[key] = fig(f"c.{s}.{key}")
        out[str(s)] = m
    what = figures.get("cpu.mixed_50.1", {}).get("what", "")
    size = re.search(r"(\d+)x(\d+)", what)
    machine = data["machine"]
    return {"scene": "mixed_50", "objects": 51,
            "width": int(size.group(1)) if size else None,
            "height": int(size.group(2)) if size else None, "stages": out,
            "cpu": machine["cpu"], "source": str(path.name),
            "how": f"{data['command']} of {data['date']}, minimum CPU time, {machine['cpu']}",
            "figures": figures}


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
    ap.add_argument("--table", type=Path, default=None,
                    help="the measured table (default: the one docs/measured/QUOTED names)")
    ap.add_argument("--scene", type=Path, default=ROOT / "scenes" / "mixed_50.json")
    ap.add_argument("--picture-size", type=parse_size, default=(480, 270))
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)

    start = time.monotonic()
    stages = [int(s) for s in args.stages.split()]
    ladder = [int(s) for s in (args.all_stages or args.stages).split()]
    if not stages:
        raise SystemExit("slides: no stage can run on this machine")
    bins = {s: args.build / f"solution{s}" / "render" for s in stages}
    for p in bins.values():
        if not p.exists():
            raise SystemExit(f"slides: {p} is missing (make slides builds it)")
    table = args.table
    if table is None:
        quoted = ROOT / "docs" / "measured" / "QUOTED"
        table = quoted.parent / quoted.read_text(encoding="utf-8").strip()
    if not table.is_file():
        raise SystemExit(f"slides: the measured table {table} does not exist (make measured)")
    threshold, max_bad = tolerance()

    settings = {"stages": stages, "ladder": ladder, "scene": str(args.scene),
                "picture": args.picture_size, "tolerance": [threshold, max_bad]}
    inputs = [*bins.values(), args.scene, TOLERANCES, table, Path(__file__),
              Path(figures.__file__)]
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
    log(f"pictures of {args.scene.name} at {args.picture_size[0]}x{args.picture_size[1]}")
    pics = pictures(bins, args.scene, *args.picture_size, img, args.jobs, threshold)
    figures.sphere_tracing(img / "sphere-tracing.png")
    figures.enclosing_sphere(img / "enclosing-sphere.png")
    numbers = numbers_from_table(table, ladder)
    log(f"numbers: {table.relative_to(ROOT) if table.is_relative_to(ROOT) else table}")
    data = {"fingerprint": key, "ladder": ladder, "stages": stages, "numbers": numbers,
            "figures": numbers.pop("figures"), "pictures": pics,
            "tolerance": {"threshold": threshold, "max_bad_fraction": max_bad}}
    tmp = data_path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    tmp.replace(data_path)
    log(f"wrote {data_path} and {img}/ in {time.monotonic() - start:.1f} s")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except MeasureError as error:
        print(f"slides: {error}", file=sys.stderr)
        sys.exit(1)
