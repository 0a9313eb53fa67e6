"""Timing: builds run in turn (ABAB...) after a warm-up; the minimum counts.

Each round runs every build once, in the same order. The spread of a build is
(median - minimum) / minimum of its samples; when any build's spread is above max_spread,
another set of rounds is added, up to `reruns` times, and the scene is then marked unstable
(its minimum still counts). Times are the grader's own: user + system CPU time of the child
from wait4 ("cpu"), or the elapsed time of the whole process ("wall"); nothing the program
prints is used. One machine-wide lock keeps two timing phases from ever running at once: a
file in the grader's private lock folder (/run/sphere-grader as root), never in a folder a
sandboxed program could write, opened without following links and never chmod-ed.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import statistics
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from grader.sandbox import Result, open_lock, private_lock_dir


class RunFailed(Exception):
    """A timed run did not finish normally; carries its Result."""

    def __init__(self, name: str, result: Result) -> None:
        super().__init__(f"{name}: {result.describe()}")
        self.name = name
        self.result = result


@dataclass
class Timing:
    """Samples (seconds) per build, the rounds run and whether the spread stayed wide."""

    samples: dict[str, list[float]] = field(default_factory=dict)
    wall: dict[str, list[float]] = field(default_factory=dict)
    rounds: int = 0
    reruns: int = 0
    unstable: bool = False

    def best(self, name: str) -> float:
        return min(self.samples[name])

    def spread(self, name: str) -> float:
        values = self.samples[name]
        low = min(values)
        return (statistics.median(values) - low) / low if low > 0 else 0.0

    def speedup(self, fast: str, slow: str) -> float:
        """best(slow) / best(fast): how many times faster `fast` is (a time of 0, below the
        clock's resolution, counts as one microsecond)."""
        return max(self.best(slow), 1e-6) / max(self.best(fast), 1e-6)

    def as_dict(self) -> dict[str, object]:
        return {"rounds": self.rounds, "reruns": self.reruns, "unstable": self.unstable,
                "best": {k: self.best(k) for k in self.samples},
                "spread": {k: self.spread(k) for k in self.samples},
                "samples": self.samples, "wall": self.wall}


Runner = Callable[[], Result]


def lock_path() -> Path:
    return Path(os.environ.get("SPHERE_GRADER_TIMING_LOCK", "")
                or private_lock_dir() / "timing.lock")


@contextlib.contextmanager
def exclusive(path: Path | None = None) -> Iterator[None]:
    """Hold the machine-wide timing lock for the duration of the block."""
    target = path or lock_path()
    with open_lock(target) as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _time(name: str, runner: Runner, clock: str) -> tuple[float, float]:
    result = runner()
    if not result.ok:
        raise RunFailed(name, result)
    return (result.cpu_s if clock == "cpu" else result.wall_s), result.wall_s


def alternate(runners: dict[str, Runner], warmup: int, rounds: int, max_spread: float,
              reruns: int, clock: str = "cpu") -> Timing:
    """Run the builds in turn and collect their times; raises RunFailed on a bad run.

    The caller holds the lock (exclusive()) around all its timing phases.
    """
    if rounds < 1:
        raise ValueError("at least one round")
    if clock not in ("cpu", "wall"):
        raise ValueError(f"clock must be cpu or wall, not {clock!r}")
    timing = Timing({name: [] for name in runners}, {name: [] for name in runners})
    for _ in range(warmup):
        for name, runner in runners.items():
            _time(name, runner, clock)
    for attempt in range(reruns + 1):
        for _ in range(rounds):
            for name, runner in runners.items():
                value, wall = _time(name, runner, clock)
                timing.samples[name].append(value)
                timing.wall[name].append(wall)
            timing.rounds += 1
        if all(timing.spread(name) <= max_spread for name in runners):
            return timing
        if attempt < reruns:
            timing.reruns += 1
    timing.unstable = True
    return timing
