"""Lab 7's speed and work targets: stage 7 against stage 6, side by side in one run.

Each scene's builds run in rounds, pinned to one core (BENCH_CPU, default the last), one
warm-up round, then --rounds rounds of stage 6 and stage 7 in turn; the minimum CPU time
(user + system) of each counts. What it checks:
- mixed 371 at 960x540: at least 3x; all.json at 1920x1080: 2x; scene0 at 1920x1080: 1.5x;
- every other paper scene and every committed scene at 960x540: never slower (1x);
- the cost growth from mixed_10 to mixed_370 at 960x540: at most 2x for stage 7;
- bound tests per step (counting builds) on mixed 371 at 960x540: at least 80% fewer.
A target missed is printed as MISSED and makes the exit status 1. Writes
build/bench/cull_targets.json.

usage: python -m bench.cull_targets [--rounds N] [--quick]
"""

from __future__ import annotations

import argparse
import os
import sys

from bench import common
from bench.common import Build

ROOT_BUILD = common.BENCH_BUILD / "cull"


def scene_list(quick: bool) -> list[tuple[str, object, int, int, float]]:
    """(name, path, width, height, the least speedup asked)."""
    big = common.ensure_sweep_scenes(["mixed_370"])["mixed_370"]
    paper = common.PAPER_SCENES
    full, half = ((192, 108), (96, 54)) if quick else ((1920, 1080), (960, 540))
    out = [("mixed_370", big, *half, 3.0)]
    if (paper / "all.json").exists():
        out += [("all", paper / "all.json", *full, 2.0),
                ("scene0", paper / "scene0.json", *full, 1.5)]
        out += [(p.stem, p, *half, 1.0) for p in sorted(paper.glob("*.json"))
                if p.stem not in ("all", "scene0")]
    out += [(p.stem, p, *half, 1.0) for p in sorted(common.SCENES_DIR.glob("*.json"))]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="small pictures, one round")
    args = ap.parse_args(argv)
    os.environ.setdefault("BENCH_CPU", str((os.cpu_count() or 1) - 1))
    rounds = 1 if args.quick else args.rounds
    bins = {n: common.build(Build(n, ROOT_BUILD)) for n in (6, 7)}
    counting = {n: common.build(Build(n, ROOT_BUILD, count=True)) for n in (6, 7)}
    rows, missed = [], []
    print(f"stage 6 and stage 7 alternating on CPU {os.environ['BENCH_CPU']}, one warm-up, "
          f"minimum CPU time of {rounds} rounds")
    best: dict[str, dict[int, float]] = {}
    for name, path, w, h, want in scene_list(args.quick):
        times: dict[int, list[float]] = {6: [], 7: []}
        for r in range(rounds + 1):
            for n, b in bins.items():
                cpu = common.render(b, path, w, h, pin=True)["cpu_seconds"]
                if r:
                    times[n].append(cpu)
        best[name] = {n: min(v) for n, v in times.items()}
        x = best[name][6] / best[name][7]
        ok = x >= want
        rows.append({"scene": name, "size": f"{w}x{h}", "stage6": best[name][6],
                     "stage7": best[name][7], "speedup": x, "target": want, "ok": ok})
        print(f"{name:12} {w}x{h}: stage 6 {best[name][6]:.3f} s, stage 7 "
              f"{best[name][7]:.3f} s, {x:.2f}x (target {want:g}x) {'ok' if ok else 'MISSED'}",
              flush=True)
        if not ok:
            missed.append(name)
    small = common.SCENES_DIR / "mixed_10.json"
    growth = {n: best["mixed_370"][n] / best["mixed_10"][n] for n in (6, 7)}
    print(f"cost growth mixed_10 -> mixed_370 at the same size: stage 6 {growth[6]:.2f}x, "
          f"stage 7 {growth[7]:.2f}x (target at most 2x) "
          f"{'ok' if growth[7] <= 2 else 'MISSED'}")
    if growth[7] > 2:
        missed.append("growth")
    w, h = (96, 54) if args.quick else (960, 540)
    per_step = {}
    for n, b in counting.items():
        work = common.render(b, scene_list(args.quick)[0][1], w, h)["work"]
        per_step[n] = work["bound_evals"] / work["steps"]
    fewer = 1 - per_step[7] / per_step[6]
    print(f"bound tests per step, mixed_370 {w}x{h}: stage 6 {per_step[6]:.1f}, stage 7 "
          f"{per_step[7]:.1f}, {100 * fewer:.1f}% fewer (target 80%) "
          f"{'ok' if fewer >= 0.8 else 'MISSED'}")
    if fewer < 0.8:
        missed.append("bound tests")
    common.write_json(common.BENCH_BUILD / "cull_targets.json",
                      {"rounds": rounds, "rows": rows, "growth": growth,
                       "bound_per_step": per_step, "small": str(small), "missed": missed})
    print("missed: " + (", ".join(missed) if missed else "none"))
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
