"""The lab's C unit tests (Criterion), built by mk/test.mk's rules and run in the sandbox.

Two groups, two programs (the paths mk/test.mk documents for `make unit-labN`):
- the common tests (tests/*.c, build/labN/test_unit): the stage contract, every stage must
  pass them; they count as correctness checks;
- the lab's own tests (tests/labN/*.c, build/labN-count/test_labN, a counting build): the
  lesson's deliverables (an untouched starter fails them); they gate speed and work points.
Both are built in the build phase (`make -k`, so that one failing to build leaves the other,
before any of the submission's code has run), then each runs in a workspace of its own with
--json=FILE. A failed test is named suite::test with its first message; a report that is not
a Criterion report (of any shape) is a failed check, not a grader error. The tests call the
submission's code in its own process, so the report is checked against what the grader sees
from outside: a report of passes from a program that did not exit 0 counts every test of it
failed, and so does a test that passed with no check run (Criterion counts a test whose
process exits 0 as passed).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from grader.sandbox import Limits, Sandbox, Workspace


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
    """Passed and failed test names from one or more concatenated Criterion JSON reports.

    Raises ValueError on anything that is not such a report (of any shape)."""
    decoder = json.JSONDecoder()
    passed: list[str] = []
    failed: list[str] = []
    pos = 0
    text = text.strip()
    while pos < len(text):
        doc, end = decoder.raw_decode(text, pos)
        suites = doc.get("test_suites") if isinstance(doc, dict) else None
        if not isinstance(suites, list):
            raise ValueError("not a Criterion report (no test_suites list)")
        for suite in suites:
            tests = suite.get("tests") if isinstance(suite, dict) else None
            if not isinstance(tests, list):
                raise ValueError("a test suite without a tests list")
            for test in tests:
                if not isinstance(test, dict):
                    raise ValueError("a test that is not an object")
                name = f"{suite.get('name', '?')}::{test.get('name', '?')}"
                state = str(test.get("status", "")).upper()
                if state == "PASSED" and test.get("assertions", 1) == 0:
                    # Criterion counts a test whose process exits with status 0 as passed:
                    # code under test that ends the process before any check earns nothing
                    failed.append(f"{name}: ended before any of its checks ran")
                elif state == "PASSED":
                    passed.append(name)
                elif state in ("FAILED", "ERRORED", "CRASHED"):
                    messages = test.get("messages")
                    messages = [str(m) for m in messages if m] if isinstance(
                        messages, list) else []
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


def _read(data: bytes) -> tuple[list[str], list[str]]:
    try:
        return parse(data.decode("utf-8", "replace"))
    except (ValueError, TypeError, AttributeError, RecursionError) as error:
        return [], [f"unreadable test report ({error})"]


REPORT = "report.json"


def run(sandbox: Sandbox, programs: dict[str, Path], harness: Path, lesson: bool,
        build_log: str, number: str, limits: Limits) -> UnitTests:
    """Run the test programs (built in the build phase, kept in the private store) in the
    sandbox; never raises.

    Each program runs in a fresh workspace whose current folder holds the harness's scenes/
    read-only, under limits.wall_s (Criterion 2.4's --timeout only caps tests that set a
    timeout of their own, so it cannot stop an endless loop); its report comes back as a
    collected file.
    """
    tests = UnitTests(available=True, ran=True, log=build_log, lesson_available=lesson)
    groups = ["common"] + (["lesson"] if lesson else [])
    for group in groups:
        outcome: tuple[list[str], list[str]]
        program = programs.get(group)
        if program is not None:
            ws = Workspace(programs={"test": program},
                           trusted={"scenes": harness / "scenes"}, collect=(REPORT,),
                           collect_bytes=16 << 20)
            ran = sandbox.run(["../bin/test", f"--json={REPORT}"], limits, ws)
            tests.log += ran.stdout + ran.stderr
            outcome = _read(ran.files[REPORT]) if REPORT in ran.files else ([], [])
            if outcome[0] and not outcome[1] and not ran.ok:
                # a report of passes from a program that failed, or was killed, was not
                # written by the runner's summary: Criterion exits 0 when every test passed
                outcome = [], [f"test_{'unit' if group == 'common' else 'lab' + number}: "
                               f"its report says every test passed, but it {ran.describe()}"]
            if not outcome[0] and not outcome[1]:
                outcome = [], [f"test_{'unit' if group == 'common' else 'lab' + number} gave "
                               f"no results ({ran.describe()})"]
        else:
            what = "the unit tests" if group == "common" else "the lab's tests"
            prefer = "" if group == "common" else f"test_lab{number}"
            outcome = [], [f"{what} did not build{_first_error(build_log, prefer)}"]
        if group == "common":
            tests.passed, tests.failed = outcome
        else:
            tests.lesson_passed, tests.lesson_failed = outcome
    return tests
