#!/usr/bin/env python3
"""Keep each lab starter in step with the solution it starts from.

labs/labN (N >= 2) is solutions/lab(N-1) plus single-line comments holding the
marker TODO(labN): the places where lab N's work goes. Removing every line that
holds the marker must give back solutions/lab(N-1) exactly, so a starter builds,
renders the right pictures and is lab N's speed baseline.

labs/lab1 is solutions/lab1 with the bodies of the distance functions left to
the student: its sdf.c is written by hand, every other file follows the rule.

    scripts/sync-labs.py --check     report starters that drifted (exit 1)
    scripts/sync-labs.py             rewrite starters from their solutions,
                                     keeping each marker before the line it
                                     stood before
"""
from __future__ import annotations

import argparse
import difflib
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ("*.c", "*.h")
HAND_WRITTEN = {1: {"sdf.c"}}  # starter files that are not derived from a solution


def marker(n: int) -> str:
    return f"TODO(lab{n})"


def source_files(folder: Path) -> dict[str, Path]:
    return {p.name: p for pattern in SOURCES for p in sorted(folder.glob(pattern))}


def strip_markers(text: str, n: int) -> str:
    return "".join(line for line in text.splitlines(True) if marker(n) not in line)


def base_of(n: int) -> Path:
    """The solution lab n starts from (lab 1 starts from its own solution)."""
    return ROOT / "solutions" / f"lab{max(n - 1, 1)}"


def labs() -> list[int]:
    found = [p.name[3:] for p in (ROOT / "labs").glob("lab*") if p.is_dir()]
    return sorted(int(n) for n in found if n.isdigit())


def reinsert(old_lab: str, new_base: str, n: int) -> str:
    """new_base with old_lab's marker lines put back before their anchor lines."""
    pending: list[str] = []
    before: dict[str, list[str]] = {}
    for line in old_lab.splitlines(True):
        if marker(n) in line:
            pending.append(line)
        elif pending:
            before.setdefault(line, []).extend(pending)
            pending = []
    out: list[str] = []
    for line in new_base.splitlines(True):
        out.extend(before.pop(line, []))
        out.append(line)
    for lost in before.values():  # the anchor changed: keep the marker at the end
        out.extend(lost)
    out.extend(pending)
    return "".join(out)


def check(n: int) -> list[str]:
    problems = []
    lab, base = ROOT / "labs" / f"lab{n}", base_of(n)
    lab_files, base_files = source_files(lab), source_files(base)
    hand = HAND_WRITTEN.get(n, set())
    for name in sorted(set(base_files) | set(lab_files)):
        if name in hand:
            continue
        if name not in lab_files:
            problems.append(f"labs/lab{n}/{name}: missing (it is in {base.relative_to(ROOT)})")
            continue
        if name not in base_files:
            problems.append(f"labs/lab{n}/{name}: not in {base.relative_to(ROOT)}")
            continue
        got = strip_markers(lab_files[name].read_text(), n)
        want = base_files[name].read_text()
        if got != want:
            diff = difflib.unified_diff(want.splitlines(True), got.splitlines(True),
                                        str(base_files[name].relative_to(ROOT)),
                                        f"labs/lab{n}/{name} without {marker(n)} lines")
            problems.append("".join(diff))
    if n > 1 and not any(marker(n) in p.read_text() for p in lab_files.values()):
        problems.append(f"labs/lab{n}: no {marker(n)} marker says where the work goes")
    return problems


def sync(n: int) -> None:
    lab, base = ROOT / "labs" / f"lab{n}", base_of(n)
    lab.mkdir(parents=True, exist_ok=True)
    lab_files, base_files = source_files(lab), source_files(base)
    hand = HAND_WRITTEN.get(n, set())
    for name, path in base_files.items():
        if name in hand:
            continue
        old = lab_files[name].read_text() if name in lab_files else ""
        (lab / name).write_text(reinsert(old, path.read_text(), n))
    for name, path in lab_files.items():
        if name not in base_files and name not in hand:
            path.unlink()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="report drift, change nothing")
    parser.add_argument("labs", nargs="*", type=int, help="lab numbers (default: all)")
    args = parser.parse_args(argv)
    numbers = args.labs or labs()
    if args.check:
        problems = [p for n in numbers for p in check(n)]
        for p in problems:
            print(p)
        print(f"labs {numbers}: {'drifted' if problems else 'in step with their solutions'}")
        return 1 if problems else 0
    for n in numbers:
        sync(n)
    return 0


if __name__ == "__main__":
    sys.exit(main())
