"""Do timings taken side by side, each on a core of its own, agree with timings taken alone?

The batch grader times several submissions at once, each timing phase on cores no other one
holds (grader/measure.py). This measures what that costs in agreement: the grader's own timing
phase (the lab's timing scenes, warm-up, ABAB rounds, minimum of each build, as in a batch)
of one submission against its starter, first alone (one phase, the other cores idle as far
as the grader is concerned), then two phases at once, started together, on two cores; and
prints, per repeat, the speedups and the ratio side-by-side / alone. Repeats alternate the
order (alone first, then the pair; then the pair first) so that a drift of the machine's load
does not favour one.

    sudo .venv/bin/python -m bench.timing_agreement --lab 4 [--submission DIR] [--repeats 3]

The submission defaults to the lab's reference solution (solutions/labN), built by the
grader's trusted build. Run as root (the sandbox); prints the machine's load average before
and after, because other processes on the machine disturb both kinds of timing.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from grader import build, sandbox
from grader.config import Layout, load_rules
from grader.grade import Session, Settings


def _load() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "unknown"


def _phase(lab: int, submission: str | None, settings: Settings, start: Any,
           results: Any, tag: str) -> None:
    """One timing phase in a process of its own: a session, the submission's trusted build,
    then (once every phase of the round is ready) the timed rounds on held cores."""
    layout = Layout.find()
    rules = load_rules()
    with sandbox.acquire() as box:
        session = Session(layout, rules, lab, settings, box, joint=False)
        try:
            session.prepare()
            assert session.trusted is not None
            folder = Path(submission) if submission else layout.solution_dir(lab)
            if folder is None:
                raise SystemExit(f"lab {lab} has no solution; give --submission")
            student = build.trusted(layout, session.cache, f"labs/{session.target}",
                                    session.target, folder)
            renders = {"student": student.render, "starter": session.trusted.starter.render}
            start.wait()
            speedups = {}
            began = time.monotonic()
            with session.timing_phase() as cpus:
                for scene, variant in session.timed:
                    timing = session._alternate(renders, variant)
                    speedups[variant.label] = timing.speedup("student", "starter")
            results.put((tag, cpus, speedups, time.monotonic() - began))
        finally:
            session.close()


def _round(lab: int, submission: str | None, settings: Settings, count: int
           ) -> list[tuple[str, list[int], dict[str, float], float]]:
    context = multiprocessing.get_context("spawn")
    start = context.Barrier(count)
    results = context.Queue()
    procs = [context.Process(target=_phase, args=(lab, submission, settings, start, results,
                                                  f"phase{i}")) for i in range(count)]
    for p in procs:
        p.start()
    got = [results.get() for _ in procs]
    for p in procs:
        p.join()
        if p.exitcode:
            raise SystemExit(f"a timing phase failed (exit {p.exitcode})")
    return sorted(got)


def geomean(values: list[float]) -> float:
    return math.exp(sum(math.log(v) for v in values) / len(values))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--lab", type=int, default=4)
    parser.add_argument("--submission", help="a lab folder (default: solutions/labN)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--rounds", type=int, help="timing rounds (default: the rules')")
    parser.add_argument("--no-hidden", action="store_true",
                        help="time the public scenes at their public size")
    args = parser.parse_args(argv)
    if os.geteuid() != 0:
        print("timing_agreement: run as root (the grader's sandbox)", file=sys.stderr)
        return 2
    cpus = len(os.sched_getaffinity(0))
    rules = load_rules()
    per_phase = rules.lab(args.lab).timing_cores
    if cpus < 2 * per_phase:
        print(f"timing_agreement: two phases of lab {args.lab} need {2 * per_phase} cores, "
              f"this machine has {cpus}", file=sys.stderr)
        return 2
    settings = Settings(hidden=not args.no_hidden, rounds=args.rounds)
    print(f"lab {args.lab}, {per_phase} core(s) per phase, {cpus} CPUs; load average before: "
          f"{_load()}")
    ratios: list[float] = []
    for repeat in range(args.repeats):
        order = ("alone", "pair") if repeat % 2 == 0 else ("pair", "alone")
        measured: dict[str, list[tuple[str, list[int], dict[str, float], float]]] = {}
        for kind in order:
            measured[kind] = _round(args.lab, args.submission, settings,
                                    1 if kind == "alone" else 2)
        alone = geomean(list(measured["alone"][0][2].values()))
        line = [f"repeat {repeat + 1}: alone {alone:.3f}x on cores "
                f"{measured['alone'][0][1]} ({measured['alone'][0][3]:.0f} s)"]
        for tag, held, speedups, seconds in measured["pair"]:
            side = geomean(list(speedups.values()))
            ratios.append(side / alone)
            line.append(f"side by side {side:.3f}x on cores {held} ({seconds:.0f} s), "
                        f"ratio {side / alone:.4f}")
        print("; ".join(line), flush=True)
    worst = max(abs(r - 1) for r in ratios)
    print(f"ratio side by side / alone: mean {statistics.mean(ratios):.4f}, "
          f"min {min(ratios):.4f}, max {max(ratios):.4f}, worst deviation {100 * worst:.2f}% "
          f"({'within' if worst <= 0.03 else 'OUTSIDE'} 3%)")
    print(f"load average after: {_load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
