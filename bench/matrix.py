"""The compiler matrix of `make stress`: gcc and clang at -O2, -O3, -Ofast, -O3 -march=native.

Every existing stage is built with each compiler and level (make solutionN CC=clang
OPT=-Ofast BUILD=build/matrix/clang-Ofast) and renders every stress case that is not heavy.
Each build must agree with the same stage's gcc -O3 build within the image tolerance and
count exactly as many non-finite pixels (a NaN check that fast-math deleted would count
none), and bench/c/nan_check.c, built the same way, must still see NaN and Inf; a case that
a known bug or a known limit of float (PRECISION_LIMITS) already breaks for the stage is
reported, not failed. One timed render of scenes/mixed_50.json per build shows whether the
flags matter for speed (the paper found they do not). Writes build/matrix/matrix.csv and
prints the table.

usage: python -m bench.matrix [--stages "1 2"] [--compilers "gcc clang"]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

from bench import common
from bench import stress_cases as sc
from bench.common import Build, BuildError, rel

OUT = common.ROOT / "build" / "matrix"
LEVELS = ["-O2", "-O3", "-Ofast", "-O3 -march=native"]
BASELINE = ("gcc", "-O3")
TIMING_SCENE = common.SCENES_DIR / "mixed_50.json"
TIMING_SIZE = (160, 90)


def slug(cc: str, opt: str) -> str:
    return f"{cc}{opt.replace(' ', '').replace('-march=', '-')}"


def run(args: argparse.Namespace) -> int:
    from grader import compare, imageio
    from rich.table import Table

    con = common.console()
    stages = common.parse_stages_arg(args.stages)
    compilers = [c for c in (args.compilers or "gcc clang").split() if shutil.which(c)]
    combos = [(cc, opt) for cc in compilers for opt in LEVELS]
    if BASELINE not in combos:
        con.print("[red]the baseline compiler gcc is missing[/]")
        return 1
    cases = [c for c in sc.CASES if not c.heavy]
    rows: list[dict[str, Any]] = []
    failures = 0
    order = [BASELINE] + [c for c in combos if c != BASELINE]
    for stage in stages:
        images: dict[tuple[str, str], dict[str, Path]] = {}
        counts: dict[tuple[str, str], dict[str, int]] = {}
        for cc, opt in order:
            name = slug(cc, opt)
            row: dict[str, Any] = {"stage": stage, "compiler": cc, "flags": opt,
                                   "build": f"build/matrix/{name}"}
            if (cc, opt) != BASELINE and BASELINE not in images:
                # every comparison is against gcc -O3: without it there is nothing to check
                row["problem"] = "not compared: gcc -O3 does not build"
                rows.append(row)
                failures += 1
                continue
            try:
                binary = common.build(Build(stage, OUT / name, cc=cc, opt=opt))
            except BuildError as error:
                con.print(f"[yellow]stage {stage} {cc} {opt}: {error}[/]")
                row["problem"] = "does not build"
                rows.append(row)
                failures += 1
                continue
            folder = OUT / "images" / f"s{stage}" / name
            images[(cc, opt)], counts[(cc, opt)] = {}, {}
            for case in cases:
                out = folder / f"{case.name}.pfm"
                r = common.render(binary, sc.case_scene_path(case), *case.size, out=out,
                                  timeout=300)
                images[(cc, opt)][case.name] = out
                counts[(cc, opt)][case.name] = r["nonfinite"]
            t = common.timed(binary, TIMING_SCENE, *TIMING_SIZE, quick=False, repeats=3)
            row["seconds_mixed_50"] = t.best
            worst, worst_case, disagree, nonfinite_differs, known = 0.0, "", [], [], []
            for case in cases:
                base = imageio.read_pfm(images[BASELINE][case.name])
                img = imageio.read_pfm(images[(cc, opt)][case.name])
                res = compare.compare(base, img, with_flip=False)
                pct = 100 * res["bad_fraction"]
                if pct > worst:
                    worst, worst_case = pct, case.name
                # a known bug, or a case where float is known not to be enough for the
                # stage: its picture is rounding-limited, so each build rounds it its own way
                bug = sc.known_bug(case.name, stage) or sc.precision_limit(case, stage)
                if pct > 100 * compare.MAX_BAD_FRACTION:
                    (known if bug else disagree).append(case.name)
                if counts[(cc, opt)][case.name] != counts[BASELINE][case.name]:
                    (known if bug else nonfinite_differs).append(case.name)
            exe = OUT / "nan_check" / f"s{stage}-{name}"
            exe.parent.mkdir(parents=True, exist_ok=True)
            proc = subprocess.run(common.nan_check_command(cc, opt, stage, exe),
                                  capture_output=True, text=True)
            nan_ok = proc.returncode == 0 and subprocess.run(
                [str(exe)], capture_output=True).returncode == 0
            row.update({"cases": len(cases),
                        "cases_outside_tolerance": len(set(disagree + known)),
                        "worst_pct": worst, "worst_case": worst_case,
                        "nonfinite_count_differs": " ".join(nonfinite_differs),
                        "nan_check": "ok" if nan_ok else "FAILED",
                        "disagree": " ".join(disagree),
                        "known_bug_cases": " ".join(sorted(set(known)))})
            failures += bool(disagree) + bool(nonfinite_differs) + (not nan_ok)
            rows.append(row)
            con.print(f"stage {stage} {cc} {opt}: {len(cases) - len(disagree)}/{len(cases)} "
                      f"cases agree with gcc -O3, NaN check {row['nan_check']}, "
                      f"{t.best:.3f} s")
    base_time = {r["stage"]: r.get("seconds_mixed_50") for r in rows
                 if (r["compiler"], r["flags"]) == BASELINE}
    for r in rows:
        if r.get("seconds_mixed_50") and base_time.get(r["stage"]):
            r["speed_vs_gcc_O3"] = base_time[r["stage"]] / r["seconds_mixed_50"]
    cols = ("stage", "compiler", "flags", "seconds_mixed_50", "speed_vs_gcc_O3", "cases",
            "cases_outside_tolerance", "worst_pct", "worst_case", "nonfinite_count_differs",
            "nan_check", "known_bug_cases")
    path = common.write_csv(OUT / "matrix.csv", rows, cols)
    table = Table(title=f"compiler matrix: against the same stage's gcc -O3 build; time of "
                        f"{rel(TIMING_SCENE)} at {TIMING_SIZE[0]}x{TIMING_SIZE[1]}")
    for col in ("stage", "compiler", "flags", "seconds", "x gcc -O3", "cases ok",
                "worst % (case)", "NaN count", "nan_check", "off by a known bug or limit"):
        table.add_column(col)
    f = common.fmt
    for r in rows:
        table.add_row(str(r["stage"]), r["compiler"], r["flags"],
                      f(r.get("seconds_mixed_50")), f(r.get("speed_vs_gcc_O3")),
                      f"{r.get('cases', 0) - r.get('cases_outside_tolerance', 0)}/"
                      f"{r.get('cases', 0)}",
                      f"{f(r.get('worst_pct'))} ({r.get('worst_case', '')})",
                      "same" if not r.get("nonfinite_count_differs") else
                      f"differs: {r['nonfinite_count_differs']}",
                      r.get("nan_check", r.get("problem", "")), r.get("known_bug_cases", ""))
    con.print(table)
    con.print(f"matrix: {rel(path)}; {failures} problem(s)")
    return 1 if failures else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stages", help="stages (default: every existing one)")
    parser.add_argument("--compilers", help="compilers (default: gcc clang)")
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
