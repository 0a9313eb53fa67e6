"""Batch grading: every entry of a folder of submissions, resumable, with a summary.

Each entry (a folder, .zip, .tar.gz or .tgz) is one submission and gets exactly one row of
OUT/grades.csv: an entry that cannot be read is INVALID with the reason, and a grader fault on
one gives a row with status ERROR (the traceback in OUT/errors.log). The file is rewritten
atomically after each submission, so an interrupted batch loses nothing: run it again and it
grades only what has no row yet, an ERROR row, or a row whose `grade_key` differs (the hash of
everything that decides the grade: the submission's files, tolerances.toml, the scenes and the
hidden spec, the harness, the grader's code, the trusted builds, the settings). Text cells
that a spreadsheet would read as a formula are prefixed with '. Beside it:
OUT/submissions/NAME/report.json (and diff images), OUT/calibration.json (the reference
solution's measured speedups, measured once per batch and reused on resume; none on the wall
clock, where the reference is timed beside each submission),
OUT/environment.json, OUT/summary.json and OUT/speedups.png (a histogram).

Submissions are graded `jobs` at a time (default: the CPUs less one), each job a process of
its own with a sandbox user of its own; each timing phase holds a core of its own (a threaded
lab: `threads` cores), and the other phases run on the cores no timing phase holds
(measure.cores, sandbox.Sandbox.run_cpus). The rows are written sorted by name, so that
grades.csv is the same whatever order the submissions finish in.

Without root there is no sandbox (submissions would run as the instructor, able to edit
grades.csv): batch grading then refuses to start unless allow_unsandboxed is given, and every
report and row says that it was not sandboxed.
"""

from __future__ import annotations

import atexit
import concurrent.futures
import contextlib
import csv
import io
import json
import multiprocessing
import os
import statistics
import traceback
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                           TimeElapsedColumn, TimeRemainingColumn)
from rich.table import Table

from grader import answers, extract, imageio, sandbox
from grader import report as reports
from grader.config import PACKAGE, Layout, Rules
from grader.extract import Submission
from grader.grade import Session, Settings, environment, grade_key, shadowing_names

BASE_COLUMNS = ["submission", "status", "score", "max_score", "speedup", "work_ratio",
                "answers", "sha256", "elapsed_s", "sandboxed", "message", "grade_key"]
TEXT_COLUMNS = ("submission", "status", "message")
FORMULA_START = ("=", "+", "-", "@", "\t", "\r", "|", "%")
NOT_ROOT = ("batch grading runs the submissions' code: without root there is no sandbox, so "
            "a submission would run as you and could change the grades. Run it as root, or "
            "pass --allow-unsandboxed to grade anyway (every report then says so).")


def scene_columns(session: Session) -> list[str]:
    cols = []
    for scene in session.scenes:
        label = f"{scene.name}@{scene.size}"
        cols += [f"{label}:bad_pct", f"{label}:psnr"]
        if scene.timing:
            cols += [f"{label}:student_s", f"{label}:starter_s", f"{label}:speedup"]
    return cols


def cell(text: str) -> str:
    """A text cell that no spreadsheet evaluates: a leading =, +, -, @, tab, ... is quoted."""
    return "'" + text if text.startswith(FORMULA_START) else text


def row_of(rep: dict[str, Any], session: Session, key: str) -> dict[str, Any]:
    speed = rep.get("speed") or {}
    work = rep.get("work") or {}
    row: dict[str, Any] = {
        "submission": rep["submission"], "status": rep["status"], "score": rep["score"],
        "max_score": rep["max_score"], "speedup": _fmt(speed.get("geomean_speedup")),
        "work_ratio": _fmt(work.get("ratio", work.get("count"))), "answers": _answered(rep),
        "sha256": rep["sha256"],
        "elapsed_s": rep.get("elapsed_s", ""), "grade_key": key,
        "sandboxed": "yes" if rep.get("sandboxed", True) else "NO",
        "message": (rep["messages"][0] if rep["messages"] else "")[:300].replace("\n", " "),
    }
    by_label = {f"{e['scene']}@{e['size']}": e for e in rep["scenes"]}
    for scene in session.scenes:
        label = f"{scene.name}@{scene.size}"
        entry = by_label.get(label, {})
        check = (entry.get("checks") or [{}])[0]
        frac = check.get("bad_fraction")
        row[f"{label}:bad_pct"] = _fmt(100 * frac if frac is not None else None)
        row[f"{label}:psnr"] = _fmt(check.get("psnr"))
        if scene.timing:
            times = entry.get("time", {})
            row[f"{label}:student_s"] = _fmt(times.get("student"))
            row[f"{label}:starter_s"] = _fmt(times.get("starter"))
            row[f"{label}:speedup"] = _fmt(entry.get("speedup"))
    return row


def _answered(rep: dict[str, Any]) -> str:
    """'3/4' questions answered, 'none' without an ANSWERS.md, '' for a lab without any."""
    info = rep.get("answers") or {}
    if not info.get("questions"):
        return ""
    return f"{info['answered']}/{info['questions']}" if info.get("present") else "none"


def write_answers(out: Path, lab: int) -> Path | None:
    """OUT/answers.md: every graded submission's written answers, question by question."""
    reps = [json.loads(p.read_text()) for p in sorted((out / "submissions").glob(
        "*/report.json"))]
    if not any((r.get("answers") or {}).get("questions") for r in reps):
        return None
    return imageio.atomic_write_bytes(out / "answers.md", answers.collect(reps, lab).encode())


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "inf" if value == float("inf") else f"{value:.4g}"
    return str(value)


def read_grades(path: Path) -> dict[str, dict[str, str]]:
    """The rows of a grades.csv by submission name (as written, quoting undone)."""
    if not path.is_file():
        return {}
    with open(path, newline="", encoding="utf-8", errors="replace") as handle:
        rows = {}
        for row in csv.DictReader(handle):
            name = row.get("submission") or ""
            if name.startswith("'") and name[1:].startswith(FORMULA_START):
                name = name[1:]
            rows[name] = {**row, "submission": name}
        return rows


def write_grades(path: Path, rows: dict[str, dict[str, Any]], columns: list[str]) -> None:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    for name in sorted(rows):
        row = dict(rows[name])
        for column in TEXT_COLUMNS:
            if isinstance(row.get(column), str):
                row[column] = cell(row[column])
        writer.writerow(row)
    imageio.atomic_write_bytes(path, buffer.getvalue().encode())


def _names(entries: list[Path]) -> dict[str, Path]:
    names: dict[str, Path] = {}
    stems = [extract.submission_name(e) for e in entries]
    for entry, stem in zip(entries, stems, strict=True):
        names[stem if stems.count(stem) == 1 else extract.display_name(entry.name)] = entry
    return names


def hidden_paths(layout: Layout, *extra: Path) -> list[Path]:
    """What sandboxed processes must not see: the checkout graded in and the grader's own
    (solutions, hidden seeds, caches), ../shared beside each, the inputs and outputs."""
    paths: list[Path] = []
    for checkout in (layout, Layout(PACKAGE.parent)):
        paths += [checkout.root] + ([checkout.shared] if checkout.shared else [])
    return list(dict.fromkeys([*paths, *extra]))


def _calibration(session: Session, out: Path) -> dict[str, Any]:
    path = out / "calibration.json"
    identity = {"tolerances": session.rules.sha256, "settings": session.settings.changed(),
                "lab": session.lab, "scenes": [v.key for _, v in session.timed],
                "key": grade_key(session, "")}
    if path.is_file():
        saved = json.loads(path.read_text())
        if saved.get("identity") == identity:
            session.calibration = saved["calibration"]
            return session.calibration
    calibration = session.calibrate()
    reports.write_json(path, {"identity": identity, "calibration": calibration})
    return calibration


def _speedups(rows: dict[str, dict[str, Any]]) -> list[float]:
    """The measured speedups of the rows (a row without a speed measurement has none)."""
    return [float(r["speedup"]) for r in rows.values() if r.get("speedup") not in ("", None)]


def histogram(rows: dict[str, dict[str, Any]], path: Path, lab: int, target: float | None
              ) -> Path | None:
    values = _speedups(rows)
    if not values:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.hist(values, bins=min(20, max(5, len(values))), color="#4c72b0", edgecolor="white")
    if target:
        ax.axvline(target, color="#c44e52", linestyle="--", label=f"target {target:.2f}x")
        ax.legend()
    ax.set_xlabel("speedup over the starter (geometric mean over scenes)")
    ax.set_ylabel("submissions")
    ax.set_title(f"lab {lab}: {len(values)} submissions with a speed measurement")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    plt.close(fig)
    return imageio.atomic_write_bytes(path, buffer.getvalue())


def summary(rows: dict[str, dict[str, Any]]) -> dict[str, Any]:
    statuses: dict[str, int] = {}
    for row in rows.values():
        statuses[row["status"]] = statuses.get(row["status"], 0) + 1
    scores = []
    for row in rows.values():
        with contextlib.suppress(TypeError, ValueError):
            scores.append(float(row["score"]))
    speedups = _speedups(rows)
    out: dict[str, Any] = {"submissions": len(rows), "statuses": statuses}
    if scores:
        out["score"] = {"mean": statistics.mean(scores), "median": statistics.median(scores),
                        "min": min(scores), "max": max(scores)}
    if speedups:
        out["speedup"] = {"min": min(speedups), "median": statistics.median(speedups),
                          "max": max(speedups)}
    return out


def summary_table(info: dict[str, Any]) -> Table:
    table = Table(title="batch summary", title_justify="left")
    table.add_column("what")
    table.add_column("value", justify="right")
    table.add_row("submissions", str(info["submissions"]))
    for status, count in sorted(info["statuses"].items()):
        table.add_row(status, str(count))
    for key in ("score", "speedup"):
        if key in info:
            d = info[key]
            table.add_row(key + " (min / median / max)",
                          f"{d['min']:.2f} / {d['median']:.2f} / {d['max']:.2f}")
    return table


def folder_name(name: str) -> str:
    """A submission's folder under OUT/submissions: its name, made safe as a file name."""
    safe = "".join(c if c.isalnum() or c in "._-+=@, " else "_" for c in name).strip(". ")
    return safe or "_"


def usable_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def default_jobs() -> int:
    """The CPUs less one (one is left for the correctness phases), at least one."""
    return max(1, usable_cpus() - 1)


def parse_jobs(text: str | int | None) -> int:
    """JOBS as given (make batch JOBS=N, --jobs N): a whole number of at least 1, or empty
    (or 'auto') for the default; raises ValueError with the reason."""
    if text is None or (isinstance(text, str) and text.strip().lower() in ("", "auto")):
        return default_jobs()
    try:
        value = int(str(text).strip(), 10)
    except ValueError:
        raise ValueError(f"JOBS must be a whole number of at least 1, not {text!r}") from None
    if value < 1:
        raise ValueError(f"JOBS must be at least 1, not {value}")
    return value


def run(layout: Layout, rules: Rules, lab: int, submissions: Path, out: Path,
        settings: Settings, console: Console | None = None, verbose: bool = False,
        allow_unsandboxed: bool = False, jobs: int = 1) -> int:
    """Grade every submission in `submissions` into `out`, `jobs` at a time; returns an exit
    code."""
    console = console or Console()
    if os.geteuid() != 0 and not allow_unsandboxed:
        console.print(f"[red]error:[/] {NOT_ROOT}", highlight=False)
        return 2
    submissions = submissions.resolve()
    out = out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    if os.geteuid() == 0:
        os.chmod(out, 0o700)
    entries = sorted(e for e in submissions.iterdir() if extract.is_submission(e))
    names = _names(entries)
    grades_path = out / "grades.csv"
    rows: dict[str, dict[str, Any]] = dict(read_grades(grades_path))
    errors = 0
    hidden = hidden_paths(layout, submissions, out)
    with contextlib.ExitStack() as held:
        box = held.enter_context(sandbox.acquire(hidden))
        log = console.log if verbose else None
        session = Session(layout, rules, lab, settings, box, joint=False, log=log)
        try:
            console.print(f"lab {lab}: preparing (trusted builds, scenes, references)")
            for line in box.missing():
                console.print(f"[yellow]sandbox:[/] {line}", highlight=False)
            session.prepare()
            if not session.joint:  # else the reference is timed beside each submission
                _calibration(session, out)
            env = environment(session)
            env["calibration"] = session.calibration
            reports.write_json(out / "environment.json", env)
            columns = BASE_COLUMNS + scene_columns(session)
            reserved = shadowing_names(layout)
            todo = []
            for name, entry in names.items():
                sub, key = _load(session, entry, name, lab, reserved)
                done = rows.get(name)
                if done is None or done.get("grade_key") != key or done.get(
                        "status") == "ERROR":
                    todo.append((name, sub, key))
            if len(todo) < len(names):
                console.print(f"{len(names) - len(todo)} of {len(names)} already graded "
                              "(the same grade_key): kept")
            jobs = max(1, min(jobs, len(todo)))
            with _progress(console) as bar:
                task = bar.add_task("grading", total=len(todo), running=0, left=len(todo))

                def finished(name: str, row: dict[str, Any], line: str, fault: str) -> None:
                    nonlocal errors
                    rows[name] = row
                    if fault:
                        errors += 1
                        with open(out / "errors.log", "a") as handle:
                            handle.write(f"--- {name}\n{fault}\n")
                    bar.console.print(line, highlight=False, markup=not line.startswith(name))
                    write_grades(grades_path, rows, columns)
                    bar.advance(task)
                    done = int(bar.tasks[0].completed)
                    running = min(jobs, len(todo) - done)
                    bar.update(task, running=running, left=len(todo) - done - running)

                bar.update(task, running=min(jobs, len(todo)),
                           left=len(todo) - min(jobs, len(todo)))
                if jobs == 1:
                    for name, sub, key in todo:
                        bar.update(task, description=f"grading {name}")
                        finished(*_grade_entry(session, sub, key, name, out, env))
                    bar.update(task, description="graded")
                else:  # each job holds a sandbox user of its own: this one's is let go
                    held.close()
                    _in_parallel(session, hidden, todo, out, env, jobs, finished)
            write_grades(grades_path, rows, columns)
        finally:
            session.close()
    info = summary(rows)
    target = _typical_target(out)
    plot = histogram(rows, out / "speedups.png", lab, target)
    info["histogram"] = str(plot) if plot else None
    said = write_answers(out, lab)
    info["answers"] = str(said) if said else None
    reports.write_json(out / "summary.json", info)
    console.print(summary_table(info))
    console.print(f"grades: {grades_path}" + (f"; histogram: {plot}" if plot else "")
                  + (f"; written answers: {said}" if said else ""))
    return 1 if errors else 0


def _progress(console: Console) -> Progress:
    """Submissions done, running and left, the time so far and the time to go (estimated
    from every submission graded so far, not a recent window: they take long)."""
    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TextColumn("done, {task.fields[running]} running, "
                               "{task.fields[left]} left"), TimeElapsedColumn(),
                    TextColumn("to go"), TimeRemainingColumn(), console=console,
                    speed_estimate_period=24 * 3600)


def _load(session: Session, entry: Path, name: str, lab: int, reserved: set[str]
          ) -> tuple[Submission, str]:
    """The submission of an entry (never raises) and its grade_key."""
    try:
        sub = extract.load(entry, lab, reserved)
    except Exception as error:  # load never raises; this is the last line of defence
        sub = Submission(name, problems=[f"unreadable submission: {type(error).__name__}"])
    sub.name = name
    return sub, grade_key(session, sub.digest)


def _grade_entry(session: Session, sub: Submission, key: str, name: str, out: Path,
                 env: dict[str, Any]) -> tuple[str, dict[str, Any], str, str]:
    """Grade one submission: (name, its row, a line for the terminal, the traceback of a
    grader fault or ''). Always a row: a fault gives an ERROR row."""
    folder = out / "submissions" / folder_name(name)
    try:
        rep = session.grade(sub, folder)
    except Exception:  # a grader fault: an ERROR row, and the batch goes on
        row = {"submission": name, "status": "ERROR", "score": 0.0,
               "max_score": session.lab_rules.max_score, "sha256": sub.digest,
               "grade_key": key, "message": "the grader failed (errors.log); a rerun grades "
               "it again"}
        return name, row, f"[red]grader error on {name}; see errors.log[/]", \
            traceback.format_exc()
    rep["environment"] = env
    rep["grade_key"] = key
    reports.write_json(folder / "report.json", rep)
    return (name, row_of(rep, session, key),
            f"{name}: {rep['status']} {rep['score']:.1f}/{rep['max_score']:g}", "")


# ---- jobs: one process each, with a sandbox user and a session of its own ---------------

_JOB: dict[str, Any] = {}


def _job_start(layout: Layout, rules: Rules, lab: int, settings: Settings,
               hidden: list[Path], calibration: dict[str, Any] | None) -> None:
    """A job process's start: its sandbox and session, prepared from the cache the batch
    filled (trusted builds, references, work counts), with the batch's calibration."""
    stack = contextlib.ExitStack()
    atexit.register(stack.close)
    box = stack.enter_context(sandbox.acquire(hidden))
    session = Session(layout, rules, lab, settings, box, joint=False)
    stack.callback(session.close)
    session.prepare()
    session.calibration = calibration
    _JOB["session"] = session


def _job_grade(sub: Submission, key: str, name: str, out: Path, env: dict[str, Any]
               ) -> tuple[str, dict[str, Any], str, str]:
    return _grade_entry(_JOB["session"], sub, key, name, out, env)


def _in_parallel(session: Session, hidden: list[Path],
                 todo: list[tuple[str, Submission, str]], out: Path, env: dict[str, Any],
                 jobs: int, finished: Any) -> None:
    """Grade todo in `jobs` processes; finished() is called as each completes (any order).
    A job that dies gives its submission an ERROR row (a rerun grades it again)."""
    context = multiprocessing.get_context("spawn")  # no fork of a process with threads
    with concurrent.futures.ProcessPoolExecutor(
            max_workers=jobs, mp_context=context, initializer=_job_start,
            initargs=(session.layout, session.rules, session.lab, session.settings, hidden,
                      session.calibration)) as pool:
        futures = {pool.submit(_job_grade, sub, key, name, out, env): (name, sub, key)
                   for name, sub, key in todo}
        for future in concurrent.futures.as_completed(futures):
            name, sub, key = futures[future]
            try:
                result = future.result()
            except Exception:  # the job process itself failed
                result = (name, {"submission": name, "status": "ERROR", "score": 0.0,
                                 "max_score": session.lab_rules.max_score,
                                 "sha256": sub.digest, "grade_key": key,
                                 "message": "the grader failed (errors.log); a rerun grades "
                                 "it again"}, f"[red]grader error on {name}; see errors.log[/]",
                          traceback.format_exc())
            finished(*result)


def _typical_target(out: Path) -> float | None:
    """The speed target of the batch (the same for every submission), from any report."""
    for path in sorted((out / "submissions").glob("*/report.json")):
        try:
            speed = json.loads(path.read_text()).get("speed", {})
        except (OSError, ValueError):
            continue
        if speed.get("geomean_target"):
            return float(speed["geomean_target"])
    return None
