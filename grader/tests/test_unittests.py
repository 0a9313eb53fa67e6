"""Reading Criterion's JSON reports."""

from __future__ import annotations

import json

import pytest

from grader import unittests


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
