"""sphere-grade: grade the labs of the sphere-tracing course.

usage:
  python -m grader grade [--lab N] [--submission PATH] [--out DIR] [--json FILE] [OPTIONS]
  python -m grader batch --lab N SUBMISSIONS OUT [--jobs N] [--allow-unsandboxed] [OPTIONS]
  python -m grader gradescope --lab N [-o ZIP]
  python -m grader autograde --lab N [--autograder-root DIR] [OPTIONS]
  python -m grader handout --lab N [-o TAR.GZ]
  python -m grader refs --lab N [--hidden] [--out DIR]
  python -m grader calibrate [--labs 2,3,...] [OPTIONS]

grade       grade one submission (default: labs/labN of this checkout, N the lab built
            last) on the public scenes; prints a table, writes OUT/report.json (default
            build/grade/labN/) and diff images of wrong pictures. Exit status 0 for OK and
            SLOW, 1 for any other status.
batch       grade every folder, .zip or .tar.gz in SUBMISSIONS, public and hidden scenes;
            OUT/grades.csv (one row per entry, resumable), OUT/submissions/NAME/report.json,
            a summary and OUT/speedups.png. --jobs N grades N at a time (default: the
            CPUs less one, at least 1), each timing phase on a core of its own; the CSV is
            the same whatever order they finish in. Runs as root (the sandbox); without root it
            refuses unless --allow-unsandboxed, and then every report says so (the same
            holds for autograde).
gradescope  build build/gradescope/labN.zip (setup.sh, run_autograder and the grader).
autograde   what run_autograder runs: grade DIR/submission into DIR/results/results.json
            (DIR: --autograder-root, else $SPHERE_AUTOGRADER_ROOT, else /autograder).
handout     build build/handout/labN.tar.gz: the student package of lab N.
refs        render the reference pictures of lab N's scenes into the cache (or --out).
calibrate   measure each lab's reference solution against its starter on the timing
            scenes and print the speed_target and work_target_ratio lines that
            tolerances.toml uses where solutions are absent (a handout).

OPTIONS (the defaults come from grader/tolerances.toml; a report lists what was changed):
  --size WxH  --count-size WxH  --scenes A,B  --timing-scenes A,B  --hidden / --no-hidden
  --hidden-limit K  --rounds R  --warmup W  --max-spread F  --reruns K  --clock cpu|wall
  --run-timeout S  --no-unit-tests  --no-flip  --tolerances FILE  --root DIR  --verbose

Statuses: OK, SLOW (correct, short of a target), INCORRECT, BUILD_FAIL, CRASH, TIMEOUT,
INVALID. grader/README.md explains the rules, the scoring and the sandbox.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from rich.console import Console

from grader.config import TOLERANCES, Layout, Rules, load_rules
from grader.grade import Settings
from grader.refs import MissingReference

GOOD = ("OK", "SLOW")


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not WIDTHxHEIGHT") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: sizes must be positive")
    return w, h


def _names(text: str) -> list[str]:
    return [n for n in text.split(",") if n]


def _jobs(text: str) -> int:
    from grader.batch import parse_jobs

    try:
        return parse_jobs(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _options(p: argparse.ArgumentParser, hidden_default: bool) -> None:
    p.add_argument("--lab", type=int)
    p.add_argument("--root", type=Path, help="the checkout (default: the grader's own)")
    p.add_argument("--tolerances", type=Path, default=TOLERANCES)
    p.add_argument("--size", type=_size)
    p.add_argument("--count-size", type=_size)
    p.add_argument("--scenes", type=_names)
    p.add_argument("--timing-scenes", type=_names)
    p.add_argument("--hidden", dest="hidden", action="store_true", default=hidden_default)
    p.add_argument("--no-hidden", dest="hidden", action="store_false")
    p.add_argument("--hidden-limit", type=int)
    p.add_argument("--rounds", type=int)
    p.add_argument("--warmup", type=int)
    p.add_argument("--max-spread", type=float)
    p.add_argument("--reruns", type=int)
    p.add_argument("--clock", choices=("cpu", "wall"))
    p.add_argument("--run-timeout", type=float)
    p.add_argument("--no-unit-tests", action="store_true")
    p.add_argument("--no-flip", action="store_true")
    p.add_argument("--verbose", action="store_true")


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="python -m grader", add_help=False)
    top.add_argument("-h", "--help", action="store_true")
    sub = top.add_subparsers(dest="command")
    grade = sub.add_parser("grade", add_help=False)
    _options(grade, hidden_default=False)
    grade.add_argument("--submission", type=Path)
    grade.add_argument("--out", type=Path)
    grade.add_argument("--json", type=str, help="also write the report here ('-': stdout)")
    batch = sub.add_parser("batch", add_help=False)
    _options(batch, hidden_default=True)
    batch.add_argument("submissions", type=Path)
    batch.add_argument("out", type=Path)
    batch.add_argument("--allow-unsandboxed", action="store_true")
    batch.add_argument("--jobs", type=_jobs, default=None)
    auto = sub.add_parser("autograde", add_help=False)
    _options(auto, hidden_default=True)
    auto.add_argument("--autograder-root", type=Path)
    auto.add_argument("--allow-unsandboxed", action="store_true")
    for name in ("gradescope", "handout"):
        p = sub.add_parser(name, add_help=False)
        p.add_argument("--lab", type=int, required=True)
        p.add_argument("--root", type=Path)
        p.add_argument("-o", "--output", type=Path)
        p.add_argument("--tolerances", type=Path, default=TOLERANCES)
    refs = sub.add_parser("refs", add_help=False)
    _options(refs, hidden_default=False)
    refs.add_argument("--out", type=Path)
    calibrate = sub.add_parser("calibrate", add_help=False)
    _options(calibrate, hidden_default=False)
    calibrate.add_argument("--labs", type=_names)
    return top


def settings_of(args: argparse.Namespace) -> Settings:
    return Settings(size=args.size, count_size=args.count_size, scenes=args.scenes,
                    timing_scenes=args.timing_scenes, hidden=args.hidden,
                    hidden_limit=args.hidden_limit, warmup=args.warmup, rounds=args.rounds,
                    max_spread=args.max_spread, reruns=args.reruns, clock=args.clock,
                    run_s=args.run_timeout, unit_tests=not args.no_unit_tests,
                    flip=not args.no_flip)


def _lab(args: argparse.Namespace, layout: Layout, rules: Rules) -> int:
    lab = args.lab if args.lab is not None else layout.last_lab()
    if lab is None:
        raise SystemExit("no lab built yet: run `make labN` first, or name one: "
                         "make grade LAB=N")
    rules.lab(lab)
    return lab


def cmd_grade(args: argparse.Namespace, console: Console) -> int:
    from grader import extract, report, sandbox
    from grader.batch import hidden_paths
    from grader.grade import Session, environment, shadowing_names

    layout = Layout.find(args.root)
    rules = load_rules(args.tolerances)
    lab = _lab(args, layout, rules)
    source = args.submission or layout.student_dir(lab)
    if not source.exists():
        console.print(f"{source} does not exist (lab {lab} has no starter here yet?)")
        return 2
    sub = extract.load(source, lab, shadowing_names(layout))
    sub.name = str(args.submission or f"labs/lab{lab}")
    out_dir = (args.out or layout.build / "grade" / f"lab{lab}").resolve()
    log = console.log if args.verbose else None
    with sandbox.acquire(hidden_paths(layout)) as box:
        session = Session(layout, rules, lab, settings_of(args), box, joint=True, log=log)
        try:
            with console.status(f"grading lab {lab}: building the starter and references"):
                session.prepare()
            with console.status(f"grading {sub.name}: build, tests, pictures, timing"):
                rep = session.grade(sub, out_dir)
            rep["environment"] = environment(session)
        finally:
            session.close()
    report.print_report(rep, console)
    path = report.write_json(out_dir / "report.json", rep)
    console.print(f"report: {path}", highlight=False)
    if args.json == "-":
        sys.stdout.write(report.to_json(rep))
    elif args.json:
        report.write_json(Path(args.json), rep)
    return 0 if rep["status"] in GOOD else 1


def cmd_batch(args: argparse.Namespace, console: Console) -> int:
    from grader import batch

    layout = Layout.find(args.root)
    rules = load_rules(args.tolerances)
    lab = _lab(args, layout, rules)
    jobs = args.jobs if args.jobs is not None else batch.default_jobs()
    return batch.run(layout, rules, lab, args.submissions, args.out, settings_of(args),
                     console, args.verbose, args.allow_unsandboxed, jobs)


def cmd_autograde(args: argparse.Namespace, console: Console) -> int:
    from grader import gradescope

    layout = Layout.find(args.root)
    rules = load_rules(args.tolerances)
    lab = _lab(args, layout, rules)
    root = args.autograder_root or Path(os.environ.get("SPHERE_AUTOGRADER_ROOT",
                                                       "/autograder"))
    return gradescope.autograde(layout, rules, lab, root, settings_of(args), console,
                                args.allow_unsandboxed)


def cmd_package(args: argparse.Namespace, console: Console) -> int:
    layout = Layout.find(args.root)
    rules = load_rules(args.tolerances)
    rules.lab(args.lab)
    if args.command == "gradescope":
        from grader import gradescope

        path = gradescope.package(layout, rules, args.lab, args.output)
    else:
        from grader import handout

        path = handout.package(layout, rules, args.lab, args.output)
    console.print(f"wrote {path}", highlight=False)
    return 0


def cmd_refs(args: argparse.Namespace, console: Console) -> int:
    from grader import refs, sandbox
    from grader.grade import Session

    layout = Layout.find(args.root)
    rules = load_rules(args.tolerances)
    lab = _lab(args, layout, rules)
    with sandbox.acquire() as box:
        session = Session(layout, rules, lab, settings_of(args), box)
        try:
            session.prepare()
        finally:
            session.close()
        base = session.trusted.baseline if session.trusted else None
        if args.out and base is not None:
            refs.write_shipped(args.out, session.scenes, base.key, base.render)
    console.print(f"{len(session.scenes)} reference pictures ready", highlight=False)
    return 0


def cmd_calibrate(args: argparse.Namespace, console: Console) -> int:
    from grader import sandbox, score
    from grader.grade import Session

    layout = Layout.find(args.root)
    rules = load_rules(args.tolerances)
    labs = [int(n) for n in args.labs] if args.labs else sorted(rules.labs)
    lines = []
    with sandbox.acquire() as box:
        for lab in labs:
            lab_rules = rules.lab(lab)
            if not lab_rules.points["speed"] or layout.solution_dir(lab) is None:
                continue
            session = Session(layout, rules, lab, settings_of(args), box, joint=False)
            try:
                session.prepare(pictures=False)
                with console.status(f"lab {lab}: timing the solution against the starter"):
                    measured = session.calibrate()
            finally:
                session.close()
            speedups = [v["speedup"] for v in measured["scenes"].values()]
            g = score.geomean(speedups)
            target = score.speed_target(g, rules.speed_floor, rules.reference_fraction)
            lines.append(f"[labs.{lab}]  # reference speedup {g:.3f} over "
                         f"{len(speedups)} scenes")
            lines.append(f"speed_target = {target:.2f}")
            ratio = session.reference_work_ratio()
            if ratio is not None:
                work = score.work_target(ratio, rules.work_fraction)
                lines.append(f"work_target_ratio = {work:.3f}  # reference ratio {ratio:.3f}")
    for line in lines:
        console.print(line, highlight=False, markup=False)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns its exit status (2 for a bad command line)."""
    try:
        args = parser().parse_args(argv)
    except SystemExit as error:
        return int(error.code or 0)
    console = Console()
    if not console.is_terminal:
        console = Console(width=130)
    if args.help or not args.command:
        print(__doc__.strip())
        return 0 if args.help else 2
    commands = {"grade": cmd_grade, "batch": cmd_batch, "autograde": cmd_autograde,
                "gradescope": cmd_package, "handout": cmd_package, "refs": cmd_refs,
                "calibrate": cmd_calibrate}
    try:
        return commands[args.command](args, console)
    except (FileNotFoundError, ValueError, MissingReference) as error:
        if getattr(args, "verbose", False):
            raise
        console.print(f"error: {error}", highlight=False, markup=False, soft_wrap=True)
        return 2


if __name__ == "__main__":
    sys.exit(main())
