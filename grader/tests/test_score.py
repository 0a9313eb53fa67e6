"""The scoring arithmetic, with exact expected values."""

from __future__ import annotations

import math

import pytest

from grader import score

POINTS = {"correctness": 40.0, "speed": 45.0, "work": 15.0}


@pytest.mark.parametrize("value, floor, target, expected", [
    (1.5, 1.0, 2.0, 0.5), (1.0, 1.0, 2.0, 0.0), (0.5, 1.0, 2.0, 0.0), (2.0, 1.0, 2.0, 1.0),
    (7.0, 1.0, 2.0, 1.0), (2.5, 1.0, 4.0, 0.5),
    # a target at or below the floor: all or nothing at the target
    (1.0, 1.0, 0.96, 1.0), (0.97, 1.0, 0.96, 1.0), (0.95, 1.0, 0.96, 0.0), (1.0, 1.0, 1.0, 1.0),
])
def test_linear_between_floor_and_target(value: float, floor: float, target: float,
                                         expected: float) -> None:
    assert score.linear(value, floor, target) == expected


def test_geomean() -> None:
    assert score.geomean([4.0]) == 4.0
    assert score.geomean([2.0, 8.0]) == pytest.approx(4.0, abs=1e-12)
    assert score.geomean([1.0, 0.0, 5.0]) == 0.0
    with pytest.raises(ValueError):
        score.geomean([])
    with pytest.raises(ValueError):
        score.geomean([1.0, -1.0])


def test_speed_target_is_80_percent_of_the_way_to_the_reference() -> None:
    assert score.speed_target(5.0, 1.0, 0.8) == pytest.approx(4.2, abs=1e-12)
    assert score.speed_target(2.0, 1.0, 0.8) == pytest.approx(1.8, abs=1e-12)
    assert score.speed_target(1.0, 1.0, 0.8) == 1.0


def test_speed_fraction_uses_geometric_means() -> None:
    g, t, frac = score.speed_fraction([1.5, 2.0, 2.5], [2.6, 2.6, 2.6], 1.0)
    assert g == pytest.approx(7.5 ** (1 / 3), abs=1e-12)
    assert t == pytest.approx(2.6, abs=1e-12)
    assert frac == pytest.approx((7.5 ** (1 / 3) - 1.0) / 1.6, abs=1e-12)
    assert 45 * frac == pytest.approx(26.92783, abs=1e-5)


def test_each_speedup_is_capped_at_its_target_before_the_mean() -> None:
    """One absurd scene does not make up for a slow one: 1.0x and 50x against targets of
    2.6x count as 1.0 and 2.6 (mean 1.61), not as a mean of 7.1 (full marks)."""
    g, t, frac = score.speed_fraction([1.0, 50.0], [2.6, 2.6], 1.0)
    assert g == pytest.approx(2.6 ** 0.5, abs=1e-12) and frac < 0.4
    assert score.speed_fraction([2.7, 3.0], [2.6, 2.6], 1.0)[2] == 1.0


def test_work_target_and_fraction() -> None:
    assert score.work_target(0.3, 0.8) == pytest.approx(0.44, abs=1e-12)
    assert score.work_target(0.0, 0.8) == pytest.approx(0.2, abs=1e-12)
    assert score.work_fraction(0.44, 0.44, 0.01) == pytest.approx(1.0, abs=1e-12)
    assert score.work_fraction(0.72, 0.44, 0.01) == pytest.approx(0.5, abs=1e-12)
    assert score.work_fraction(0.1, 0.44, 0.01) == 1.0
    assert score.work_fraction(1.2, 0.44, 0.01) == 0.0
    # a metric the reference does not move: full marks unless it grows past the slack
    assert score.work_fraction(1.005, 1.0, 0.01) == 1.0
    assert score.work_fraction(1.02, 1.0, 0.01) == 0.0


def test_correctness_is_the_mean_of_pictures_and_unit_tests() -> None:
    assert score.correctness_fraction([(3, 3), (10, 10)]) == 1.0
    assert score.correctness_fraction([(2, 4), (10, 10)]) == 0.75
    assert score.correctness_fraction([(0, 3), (57, 57)]) == 0.5
    assert score.correctness_fraction([(1, 4)]) == 0.25
    assert score.correctness_fraction([(3, 3), (0, 0)]) == 1.0  # no unit tests: pictures
    assert score.correctness_fraction([]) == 0.0


def test_combine_full_marks() -> None:
    points = score.combine(POINTS, [(3, 3), (10, 10)], 1.0, 1.0)
    assert (points.correctness, points.speed, points.work, points.total) == (
        40.0, 45.0, 15.0, 100.0)


def test_combine_partial_speed() -> None:
    points = score.combine(POINTS, [(3, 3), (10, 10)], 0.5, 1.0)
    assert (points.correctness, points.speed, points.work, points.total) == (
        40.0, 22.5, 15.0, 77.5)


def test_correctness_gates_speed_and_work() -> None:
    points = score.combine(POINTS, [(2, 4), (10, 10)], 1.0, 1.0)
    assert (points.correctness, points.speed, points.work) == (30.0, 0.0, 0.0)
    points = score.combine(POINTS, [(4, 4), (9, 10)], 1.0, 1.0)
    assert (points.correctness, points.speed, points.work) == (38.0, 0.0, 0.0)
    points = score.combine(POINTS, [(0, 0)], 1.0, 1.0)
    assert points.total == 0.0


def test_correctness_only_lab() -> None:
    lab1 = {"correctness": 100.0, "speed": 0.0, "work": 0.0}
    assert score.combine(lab1, [(3, 3), (20, 20)], 1.0, 1.0).total == 100.0
    assert score.status(None, score.combine(lab1, [(3, 3)], None, None), lab1) == "OK"


def test_status() -> None:
    full = score.combine(POINTS, [(3, 3)], 1.0, 1.0)
    short = score.combine(POINTS, [(3, 3)], 0.9, 1.0)
    no_work = score.combine(POINTS, [(3, 3)], 1.0, 0.0)
    assert score.status(None, full, POINTS) == "OK"
    assert score.status(None, short, POINTS) == "SLOW"
    assert score.status(None, no_work, POINTS) == "SLOW"
    assert score.status("CRASH", full, POINTS) == "CRASH"
    with pytest.raises(ValueError):
        score.status("FINE", full, POINTS)
    assert set(score.STATUSES) == {"OK", "INCORRECT", "SLOW", "BUILD_FAIL", "CRASH",
                                   "TIMEOUT", "INVALID"}
    assert not math.isnan(full.total)


def test_the_lab_tests_gate_speed_and_work() -> None:
    points = score.combine(POINTS, [(3, 3), (57, 57)], 1.0, 1.0, gate=False)
    assert (points.correctness, points.speed, points.work) == (40.0, 0.0, 0.0)
    assert score.status(None, points, POINTS) == "SLOW"


def test_a_speedup_below_its_target_is_not_capped() -> None:
    assert score.cap(1.2, 2.6) == 1.2 and score.cap(3.0, 2.6) == 2.6


def test_a_scene_counts_up_to_the_reference_speedup_never_below_the_target() -> None:
    assert score.ceiling(1.3, 1.4) == 1.4 and score.ceiling(1.3, None) == 1.3
    assert score.ceiling(1.3, 1.1) == 1.3  # a reference slower than usual: the target


def test_a_copy_of_the_reference_with_noise_earns_full_speed() -> None:
    """Reference 1.40x on both scenes, targets 1.32x; the copy measures 1.45x and 1.30x
    (geometric mean 1.373x, above the target): full marks, as the reference would get."""
    targets = [score.speed_target(1.4, 1.0, 0.8)] * 2
    ceilings = [score.ceiling(t, 1.4) for t in targets]
    g, t, frac = score.speed_fraction([1.45, 1.30], targets, 1.0, ceilings)
    assert frac == 1.0 and g > t
    _, _, capped_at_target = score.speed_fraction([1.45, 1.30], targets, 1.0)
    assert capped_at_target < 1.0  # what a cap at the target did to the same copy


def test_one_absurd_scene_makes_up_for_another_no_more_than_the_reference() -> None:
    targets = [score.speed_target(1.4, 1.0, 0.8)] * 2
    ceilings = [score.ceiling(t, 1.4) for t in targets]
    _, _, frac = score.speed_fraction([50.0, 1.0], targets, 1.0, ceilings)
    assert frac < 0.6  # the trick's 50x counts as 1.4x: sqrt(1.4) = 1.18x of a 1.32x target


MILESTONES = [("lab6_layout", "layout", 10.0), ("lab6_search", "search", 10.0),
              ("lab6_lanes", "lanes", 10.0)]
LAB6 = {"correctness": 30.0, "speed": 30.0, "work": 10.0, "milestones": 30.0}


def test_a_milestone_earns_its_points_when_its_whole_suite_passes() -> None:
    results = score.milestone_results(
        MILESTONES, ["lab6_layout::a", "lab6_layout::b", "lab6_search::c"],
        ["lab6_search::d: 3 bound tests per step", "lab6_lanes::e: ties"])
    assert [r["earned"] for r in results] == [10.0, 0.0, 0.0]
    assert results[1]["failed"] == ["lab6_search::d: 3 bound tests per step"]
    points = score.combine(LAB6, [(6, 6), (59, 59)], 1.0, 1.0, milestones=results)
    assert (points.correctness, points.milestones, points.speed, points.work,
            points.total) == (30.0, 10.0, 30.0, 10.0, 80.0)
    assert score.status(None, points, LAB6) == "SLOW"


def test_lab_tests_that_do_not_build_fail_every_milestone() -> None:
    results = score.milestone_results(MILESTONES, [], ["the lab's tests did not build: x"])
    assert [r["earned"] for r in results] == [0.0, 0.0, 0.0]
    assert all("no test of this suite ran" in r["failed"][0] for r in results)
    points = score.combine(LAB6, [(6, 6), (59, 59)], 0.0, 0.0, milestones=results)
    assert points.total == 30.0 and score.status(None, points, LAB6) == "SLOW"


def test_every_milestone_and_target_is_ok() -> None:
    results = score.milestone_results(MILESTONES, ["lab6_layout::a", "lab6_search::b",
                                                   "lab6_lanes::c"], [])
    points = score.combine(LAB6, [(6, 6)], 1.0, 1.0, milestones=results)
    assert points.total == 100.0 and score.status(None, points, LAB6) == "OK"


def test_the_tolerance_file_s_milestones_add_up() -> None:
    from grader.config import load_rules

    for lab in load_rules().labs.values():
        if lab.milestones:
            assert lab.points["milestones"] == sum(m.points for m in lab.milestones)
        assert lab.max_score == 100.0, f"lab {lab.lab}: {lab.points}"
