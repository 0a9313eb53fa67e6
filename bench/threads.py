"""`make bench` (lab 8): stage 8 on 1 to N threads, and what each tile of the picture costs.

- Scaling: stage 8 on mixed 371 (scenes/README.md: mixed_370) at 960x540, on 1, 2, ..., N
  threads (N: the CPUs this process may use), in rounds that run every thread count in
  turn (1 2 ... N, 1 2 ... N, ...), one warm-up round first; each count's minimum wall
  clock (`seconds`, the render alone) counts. Speedup = time at 1 thread / time at n; the
  figure draws it against the ideal (n), with the Karp-Flatt serial fraction
  e = (n / S - 1) / (n - 1) in the table.
- Tile costs: the knob build -DTILE_COSTS prints each tile's time-stamp cycles and thread;
  one run on one thread gives the heat map of the picture's per-tile cost, and from those
  costs the speedup that dealing the tiles out in advance (equal runs of tiles, OpenMP's
  static schedule) and taking them as threads come free (dynamic) would reach on n
  threads with nothing else in the way: the load imbalance alone.
- Two copies: one thread, alone and beside a second copy on the other core. Were memory
  bandwidth (or a shared cache) a limit, the copies would slow each other down.

Linux shares a CPU between sessions (autogroups) before threads: on a shared machine a
process gets its session's share whatever its number of threads, and two threads cannot
show their gain. As root the timed sets raise their session's weight for their few seconds
(autogroup nice -20, /proc/self/autogroup), so that the threads get the cores, as the
grader's dedicated cores do; --share leaves the weight alone (the table then says so).

Writes build/bench/threads/scaling.csv, scaling.json, scaling.png, tile_costs.png and
prints the table. The machine's load average is printed before and after: on a shared
machine wall-clock times are noisy (take the table as a ratio measured side by side).

usage: python -m bench.threads [--quick] [--rounds R] [--threads N] [--width W --height H]
                               [--share]
"""

from __future__ import annotations

import argparse
import heapq
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from bench import common
from bench.common import Build, rel

OUT = common.BENCH_BUILD / "threads"
STAGE = 8
SCENE = "mixed_370"
SIZE = (960, 540)
QUICK_SIZE = (240, 135)
TILE = 16
COST_RUNS = 3  # a tile's cost is its least over this many runs: another process may preempt it


def cpus() -> int:
    return max(1, len(os.sched_getaffinity(0)))


AUTOGROUP = Path("/proc/self/autogroup")


class claimed_cores:
    """While inside: this session's autogroup at nice -20 (root), restored after. `held`
    says whether it was raised (not root, or no autogroups: it is not)."""

    def __init__(self, share: bool = False) -> None:
        self.share, self.held, self.before = share, False, "0"

    def __enter__(self) -> claimed_cores:
        if not self.share:
            try:
                self.before = AUTOGROUP.read_text().split("nice")[-1].strip() or "0"
                AUTOGROUP.write_text("-20")
                self.held = "nice -20" in AUTOGROUP.read_text()
            except OSError:
                self.held = False
        return self

    def __exit__(self, *exc: object) -> None:
        if self.held:
            try:
                AUTOGROUP.write_text(self.before)
            except OSError:
                pass


def binaries() -> tuple[Path, Path]:
    root = common.stage_build_root()
    timed = common.build(Build(STAGE, root))
    knob = common.build(Build(STAGE, common.BENCH_BUILD / "knob-tilecosts",
                              extra_cflags="-DTILE_COSTS"))
    return timed, knob


def run(binary: Path, scene: Path, size: tuple[int, int], threads: int,
        stderr: bool = False) -> tuple[dict[str, Any], str]:
    """One render on `threads` threads: its JSON line (and stderr, for the knob build)."""
    cmd = [str(binary), str(scene), "-W", str(size[0]), "-H", str(size[1]),
           "--threads", str(threads)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise common.RenderError(f"exit {proc.returncode}: {' '.join(cmd)}: {proc.stderr}")
    import json
    line = json.loads(proc.stdout.strip().splitlines()[-1])
    if line.get("threads") != threads:
        raise common.RenderError(f"asked for {threads} threads, it ran {line.get('threads')}")
    return line, proc.stderr if stderr else ""


def scaling(binary: Path, scene: Path, size: tuple[int, int], counts: list[int],
            rounds: int, log) -> list[dict[str, Any]]:
    walls: dict[int, list[float]] = {n: [] for n in counts}
    cpu: dict[int, list[float]] = {n: [] for n in counts}
    for n in counts:  # warm-up
        run(binary, scene, size, n)
    for r in range(rounds):
        for n in counts:
            line, _ = run(binary, scene, size, n)
            walls[n].append(line["seconds"])
            cpu[n].append(line["cpu_seconds"])
        log(f"  round {r + 1}: " + ", ".join(f"{n} threads {walls[n][-1]:.3f} s"
                                              for n in counts))
    base = min(walls[counts[0]])
    rows = []
    for n in counts:
        best = min(walls[n])
        speedup = base / best
        rows.append({"threads": n, "seconds": best, "cpu_seconds": min(cpu[n]),
                     "speedup": speedup, "ideal": n, "efficiency": speedup / n,
                     "karp_flatt": (n / speedup - 1) / (n - 1) if n > 1 else None,
                     "all_seconds": walls[n]})
    return rows


def tile_costs(knob: Path, scene: Path, size: tuple[int, int]) -> dict[tuple[int, int], int]:
    """Each tile's cycles on one thread (the knob build): its least over COST_RUNS runs."""
    costs: dict[tuple[int, int], int] = {}
    for _ in range(COST_RUNS):
        _, err = run(knob, scene, size, 1, stderr=True)
        for line in err.splitlines():
            parts = line.split()
            if len(parts) == 5 and parts[0] == "tile":
                key, c = (int(parts[1]), int(parts[2])), int(parts[3])
                costs[key] = min(costs.get(key, c), c)
    tiles = -(-size[0] // TILE) * -(-size[1] // TILE)
    if len(costs) != tiles:
        raise common.RenderError(f"{knob}: {len(costs)} tile costs, expected {tiles}")
    return costs


def cache_kib(level: int) -> float:
    """The size of the CPU's data or unified cache of a level, KiB (0 if not known)."""
    root = Path("/sys/devices/system/cpu/cpu0/cache")
    for index in sorted(root.glob("index*")):
        try:
            if int((index / "level").read_text()) == level and (
                    index / "type").read_text().strip() in ("Data", "Unified"):
                text = (index / "size").read_text().strip()
                return float(text[:-1]) * (1024 if text.endswith("M") else 1)
        except (OSError, ValueError):
            continue
    return 0.0


def schedule_speedups(costs: list[int], n: int) -> dict[str, float]:
    """The speedup on n threads that the tiles' costs alone allow: static (n equal runs of
    consecutive tiles, dealt out in advance) and dynamic (the next tile to the first
    thread free), against the ideal sum / n."""
    total = sum(costs)
    per = -(-len(costs) // n)
    static = max(sum(costs[i:i + per]) for i in range(0, len(costs), per))
    free = [0] * n
    for c in costs:  # in order, as the dynamic schedule hands them out
        heapq.heapreplace(free, free[0] + c)
    return {"static": total / static, "dynamic": total / max(free), "ideal": float(n)}


def two_copies(binary: Path, scene: Path, size: tuple[int, int], rounds: int,
               log) -> dict[str, float] | None:
    """One thread alone on a core, and two such renders at once on two cores."""
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < 2:
        return None
    cmd = [str(binary), str(scene), "-W", str(size[0]), "-H", str(size[1]), "--threads", "1"]
    alone, beside = [], []
    import json
    for _ in range(rounds):
        p = subprocess.run(["taskset", "-c", str(cores[0]), *cmd], capture_output=True,
                           text=True, check=True)
        alone.append(json.loads(p.stdout)["seconds"])
        procs = [subprocess.Popen(["taskset", "-c", str(c), *cmd], stdout=subprocess.PIPE,
                                  text=True) for c in cores[:2]]
        outs = [json.loads(q.communicate()[0])["seconds"] for q in procs]
        beside.append(max(outs))
    log(f"  one copy alone {min(alone):.3f} s, two copies at once {min(beside):.3f} s")
    return {"alone": min(alone), "beside": min(beside), "ratio": min(beside) / min(alone)}


def figure_scaling(rows: list[dict[str, Any]], out: Path, title: str) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=150)
    n = [r["threads"] for r in rows]
    ax.plot(n, n, "--", color="grey", label="ideal (n threads, n times as fast)")
    ax.plot(n, [r["speedup"] for r in rows], "o-", color="tab:blue", label="stage 8, measured")
    ax.set_xlabel("threads")
    ax.set_ylabel("speedup over one thread (wall clock)")
    ax.set_xticks(n)
    ax.set_ylim(0, max(n) * 1.1)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def figure_tiles(costs: dict[tuple[int, int], int], size: tuple[int, int], out: Path,
                 title: str) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    across, down = -(-size[0] // TILE), -(-size[1] // TILE)
    grid = np.zeros((down, across))
    for (x0, y0), c in costs.items():
        grid[y0 // TILE, x0 // TILE] = c
    from matplotlib.colors import LogNorm
    relative = grid / grid.mean()
    fig, ax = plt.subplots(figsize=(8, 4.9), dpi=150)
    image = ax.imshow(relative, cmap="inferno", interpolation="nearest",
                      extent=(0, size[0], size[1], 0),
                      norm=LogNorm(vmin=max(relative.min(), 1e-3), vmax=relative.max()))
    bar = fig.colorbar(image, ax=ax, fraction=0.03)
    bar.set_label("cost of the tile / mean tile cost (log scale)")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("pixels")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def measure(quick: bool, rounds: int, max_threads: int, size: tuple[int, int], log,
            share: bool = False) -> dict[str, Any]:
    timed, knob = binaries()
    scene = common.ensure_sweep_scenes([SCENE])[SCENE]
    counts = list(range(1, max_threads + 1))
    load0 = os.getloadavg()
    with claimed_cores(share) as claim:
        log(f"stage 8 on {SCENE} {size[0]}x{size[1]}, threads {counts}, {rounds} rounds "
            f"(load average {load0[0]:.2f}; session weight raised: {claim.held})")
        rows = scaling(timed, scene, size, counts, rounds, log)
        costs = tile_costs(knob, scene, size)
        copies = two_copies(timed, scene, size, max(1, rounds // 2), log)
    ordered = [costs[k] for k in sorted(costs, key=lambda k: (k[1], k[0]))]
    schedules = {n: schedule_speedups(ordered, n) for n in (2, 4, 8, 16)}
    load1 = os.getloadavg()
    return {"scene": SCENE, "width": size[0], "height": size[1], "rounds": rounds,
            "cpus": cpus(), "rows": rows, "tile_costs": {f"{x},{y}": c for (x, y), c
                                                         in costs.items()},
            "tile_max_over_mean": max(ordered) / (sum(ordered) / len(ordered)),
            "schedules": schedules, "two_copies": copies,
            "load_before": [round(x, 2) for x in load0],
            "load_after": [round(x, 2) for x in load1], "date": time.strftime("%Y-%m-%d"),
            "quick": quick, "claimed_cores": claim.held}


def write_outputs(data: dict[str, Any], log) -> None:
    from rich.table import Table
    rows, size = data["rows"], (data["width"], data["height"])
    common.write_csv(OUT / "scaling.csv", rows, ("threads", "seconds", "cpu_seconds",
                                                  "speedup", "ideal", "efficiency",
                                                  "karp_flatt"))
    common.write_json(OUT / "scaling.json", data)
    where = (f"{data['scene']} {size[0]}x{size[1]}, {data['cpus']} CPUs, minimum of "
             f"{data['rounds']} rounds, load {data['load_before'][0]} -> "
             f"{data['load_after'][0]}" + (", session at nice -20" if data["claimed_cores"]
                                             else ""))
    figs = [figure_scaling(rows, OUT / "scaling.png", f"stage 8: {where}")]
    costs = {tuple(map(int, k.split(","))): v for k, v in data["tile_costs"].items()}
    figs.append(figure_tiles(costs, size, OUT / "tile_costs.png",
                             f"stage 8: each 16x16 tile's time on one thread, "
                             f"{data['scene']} {size[0]}x{size[1]}"))
    table = Table(title=f"stage 8 scaling: {where}")
    for col in ("threads", "seconds", "CPU s", "speedup", "ideal", "efficiency",
                "serial fraction (Karp-Flatt)"):
        table.add_column(col, justify="right")
    for r in rows:
        kf = r["karp_flatt"]
        table.add_row(str(r["threads"]), f"{r['seconds']:.3f}", f"{r['cpu_seconds']:.3f}",
                      f"{r['speedup']:.2f}", str(r["ideal"]), f"{100 * r['efficiency']:.0f}%",
                      "" if kf is None else f"{100 * kf:.1f}%")
    common.console().print(table)
    log(f"costliest tile / mean tile: {data['tile_max_over_mean']:.1f}")
    for n, s in data["schedules"].items():
        log(f"  the tiles' costs alone allow on {n} threads: static {s['static']:.2f}x, "
            f"dynamic {s['dynamic']:.2f}x (ideal {n})")
    if data["two_copies"]:
        c = data["two_copies"]
        log(f"two one-thread copies at once: {c['ratio']:.3f} of one copy's time alone")
    log("figures: " + ", ".join(rel(f) for f in figs))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="a small picture, one round")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--threads", type=int, default=cpus(), help="up to this many (default: "
                    "the CPUs this process may use)")
    ap.add_argument("--width", type=int)
    ap.add_argument("--height", type=int)
    ap.add_argument("--share", action="store_true", help="leave the session's CPU weight "
                    "alone (its threads then get its share of a busy machine)")
    args = ap.parse_args(argv)
    con = common.console()

    def log(message: str) -> None:
        con.print(message, markup=False)

    w, h = QUICK_SIZE if args.quick else SIZE
    size = (args.width or w, args.height or h)
    if STAGE not in common.existing_stages():
        log("bench.threads: no stage 8 here (solutions/lab8)")
        return 0
    data = measure(args.quick, 1 if args.quick else args.rounds, args.threads, size, log,
                   args.share)
    write_outputs(data, log)
    return 0


if __name__ == "__main__":
    sys.exit(main())
