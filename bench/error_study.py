"""Run time against error: the speed/accuracy knobs of common/params.h, swept and measured.

Every point is its own build (EXTRA_CFLAGS, own BUILD folder under build/bench/knobs/),
timed like the benchmark (pinned, repeated, minimum) and measured against the converged
reference (stage 1, double precision, HIT_EPS 1e-6, NORMAL_DELTA 1e-6, no step cap):
the published pixel rule, PSNR, FLIP mean, hit/miss mismatches, depth and normal error from
the --aov depth/normal/id outputs. The default build of every existing stage is measured
the same way. Writes build/bench/error_study.csv/.json, pareto.png, and prints the table
that says which settings are free speed and which buy speed with visible error.

usage: python -m bench.error_study [--quick] [--stages "1 2"] [--sweep-stages "1 6"]
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench import common
from bench.common import Build, BuildError, rel
from grader.imageio import read_pfm

OUT = common.BENCH_BUILD
FASTER = 0.08  # faster or slower than the default: by more than 8% (this machine's noise)


@dataclass(frozen=True)
class Knob:
    """One point of the sweep: a label, its flags, and the macro a stage must know."""

    knob: str  # the family: HIT_EPS, MAX_STEPS, normals, SHADOW_K
    label: str
    cflags: str
    needs: str | None = None  # a macro the stage's sources must mention (else skipped)
    skip_if: str | None = None  # a macro whose presence makes the point meaningless


def knob_points(quick: bool, fov: float, height: int) -> list[Knob]:
    """The sweep. HIT_EPS in three forms: relative, absolute (world units), pixel footprint."""
    rel_eps = [2e-3, 1e-2] if quick else [1e-4, 3e-4, 2e-3, 5e-3, 1e-2]
    abs_eps = [1.5e-2] if quick else [3e-3, 1.5e-2, 5e-2]
    footprint = [1.0] if quick else [0.25, 1.0, 2.0]
    steps = [64, 256] if quick else [32, 64, 128, 256]
    shadow_k = [8] if quick else [2, 8, 16]
    points = [Knob("default", "default", "")]
    points += [Knob("HIT_EPS rel", f"eps {e:g}", f"-DHIT_EPS={e:g}") for e in rel_eps]
    points += [Knob("HIT_EPS abs", f"abs {e:g}", f"-DHIT_ABSOLUTE -DHIT_EPS={e:g}")
               for e in abs_eps]
    for k in footprint:
        eps = common.footprint_eps(k, fov, height)
        points.append(Knob("HIT_EPS pixel", f"{k:g} px ({eps:.2g})", f"-DHIT_EPS={eps:.6g}"))
    points += [Knob("MAX_STEPS", f"steps {n}", f"-DMAX_STEPS={n}") for n in steps]
    # the difference step relative to t (default 3e-5): ten times coarser and finer
    deltas = [3e-4] if quick else [3e-4, 3e-6]
    # stage 1 has numerical normals only: its knob is the difference step
    points += [Knob("normals", f"delta {d:g}", f"-DNORMAL_DELTA={d:g}",
                    skip_if="NORMALS_NUMERIC") for d in deltas]
    # later stages: analytic normals, or stage 1's numerical ones behind NORMALS_NUMERIC
    points.append(Knob("normals", "numeric", "-DNORMALS_NUMERIC=1", needs="NORMALS_NUMERIC"))
    points += [Knob("normals", f"numeric {d:g}", f"-DNORMALS_NUMERIC=1 -DNORMAL_DELTA={d:g}",
                    needs="NORMALS_NUMERIC") for d in deltas]
    points += [Knob("SHADOW_K", f"k {k:g}", f"-DSHADOW_K={k:.1f}f") for k in shadow_k]
    return points


def applies(stage: int, knob: Knob) -> bool:
    if knob.needs and not common.stage_uses_macro(stage, knob.needs):
        return False
    if knob.skip_if and common.stage_uses_macro(stage, knob.skip_if):
        return False
    return True


def slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-." else "_" for c in text).strip("_") or "x"


# ----------------------------------------------------------------------------- errors

def aov_errors(ref: dict[str, Path], got: dict[str, Path]) -> dict[str, Any]:
    """Hit/miss and object mismatches, depth and normal error against the reference AOVs."""
    rid = read_pfm(ref["id"])[:, :, 0]
    gid = read_pfm(got["id"])[:, :, 0]
    rhit, ghit = rid >= 0, gid >= 0
    n = rid.size
    same = rhit & ghit & (rid == gid)
    out: dict[str, Any] = {
        "hit_mismatch_pct": 100.0 * np.count_nonzero(rhit != ghit) / n,
        "id_mismatch_pct": 100.0 * np.count_nonzero(rhit & ghit & (rid != gid)) / n,
    }
    rd = read_pfm(ref["depth"])[:, :, 0].astype(np.float64)
    gd = read_pfm(got["depth"])[:, :, 0].astype(np.float64)
    rn = read_pfm(ref["normal"]).astype(np.float64)
    gn = read_pfm(got["normal"]).astype(np.float64)
    if np.any(same):
        relerr = np.abs(gd[same] - rd[same]) / np.maximum(rd[same], 1e-9)
        cosang = np.clip(np.sum(rn[same] * gn[same], axis=1) /
                         np.maximum(np.linalg.norm(rn[same], axis=1) *
                                    np.linalg.norm(gn[same], axis=1), 1e-30), -1, 1)
        ang = np.degrees(np.arccos(cosang))
        ang = np.where(np.isfinite(ang), ang, 180.0)
        out.update({"depth_rel_err_median": float(np.median(relerr)),
                    "depth_rel_err_p99": float(np.percentile(relerr, 99)),
                    "normal_err_deg_mean": float(np.mean(ang)),
                    "normal_err_deg_p99": float(np.percentile(ang, 99))})
    return out


def render_aovs(binary: Path, scene: Path, w: int, h: int, folder: Path) -> dict[str, Path]:
    paths = {}
    for aov in ("depth", "normal", "id"):
        paths[aov] = folder / f"{aov}.pfm"
        common.render(binary, scene, w, h, out=paths[aov], aov=aov)
    return paths


# ----------------------------------------------------------------------------- pareto

def pareto_front(points: list[dict[str, Any]], err_key: str, time_key: str = "seconds"
                 ) -> list[dict[str, Any]]:
    """The points that no other point beats in both run time and error (ties kept once)."""
    pts = [p for p in points if p.get(err_key) is not None and p.get(time_key) is not None]
    pts.sort(key=lambda p: (p[err_key], p[time_key]))
    front, best_time = [], math.inf
    for p in pts:
        if p[time_key] < best_time:
            front.append(p)
            best_time = p[time_key]
    return front


def classify(point: dict[str, Any], default: dict[str, Any]) -> str:
    """What a setting does relative to its stage's default build.

    Visible: the picture breaks the published rule (more than 1% of pixels off by more
    than 5) against the default build's own picture.
    """
    if point["is_default"]:
        return "the default"
    if point["vs_default_pixels_over_tol_pct"] == 0 and point["psnr_db"] == default["psnr_db"]:
        return "no effect (same picture)"
    ratio = default["seconds"] / point["seconds"]
    noise = FASTER
    visible = not point["passes_vs_default"]
    worse = (point["pixels_over_tol_pct"] > default["pixels_over_tol_pct"] + 0.1 or
             point["flip_mean"] > default["flip_mean"] * 1.05)
    if ratio > 1 + noise:
        return "speed for visible error" if visible else "free speed"
    if ratio < 1 - noise:
        if not worse and point["pixels_over_tol_pct"] < default["pixels_over_tol_pct"] - 0.1:
            return "accuracy for time"
        return "slower, no gain"
    if visible:
        return "same speed, visibly " + ("worse" if worse else "different")
    return "no effect"


# ----------------------------------------------------------------------------- the study

def run(args: argparse.Namespace) -> list[dict[str, Any]]:
    con = common.console()
    stages = common.parse_stages_arg(args.stages)
    sweep = common.parse_stages_arg(args.sweep_stages) if args.sweep_stages else (
        sorted({stages[0], stages[-1]}) if stages else [])
    scene = Path(args.scene) if args.scene else common.SCENES_DIR / (
        "mixed_10.json" if args.quick else "mixed_50.json")
    w, h = common.QUICK_SIZE if args.quick else common.FULL_SIZE
    w, h = args.width or w, args.height or h
    fov = common.scene_fov(scene)
    defaults = common.params_defaults()
    con.print(f"[bold]run time against error[/]: {rel(scene)} at {w}x{h}; default builds of "
              f"stages {' '.join(map(str, stages))}, knobs swept on {' '.join(map(str, sweep))}")
    con.print(f"HIT_EPS {defaults.get('HIT_EPS'):g} is "
              f"{defaults['HIT_EPS'] / common.footprint_eps(1, fov, h):.2f} pixel footprints "
              f"at height {h} ({defaults['HIT_EPS'] / common.footprint_eps(1, fov, 1080):.2f}"
              f" at 1080)")
    knobs = knob_points(args.quick, fov, h)
    jobs: list[tuple[int, Knob]] = [(s, k) for s in stages for k in knobs
                                    if (k.knob == "default" or s in sweep) and applies(s, k)]
    folder = OUT / "study" / scene.stem / f"{w}x{h}"

    # references: converged (the error axis) and the model's own (the picture it defines)
    ref_bins = {kind: common.build(common.reference_build(kind))
                for kind in ("converged", "model")}
    refs = {}
    for kind, binary in ref_bins.items():
        rf = folder / f"ref-{kind}"
        common.render(binary, scene, w, h, out=rf / "shaded.ppm")
        refs[kind] = {"shaded": rf / "shaded.ppm", **render_aovs(binary, scene, w, h, rf)}

    binaries: dict[tuple[int, str], Path] = {}
    for s, k in jobs:
        root = common.stage_build_root() if k.knob == "default" else (
            OUT / "knobs" / slug(k.label))
        try:
            binaries[(s, k.label)] = common.build(Build(s, root, extra_cflags=k.cflags))
        except BuildError as error:
            con.print(f"[yellow]skipping stage {s} {k.label}: {error}[/]")
    jobs = [j for j in jobs if (j[0], j[1].label) in binaries]

    rows: list[dict[str, Any]] = []
    with common.progress(console=con) as progress:
        task = progress.add_task("timing the knob points", total=len(jobs))
        timings = {}
        for s, k in jobs:
            progress.update(task, description=f"timing stage {s}, {k.label}")
            pf = folder / f"s{s}" / slug(k.label)
            timings[(s, k.label)] = common.timed(binaries[(s, k.label)], scene, w, h,
                                                 args.quick, out=pf / "shaded.ppm")
            progress.advance(task)
        task = progress.add_task("AOVs and errors", total=len(jobs))

        def measure(job):
            s, k = job
            pf = folder / f"s{s}" / slug(k.label)
            aovs = render_aovs(binaries[(s, k.label)], scene, w, h, pf)
            progress.advance(task)
            return aovs
        all_aovs = dict(zip(jobs, common.parallel_map(measure, jobs, common.default_jobs())))

    for s, k in jobs:
        t = timings[(s, k.label)]
        pf = folder / f"s{s}" / slug(k.label)
        row: dict[str, Any] = {
            "stage": s, "knob": k.knob, "label": k.label, "cflags": k.cflags,
            "scene": scene.stem, "width": w, "height": h, "seconds": t.best,
            "cpu_seconds": t.best_cpu, "contention": t.contention,
            "seconds_spread_pct": t.spread_pct, "runs": len(t.seconds),
            "primary_steps": t.last["primary_steps"], "hits": t.last["hits"],
            "nonfinite": t.last["nonfinite"], "is_default": k.knob == "default",
        }
        m = common.image_metrics(refs["converged"]["shaded"], pf / "shaded.ppm")
        row.update({key: m[key] for key in ("pixels_over_tol_pct", "psnr_db", "flip_mean")})
        mm = common.image_metrics(refs["model"]["shaded"], pf / "shaded.ppm", with_flip=False)
        row["vs_model_pixels_over_tol_pct"] = mm["pixels_over_tol_pct"]
        row["vs_model_psnr_db"] = mm["psnr_db"]
        row.update(aov_errors(refs["converged"], all_aovs[(s, k)]))
        rows.append(row)
    basis = common.time_basis_as_seconds(rows)  # `seconds`: the time the comparisons use
    if basis == "cpu_seconds":
        con.print("[yellow]the machine was busy: run times are CPU times[/]")
    for s in stages:
        default = next((r for r in rows if r["stage"] == s and r["is_default"]), None)
        if default is None:
            continue
        dimg = folder / f"s{s}" / "default" / "shaded.ppm"
        for r in (r for r in rows if r["stage"] == s):
            img = folder / f"s{s}" / slug(r["label"]) / "shaded.ppm"
            md = common.image_metrics(dimg, img, with_flip=False)
            r["vs_default_pixels_over_tol_pct"] = md["pixels_over_tol_pct"]
            r["passes_vs_default"] = md["passed"]
    meta = {"scene": rel(scene), "width": w, "height": h,
            "reference": "stage 1, double, HIT_EPS 1e-6, NORMAL_DELTA 1e-6, MAX_STEPS 100000",
            "time_basis": basis, "defaults": defaults}
    finish(rows, meta, con)
    return rows


def finish(rows: list[dict[str, Any]], meta: dict[str, Any], con) -> None:
    """Speedups, verdicts and Pareto fronts from measured rows; then the outputs."""
    for s in sorted({r["stage"] for r in rows}):
        default = next((r for r in rows if r["stage"] == s and r["is_default"]), None)
        if default is None:
            continue
        for r in (r for r in rows if r["stage"] == s):
            r["speedup_vs_default"] = default["seconds"] / r["seconds"]
            r["verdict"] = classify(r, default)
    fronts = {}
    for key in ("pixels_over_tol_pct", "flip_mean"):
        front = []
        for s in sorted({r["stage"] for r in rows}):
            front += pareto_front([r for r in rows if r["stage"] == s], key)
        fronts[key] = front
        for r in rows:
            r[f"on_front_{key}"] = any(r is f for f in front)
    write_outputs(rows, fronts, meta, con)


def write_outputs(rows, fronts, meta, con) -> None:
    from bench import figures
    cols = ("stage", "knob", "label", "seconds", "speedup_vs_default", "pixels_over_tol_pct",
            "psnr_db", "flip_mean", "hit_mismatch_pct", "depth_rel_err_median",
            "normal_err_deg_mean", "vs_default_pixels_over_tol_pct", "verdict")
    csv_path = common.write_csv(OUT / "error_study.csv", rows, cols)
    json_path = common.write_json(OUT / "error_study.json", {"meta": meta, "rows": rows})
    fig = figures.figure_pareto(rows, fronts, OUT / "pareto.png")
    print_table(rows, con)
    con.print(f"results: {rel(csv_path)}, {rel(json_path)}; figure: {rel(fig)}")


def print_table(rows, con) -> None:
    from rich.table import Table
    f = common.fmt
    table = Table(title="run time against error (error against the converged reference; "
                        "'visible' = breaks the pixel rule against the stage's default)")
    for col in ("stage", "setting", "seconds", "x default", "over tol %", "PSNR dB", "FLIP",
                "hit/miss %", "depth rel", "normal deg", "vs default %", "front", "verdict"):
        table.add_column(col, justify="right" if col not in ("setting", "verdict") else "left")
    for r in sorted(rows, key=lambda r: (r["stage"], r["knob"] != "default", r["knob"],
                                         r["seconds"])):
        front = ("P" if r.get("on_front_pixels_over_tol_pct") else "") + (
            "F" if r.get("on_front_flip_mean") else "")
        table.add_row(str(r["stage"]), r["label"], f"{r['seconds']:.3f}",
                      f(r.get("speedup_vs_default")), f(r["pixels_over_tol_pct"]),
                      f(r["psnr_db"]), f(r["flip_mean"], 2), f(r["hit_mismatch_pct"], 2),
                      f(r.get("depth_rel_err_median"), 2), f(r.get("normal_err_deg_mean"), 2),
                      f(r.get("vs_default_pixels_over_tol_pct"), 2), front,
                      r.get("verdict", ""))
    con.print(table)
    con.print("front: P = on the Pareto front of run time and pixels over tolerance, "
              "F = of run time and FLIP mean")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a reduced sweep, small image")
    parser.add_argument("--stages", help="stages whose default build is measured")
    parser.add_argument("--sweep-stages", help="stages the knobs are swept on "
                                               "(default: the first and the last)")
    parser.add_argument("--scene", help="scene file (default scenes/mixed_50.json)")
    parser.add_argument("--width", type=int)
    parser.add_argument("--height", type=int)
    return common.run_or_replot(parser, argv, OUT / "error_study.json",
                                "recompute the verdicts, the fronts, the table and the figure",
                                run, finish)


if __name__ == "__main__":
    sys.exit(main())
