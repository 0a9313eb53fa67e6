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
