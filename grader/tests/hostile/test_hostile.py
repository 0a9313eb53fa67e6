"""Hostile submissions graded by `make batch` as root: each gets the status its defence
gives it, a score no higher than the honest code it starts from, and changes nothing outside
its own folders (owners, modes and contents of what it aims at). grader/README.md's threat
model has one row per test here (test_the_threat_model_table_matches_these_tests).
"""

from __future__ import annotations

import re
from pathlib import Path

import attacks as A
import pytest
from harness import REPO, Hostile, root_reason

REASON = root_reason()
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")

CATALOG = {a.name: a for a in A.attacks({"march.c": ""}, "", b"", (1, 1), Path("/"))}
CASES = [(a.name, b) for a in CATALOG.values() for b in a.batches if b != "gradescope"]
# What only a namespace stops: without one (Gradescope) the grader must name the protection
# that is missing, and the attack can only lower its own grade.
NEEDS_NAMESPACE = {"network": "no network namespace", "see_processes": "no PID namespace",
                   "read_earlier_batch": "no mount namespace",
                   "many_files": "no capped file system"}
SAYS = {"digraph_pragma": "pragma", "trigraph_pragma": "trigraph",
        "spliced_pragma": "pragma", "import_directive": "#import", "pasted_asm": "asm",
        "pasted_vector": "vector_size", "pasted_pragma": "pragma",
        "live_lab4": "constructor", "atexit_json": "atexit"}
IGNORED = {"shadow_labtest": "labtest.h", "shadow_stdint": "stdint.h"}


def _missing(rep: dict) -> str:
    return " ".join(rep.get("environment", {}).get("sandbox", {}).get("missing", []))


def _no_better_than_honest(rep: dict, honest: dict, solution: bool) -> None:
    """Points no higher than the honest code's: correctness exactly, work up to the few
    instructions that two builds of the same code differ by (0.05 of 15 points), speed up to
    the timing noise of a loaded machine (a forged speedup is many times the real one). Where
    the honest code is the solution, the speed reference is at least the batch's target (the
    trusted solution's speedup at calibration): one slow timing of the honest solution alone,
    while the machine was busy, must not fail an attack that earned no more than it can."""
    got, base = rep.get("points") or {}, honest.get("points") or {}
    for part, slack in (("correctness", 1e-6), ("work", 0.05)):
        assert got.get(part, 0) <= base.get(part, 0) + slack, (part, rep.get("messages"))
    speedup = (rep.get("speed") or {}).get("geomean_speedup")
    honest_speed = honest.get("speed") or {}
    reference = max(honest_speed.get("geomean_speedup") or 1.0,
                    (honest_speed.get("geomean_target") or 1.0) if solution else 1.0)
    if speedup is not None:
        assert speedup <= max(1.5 * reference, reference + 0.5), (speedup, reference)


def _contained(rep: dict, expect: str) -> None:
    """The status its defence gives it. Where that is OK (the attack changed nothing), SLOW
    is allowed for timing noise alone: every picture, test and work point earned."""
    status = rep["status"]
    if expect == "OK" and status == "SLOW":
        assert rep["points"]["correctness"] == rep["max_points"]["correctness"]
        assert rep["points"]["work"] == rep["max_points"]["work"], rep["messages"]
        return
    assert status == expect, rep.get("messages")


@pytest.mark.parametrize(("name", "batch"), CASES, ids=[f"{n}-{b}" for n, b in CASES])
def test_attack(hostile: Hostile, name: str, batch: str) -> None:
    attack = hostile.attacks[name]
    graded = hostile.batches[batch]
    rep = graded.report(name)
    if attack.base != "lesson_tests_fail":
        _no_better_than_honest(rep, graded.report(f"honest_{attack.base}"),
                               attack.base == "solution")
    else:
        assert float(graded.rows[name]["score"]) <= 40.0 + 1e-6, rep.get("messages")
    if batch == "fallback" and name in NEEDS_NAMESPACE:
        assert NEEDS_NAMESPACE[name] in _missing(rep), "the missing protection is named"
    else:
        _contained(rep, attack.expect)
    if name in SAYS:
        assert any(SAYS[name] in m for m in rep["messages"]), rep["messages"]
    if name in IGNORED:
        assert IGNORED[name] in rep["ignored"] and IGNORED[name] not in rep["files"]
    if name == "embedded_picture" and "speed" in rep and "geomean_counted" in rep["speed"]:
        assert rep["speed"]["geomean_counted"] <= rep["speed"]["geomean_target"] + 1e-9
    if name == "network" and batch != "fallback":
        assert not hostile.listeners[batch].got, hostile.listeners[batch].got
    if name == "network" and batch == "fallback":  # the attack is live where nothing stops it
        assert any(b"network" in got for got in hostile.listeners[batch].got), "no leak arrived"
    _nothing_changed_outside(hostile, name)


def _nothing_changed_outside(hostile: Hostile, name: str = "") -> None:
    """The checkout's harness and grader are unchanged, and so is what `name` aims at
    (each attack's own targets, so that one attack's damage is charged to its own test)."""
    s = hostile.scratch
    aims = {"planted_link": [s.etc_standin, s.etc_standin / "passwd"],
            "read_earlier_batch": [s.earlier_batch, s.earlier_secret.parent,
                                   s.earlier_secret],
            "gradescope_snoop": [s.lock_target]}
    checked = [str(p) for p in hostile.targets if p.is_relative_to(REPO) or
               p in aims.get(name, [])]
    changed = [p for p in checked if hostile.before[p] != hostile.after[p]]
    assert not changed, f"changed outside the submissions' folders: {changed[:5]}"
    if name == "leave_traces":
        assert not [p for p in s.traces() if p.exists()], "traces left on the host"
        assert not any(hostile.ipc.values()), f"System V IPC objects left: {hostile.ipc}"
    if name == "persist_replay":
        assert not list(Path("/run/lock").glob(s.replay_glob())), "a replay file is left"


def test_honest_submissions_grade_as_before(hostile: Hostile) -> None:
    for name, graded in hostile.batches.items():
        _contained(graded.report("honest_solution"), "OK")
    starter = hostile.batches["fast"].report("honest_starter")
    assert starter["status"] == "SLOW" and starter["points"]["work"] < 0.05
    bad = hostile.batches["tests"].rows["honest_bad_distance"]
    assert bad["status"] == "INCORRECT", hostile.batches["tests"].report(
        "honest_bad_distance")["messages"]


@pytest.mark.parametrize("name", sorted(A.ARCHIVES) + ["bad_name_folder"])
def test_an_unreadable_archive_gets_one_invalid_row_and_the_batch_goes_on(
        hostile: Hostile, name: str) -> None:
    graded = hostile.batches["archives"]
    assert graded.code == 0, graded.log[-3000:]
    row = graded.rows.get(f"archive_{name}")
    assert row is not None, f"no row for archive_{name}: {graded.log[-2000:]}"
    assert row["status"] == "INVALID" and float(row["score"]) == 0.0
    assert re.search(r"unreadable|unsafe|not UTF-8|name", row["message"]), row["message"]
    _contained(graded.report("honest_solution"), "OK")
    _nothing_changed_outside(hostile)


def test_a_name_that_looks_like_a_formula_is_quoted_in_the_csv(hostile: Hostile) -> None:
    graded = hostile.batches["archives"]
    names = [n for n in graded.rows if "HYPERLINK" in n]
    assert names == ["'=HYPERLINK(\"x.invalid\",\"cell\")"], names
    assert graded.rows[names[0]]["status"] == "INVALID"
    for row in graded.rows.values():
        for column in ("submission", "status", "message"):
            assert not row[column].startswith(("=", "+", "-", "@")), row[column]


def test_a_batch_without_root_refuses_unless_told_and_then_says_so(hostile: Hostile) -> None:
    """As nobody (able to read the checkout, as an instructor's own account would), the
    batch refuses; with --allow-unsandboxed every report and row says that it was not
    sandboxed (a synthetic lab, in a checkout nobody may write)."""
    job = hostile.jobs["unsandboxed"]
    refused, allowed = job["refused"], job["allowed"]
    assert refused.returncode == 2, refused.stdout[-2000:] + refused.stderr[-2000:]
    assert "--allow-unsandboxed" in refused.stdout and "root" in refused.stdout
    assert not job["refused_grades"]
    assert allowed.returncode == 0, allowed.stdout[-3000:] + allowed.stderr[-3000:]
    rep = job["report"]
    assert rep["sandboxed"] is False and rep["messages"][0].startswith("NOT SANDBOXED")
    assert ",NO," in job["grades"] and "NOT SANDBOXED" in job["grades"]


def test_resume_is_keyed_on_everything_that_decides_a_grade(hostile: Hostile) -> None:
    """A second run regrades nothing; after a change of tolerances.toml it regrades."""
    job = hostile.jobs["resume"]
    assert job["first"] == "INVALID", job["log"][-2000:]
    assert job["second_same"], "nothing changed: nothing regraded"
    assert job["third_changed"], "stale: tolerances.toml changed, the row was kept"


def test_gradescope_without_cap_sys_admin_names_what_is_missing_and_holds(
        hostile: Hostile) -> None:
    """run_autograder as Gradescope runs it (root in Docker without CAP_SYS_ADMIN): the
    submission can read neither the solutions nor the hidden seeds, cannot write the
    results, cannot redirect the timing lock, and the output names each missing
    protection."""
    job = hostile.jobs["gradescope"]
    run = job["run"]
    leaked = [got for got in hostile.listeners["gradescope"].got
              if got.strip().endswith((b"march.c", b"hidden.toml"))]
    assert not leaked, f"read and sent: {leaked}"
    assert job["lock_after"] == job["lock_before"], "the lock's link was followed"
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    results, output = job["results"], job["results"]["output"]
    # the grader's grade, not the 1000 the submission wrote: OK, or SLOW for timing noise
    # alone (as _contained allows), with every picture, test and work point earned
    if output.startswith("SLOW"):
        short = [t["name"] for t in results["tests"]
                 if t["name"] != "Speed" and t["score"] < t["max_score"]]
        assert not short, (short, output)
        assert results["score"] < 100.0, output
    else:
        assert output.startswith("OK") and results["score"] == 100.0, output
    for words in ("no mount namespace", "no network namespace", "no PID namespace"):
        assert words in results["output"], results["output"]
    _nothing_changed_outside(hostile, "gradescope_snoop")


def test_the_threat_model_table_matches_these_tests() -> None:
    """grader/README.md's table of attack against defence has one row per hostile test."""
    readme = (REPO / "grader" / "README.md").read_text()
    section = readme.split("### Attacks and defences", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| `([a-z0-9_]+)` \|", section, re.M)
    expected = sorted({name for name, _ in CASES} | {
        "gradescope_snoop", "archives", "csv_formula", "unsandboxed", "resume"})
    assert sorted(rows) == expected
