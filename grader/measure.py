"""Timing: builds run in turn (ABAB...) after a warm-up; the minimum counts.

Each round runs every build once, in the same order. The spread of a build is
(median - minimum) / minimum of its samples; when any build's spread is above max_spread,
another set of rounds is added, up to `reruns` times, and the scene is then marked unstable
(its minimum still counts). Times are the grader's own: user + system CPU time of the child
from wait4 ("cpu"), or the elapsed time of the whole process ("wall"); nothing the program
prints is used.

Each timing phase holds cores of its own (cores()): one lock per CPU (`coreN.lock`), one core
for a lab without threads and `threads` cores for a threaded lab, so that timing phases run
side by side, each on cores no other timing phase and no other run of the grader uses
(sandbox.Sandbox.run_cpus). The locks are files in the grader's private lock folder
(/run/sphere-grader as root), never in a folder a sandboxed program could write, opened
without following links and never chmod-ed. The machine-wide `timing.lock` of earlier
versions, which held it alone for a whole phase, is held shared for the phase, so that
such a grader still never times beside this one.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import random
import statistics
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from grader.sandbox import Result, core_lock_dir, core_lock_path, open_lock, private_lock_dir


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
def cores(count: int, cpus: Sequence[int] = (), poll_s: float = 0.1) -> Iterator[list[int]]:
    """Hold `count` cores for a timing phase, the lowest free ones of `cpus` (default: those
    the grader may use), waiting until that many are free; yields their numbers.

    The cores are taken together, under a short allocation lock, so that two phases that
    need two cores each never hold one each and wait for ever."""
    allowed = sorted(cpus) or sorted(os.sched_getaffinity(0))
    if count < 1 or count > len(allowed):
        raise ValueError(f"a timing phase needs {count} cores; the grader may use "
                         f"{len(allowed)} ({', '.join(map(str, allowed))})")
    held: list[tuple[int, object]] = []
    with open_lock(lock_path()) as legacy, open_lock(
            core_lock_dir() / "cores.lock") as allocation:
        fcntl.flock(legacy, fcntl.LOCK_SH)
        try:
            while True:
                fcntl.flock(allocation, fcntl.LOCK_EX)
                try:
                    for cpu in allowed:
                        handle = open_lock(core_lock_path(cpu))
                        try:
                            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                        except BlockingIOError:
                            handle.close()
                            continue
                        held.append((cpu, handle))
                        if len(held) == count:
                            break
                    if len(held) < count:
                        for _, handle in held:
                            handle.close()  # type: ignore[attr-defined]
                        held = []
                finally:
                    fcntl.flock(allocation, fcntl.LOCK_UN)
                if held:
                    break
                time.sleep(poll_s * (0.5 + random.random()))
            yield [cpu for cpu, _ in held]
        finally:
            for _, handle in held:
                handle.close()  # type: ignore[attr-defined]


@contextlib.contextmanager
def exclusive(path: Path | None = None) -> Iterator[None]:
    """Hold the machine-wide timing lock alone for the duration of the block (what earlier
    versions did around every timing phase)."""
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

    The caller holds its cores (cores()) around all its timing phases.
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
