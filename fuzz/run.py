"""`make fuzz`: runs every fuzz target for its share of the time and reports what it reached.

    python fuzz/run.py --seconds TOTAL [--build DIR] [--stage N] [TARGET...]

TOTAL is the whole run, shared equally by the targets (scene, imageio, extract), which run one
after the other on one core. Each target keeps its corpus in DIR/fuzz/corpus/TARGET (it grows
from run to run) and starts from its seeds and the committed regression corpus
(fuzz/regressions/TARGET). A crash is written to DIR/fuzz/crashes/TARGET/ and the target
restarts for the rest of its time. The scene target fuzzes one stage; its corpus is then
replayed through every stage (DIR/fuzz/scene_replay-stageN), and its line coverage of
common/scene_load.c measured with gcov. The Python targets' corpora are replayed under
coverage.py for the line and branch coverage of grader/imageio.py and grader/extract.py.

Prints a table and writes it to DIR/fuzz/summary.txt; exits 1 when anything crashed.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYTHON = sys.executable
PAPER_SCENES = ROOT.parent / "shared" / "paper-scenes"

# libFuzzer flags of each target: the largest input, a time per input that only a hang takes.
FLAGS = {
    "scene": ["-max_len=16384", "-timeout=10", f"-dict={ROOT / 'fuzz/scene.dict'}"],
    "imageio": ["-max_len=4096", "-timeout=20"],
    "extract": ["-max_len=65536", "-timeout=30", f"-dict={ROOT / 'fuzz/extract.dict'}"],
}
MODULE = {"imageio": "grader/imageio.py", "extract": "grader/extract.py"}
STATUS = re.compile(rb"#(\d+)\s+\w+\s+cov: (\d+) ft: (\d+) corp: (\d+)/")
MAX_RESTARTS = 50


@dataclass
class Result:
    target: str
    seconds: float = 0.0
    execs: int = 0
    cov: int = 0
    ft: int = 0
    corpus: int = 0
    crashes: list[str] = field(default_factory=list)
    coverage: str = ""


def seeds(target: str, folder: Path) -> Path:
    """The seed folder of a target, made afresh."""
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    if target == "scene":
        # every committed scene and the paper's, where the paper's folder is
        sources = [*sorted((ROOT / "scenes").glob("*.json")),
                   *sorted((ROOT / "scenes" / "stress").glob("*.json")),
                   *sorted(PAPER_SCENES.glob("*.json"))]
        for path in sources:
            shutil.copy(path, folder / f"{path.parent.name}_{path.name}")
    else:
        subprocess.run([PYTHON, str(ROOT / "fuzz/seeds.py"), target, str(folder)], check=True)
    return folder


def command(target: str, build: Path, stage: int) -> list[str]:
    if target == "scene":
        return ["nice", "-n", "19", str(build / f"fuzz/scene_fuzz-stage{stage}")]
    return ["nice", "-n", "19", PYTHON, str(ROOT / f"fuzz/{target}_fuzz.py"), "fuzz"]


def fuzz(target: str, seconds: float, build: Path, stage: int) -> Result:
    out = build / "fuzz"
    corpus, crashes = out / "corpus" / target, out / "crashes" / target
    logs = out / "logs"
    for folder in (corpus, crashes, logs):
        folder.mkdir(parents=True, exist_ok=True)
    seed_dir = seeds(target, out / "seeds" / target)
    regressions = ROOT / "fuzz" / "regressions" / target
    known = set(os.listdir(crashes))
    result = Result(target)
    started = time.monotonic()
    deadline = started + seconds
    log_path = logs / f"{target}.log"
    with open(log_path, "wb") as log:
        for _ in range(MAX_RESTARTS):
            left = int(deadline - time.monotonic())
            if left < 5:
                break
            args = [*command(target, build, stage), *FLAGS[target], f"-max_total_time={left}",
                    f"-artifact_prefix={crashes}/", "-print_final_stats=1",
                    str(corpus), str(seed_dir), *([str(regressions)] if regressions.is_dir()
                                                  else [])]
            log.write(f"$ {' '.join(args)}\n".encode())
            log.flush()
            run = subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
            log.write(run.stdout)
            statuses = STATUS.findall(run.stdout)
            if statuses:
                last = statuses[-1]
                result.execs += int(last[0])
                result.cov, result.ft = max(result.cov, int(last[1])), max(result.ft,
                                                                           int(last[2]))
                result.corpus = int(last[3])
            if run.returncode == 0:
                break
            print(f"fuzz: {target}: exit {run.returncode}, see {log_path}; restarting")
    result.seconds = time.monotonic() - started
    result.crashes = sorted(set(os.listdir(crashes)) - known)
    result.corpus = len(os.listdir(corpus))
    return result


def replay_stages(build: Path, result: Result) -> None:
    """The scene corpus through every stage's replay build, one file at a time on failure."""
    corpus = sorted((build / "fuzz/corpus/scene").iterdir())
    replays = sorted((build / "fuzz").glob("scene_replay-stage*"))
    crashes = build / "fuzz/crashes/scene"
    for replay in replays:
        failed = []
        for start in range(0, len(corpus), 500):
            chunk = corpus[start:start + 500]
            run = subprocess.run(["nice", "-n", "19", str(replay), *map(str, chunk)],
                                 capture_output=True)
            if run.returncode != 0:
                failed += [p for p in chunk if subprocess.run(
                    [str(replay), str(p)], capture_output=True).returncode != 0]
        for path in failed:
            name = f"{replay.name}-{path.name}"
            shutil.copy(path, crashes / name)
            result.crashes.append(name)
        print(f"fuzz: scene corpus ({len(corpus)} inputs) through {replay.name}: "
              f"{len(failed)} failed")


def scene_line_coverage(build: Path, stage: int) -> str:
    """gcov line and branch coverage of common/scene_load.c reached by the scene corpus."""
    out = build / "fuzz"
    exe = out / f"scene_gcov-stage{stage}"
    for stale in out.glob(f"{exe.name}-*.gcda"):
        stale.unlink()
    corpus = sorted(map(str, (out / "corpus/scene").iterdir()))
    for start in range(0, len(corpus), 500):
        subprocess.run(["nice", "-n", "19", str(exe), *corpus[start:start + 500]],
                       capture_output=True)
    gcda = sorted(out.glob(f"{exe.name}-*scene_load.gcda"))
    if not gcda:
        return "gcov: no coverage data"
    report = subprocess.run(["gcov", "-n", "-b", str(gcda[0])], cwd=out, capture_output=True,
                            text=True).stdout
    part = next((p for p in report.split("File '") if p.split("'")[0].endswith(
        "common/scene_load.c")), "")
    lines = re.search(r"Lines executed:([\d.]+)% of (\d+)", part)
    branches = re.search(r"Taken at least once:([\d.]+)% of (\d+)", part)
    if not lines:
        return "gcov: scene_load.c not in the report"
    text = f"common/scene_load.c lines {lines[1]}% of {lines[2]}"
    return text + (f", branches taken {branches[1]}% of {branches[2]}" if branches else "")


def python_coverage(target: str, build: Path) -> str:
    """coverage.py line and branch coverage of the target's module over its corpus."""
    data = build / "fuzz" / f"coverage-{target}"
    module = ROOT / MODULE[target]
    corpus = [str(build / "fuzz/corpus" / target)]
    regressions = ROOT / "fuzz/regressions" / target
    if regressions.is_dir():
        corpus.append(str(regressions))
    run = subprocess.run([PYTHON, "-m", "coverage", "run", "--branch", f"--data-file={data}",
                          f"--include={module}", str(ROOT / f"fuzz/{target}_fuzz.py"),
                          "replay", *corpus], capture_output=True, text=True)
    if run.returncode != 0:
        return f"replay failed: {run.stderr.strip().splitlines()[-1:]}"
    report = subprocess.run([PYTHON, "-m", "coverage", "report", f"--data-file={data}",
                             "--format=total", "--precision=1"], capture_output=True, text=True)
    json_out = subprocess.run([PYTHON, "-m", "coverage", "json", f"--data-file={data}", "-q",
                               "-o", "-"], capture_output=True, text=True)
    try:
        import json

        totals = json.loads(json_out.stdout)["totals"]
        return (f"{MODULE[target]} lines {totals['covered_lines']}/{totals['num_statements']},"
                f" branches {totals['covered_branches']}/{totals['num_branches']}"
                f" ({report.stdout.strip()}% combined)")
    except (ValueError, KeyError):
        return f"{MODULE[target]} {report.stdout.strip()}%"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=600, help="the whole run's time")
    parser.add_argument("--build", type=Path, default=ROOT / "build")
    parser.add_argument("--stage", type=int, default=6)
    parser.add_argument("targets", nargs="*", default=["scene", "imageio", "extract"])
    args = parser.parse_args()
    build = args.build if args.build.is_absolute() else ROOT / args.build
    unknown = [t for t in args.targets if t not in FLAGS]
    if unknown:
        parser.error(f"unknown targets {unknown} (expected {sorted(FLAGS)})")
    share = args.seconds / len(args.targets)
    results = []
    for target in args.targets:
        print(f"fuzz: {target} for {share:.0f} s")
        result = fuzz(target, share, build, args.stage)
        if target == "scene":
            replay_stages(build, result)
            result.coverage = scene_line_coverage(build, args.stage)
        else:
            result.coverage = python_coverage(target, build)
        results.append(result)
    lines = [f"make fuzz: {args.seconds:.0f} s in all, {share:.0f} s per target "
             f"(scene target on stage {args.stage})",
             f"{'target':8} {'seconds':>7} {'execs':>10} {'exec/s':>7} {'cov':>5} {'ft':>6} "
             f"{'corpus':>6} {'new crashes':>11}  coverage"]
    for r in results:
        lines.append(f"{r.target:8} {r.seconds:7.0f} {r.execs:10d} "
                     f"{r.execs / max(r.seconds, 1):7.0f} {r.cov:5d} {r.ft:6d} {r.corpus:6d} "
                     f"{len(r.crashes):11d}  {r.coverage}")
        lines += [f"  crash: {build / 'fuzz/crashes' / r.target / c}" for c in r.crashes]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    (build / "fuzz" / "summary.txt").write_text(text)
    return 1 if any(r.crashes for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
