"""Timing: a known 10x speed ratio is measured as such; reruns, instability and the lock."""

from __future__ import annotations

import os
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from grader import measure, sandbox
from grader.sandbox import Limits, Result, Workspace

LOOP = """
int main(void) {
    volatile unsigned long x = 0;
    for (unsigned long i = 0; i < %dUL; i++) x += i;
    return (int)(x & 1) * 0;
}
"""


@pytest.fixture(scope="module")
def loops(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """Two programs doing the same loop, the second ten times as many iterations: long
    enough (at least about 0.25 s and 2.5 s, whatever the CPU's speed) that a sandboxed
    run's fixed cost in wall time (namespaces, the process policy's helper: some 30 ms)
    does not pull the ratio below 7."""
    folder = tmp_path_factory.mktemp("loops")
    folder.chmod(0o755)

    def compile_loop(name: str, count: int) -> Path:
        (folder / f"{name}.c").write_text(LOOP % count)
        subprocess.run(["cc", "-O1", "-o", str(folder / name), str(folder / f"{name}.c")],
                       check=True)
        return folder / name

    probe, count = compile_loop("probe", 100_000_000), 100_000_000
    started = time.perf_counter()
    subprocess.run([str(probe)], check=True)
    count = int(count * max(1.0, 0.25 / (time.perf_counter() - started)))
    paths = [compile_loop(name, n) for name, n in (("fast", count), ("slow", 10 * count))]
    return paths[0], paths[1]


@pytest.fixture(scope="module")
def box() -> Iterator[sandbox.Sandbox]:
    with sandbox.acquire() as sb:
        yield sb


@pytest.mark.parametrize("clock", ["cpu", "wall"])
def test_a_tenfold_ratio_is_measured(loops: tuple[Path, Path], box: sandbox.Sandbox,
                                     clock: str, tmp_path: Path) -> None:
    # A run sees a trusted program as ../bin/NAME, read-only.
    fast, slow = loops
    limits = Limits(wall_s=30, cpu_s=30, processes=1)
    runners = {name: (lambda p=path: box.run(["../bin/loop"], limits,
                                             Workspace(programs={"loop": p})))
               for name, path in (("fast", fast), ("slow", slow))}
    with measure.cores(1, box.all_cpus) as cpus, box.pinned(cpus):  # as a timing phase
        timing = measure.alternate(runners, warmup=1, rounds=3, max_spread=1.0, reruns=0,
                                   clock=clock)
    assert timing.rounds == 3 and len(timing.samples["fast"]) == 3
    # On a shared machine both clocks carry the host's contention: fresh clones measured
    # 6.9 and 14.1 (wall) and 6.7 (CPU). The range still fails a clock that times the
    # sandbox's start-up instead of the program (a ratio of about 1), or swaps the two (0.1).
    assert 3.0 < timing.speedup("fast", "slow") < 30.0
    assert timing.best("fast") <= min(timing.samples["fast"])


def _canned(values: list[float]) -> measure.Runner:
    queue = list(values)

    def run() -> Result:
        value = queue.pop(0) if len(queue) > 1 else queue[0]
        return Result(["x"], 0, None, False, value, value, 0, "", "")

    return run


def test_order_is_abab_after_a_warmup() -> None:
    calls: list[str] = []

    def runner(name: str) -> measure.Runner:
        def run() -> Result:
            calls.append(name)
            return Result([name], 0, None, False, 1.0, 1.0, 0, "", "")
        return run

    measure.alternate({"A": runner("A"), "B": runner("B")}, warmup=1, rounds=5,
                      max_spread=0.1, reruns=2)
    assert calls == ["A", "B"] * 6


def test_a_wide_spread_is_rerun_then_marked_unstable() -> None:
    noisy = [1.0, 1.0, 1.5, 1.5, 1.5] * 10  # warm-up 1.0, then a median far above the minimum
    timing = measure.alternate({"a": _canned(noisy), "b": _canned([2.0])}, warmup=1,
                               rounds=4, max_spread=0.1, reruns=2)
    assert timing.unstable and timing.reruns == 2 and timing.rounds == 12
    assert timing.best("a") == 1.0 and timing.speedup("a", "b") == 2.0
    assert timing.spread("a") == pytest.approx(0.5)


def test_a_narrow_spread_is_not_rerun() -> None:
    timing = measure.alternate({"a": _canned([1.0]), "b": _canned([3.0])}, warmup=1,
                               rounds=5, max_spread=0.1, reruns=2)
    assert not timing.unstable and timing.reruns == 0 and timing.rounds == 5
    assert timing.speedup("a", "b") == 3.0


def test_a_failed_run_raises() -> None:
    def crash() -> Result:
        return Result(["x"], None, 11, False, 0.1, 0.1, 0, "", "")

    with pytest.raises(measure.RunFailed, match="SIGSEGV"):
        measure.alternate({"a": _canned([1.0]), "b": crash}, 0, 1, 0.1, 0)


def test_the_lock_is_never_a_link_and_never_chmod_ed(tmp_path: Path) -> None:
    """A planted link at the lock's place is not followed (nor its target's mode changed)."""
    target = tmp_path / "target"
    target.write_text("root's\n")
    os.chmod(target, 0o600)
    link = tmp_path / "timing.lock"
    link.symlink_to(target)
    with pytest.raises(OSError), measure.exclusive(link):
        pass
    assert target.stat().st_mode & 0o777 == 0o600 and target.read_text() == "root's\n"
    assert not str(measure.lock_path()).startswith(("/tmp/", "/var/tmp/", "/dev/shm/"))


def test_timing_phases_never_overlap(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SPHERE_GRADER_TIMING_LOCK", str(tmp_path / "timing.lock"))
    spans: list[tuple[float, float]] = []

    def phase() -> None:
        with measure.exclusive():
            start = time.monotonic()
            time.sleep(0.2)
            spans.append((start, time.monotonic()))

    threads = [threading.Thread(target=phase) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    spans.sort()
    assert len(spans) == 3
    for (_, end), (start, _) in zip(spans, spans[1:], strict=False):
        assert start >= end


@pytest.fixture()
def core_locks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Core locks and the old machine-wide lock of this test alone."""
    monkeypatch.setenv("SPHERE_GRADER_CORE_LOCKS", str(tmp_path))
    monkeypatch.setenv("SPHERE_GRADER_TIMING_LOCK", str(tmp_path / "timing.lock"))
    return tmp_path


def test_timing_phases_get_cores_of_their_own(core_locks: Path) -> None:
    """Three one-core phases on three CPUs run at once, each on another core; a fourth
    waits for one of them."""
    got: list[tuple[int, float, float]] = []
    lock = threading.Lock()

    def phase() -> None:
        with measure.cores(1, [4, 5, 6], poll_s=0.02) as cpus:
            start = time.monotonic()
            time.sleep(0.3)
            with lock:
                got.append((cpus[0], start, time.monotonic()))

    threads = [threading.Thread(target=phase) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    got.sort(key=lambda g: g[1])
    first = got[:3]
    assert sorted(c for c, _, _ in first) == [4, 5, 6]
    assert max(s for _, s, _ in first) < min(e for _, _, e in first), "the three overlap"
    assert got[3][1] >= min(e for _, _, e in first) - 0.01, "the fourth waited"
    for cpu, start, end in got:  # no core ever had two phases at once
        others = [g for g in got if g[0] == cpu and g[1] != start]
        assert all(e <= start + 0.01 or s >= end - 0.01 for _, s, e in others)


def test_a_threaded_lab_takes_its_cores_together(core_locks: Path) -> None:
    """Two-core phases on three CPUs: one at a time (never one core each, waiting)."""
    spans: list[tuple[list[int], float, float]] = []

    def phase() -> None:
        with measure.cores(2, [0, 1, 2], poll_s=0.02) as cpus:
            start = time.monotonic()
            time.sleep(0.2)
            spans.append((cpus, start, time.monotonic()))

    threads = [threading.Thread(target=phase) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=10)
    assert len(spans) == 3 and all(len(set(c)) == 2 for c, _, _ in spans)
    spans.sort(key=lambda s: s[1])
    for (_, _, end), (_, start, _) in zip(spans, spans[1:]):
        assert start >= end - 0.01


def test_more_cores_than_the_machine_is_refused(core_locks: Path) -> None:
    with pytest.raises(ValueError, match="needs 3 cores"), measure.cores(3, [0, 1]):
        pass


def test_an_old_grader_still_times_alone(core_locks: Path) -> None:
    """An earlier version's phase (the machine-wide lock, held alone) keeps a phase of
    this one waiting, and the other way round."""
    order: list[str] = []
    with measure.exclusive():
        def phase() -> None:
            with measure.cores(1, [0]):
                order.append("new")
        t = threading.Thread(target=phase)
        t.start()
        time.sleep(0.3)
        order.append("old done")
    t.join()
    assert order == ["old done", "new"]
