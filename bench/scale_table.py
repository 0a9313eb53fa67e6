"""What each stage keeps at each scale and offset: the table of bench/README.md.

    python -m bench.scale_table [--stages "1 2 3 4 5 6"] [--size WxH] [--jobs N]

Renders every member of the stress suite's scale and offset families (FAMILY_CASES in
bench/stress_cases.py, heavy ones too: every committed scene, and the paper's where
../shared/paper-scenes is present) with each stage's float build, stage 1's double build,
and the reference (stage 2, double precision, analytic normals), each at the same scale
with the same world-unit constants. Prints, per member and stage, the worst and the mean
percentage of pixels over the rule (|dR|+|dG|+|dB| > 5) against the reference over the
base scenes, marked against the tiers, and writes build/bench/scale_table.json.
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import textwrap
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

from bench import common
from bench import stress_cases as sc
from grader import compare, imageio

OUT = common.BENCH_BUILD / "scale_table"
# the reference against itself on the base scene: how far the model's own picture moves
MODEL = "reference vs base"


def parse_size(text: str) -> tuple[int, int]:
    w, h = (int(v) for v in text.lower().split("x"))
    return w, h


def columns(stages: list[int]) -> list[tuple[str, int, str | None]]:
    """(label, stage, precision) of each column: every stage in float, stage 1 in double."""
    cols: list[tuple[str, int, str | None]] = [(str(n), n, None) for n in stages]
    if 1 in stages:
        cols.append(("1 double", 1, "double"))
    return cols


def measure(stages: list[int], size: tuple[int, int], jobs: int) -> dict[str, Any]:
    cases = sc.FAMILY_CASES
    cols = columns(stages)
    builds = {}
    for units in sorted({c.units for c in cases}):
        builds[("ref", units)] = common.build(sc.reference_build(units))
        for label, stage, precision in cols:
            builds[(label, units)] = common.build(sc.case_build(stage, units, precision))
    shutil.rmtree(OUT / "scenes", ignore_errors=True)  # derived afresh from today's files
    scenes = {case.name: sc.case_scene_path(case, OUT / "scenes") for case in cases}
    scenes.update({base: path for base, path in sc.family_bases()})
    jobs_list = [(case.name, case.units, label) for case in cases
                 for label in ["ref"] + [c[0] for c in cols]]
    # the reference on each base scene itself: what the model does to a scaled scene
    jobs_list += [(base, 1.0, "ref") for base, _ in sc.family_bases()]

    def render(job: tuple[str, float, str]) -> tuple[str, str, Path]:
        name, units, label = job
        out = OUT / label.replace(" ", "-") / f"{name}.pfm"
        common.render(builds[(label, units)], scenes[name], *size, out=out, timeout=600)
        return name, label, out

    started = time.monotonic()
    images = {(name, label): out for name, label, out in
              common.parallel_map(render, jobs_list, jobs)}
    rows: dict[str, dict[str, list[tuple[float, str]]]] = defaultdict(lambda: defaultdict(list))
    def pct(ref: Path, img: Path) -> float:
        result = compare.compare(imageio.read_pfm(ref), imageio.read_pfm(img),
                                 with_flip=False)
        return 100 * result["bad_fraction"]

    for case in cases:
        ref, base = images[(case.name, "ref")], case.extra["base"]
        member = case.name.split(".", 1)[1]
        for label, _, _ in cols:
            rows[member][label].append((pct(ref, images[(case.name, label)]), base))
        rows[member][MODEL].append((pct(images[(base, "ref")], ref), base))
    return {"size": list(size), "columns": [c[0] for c in cols] + [MODEL],
            "bases": sorted({c.extra["base"] for c in cases}),
            "seconds": round(time.monotonic() - started, 1),
            "rows": {m: {k: sorted(v, reverse=True) for k, v in r.items()}
                     for m, r in rows.items()}}


def cell(values: list[tuple[float, str]], tight: float, standard: float) -> str:
    worst = values[0][0]
    mean = sum(v for v, _ in values) / len(values)
    mark = "**" if worst > standard else "*" if worst > tight else ""
    return f"{worst:.2f}{mark} / {mean:.2f}"


def table(data: dict[str, Any]) -> str:
    tight, standard = sc.tier_pct("tight"), sc.tier_pct("standard")
    cols = data["columns"]
    lines = ["| member | " + " | ".join(c if c == MODEL else f"stage {c}" for c in cols)
             + " |",
             "| --- |" + " --- |" * len(cols)]
    for member, row in data["rows"].items():
        lines.append(f"| {member} | " + " | ".join(
            cell(row[c], *((tight, standard) if c != MODEL else (math.inf, math.inf)))
            for c in cols) + " |")
    w, h = data["size"]
    lines += [""] + textwrap.wrap(
        f"Worst / mean percentage of pixels over the rule against the reference, over "
        f"{len(data['bases'])} scenes at {w}x{h}; * above the tight tier ({tight:g}%), ** "
        f"above the standard tier ({standard:g}%). \"{MODEL}\": the reference's picture of "
        "the member against its picture of the base scene (no stage is held to it).", 92)
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stages", help="stages to measure (default: every existing one)")
    parser.add_argument("--size", type=parse_size, default=sc.FAMILY_SIZE,
                        help="WxH (default: the families' size in the stress suite)")
    parser.add_argument("--jobs", type=int, default=common.default_jobs())
    args = parser.parse_args(argv)
    data = measure(common.parse_stages_arg(args.stages), args.size, args.jobs)
    common.write_json(common.BENCH_BUILD / "scale_table.json", data)
    print(table(data))
    print(f"\n{len(sc.FAMILY_CASES)} members rendered in {data['seconds']} s; "
          f"{common.rel(common.BENCH_BUILD / 'scale_table.json')} has every scene's value")
    return 0


if __name__ == "__main__":
    sys.exit(main())
