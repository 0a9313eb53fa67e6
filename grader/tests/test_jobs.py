"""A batch on every core: JOBS, the rows' order, a lab's own clock and threads."""

from __future__ import annotations

import itertools
import os
import subprocess
from pathlib import Path

import pytest

from grader import batch
from grader.config import load_rules

REPO = Path(__file__).resolve().parents[2]


def test_jobs_default_to_the_cpus_less_one(monkeypatch: pytest.MonkeyPatch) -> None:
    for cpus, jobs in ((1, 1), (2, 1), (3, 2), (32, 31)):
        monkeypatch.setattr(batch, "usable_cpus", lambda c=cpus: c)
        assert batch.default_jobs() == jobs
        assert batch.parse_jobs("") == batch.parse_jobs(None) == batch.parse_jobs("auto") == jobs


@pytest.mark.parametrize("text,value", [("1", 1), ("2", 2), (" 16 ", 16), (3, 3)])
def test_jobs_are_whole_numbers(text: str | int, value: int) -> None:
    assert batch.parse_jobs(text) == value


@pytest.mark.parametrize("text", ["0", "-2", "two", "1.5", "2x", "0x2"])
def test_bad_jobs_are_refused_with_the_reason(text: str) -> None:
    with pytest.raises(ValueError, match="JOBS must be"):
        batch.parse_jobs(text)


def test_make_batch_passes_jobs_and_the_command_line_checks_them(tmp_path: Path) -> None:
    dry = subprocess.run(["make", "-n", "batch", "LAB=3", "SUBMISSIONS=s", "OUT=o", "JOBS=5"],
                         cwd=REPO, capture_output=True, text=True, check=True).stdout
    assert '--jobs "5"' in dry
    dry = subprocess.run(["make", "-n", "batch", "LAB=3", "SUBMISSIONS=s", "OUT=o"], cwd=REPO,
                         capture_output=True, text=True, check=True).stdout
    assert "--jobs" not in dry  # the grader's default: the CPUs less one
    python = REPO / ".venv" / "bin" / "python"
    bad = subprocess.run([str(python), "-m", "grader", "batch", "--lab", "3", "--jobs", "0",
                          str(tmp_path), str(tmp_path / "out")], cwd=REPO,
                         capture_output=True, text=True)
    assert bad.returncode != 0 and "JOBS must be at least 1" in bad.stderr
    assert not (tmp_path / "out").exists()


def test_grades_csv_is_the_same_whatever_order_rows_finish_in(tmp_path: Path) -> None:
    rows = {name: {"submission": name, "status": status, "score": score}
            for name, status, score in (("b", "OK", 100.0), ("=a", "SLOW", 61.5),
                                        ("c10", "INVALID", 0.0), ("c9", "CRASH", 20.0))}
    columns = ["submission", "status", "score"]
    written = set()
    for order in itertools.permutations(rows):
        done = {name: rows[name] for name in order}  # the order the jobs finished in
        path = tmp_path / f"{'-'.join(order)}.csv"
        batch.write_grades(path, done, columns)
        written.add(path.read_bytes())
    assert len(written) == 1
    lines = written.pop().decode().splitlines()
    assert [line.split(",")[0] for line in lines[1:]] == ["'=a", "b", "c10", "c9"]


def test_a_lab_may_have_its_own_clock_and_threads(tmp_path: Path) -> None:
    text = (REPO / "grader" / "tolerances.toml").read_text()
    text += '\n[labs.9]\nlesson = "threads"\nclock = "wall"\nthreads = 2\n'
    path = tmp_path / "tolerances.toml"
    path.write_text(text)
    rules = load_rules(path)
    assert rules.lab(9).clock == "wall" and rules.lab(9).threads == 2
    assert rules.lab(9).timing_cores == 2
    assert rules.lab(3).clock is None and rules.lab(3).threads == 0
    assert rules.lab(3).timing_cores == 1
    assert rules.limits.threads >= 2
    for bad, why in (('clock = "sundial"', "clock"), ("threads = -1", "threads"),
                     ('threads = "2"', "threads")):
        path.write_text(text.replace('clock = "wall"\nthreads = 2', bad))
        with pytest.raises(ValueError, match=why):
            load_rules(path)


def test_a_threaded_lab_is_timed_on_wall_time_with_threads_and_its_cores(
        tmp_path: Path) -> None:
    """The session's limits and clock for a lab with threads, and for one without."""
    from grader.config import Layout
    from grader.grade import Session, Settings
    from grader.sandbox import Identity, Sandbox

    text = (REPO / "grader" / "tolerances.toml").read_text()
    path = tmp_path / "tolerances.toml"
    path.write_text(text + '\n[labs.9]\nlesson = "threads"\nclock = "wall"\nthreads = 2\n')
    rules = load_rules(path)
    box = Sandbox(Identity("x", os.getuid(), os.getgid(), False), tmp_path)
    threaded = Session(Layout(REPO), rules, 9, Settings(), box)
    plain = Session(Layout(REPO), rules, 3, Settings(), box)
    try:
        assert threaded.timing_rules.clock == "wall" and plain.timing_rules.clock == "cpu"
        assert threaded.timing_cores == 2 and plain.timing_cores == 1
        assert threaded.run_limits.processes == rules.limits.threads
        assert plain.run_limits.processes == 1, "no thread in a lab without them"
        for session in (threaded, plain):
            assert not session.run_limits.new_processes
            assert not session.work_limits.new_processes and session.work_limits.execs == 2
            assert session.build_limits.new_processes  # make and the compiler fork
        assert Session(Layout(REPO), rules, 9, Settings(clock="cpu"), box
                       ).timing_rules.clock == "cpu", "the command line still decides"
    finally:
        threaded.close()
        plain.close()


def test_a_batch_times_the_reference_beside_each_submission_on_the_wall_clock(
        tmp_path: Path) -> None:
    """A batch sets CPU-time targets once, from its calibration; on the wall clock a threaded
    build's gain depends on the moment, so the reference runs in each submission's rounds."""
    from grader.config import Layout
    from grader.grade import Session, Settings
    from grader.sandbox import Identity, Sandbox

    text = (REPO / "grader" / "tolerances.toml").read_text()
    path = tmp_path / "tolerances.toml"
    path.write_text(text + '\n[labs.9]\nlesson = "threads"\nclock = "wall"\nthreads = 2\n')
    rules = load_rules(path)
    box = Sandbox(Identity("x", os.getuid(), os.getgid(), False), tmp_path)
    sessions = {(lab, clock): Session(Layout(REPO), rules, lab, Settings(clock=clock), box,
                                      joint=False)
                for lab, clock in ((9, None), (3, None), (3, "wall"), (9, "cpu"))}
    sessions[3, "single"] = Session(Layout(REPO), rules, 3, Settings(), box)  # make grade
    try:
        assert sessions[9, None].joint and sessions[3, "wall"].joint
        assert not sessions[3, None].joint and not sessions[9, "cpu"].joint
        assert sessions[3, "single"].joint, "make grade times the reference beside, always"
    finally:
        for session in sessions.values():
            session.close()
