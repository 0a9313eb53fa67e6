"""The report's summary lines for lab 2's calls check, lab 6's milestones and the answers."""

from __future__ import annotations

from grader import report


def base(**extra: object) -> dict:
    rep = {"points": {"correctness": 40.0, "speed": 0.0, "work": 0.0, "milestones": 0.0},
           "max_points": {"correctness": 40.0, "speed": 45.0, "work": 15.0},
           "checks": {"pictures": [6, 6], "unit_tests": [59, 59], "lab_tests": [0, 0]},
           "speed": {}, "work": {}}
    rep.update(extra)
    return rep


def test_the_calls_check_names_the_first_call_left() -> None:
    rep = base(work={"metric": "calls", "count": 1, "calls": ["scene_distance: call *(%rax)"],
                     "fraction": 0.0})
    lines = report.summary_lines(rep)
    assert "work: 1 call left in the march (need 0): scene_distance: call *(%rax) -> 0.0/15" \
        in lines
    rep = base(work={"metric": "calls", "count": 0, "calls": [], "fraction": 1.0})
    rep["points"]["work"] = 15.0
    assert "work: 0 calls left in the march (need 0) -> 15.0/15" in report.summary_lines(rep)


def test_each_milestone_has_its_line_and_the_answers_theirs() -> None:
    rep = base(milestones=[
        {"suite": "lab6_layout", "title": "layout", "points": 10.0, "earned": 10.0,
         "passed": 2, "failed": []},
        {"suite": "lab6_search", "title": "search", "points": 10.0, "earned": 0.0,
         "passed": 1, "failed": ["lab6_search::x: y"]},
        {"suite": "lab6_lanes", "title": "lanes", "points": 10.0, "earned": 0.0,
         "passed": 0, "failed": ["lab6_lanes: no test of this suite ran"]}],
        answers={"present": True, "questions": 5, "answered": 3})
    rep["max_points"]["milestones"] = 30.0
    lines = report.summary_lines(rep)
    assert "milestone lab6_layout (layout): passed -> 10.0/10" in lines
    assert "milestone lab6_search (search): 1 failed -> 0.0/10" in lines
    assert "milestone lab6_lanes (lanes): not run -> 0.0/10" in lines
    assert any(line.startswith("answers: 3/5 questions answered") for line in lines)
    assert not any("they gate speed and work" in line for line in lines)
