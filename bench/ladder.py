"""`make bench-ladder`: every stage side by side on the two scenes the published numbers use.

The mixed scene of 371 objects at 960x540 (build/scenes/mixed_370.json, generated when
missing) and ../shared/paper-scenes/all.json at 1920x1080 (skipped, with a message, when
../shared is absent). Each stage is timed pinned to one core, repeated, minimum taken, and
the table gives the ratios stage(N-1)/stage(N) and stage 1/stage N beside the published
times (reference stage and final AVX2 stage, one core, gcc 12.2). It is slow: stage 1 takes
about a minute per run on all.json. Writes build/bench/ladder.csv and .json.

usage: python -m bench.ladder [--stages "1 2"] [--repeats N]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from bench import common
from bench.common import Build, BuildError, rel

OUT = common.BENCH_BUILD
# published times, one core: (reference stage, final AVX2 stage), seconds
PUBLISHED = {"mixed_370": (73.2, 1.65), "all": (104.5, 3.08)}
# published step-by-step speedups on all.json at 1920x1080, stage N-1 -> N
PUBLISHED_STEPS_ALL = {2: 3.9, 3: 1.08, 4: 1.77, 5: 1.46, 6: 3.1}


def scenes() -> list[tuple[str, Path | None, int, int, str]]:
    """(name, path or None, width, height, why it is missing)."""
    mixed = common.ensure_sweep_scenes(["mixed_370"])["mixed_370"]
    all_json = common.PAPER_SCENES / "all.json"
    missing = "" if all_json.exists() else f"{all_json} not found (../shared is absent)"
    return [("mixed_370", mixed, 960, 540, ""),
            ("all", all_json if all_json.exists() else None, 1920, 1080, missing)]


def run(args: argparse.Namespace) -> list[dict[str, Any]]:
    from rich.table import Table

    con = common.console()
    stages = common.parse_stages_arg(args.stages)
    bins = {}
    for s in stages:
        try:
            bins[s] = common.build(Build(s, common.stage_build_root("ladder-stages")))
        except BuildError as error:
            con.print(f"[yellow]skipping stage {s}: {error}[/]")
    stages = [s for s in stages if s in bins]
    rows: list[dict[str, Any]] = []
    plan = scenes()
    for name, path, w, h, why in plan:
        if path is None:
            con.print(f"[yellow]skipping {name}: {why}[/]")
            continue
        for s in stages:
            con.print(f"timing stage {s} on {rel(path)} at {w}x{h} ...")
            t = common.timed(bins[s], path, w, h, quick=False, repeats=args.repeats)
            rows.append({"stage": s, "scene": name, "path": rel(path), "width": w, "height": h,
                         "seconds": t.best, "seconds_spread_pct": t.spread_pct,
                         "cpu_seconds": t.best_cpu, "contention": t.contention,
                         "runs": len(t.seconds)})
            con.print(f"  {t.best:.3f} s, CPU {t.best_cpu:.3f} s (spread {t.spread_pct:.1f}%, "
                      f"{len(t.seconds)} runs)")
    basis = common.time_basis_as_seconds(rows)  # `seconds`: the time the comparisons use
    if basis == "cpu_seconds":
        con.print("[yellow]the machine was busy (wall time well above CPU time): the table "
                  "uses CPU times[/]")
    by = {(r["scene"], r["stage"]): r for r in rows}
    for r in rows:
        first = by.get((r["scene"], stages[0]))
        prev = by.get((r["scene"], stages[stages.index(r["stage"]) - 1])) if (
            r["stage"] != stages[0]) else None
        r["x_stage1"] = first["seconds"] / r["seconds"] if first else None
        r["x_prev"] = prev["seconds"] / r["seconds"] if prev else None
        ref, final = PUBLISHED.get(r["scene"], (None, None))
        r["published_reference_s"], r["published_final_s"] = ref, final
        if r["scene"] == "all":
            r["published_x_prev"] = PUBLISHED_STEPS_ALL.get(r["stage"])
    common.write_csv(OUT / "ladder.csv", rows, ("stage", "scene", "width", "height", "seconds",
                                                "x_prev", "x_stage1", "seconds_spread_pct"))
    common.write_json(OUT / "ladder.json", {"stages": stages, "rows": rows,
                                            "published": PUBLISHED,
                                            "published_steps_all": PUBLISHED_STEPS_ALL})
    f = common.fmt
    names = [(n, w, h) for n, p, w, h, _ in plan if p is not None]
    table = Table(title="the ladder, one core: seconds, and speedups stage(N-1)/stage(N) "
                        "and stage 1/stage N")
    table.add_column("stage")
    for n, w, h in names:
        label = "mixed 371" if n == "mixed_370" else "all.json"
        table.add_column(f"{label} {w}x{h} s", justify="right")
        table.add_column("x prev", justify="right")
        table.add_column("x stage 1", justify="right")
        if n == "all":
            table.add_column("published x prev", justify="right")
    for s in stages:
        cells = [str(s)]
        for n, _, _ in names:
            r = by.get((n, s), {})
            cells += [f(r.get("seconds")), f(r.get("x_prev")), f(r.get("x_stage1"))]
            if n == "all":
                cells.append(f(PUBLISHED_STEPS_ALL.get(s)))
        table.add_row(*cells)
    for label, idx in (("published reference", 0), ("published final", 1)):
        cells = [label]
        for n, _, _ in names:
            ref, final = PUBLISHED[n]
            cells += [f"{PUBLISHED[n][idx]:g}", "", f(ref / final) if idx else ""]
            if n == "all":
                cells.append("")
        table.add_row(*cells)
    con.print(table)
    for n, _, _ in names:
        first, last = by.get((n, stages[0])), by.get((n, stages[-1]))
        ref, final = PUBLISHED[n]
        if first and last:
            con.print(f"{n}: stage {stages[0]} {first['seconds']:.2f} s (published reference "
                      f"{ref} s, ratio {first['seconds'] / ref:.2f}); stage {stages[-1]} "
                      f"{last['seconds']:.2f} s (published final {final} s, ratio "
                      f"{last['seconds'] / final:.2f}); speedup {last['x_stage1']:.1f}x "
                      f"(published {ref / final:.1f}x)")
    con.print(f"results: {rel(OUT / 'ladder.csv')}")
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stages", help="stages (default: every existing one)")
    parser.add_argument("--repeats", type=int, help="runs per point (default: 5 below 2 s, "
                                                    "3 below 15 s, else 2)")
    run(parser.parse_args(argv))
    return 0


if __name__ == "__main__":
    sys.exit(main())
