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
solution's measured speedups, measured once per batch and reused on resume),
OUT/environment.json, OUT/summary.json and OUT/speedups.png (a histogram).

Without root there is no sandbox (submissions would run as the instructor, able to edit
grades.csv): batch grading then refuses to start unless allow_unsandboxed is given, and every
report and row says that it was not sandboxed.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import statistics
import traceback
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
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


def run(layout: Layout, rules: Rules, lab: int, submissions: Path, out: Path,
        settings: Settings, console: Console | None = None, verbose: bool = False,
        allow_unsandboxed: bool = False) -> int:
    """Grade every submission in `submissions` into `out`; returns an exit code."""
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
    with sandbox.acquire(hidden_paths(layout, submissions, out)) as box:
        log = console.log if verbose else None
        session = Session(layout, rules, lab, settings, box, joint=False, log=log)
        try:
            console.print(f"lab {lab}: preparing (trusted builds, scenes, references)")
            for line in box.missing():
                console.print(f"[yellow]sandbox:[/] {line}", highlight=False)
            session.prepare()
            _calibration(session, out)
            env = environment(session)
            env["calibration"] = session.calibration
            reports.write_json(out / "environment.json", env)
            columns = BASE_COLUMNS + scene_columns(session)
            reserved = shadowing_names(layout)
            with Progress(TextColumn("{task.description}"), BarColumn(),
                          MofNCompleteColumn(), TimeElapsedColumn(), console=console) as bar:
                task = bar.add_task("grading", total=len(names))
                for name, entry in names.items():
                    bar.update(task, description=f"grading {name}")
                    errors += _one(session, entry, name, lab, reserved, out, rows, env,
                                   columns, bar.console)
                    write_grades(grades_path, rows, columns)
                    bar.advance(task)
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


def _one(session: Session, entry: Path, name: str, lab: int, reserved: set[str], out: Path,
         rows: dict[str, dict[str, Any]], env: dict[str, Any], columns: list[str],
         console: Console) -> int:
    """Grade one entry into rows[name] (always a row); returns 1 on a grader fault."""
    folder = out / "submissions" / folder_name(name)
    try:
        sub = extract.load(entry, lab, reserved)
    except Exception as error:  # load never raises; this is the last line of defence
        sub = Submission(name, problems=[f"unreadable submission: {type(error).__name__}"])
    sub.name = name
    key = grade_key(session, sub.digest)
    done = rows.get(name)
    if done is not None and done.get("grade_key") == key and done.get("status") != "ERROR":
        return 0
    try:
        rep = session.grade(sub, folder)
    except Exception:  # a grader fault: log it, give an ERROR row, go on
        with open(out / "errors.log", "a") as handle:
            handle.write(f"--- {name}\n{traceback.format_exc()}\n")
        console.print(f"[red]grader error on {name}; see errors.log[/]", highlight=False)
        rows[name] = {"submission": name, "status": "ERROR", "score": 0.0,
                      "max_score": session.lab_rules.max_score, "sha256": sub.digest,
                      "grade_key": key, "message": "the grader failed (errors.log); a rerun "
                      "grades it again"}
        return 1
    rep["environment"] = env
    rep["grade_key"] = key
    reports.write_json(folder / "report.json", rep)
    rows[name] = row_of(rep, session, key)
    console.print(f"{name}: {rep['status']} {rep['score']:.1f}/{rep['max_score']:g}",
                  highlight=False, markup=False)
    return 0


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
