"""The lab's C unit tests (Criterion), built by mk/test.mk's rules and run in the sandbox.

Two groups, two programs (the paths mk/test.mk documents for `make unit-labN`):
- the common tests (tests/*.c, build/labN/test_unit): the stage contract, every stage must
  pass them; they count as correctness checks;
- the lab's own tests (tests/labN/*.c, build/labN-count/test_labN, a counting build): the
  lesson's deliverables (an untouched starter fails them); they gate speed and work points.
Both are built with `make -k`, so that one failing to build leaves the other, then each is
run with --json=FILE. A failed test is named suite::test with its first message.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from grader import files
from grader.build import compiler
from grader.sandbox import Limits, Sandbox

REPORTS = "unit-reports"


@dataclass
class UnitTests:
    available: bool
    ran: bool = False
    passed: list[str] = field(default_factory=list)  # common tests
    failed: list[str] = field(default_factory=list)  # "suite::test: message"
    lesson_available: bool = False
    lesson_passed: list[str] = field(default_factory=list)
    lesson_failed: list[str] = field(default_factory=list)
    log: str = ""

    @property
    def ok(self) -> bool:
        return not self.available or (self.ran and not self.failed)

    def as_dict(self) -> dict[str, object]:
        return {"available": self.available, "ran": self.ran, "passed": len(self.passed),
                "failed": self.failed, "lesson": {
                    "available": self.lesson_available, "passed": len(self.lesson_passed),
                    "failed": self.lesson_failed}, "log": self.log[-4000:]}


def parse(text: str) -> tuple[list[str], list[str]]:
    """Passed and failed test names from one or more concatenated Criterion JSON reports."""
    decoder = json.JSONDecoder()
    passed: list[str] = []
    failed: list[str] = []
    pos = 0
    text = text.strip()
    while pos < len(text):
        doc, end = decoder.raw_decode(text, pos)
        for suite in doc.get("test_suites", []):
            for test in suite.get("tests", []):
                name = f"{suite.get('name', '?')}::{test.get('name', '?')}"
                state = str(test.get("status", "")).upper()
                if state == "PASSED":
                    passed.append(name)
                elif state in ("FAILED", "ERRORED", "CRASHED"):
                    messages = [m for m in test.get("messages", []) if m]
                    failed.append(f"{name}: {messages[0]}" if messages else f"{name}: {state}")
        pos = end
        while pos < len(text) and text[pos].isspace():
            pos += 1
    return passed, failed


def _first_error(log: str, prefer: str = "") -> str:
    lines = [line.strip() for line in log.splitlines()
             if ("error" in line or "undefined reference" in line)
             and not line.startswith(("collect2", "make"))]
    preferred = [line for line in lines if prefer and prefer in line]
    chosen = (preferred or lines)[:1]
    return f": {chosen[0]}" if chosen else ""


def _read(path: Path) -> tuple[list[str], list[str]]:
    try:
        return parse(files.read_untrusted(path, 16 << 20).decode("utf-8", "replace"))
    except (OSError, ValueError, AttributeError) as error:
        return [], [f"unreadable report {path.name} ({error})"]


def run(sandbox: Sandbox, tree: Path, target: str, limits: Limits) -> UnitTests:
    """Build and run the unit tests of `target` (labN) in the tree; never raises.

    Each program runs under limits.wall_s (Criterion 2.4's --timeout only caps tests that
    set a timeout of their own, so it cannot stop an endless loop).
    """
    number = re.sub(r"\D", "", target)
    reports = tree / REPORTS
    sandbox.own(reports)
    lesson = any((tree / "tests" / f"lab{number}").glob("*.c"))
    programs = {"common": f"build/{target}/test_unit"}
    if lesson:
        programs["lesson"] = f"build/{target}-count/test_lab{number}"
    result = sandbox.run(["make", "-k", "--no-print-directory", *programs.values(),
                          "BUILD=build", f"CC={compiler()}"], tree, limits)
    tests = UnitTests(available=True, ran=True, log=result.stdout + result.stderr,
                      lesson_available=lesson)
    for group, relative in programs.items():
        program = tree / relative
        outcome: tuple[list[str], list[str]]
        if program.is_file() and not program.is_symlink():
            report = reports / f"{group}.json"
            ran = sandbox.run([str(program), f"--json={report}"], tree, limits)
            tests.log += ran.stdout + ran.stderr
            outcome = _read(report) if report.is_file() else ([], [])
            if not outcome[0] and not outcome[1]:
                outcome = [], [f"{relative} gave no results ({ran.describe()})"]
        else:
            what = "the unit tests" if group == "common" else "the lab's tests"
            prefer = "" if group == "common" else f"test_lab{number}"
            outcome = [], [f"{what} did not build{_first_error(tests.log, prefer)}"]
        if group == "common":
            tests.passed, tests.failed = outcome
        else:
            tests.lesson_passed, tests.lesson_failed = outcome
    return tests
