"""`make bench-ladder`: every stage side by side on the two scenes the published numbers use.

The mixed scene of 371 objects at 960x540 (build/scenes/mixed_370.json, generated when
missing) and ../shared/paper-scenes/all.json at 1920x1080 (skipped, with a message, when
../shared is absent). The builds are timed in rounds, pinned to one core: each round runs
every build once, in turn (ABC ABC ...), so that a drift of the machine's speed hits all
alike; a build gets 5 runs when its first took under 2 s, 3 under 15 s, else 2, and the
minimum counts. The table gives the ratios stage(N-1)/stage(N) and stage 1/stage N beside
the published times (reference stage and final AVX2 stage, one core, gcc 12.2).

--published PATH times a build of the published code on this machine in the same rounds:
PATH is its `main` (usage `main IMPL SCENE WIDTH HEIGHT`, its render time on stderr as
`Microseconds: N`); --published-impls picks its implementations (default its final stage,
vec4; `ref vec4` adds its reference, about 75 s and 105 s a run). Nothing of it is part
of this repository. It is slow: stage 1 takes about a minute per run on all.json. Writes
build/bench/ladder.csv and .json.

usage: python -m bench.ladder [--stages "1 2"] [--repeats N] [--published PATH]
                              [--published-impls "vec4"]
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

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


@dataclass
class Timed:
    """One build in the ladder's rounds: a stage of this repository or a published one."""

    name: str                      # "1" ... "7", or "published vec4"
    run: Callable[[], dict[str, Any]]
    timing: common.Timing = field(default_factory=common.Timing)
    wanted: int = 0                # runs it gets (after the first)


def published_render(binary: Path, impl: str, scene: Path, width: int, height: int
                     ) -> dict[str, Any]:
    """One pinned run of a published build: its own render time (`Microseconds:` on
    stderr) as `seconds`, and the process's CPU time."""
    import resource
    import subprocess
    cmd = [str(binary), impl, str(scene), str(width), str(height)]
    cpu = common.bench_cpu()
    if cpu is not None:
        cmd = ["taskset", "-c", cpu, *cmd]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    found = re.search(r"^Microseconds:\s*(\d+)", proc.stderr, re.MULTILINE)
    if proc.returncode != 0 or not found:
        raise common.RenderError(f"{' '.join(cmd)}: exit {proc.returncode}, no "
                                 f"'Microseconds:' line: {proc.stderr.strip()[-300:]}")
    return {"seconds": int(found.group(1)) / 1e6, "cycles": 0,
            "cpu_seconds": (after.ru_utime - before.ru_utime) +
                           (after.ru_stime - before.ru_stime)}


def time_in_rounds(builds: list[Timed], repeats: int | None, con) -> None:
    """Every build once per round, in turn, until each has had its runs."""
    for b in builds:
        b.timing.add(b.run())
        b.wanted = repeats if repeats is not None else common.repeats_for(
            b.timing.seconds[0], quick=False)
    while any(len(b.timing.seconds) < b.wanted for b in builds):
        for b in builds:
            if len(b.timing.seconds) < b.wanted:
                b.timing.add(b.run())
    for b in builds:
        t = b.timing
        con.print(f"  {b.name}: {t.best:.3f} s, CPU {t.best_cpu:.3f} s (spread "
                  f"{t.spread_pct:.1f}%, {len(t.seconds)} runs)")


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
    published = Path(args.published) if args.published else None
    impls = (args.published_impls or "vec4").split() if published else []
    if published is not None and not published.is_file():
        con.print(f"[red]--published {published}: no such file[/]")
        sys.exit(1)
    rows: list[dict[str, Any]] = []
    plan = scenes()
    for name, path, w, h, why in plan:
        if path is None:
            con.print(f"[yellow]skipping {name}: {why}[/]")
            continue
        builds = [Timed(str(s), lambda b=bins[s], p=path, w=w, h=h: common.render(
            b, p, w, h, pin=True)) for s in stages]
        builds += [Timed(f"published {i}", lambda i=i, p=path, w=w, h=h: published_render(
            published, i, p, w, h)) for i in impls]
        con.print(f"timing {', '.join(b.name for b in builds)} on {rel(path)} at {w}x{h}, "
                  "in rounds ...")
        time_in_rounds(builds, args.repeats, con)
        for b in builds:
            t = b.timing
            rows.append({"stage": int(b.name) if b.name.isdigit() else b.name, "scene": name,
                         "path": rel(path), "width": w, "height": h, "seconds": t.best,
                         "seconds_spread_pct": t.spread_pct, "cpu_seconds": t.best_cpu,
                         "contention": t.contention, "runs": len(t.seconds)})
    basis = common.time_basis_as_seconds(rows)  # `seconds`: the time the comparisons use
    if basis == "cpu_seconds":
        con.print("[yellow]the machine was busy (wall time well above CPU time): the table "
                  "uses CPU times[/]")
    by = {(r["scene"], r["stage"]): r for r in rows}
    for r in rows:
        first = by.get((r["scene"], stages[0]))
        is_stage = isinstance(r["stage"], int)
        prev = by.get((r["scene"], stages[stages.index(r["stage"]) - 1])) if (
            is_stage and r["stage"] != stages[0]) else None
        r["x_stage1"] = first["seconds"] / r["seconds"] if first else None
        r["x_prev"] = prev["seconds"] / r["seconds"] if prev else None
        ref, final = PUBLISHED.get(r["scene"], (None, None))
        r["published_reference_s"], r["published_final_s"] = ref, final
        if r["scene"] == "all" and is_stage:
            r["published_x_prev"] = PUBLISHED_STEPS_ALL.get(r["stage"])
        measured = by.get((r["scene"], f"published {impls[-1]}")) if impls else None
        r["x_published_here"] = measured["seconds"] / r["seconds"] if measured else None
    common.write_csv(OUT / "ladder.csv", rows, ("stage", "scene", "width", "height", "seconds",
                                                "x_prev", "x_stage1", "seconds_spread_pct"))
    common.write_json(OUT / "ladder.json", {"stages": stages, "rows": rows,
                                            "published": PUBLISHED,
                                            "published_steps_all": PUBLISHED_STEPS_ALL,
                                            "published_build": str(published or ""),
                                            "published_impls": impls, "time_basis": basis})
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
        if impls:
            table.add_column(f"x published {impls[-1]}", justify="right")
        if n == "all":
            table.add_column("published x prev", justify="right")
    for s in [*stages, *(f"published {i}" for i in impls)]:
        cells = [str(s)]
        for n, _, _ in names:
            r = by.get((n, s), {})
            cells += [f(r.get("seconds")), f(r.get("x_prev")), f(r.get("x_stage1"))]
            if impls:
                cells.append(f(r.get("x_published_here")))
            if n == "all":
                cells.append(f(PUBLISHED_STEPS_ALL.get(s)) if isinstance(s, int) else "")
        table.add_row(*cells)
    for label, idx in (("published reference", 0), ("published final", 1)):
        cells = [label + " (paper's machine)" if impls else label]
        for n, _, _ in names:
            ref, final = PUBLISHED[n]
            cells += [f"{PUBLISHED[n][idx]:g}", "", f(ref / final) if idx else ""]
            if impls:
                cells.append("")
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
        measured = by.get((n, f"published {impls[-1]}")) if impls else None
        if measured and last:
            con.print(f"{n}: the published {impls[-1]} here {measured['seconds']:.2f} s; "
                      f"stage {stages[-1]} is {measured['seconds'] / last['seconds']:.2f}x "
                      "faster, in the same rounds")
    con.print(f"results: {rel(OUT / 'ladder.csv')}")
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stages", help="stages (default: every existing one)")
    parser.add_argument("--repeats", type=int, help="runs per point (default: 5 below 2 s, "
                                                    "3 below 15 s, else 2)")
    parser.add_argument("--published", help="a build of the published code (its `main`) to "
                                            "time in the same rounds")
    parser.add_argument("--published-impls", help="its implementations to time (default: "
                                                  "vec4, its final stage)")
    run(parser.parse_args(argv))
    return 0


if __name__ == "__main__":
    sys.exit(main())
