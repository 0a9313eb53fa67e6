"""The scoring arithmetic, free of any I/O so that it can be tested with exact values.

points = correctness + speed + work, each out of the lab's maximum:
- correctness = C * the mean of the fractions passed of each part: the pictures (one check
  per scene) and, where the checkout has them, the common unit tests (one check per test);
- speed = S * linear(G, floor, T) where G is the geometric mean over the timing scenes of the
  speedups over the starter, each capped at its scene's ceiling (the reference's speedup
  there where it was measured, else the target), and T the geometric mean of the per-scene
  targets;
  target = floor + f * (reference - floor) with f = 0.8 when the lab's reference solution was
  measured, else the tolerance file's speed_target;
- work = W * clamp((1 - R) / (1 - R_t), 0, 1), R the geometric mean over scenes of
  student metric / starter metric (per step), R_t = 1 - f * (1 - reference ratio); when the
  reference does not move the metric, full marks unless it grows by more than the slack;
  a lab with a static work check (ymm, calls) gets W or 0;
- milestones (a lab that has them): each milestone's points when every test of its suite of
  tests/labN passed.
Correctness gates speed and work: they count only when every check passed, and, in a lab
without milestones, when the lab's own tests (tests/labN, the lesson's deliverables) passed.
In a lab with milestones those tests earn the milestones' points instead of gating.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

STATUSES = ("OK", "INCORRECT", "SLOW", "BUILD_FAIL", "CRASH", "TIMEOUT", "INVALID")
_EPS = 1e-9


def clamp01(x: float) -> float:
    return 0.0 if x < 0 else 1.0 if x > 1 else x


def linear(value: float, floor: float, target: float) -> float:
    """0 at or below floor, 1 at or above target, linear between."""
    if target <= floor:
        return 1.0 if value >= target else 0.0
    return clamp01((value - floor) / (target - floor))


def geomean(values: list[float]) -> float:
    """Geometric mean; 0 when any value is 0; ValueError for no values or negatives."""
    if not values:
        raise ValueError("geometric mean of no values")
    if any(v < 0 for v in values):
        raise ValueError(f"geometric mean of negative values {values}")
    if any(v == 0 for v in values):
        return 0.0
    return math.exp(sum(math.log(v) for v in values) / len(values))


def speed_target(reference: float, floor: float, fraction: float) -> float:
    """Full marks at `fraction` of the way from the floor to the reference speedup."""
    return floor + fraction * (reference - floor)


def work_target(reference_ratio: float, fraction: float) -> float:
    """Full marks at `fraction` of the reference's reduction of the metric."""
    return 1.0 - fraction * (1.0 - reference_ratio)


def work_fraction(ratio: float, target_ratio: float, slack: float) -> float:
    """How far a metric ratio (student / starter) went towards the target ratio."""
    if target_ratio >= 1.0 - _EPS:
        return 1.0 if ratio <= 1.0 + slack else 0.0
    return clamp01((1.0 - ratio) / (1.0 - target_ratio))


def ceiling(target: float, reference: float | None) -> float:
    """The most a scene's speedup counts for: the reference solution's speedup there when
    it was measured (never below the target), else the target. So no scene (one a trick
    made absurdly fast, say) makes up for another by more than the reference earns, while
    the timing noise of a copy of the reference, above its target on one scene and below
    on another, evens out as it does for the reference itself."""
    return target if reference is None else max(target, reference)


def cap(speedup: float, ceiling_: float) -> float:
    """A scene's speedup as it counts: at most its ceiling()."""
    return min(speedup, ceiling_)


def speed_fraction(speedups: list[float], targets: list[float], floor: float,
                   ceilings: list[float] | None = None) -> tuple[float, float, float]:
    """(G, T, linear(G, floor, T)): G the geometric mean of the speedups, each capped at its
    scene's ceiling (default: its target), T the geometric mean of the targets."""
    tops = targets if ceilings is None else ceilings
    g = geomean([cap(s, c) for s, c in zip(speedups, tops, strict=True)])
    t = geomean(targets)
    return g, t, linear(g, floor, t)


@dataclass(frozen=True)
class Points:
    correctness: float
    speed: float
    work: float
    milestones: float = 0.0

    @property
    def total(self) -> float:
        return self.correctness + self.speed + self.work + self.milestones


def milestone_results(milestones: list[tuple[str, str, float]], passed: list[str],
                      failed: list[str]) -> list[dict[str, object]]:
    """Each milestone (suite, title, points) against the lab tests' results, the names
    'suite::test' (a failure with its message after ': '): its points when the suite ran
    and every test of it passed, else none. A lab test program that did not build runs no
    suite, so every milestone fails."""
    out = []
    for suite, title, points in milestones:
        ran = [n for n in passed if n.split("::")[0] == suite]
        bad = [n for n in failed if n.split("::")[0] == suite]
        ok = bool(ran) and not bad
        if not ran and not bad:
            bad = [f"{suite}: no test of this suite ran"]
        out.append({"suite": suite, "title": title, "points": points,
                    "earned": points if ok else 0.0, "passed": len(ran), "failed": bad})
    return out


def correctness_fraction(parts: list[tuple[int, int]]) -> float:
    """Mean over the parts (passed, total) that have checks of passed / total."""
    fractions = [passed / total for passed, total in parts if total > 0]
    return sum(fractions) / len(fractions) if fractions else 0.0


def combine(maximum: dict[str, float], parts: list[tuple[int, int]],
            speed_frac: float | None, work_frac: float | None, gate: bool = True,
            milestones: list[dict[str, object]] | None = None) -> Points:
    """Points out of `maximum` (keys correctness, speed, work, and milestones in a lab that
    has them); None fractions earn 0.

    parts: (passed, total) of the pictures and of the unit tests. Speed and work count only
    when every check of every part passed and `gate` (the lab's own tests passed) holds.
    milestones: milestone_results(); each earns its own points, whatever the rest did.
    """
    correct = gate and any(total for _, total in parts) and all(p == t for p, t in parts)
    c = maximum["correctness"] * correctness_fraction(parts)
    s = maximum["speed"] * (speed_frac or 0.0) if correct else 0.0
    w = maximum["work"] * (work_frac or 0.0) if correct else 0.0
    m = sum(float(r["earned"]) for r in milestones or [])  # type: ignore[arg-type]
    return Points(round(c, 6), round(s, 6), round(w, 6), round(m, 6))


def status(failure: str | None, points: Points, maximum: dict[str, float]) -> str:
    """OK when every point was earned; SLOW when correct but short of a target or of a
    milestone."""
    if failure is not None:
        if failure not in STATUSES:
            raise ValueError(f"unknown status {failure}")
        return failure
    short = (points.speed < maximum["speed"] - _EPS) or (points.work < maximum["work"] - _EPS) \
        or (points.milestones < maximum.get("milestones", 0.0) - _EPS)
    return "SLOW" if short else "OK"
