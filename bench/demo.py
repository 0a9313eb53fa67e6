"""`make demo`: one scene, rendered by every stage in turn, with a live table.

Builds what it needs, renders the scene with each existing stage and shows the time
(the fastest of 2 to 5 runs, pinned to one core; a stage whose lesson is threads on every
CPU the process may use, by the wall clock, its threads in the titles), the speedup over
stage 1 and the error against stage 1's picture (the published pixel rule and PSNR) as
each stage finishes. Then writes into build/demo/: montage.png (the pictures, labelled),
steps.png (a heat map of the march steps per pixel) and speedup.png (a bar plot), and
prints where they are.

usage: python -m bench.demo [--scene FILE] [--width W] [--height H] [--stages "1 2"]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from bench import common
from bench.common import Build, BuildError, rel

OUT = common.ROOT / "build" / "demo"
DEFAULT_SCENE = common.SCENES_DIR / "mixed_50.json"
# Runs of each stage, the fastest counting: a shared machine makes one run of a fast stage
# wander by a third. At least MIN_RUNS, more while a stage has taken under BUDGET_S.
MIN_RUNS, MAX_RUNS, BUDGET_S = 2, 5, 1.5


def time_stage(binary: Path, scene: Path, w: int, h: int, img: Path, stage: int
               ) -> dict[str, Any]:
    """The fastest of a few runs of one stage (the first writes the picture): its seconds,
    the CPU time where the core was busy (the wall clock then counts other processes)."""
    threaded = common.threaded_stage(stage)  # its lesson needs the other cores: not pinned
    runs: list[dict[str, Any]] = []
    while len(runs) < MAX_RUNS and (len(runs) < MIN_RUNS or
                                    sum(r["seconds"] for r in runs) < BUDGET_S):
        r = common.render(binary, scene, w, h, out=None if runs else img, pin=not threaded)
        r["busy"] = (not threaded and r["cpu_seconds"] > 0
                     and r["seconds"] > common.BUSY * r["cpu_seconds"])
        r["counted"] = r["cpu_seconds"] if r["busy"] else r["seconds"]
        runs.append(r)
    best = min(runs, key=lambda r: r["counted"])
    return {"stage": stage, "seconds": best["counted"], "wall_seconds": best["seconds"],
            "busy": best["busy"], "runs": len(runs), "image": img,
            "threads": int(best.get("threads", 1)), "nonfinite": runs[0]["nonfinite"]}


def cores(rows: list[dict[str, Any]]) -> str:
    """Where the stages ran: one core, but a threaded stage on its threads."""
    threaded = [f"stage {r['stage']} on {r['threads']} threads" for r in rows
                if r["threads"] > 1]
    return "one core" + (f" ({', '.join(threaded)})" if threaded else "")


def table(rows: list[dict[str, Any]], total: int, scene: Path, w: int, h: int):
    from rich.table import Table
    from bench.figures import stage_label
    busy = any(r.get("busy") for r in rows)
    t = Table(title=f"{rel(scene)} at {w}x{h}, {cores(rows)}, fastest of {MIN_RUNS} to "
              f"{MAX_RUNS} runs" + (
        " (* CPU time: the core was busy)" if busy else ""), min_width=78)
    for col in ("stage", "seconds", "speedup over stage 1", "over tol % vs stage 1",
                "PSNR dB vs stage 1"):
        t.add_column(col, justify="right" if col != "stage" else "left")
    for r in rows:
        t.add_row(stage_label(r["stage"]), f"{r['seconds']:.3f}" + ("*" if r["busy"] else ""),
                  f"{r['speedup']:.2f}x",
                  common.fmt(r.get("pixels_over_tol_pct"), 2), common.fmt(r.get("psnr_db"))
                  if r.get("psnr_db") != float("inf") else "identical")
    for _ in range(total - len(rows)):
        t.add_row("...", "", "", "", "")
    return t


def montage(rows: list[dict[str, Any]], path: Path, scene: Path) -> Path:
    from bench.figures import _save, plt, stage_label
    from grader import imageio
    n = len(rows)
    cols = 3 if n > 4 else max(n, 1)
    nrows = (n + cols - 1) // cols
    img0 = imageio.read_ppm(rows[0]["image"])
    aspect = img0.shape[0] / img0.shape[1]
    fig, axes = plt.subplots(nrows, cols, figsize=(5.4 * cols, 5.4 * aspect * nrows + 0.9),
                             squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, r in zip(axes.flat, rows):
        ax.imshow(imageio.read_ppm(r["image"]))
        err = "" if r["stage"] == rows[0]["stage"] else (
            f", {common.fmt(r['pixels_over_tol_pct'], 2)}% over tol")
        on = f" on {r['threads']} threads" if r["threads"] > 1 else ""
        ax.set_title(f"{stage_label(r['stage'])}\n{r['seconds']:.2f} s{on}, "
                     f"{r['speedup']:.1f}x{err}", fontsize=13)
    fig.suptitle(f"Every stage renders {rel(scene)}", fontsize=16)
    return _save(fig, path, dpi=110)


def steps_heatmap(steps_pfm: Path, path: Path, stage: int) -> Path:
    from bench.figures import _save, plt
    from grader import imageio
    steps = imageio.read_pfm(steps_pfm)[:, :, 0]
    fig, ax = plt.subplots(figsize=(11, 11 * steps.shape[0] / steps.shape[1] + 0.6))
    im = ax.imshow(steps, cmap="inferno")
    ax.axis("off")
    fig.colorbar(im, ax=ax, fraction=0.03, pad=0.02, shrink=0.8,
                 label="march steps of the primary ray")
    ax.set_title(f"Steps per pixel (stage {stage}): mean {steps.mean():.1f}, "
                 f"max {int(steps.max())}", fontsize=15)
    return _save(fig, path, dpi=110)


def speedup_plot(rows: list[dict[str, Any]], path: Path, scene: Path, w: int, h: int) -> Path:
    from bench.figures import SLIDE, _color, _save, plt, stage_label
    fig, ax = plt.subplots(figsize=SLIDE)
    xs = range(len(rows))
    bars = ax.bar(xs, [r["speedup"] for r in rows], color=[_color(r["stage"]) for r in rows])
    for bar, r in zip(bars, rows):
        ax.text(bar.get_x() + bar.get_width() / 2, bar.get_height(), f"{r['speedup']:.1f}x\n"
                f"{r['seconds']:.2f} s", ha="center", va="bottom", fontsize=12)
    # a word a line: eight lessons side by side ("4 enclosing spheres") would overlap
    ax.set_xticks(list(xs), [stage_label(r["stage"]).replace(" ", "\n") for r in rows])
    ax.set_ylabel("speedup over stage 1")
    ax.set_ylim(0, max(r["speedup"] for r in rows) * 1.25)
    ax.set_title(f"Speedup of each stage, {rel(scene)} at {w}x{h}\n{cores(rows)}")
    return _save(fig, path)


def run(args: argparse.Namespace) -> int:
    from rich.console import Group
    from rich.live import Live

    con = common.console()
    scene = Path(args.scene) if args.scene else DEFAULT_SCENE
    if not scene.exists() and scene.resolve().parent == common.GENERATED_SCENES.resolve():
        try:  # a sweep scene that is not generated yet
            common.ensure_sweep_scenes([scene.stem])
        except FileNotFoundError:
            pass
    if not scene.exists():
        con.print(f"[red]no scene {scene}[/] (sweep scenes: make scenes)")
        return 1
    w, h = args.width, args.height
    stages = common.parse_stages_arg(args.stages)
    OUT.mkdir(parents=True, exist_ok=True)
    progress = common.progress()
    task = progress.add_task("building", total=len(stages))
    rows: list[dict[str, Any]] = []
    start = time.perf_counter()
    with Live(Group(progress, table(rows, len(stages), scene, w, h)), console=con,
              refresh_per_second=8) as live:
        binaries = {}
        for s in stages:
            progress.update(task, description=f"building stage {s}")
            try:
                binaries[s] = common.build(Build(s, common.stage_build_root()))
            except BuildError as error:
                con.print(f"[yellow]skipping stage {s}: {error}[/]")
            progress.advance(task)
        stages = [s for s in stages if s in binaries]
        progress.reset(task, total=len(stages), description="rendering")
        for s in stages:
            progress.update(task, description=f"rendering stage {s}")
            img = OUT / f"stage{s}.ppm"
            row = time_stage(binaries[s], scene, w, h, img, s)
            row["speedup"] = (rows[0]["seconds"] if rows else row["seconds"]) / row["seconds"]
            if rows:
                m = common.image_metrics(rows[0]["image"], img, with_flip=False)
                row.update(pixels_over_tol_pct=m["pixels_over_tol_pct"], psnr_db=m["psnr_db"])
            rows.append(row)
            progress.advance(task)
            live.update(Group(progress, table(rows, len(stages), scene, w, h)))
    con.print()
    if not rows:
        con.print("[red]no stage could be built[/]")
        return 1
    last = stages[-1]
    steps_pfm = OUT / f"steps_stage{last}.pfm"
    common.render(binaries[last], scene, w, h, out=steps_pfm, aov="steps")
    from grader import imageio
    pngs = []
    for r in rows:
        png = OUT / f"stage{r['stage']}.png"
        imageio.write_png(png, imageio.read_ppm(r["image"]))
        pngs.append(png)
    outputs = [montage(rows, OUT / "montage.png", scene),
               steps_heatmap(steps_pfm, OUT / "steps.png", last),
               speedup_plot(rows, OUT / "speedup.png", scene, w, h)]
    common.write_json(OUT / "demo.json", {"scene": rel(scene), "width": w, "height": h,
                                          "rows": [{**r, "image": rel(r["image"])}
                                                   for r in rows]})
    con.print(f"demo finished in {time.perf_counter() - start:.0f} s; stage {rows[0]['stage']}"
              f" -> stage {rows[-1]['stage']}: {rows[-1]['speedup']:.1f}x")
    con.print("montage:  " + rel(outputs[0]))
    con.print("steps:    " + rel(outputs[1]))
    con.print("speedup:  " + rel(outputs[2]))
    con.print("pictures: " + ", ".join(rel(p) for p in pngs))
    bad = [r["stage"] for r in rows if r["nonfinite"]]
    if bad:
        con.print(f"[yellow]stages with non-finite pixels: {bad}[/]")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scene", help="scene file (default scenes/mixed_50.json)")
    parser.add_argument("--width", type=int, default=common.FULL_SIZE[0])
    parser.add_argument("--height", type=int, default=common.FULL_SIZE[1])
    parser.add_argument("--stages", help="stages (default: every existing one)")
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
