"""Reading Criterion's JSON reports."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from grader import unittests
from grader.sandbox import Limits, Result


def _report(suite: str, tests: list[dict[str, object]]) -> str:
    return json.dumps({"id": "Criterion v2.4.1", "passed": 0, "failed": 0, "errored": 0,
                       "skipped": 0, "test_suites": [{"name": suite, "tests": tests}]})


def test_passed_and_failed_tests_are_named() -> None:
    text = _report("distance", [
        {"name": "sphere", "assertions": 3, "status": "PASSED"},
        {"name": "box", "assertions": 2, "status": "FAILED",
         "messages": ["test_distance.c:40: box distance 1.5, expected 1"]},
        {"name": "torus", "assertions": 0, "status": "ERRORED", "messages": []}])
    passed, failed = unittests.parse(text)
    assert passed == ["distance::sphere"]
    assert failed == ["distance::box: test_distance.c:40: box distance 1.5, expected 1",
                      "distance::torus: ERRORED"]


def test_concatenated_reports() -> None:
    text = (_report("a", [{"name": "x", "status": "PASSED"}]) + "\n"
            + _report("b", [{"name": "y", "status": "FAILED", "messages": ["m"]}]))
    assert unittests.parse(text) == (["a::x"], ["b::y: m"])


def test_skipped_tests_count_neither_way() -> None:
    assert unittests.parse(_report("a", [{"name": "x", "status": "SKIPPED"}])) == ([], [])


def test_broken_report_raises() -> None:
    with pytest.raises(ValueError):
        unittests.parse("{not json")


def test_unavailable_tests_are_ok() -> None:
    assert unittests.UnitTests(available=False).ok
    assert not unittests.UnitTests(available=True, ran=True, failed=["x: y"]).ok


@pytest.mark.parametrize("text", [
    '{"test_suites": 5}', '{"test_suites": [5]}', '{"test_suites": [{"tests": 5}]}',
    '{"test_suites": [{"tests": [5]}]}', "[1, 2]", "5"])
def test_reports_of_an_odd_shape_raise_value_error(text: str) -> None:
    with pytest.raises(ValueError):
        unittests.parse(text)


def test_an_odd_report_is_a_failed_check_not_a_grader_error() -> None:
    passed, failed = unittests._read(b'{"test_suites": 5}')
    assert passed == [] and failed and "unreadable test report" in failed[0]
    passed, failed = unittests._read(b"\xff\xfe not json")
    assert passed == [] and failed


def test_a_test_that_passed_without_running_a_check_failed() -> None:
    """Criterion calls a test whose process exits 0 passed: code under test that ends the
    process before the checks must not earn the test."""
    text = _report("lab6_search", [{"name": "early", "assertions": 0, "status": "PASSED"},
                                   {"name": "real", "assertions": 4, "status": "PASSED"}])
    passed, failed = unittests.parse(text)
    assert passed == ["lab6_search::real"]
    assert failed == ["lab6_search::early: ended before any of its checks ran"]


class _Sandbox:
    """Runs nothing: every program 'writes' the given report and ends as told."""

    def __init__(self, report: str, returncode: int | None, sig: int | None = None) -> None:
        self.report, self.returncode, self.sig = report, returncode, sig

    def run(self, argv: list[str], limits: object, ws: object) -> Result:
        return Result(argv, self.returncode, self.sig, False, 0.1, 0.1, 0, "", "",
                      files={unittests.REPORT: self.report.encode()})


ALL_PASSED = _report("lab6_layout", [{"name": "a", "assertions": 2, "status": "PASSED"}])


@pytest.mark.parametrize(("returncode", "sig"), [(1, None), (None, 9)])
def test_a_report_of_passes_from_a_program_that_failed_is_not_trusted(
        tmp_path: Path, returncode: int | None, sig: int | None) -> None:
    """A test process that wrote a report of passes and then killed its runner (or made the
    runner's own report unwritable, so that it exits 1) forges nothing."""
    programs = {"common": tmp_path / "test_unit", "lesson": tmp_path / "test_lab6"}
    got = unittests.run(_Sandbox(ALL_PASSED, returncode, sig), programs,  # type: ignore[arg-type]
                        tmp_path, True, "", "6", Limits(wall_s=5))
    assert got.passed == [] and got.lesson_passed == []
    assert "every test passed, but it" in got.failed[0]
    assert "every test passed, but it" in got.lesson_failed[0]
    honest = unittests.run(_Sandbox(ALL_PASSED, 0), programs,  # type: ignore[arg-type]
                           tmp_path, True, "", "6", Limits(wall_s=5))
    assert honest.lesson_passed == ["lab6_layout::a"] and not honest.lesson_failed
