"""Reports: the table a student reads, the JSON a tool reads."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from grader import answers, imageio

STATUS_STYLE = {"OK": "bold green", "SLOW": "bold yellow", "INCORRECT": "bold red",
                "BUILD_FAIL": "bold red", "CRASH": "bold red", "TIMEOUT": "bold red",
                "INVALID": "bold magenta"}


def _num(value: Any, fmt: str, missing: str = "-") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return missing
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return format(value, fmt)


def _picture_cell(entry: dict[str, Any]) -> str:
    if entry.get("run_status", "OK") != "OK":
        return f"[red]{entry['run_status']}[/]"
    cells = []
    for check in entry.get("checks", []):
        frac = check.get("bad_fraction")
        text = "size?" if frac is None else f"{100 * frac:.3f}%"
        style = "green" if check["passed"] else "red"
        cells.append(f"[{style}]{text}[/]")
    return " / ".join(cells) or "-"


def scene_table(report: dict[str, Any]) -> Table:
    table = Table(title=f"lab {report['lab']} ({report['lesson']}): {report['submission']}",
                  title_justify="left")
    for name, justify in (("scene", "left"), ("size", "left"), ("bad px", "right"),
                          ("PSNR", "right"), ("FLIP", "right"), ("student s", "right"),
                          ("starter s", "right"), ("speedup", "right"),
                          ("target", "right"), ("points", "right")):
        table.add_column(name, justify=justify)  # type: ignore[arg-type]
    for entry in report["scenes"]:
        base = (entry.get("checks") or [{}])[0]
        times = entry.get("time", {})
        name = entry["scene"] + (" (hidden)" if entry.get("hidden") else "")
        table.add_row(
            name, entry["size"], _picture_cell(entry), _num(base.get("psnr"), ".1f"),
            _num(base.get("flip"), ".4f"), _num(times.get("student"), ".3f"),
            _num(times.get("starter"), ".3f"),
            _num(entry.get("speedup"), ".2f") + ("x" if "speedup" in entry else ""),
            _num(entry.get("target"), ".2f") + ("x" if "target" in entry else ""),
            _num(entry.get("speed_points"), ".1f"))
    return table


def summary_lines(report: dict[str, Any]) -> list[str]:
    points, maximum = report["points"], report["max_points"]
    lines = []
    checks = report.get("checks", {})
    pictures = checks.get("pictures", [0, 0])
    unit = checks.get("unit_tests", [0, 0])
    tests = f", unit tests {unit[0]}/{unit[1]}" if unit[1] else ", no unit tests"
    lesson = checks.get("lab_tests", [0, 0])
    lab = (f"; lab tests {lesson[0]}/{lesson[1]}" + (" (they gate speed and work)"
                                                    if lesson[0] < lesson[1] else "")
           if lesson[1] else "")
    if report.get("milestones"):
        lab = f"; lab tests {lesson[0]}/{lesson[1]}" if lesson[1] else ""
    lines.append(f"correctness: pictures {pictures[0]}/{pictures[1]}{tests} -> "
                 f"{points.get('correctness', 0):.1f}/{maximum['correctness']:g}{lab}")
    for m in report.get("milestones") or []:
        state = "passed" if m["earned"] else (
            f"{len(m['failed'])} failed" if m["passed"] else "not run")
        lines.append(f"milestone {m['suite']} ({m['title']}): {state} -> "
                     f"{float(m['earned']):.1f}/{float(m['points']):g}")
    speed = report.get("speed") or {}
    if maximum.get("speed"):
        if "geomean_speedup" in speed:
            lines.append(f"speed: geometric mean speedup {speed['geomean_speedup']:.2f}x, "
                         f"target {speed['geomean_target']:.2f}x (from the "
                         f"{speed['target_from']}), floor {speed['floor']:.2f}x -> "
                         f"{points.get('speed', 0):.1f}/{maximum['speed']:g}")
        else:
            lines.append(f"speed: not measured (correctness first) -> 0/{maximum['speed']:g}")
    work = report.get("work") or {}
    if maximum.get("work"):
        if work.get("metric") == "ymm":
            lines.append(f"work: {work['count']} 256-bit instructions in the lab's functions "
                         f"(need {work['needed']}) -> {points.get('work', 0):.1f}/"
                         f"{maximum['work']:g}")
        elif work.get("metric") == "calls":
            left = f": {work['calls'][0]}" + (" ..." if work["count"] > 1 else "") \
                if work["count"] else ""
            lines.append(f"work: {work['count']} call{'s' if work['count'] != 1 else ''} left "
                         f"in the march (need 0){left} -> {points.get('work', 0):.1f}/"
                         f"{maximum['work']:g}")
        elif "ratio" in work:
            lines.append(f"work: {work['metric']} student/starter {_num(work['ratio'], '.3f')},"
                         f" target {work['target_ratio']:.3f} (from the {work['target_from']}) "
                         f"-> {points.get('work', 0):.1f}/{maximum['work']:g}")
        else:
            lines.append(f"work: not measured -> 0/{maximum['work']:g}")
    said = answers.line(report.get("answers"))
    if said:
        lines.append(said)
    return lines


def print_report(report: dict[str, Any], console: Console | None = None) -> None:
    console = console or Console()
    console.print(scene_table(report))
    for line in summary_lines(report):
        console.print(line, highlight=False)
    style = STATUS_STYLE.get(report["status"], "bold")
    console.print(f"[{style}]{report['status']}[/]  score {report['score']:.1f} / "
                  f"{report['max_score']:g}", highlight=False)
    for message in report["messages"]:
        console.print(f"- {message}", highlight=False, markup=False)


def _clean(value: Any) -> Any:
    """JSON has no infinity or NaN: they become strings."""
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        if math.isnan(value):
            return None
        return value
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def to_json(report: dict[str, Any]) -> str:
    return json.dumps(_clean(report), indent=2, sort_keys=False) + "\n"


def write_json(path: Path, report: dict[str, Any]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    return imageio.atomic_write_bytes(path, to_json(report).encode())
