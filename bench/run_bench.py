"""`make bench [QUICK=1]`: time, count and check every stage on the paper's benchmark scenes.

Phases, strictly one after the other:
  1. build every existing stage (timed build and counting build) and the reference build;
  2. generate the sweep scenes into build/scenes/ when they are missing;
  3. render the high-accuracy reference of each scene (untimed; BENCH_JOBS at a time);
  4. count flops with each stage's counting build (untimed; BENCH_JOBS at a time);
  5. time every stage on every scene, one render at a time, pinned to core BENCH_CPU;
  6. compare each picture with the reference and with stage 1's picture;
  7. write build/bench/results.csv and .json and the figures, print the table.

usage: python -m bench.run_bench [--quick] [--stages "1 2 3"] [--width W --height H]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path
from typing import Any

from bench import common
from bench.common import FULL_SIZE, QUICK_SIZE, Build, BuildError, rel
from scenes import generate

OUT = common.BENCH_BUILD
COLUMNS = ("stage", "scene", "objects", "width", "height", "seconds", "gflops",
           "flops_per_cycle", "psnr_db", "flip_mean", "pixels_over_tol_pct")
MIXED_FULL = [f"mixed_{n}" for n in generate.MIXED_SWEEP_SIZES]
MIXED_QUICK = ["mixed_10", "mixed_90", "mixed_170", "mixed_370"]
SINGLES = sorted(f"{generate.PLURALS[kind]}_{generate.SINGLE_KIND_SWEEP_SIZE}"
                 for kind in generate.SINGLE_KIND_SEEDS)


def plan(quick: bool, width: int | None, height: int | None) -> list[tuple[str, int, int]]:
    """(scene stem, width, height) of every benchmark point."""
    w, h = QUICK_SIZE if quick else FULL_SIZE
    w, h = width or w, height or h
    names = (MIXED_QUICK if quick else MIXED_FULL) + SINGLES
    return [(n, w, h) for n in names]


def _fresh(path: Path, *inputs: Path) -> bool:
    """True when path exists and is newer than every input (a cached result still holds)."""
    if not path.exists():
        return False
    mtime = path.stat().st_mtime
    return all(p.stat().st_mtime <= mtime for p in inputs)


def reference_image(ref_bin: Path, scene: Path, w: int, h: int) -> Path:
    out = OUT / "ref-images" / f"{scene.stem}_{w}x{h}.ppm"
    if not _fresh(out, ref_bin, scene):
        common.render(ref_bin, scene, w, h, out=out)
    return out


def count_run(count_bin: Path, stage: int, scene: Path, w: int, h: int) -> dict[str, Any]:
    """The counting build's JSON line for one point (cached beside the binary's age)."""
    cache = OUT / "counts" / f"s{stage}_{scene.stem}_{w}x{h}.json"
    if _fresh(cache, count_bin, scene):
        return common.read_json(cache)
    result = common.render(count_bin, scene, w, h)
    common.write_json(cache, result)
    return result


def build_all(stages: list[int], con) -> tuple[dict[int, Path], dict[int, Path], Path]:
    timed_bins, count_bins = {}, {}
    root = common.stage_build_root()
    for stage in stages:
        try:
            timed_bins[stage] = common.build(Build(stage, root))
            count_bins[stage] = common.build(Build(stage, root, count=True))
        except BuildError as error:
            con.print(f"[yellow]skipping stage {stage}: {error}[/]")
            timed_bins.pop(stage, None)
    ref_bin = common.build(common.reference_build("model"))
    return timed_bins, count_bins, ref_bin


def run(args: argparse.Namespace) -> list[dict[str, Any]]:
    con = common.console()
    stages = common.parse_stages_arg(args.stages)
    if not stages:
        con.print("[red]no stage exists yet (solutions/labN)[/]")
        sys.exit(1)
    t_start = time.perf_counter()
    con.print(f"[bold]bench[/] ({'quick' if args.quick else 'full'}): stages "
              f"{' '.join(map(str, stages))}, timed on core {common.bench_cpu()}")
    timed_bins, count_bins, ref_bin = build_all(stages, con)
    stages = [s for s in stages if s in timed_bins]
    points = plan(args.quick, args.width, args.height)
    committed = {p.stem: p for p in common.SCENES_DIR.glob("*.json")}
    need = [n for n, _, _ in points if n not in committed]
    scene_paths = dict(committed)
    scene_paths.update(common.ensure_sweep_scenes(need) if need else {})
    jobs = common.default_jobs()

    with common.progress(console=con) as progress:
        task = progress.add_task("references (double, no step cap)", total=len(points))

        def ref_job(p):
            out = reference_image(ref_bin, scene_paths[p[0]], p[1], p[2])
            progress.advance(task)
            return out
        refs = dict(zip(points, common.parallel_map(ref_job, points, jobs)))

        count_points = [(s, p) for p in points for s in stages]
        task = progress.add_task("flop counts (counting builds)", total=len(count_points))

        def count_job(sp):
            s, p = sp
            out = count_run(count_bins[s], s, scene_paths[p[0]], p[1], p[2])
            progress.advance(task)
            return out
        counts = dict(zip(count_points, common.parallel_map(count_job, count_points, jobs)))

        task = progress.add_task(f"timing, one at a time, core {common.bench_cpu()}",
                                 total=len(count_points))
        timings: dict[tuple[int, tuple], common.Timing] = {}
        images: dict[tuple[int, tuple], Path] = {}
        for p in points:
            for s in stages:
                progress.update(task, description=f"timing stage {s} on {p[0]} {p[1]}x{p[2]}")
                img = OUT / "images" / f"s{s}_{p[0]}_{p[1]}x{p[2]}.ppm"
                timings[(s, p)] = common.timed(timed_bins[s], scene_paths[p[0]], p[1], p[2],
                                               args.quick, out=img)
                images[(s, p)] = img
                progress.advance(task)

        task = progress.add_task("comparing pictures", total=len(count_points))
        rows = []
        for p in points:
            for s in stages:
                rows.append(make_row(s, p, timings[(s, p)], counts[(s, p)], refs[p],
                                     images[(s, p)], images.get((stages[0], p)),
                                     with_flip=True))
                progress.advance(task)
    basis = common.apply_time_basis(rows)
    add_rates(rows)
    add_speedups(rows)
    if basis == "cpu_seconds":
        con.print(f"[yellow]the machine was busy (wall time > {common.BUSY} x CPU time on "
                  f"most runs): speedups, flops per cycle and the figures use CPU time[/]")
    elapsed = time.perf_counter() - t_start
    meta = {"quick": args.quick, "stages": stages, "cpu": platform.processor() or
            platform.machine(), "pinned_core": common.bench_cpu(), "seconds_total": elapsed,
            "reference": "stage 1, double precision, MAX_STEPS=100000, default HIT_EPS",
            "time_basis": basis,
            "scalar_peak": common.SCALAR_PEAK, "avx2_peak": common.AVX2_PEAK}
    write_outputs(rows, meta, con)
    con.print(f"bench finished in {elapsed:.0f} s")
    return rows


def make_row(stage: int, point: tuple[str, int, int], timing: common.Timing,
             count: dict[str, Any], ref_img: Path, img: Path, stage1_img: Path | None,
             with_flip: bool) -> dict[str, Any]:
    name, w, h = point
    last = timing.last
    flops = count.get("flops", {})
    total = int(flops.get("total", 0))
    row: dict[str, Any] = {
        "stage": stage, "scene": name, "objects": last["objects"], "width": w, "height": h,
        "seconds": timing.best, "seconds_spread_pct": timing.spread_pct,
        "cpu_seconds": timing.best_cpu, "contention": timing.contention,
        "runs": len(timing.seconds), "cycles": timing.best_cycles, "gflops": total / 1e9,
        "march_gflops": common.flop_total(flops.get("march", {})) / 1e9,
        "shade_gflops": common.flop_total(flops.get("shade", {})) / 1e9,
        "hits": last["hits"], "primary_steps": last["primary_steps"],
        "nonfinite": last["nonfinite"], "image": rel(img),
    }
    for kind, value in common.flops_by_category(flops).items():
        row[f"flops_{kind}"] = value
    for kind, value in count.get("work", {}).items():
        row[f"work_{kind}"] = value
    m = common.image_metrics(ref_img, img, with_flip=with_flip)
    row.update({k: m[k] for k in ("psnr_db", "flip_mean", "pixels_over_tol_pct")})
    row["passes_rule"] = m["passed"]
    if stage1_img is not None and stage1_img != img:
        m1 = common.image_metrics(stage1_img, img, with_flip=False)
        row["vs_stage1_pixels_over_tol_pct"] = m1["pixels_over_tol_pct"]
        row["vs_stage1_psnr_db"] = m1["psnr_db"]
    return row


def add_rates(rows: list[dict[str, Any]]) -> None:
    """GFlop/s, flops per cycle and percent of peak from each row's time_s (see time_basis).

    The clock rate is the timed run's cycles / seconds, so on CPU time the cycles shrink too.
    """
    for r in rows:
        hz = r["cycles"] / r["seconds"] if r["seconds"] else 0
        flops = r["gflops"] * 1e9
        r["flops_per_cycle"] = flops / (r["time_s"] * hz) if hz and r["time_s"] else None
        r["gflops_per_s"] = r["gflops"] / r["time_s"]
        fpc = r["flops_per_cycle"]
        r["pct_scalar_peak"] = None if fpc is None else 100 * fpc / common.SCALAR_PEAK
        r["pct_avx2_peak"] = None if fpc is None else 100 * fpc / common.AVX2_PEAK


def add_speedups(rows: list[dict[str, Any]]) -> None:
    """speedup_vs_stage1 and speedup_vs_prev (the previous existing stage) per scene."""
    by_scene: dict[tuple, dict[int, dict]] = {}
    for r in rows:
        by_scene.setdefault((r["scene"], r["width"], r["height"]), {})[r["stage"]] = r
    for per_stage in by_scene.values():
        order = sorted(per_stage)
        key = "time_s" if all("time_s" in r for r in per_stage.values()) else "seconds"
        first = per_stage[order[0]][key]
        for i, s in enumerate(order):
            r = per_stage[s]
            r["speedup_vs_stage1"] = first / r[key]
            r["speedup_vs_prev"] = (per_stage[order[i - 1]][key] / r[key] if i else None)


def write_outputs(rows: list[dict[str, Any]], meta: dict[str, Any], con) -> None:
    from bench import figures
    rows.sort(key=lambda r: (not r["scene"].startswith("mixed_"), r["objects"], r["scene"],
                             r["stage"]))
    csv_path = common.write_csv(OUT / "results.csv", rows, COLUMNS)
    json_path = common.write_json(OUT / "results.json", {"meta": meta, "rows": rows})
    figs = [
        figures.figure_runtime(rows, OUT / "fig2_runtime.png"),
        figures.figure_flops(rows, OUT / "fig3_flops.png"),
        figures.figure_flop_categories(rows, OUT / "fig4_flop_categories.png"),
        figures.figure_performance(rows, OUT / "fig5_performance.png"),
        figures.figure_single_kind(rows, OUT / "fig_single_kind.png"),
    ]
    print_table(rows, con)
    con.print(f"results: {rel(csv_path)}, {rel(json_path)}")
    con.print("figures: " + ", ".join(rel(f) for f in figs))


def print_table(rows: list[dict[str, Any]], con) -> None:
    from rich.table import Table
    f = common.fmt
    table = Table(title="bench results (error against the high-accuracy reference)")
    for col in ("stage", "scene", "size", "seconds", "CPU s", "spread %", "x stage 1",
                "GFlop", "flops/cycle", "% scalar peak", "over tol %", "PSNR dB", "FLIP"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(str(r["stage"]), r["scene"], f"{r['width']}x{r['height']}",
                      f"{r['seconds']:.3f}", f"{r['cpu_seconds']:.3f}",
                      f"{r['seconds_spread_pct']:.1f}",
                      f(r.get("speedup_vs_stage1")), f(r["gflops"]),
                      f(r["flops_per_cycle"]), f(r["pct_scalar_peak"]),
                      f(r["pixels_over_tol_pct"]), f(r["psnr_db"]), f(r["flip_mean"], 2))
    con.print(table)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small images, few scenes")
    parser.add_argument("--stages", help="stages to run (default: every existing one)")
    parser.add_argument("--width", type=int)
    parser.add_argument("--height", type=int)
    return common.run_or_replot(parser, argv, OUT / "results.json",
                                "redraw the figures and the table", run, write_outputs)


if __name__ == "__main__":
    sys.exit(main())
