"""The lab ladder itself: starters in step with their solutions, and the static
properties that a lesson must leave in the binary (lab 2: no calls left in the march;
lab 6: 256-bit vector instructions in it)."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from bench import common
from renderkit import BUILD, REPO, solution_render

SYNC = REPO / "scripts" / "sync-labs.py"
MARCH_FUNCTIONS = ("march_primary", "march_shadow", "scene_distance", "nearest_on_ray")


def disassembly(binary: Path) -> dict[str, str]:
    """Function name -> its disassembly, from objdump."""
    if not binary.exists():
        pytest.fail(f"{binary} is missing: run `make solutions labs` first")
    out = subprocess.run(["objdump", "-d", "--no-show-raw-insn", str(binary)], check=True,
                         capture_output=True, text=True).stdout
    functions, name = {}, None
    for line in out.splitlines():
        m = re.match(r"^[0-9a-f]+ <([^>]+)>:$", line)
        if m:
            name = m.group(1)
            functions[name] = ""
        elif name:
            functions[name] += line + "\n"
    return functions


def march_code(binary: Path) -> str:
    functions = disassembly(binary)
    code = "".join(functions.get(f, "") for f in MARCH_FUNCTIONS)
    assert code, f"{binary}: none of {MARCH_FUNCTIONS} found (is it stripped?)"
    return code


def objdump(binary: Path) -> str:
    if not binary.exists():
        pytest.fail(f"{binary} is missing: run `make solutions labs` first")
    return subprocess.run(["objdump", "-d", "--no-show-raw-insn", str(binary)], check=True,
                          capture_output=True, text=True).stdout


def calls_in_march(binary: Path) -> list[str]:
    """The calls left in the march, as the grader counts them for lab 2."""
    from grader.marchcalls import calls_in_march as grader_calls
    from grader.static import common_functions

    return grader_calls(objdump(binary), common_functions(REPO / "common"))


def solution_stages() -> list[int]:
    """Every stage with a solution that this CPU runs (some need AVX2)."""
    found = sorted(int(p.name[3:]) for p in (REPO / "solutions").glob("lab*"))
    return [n for n in found if common.runs_here(n)]


def test_starters_are_their_solutions_plus_markers() -> None:
    result = subprocess.run([sys.executable, str(SYNC), "--check"], capture_output=True,
                            text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_sync_check_catches_a_drifted_starter(tmp_path: Path) -> None:
    for folder in ("labs", "solutions", "scripts"):
        shutil.copytree(REPO / folder, tmp_path / folder)
    march = tmp_path / "labs" / "lab4" / "march.c"
    march.write_text(march.read_text() + "static int drifted;\n")
    result = subprocess.run([sys.executable, str(tmp_path / "scripts" / "sync-labs.py"),
                             "--check", "4"], capture_output=True, text=True)
    assert result.returncode == 1
    assert "labs/lab4/march.c" in result.stdout and "drifted" in result.stdout


@pytest.mark.parametrize("stage", [n for n in solution_stages() if n >= 2])
def test_lab2_lesson_holds_in_every_later_stage_no_calls_left_in_the_march(stage: int) -> None:
    calls = calls_in_march(BUILD / f"solution{stage}" / "render")
    assert not calls, f"calls left in the stage {stage} march: {calls[:5]}"


def test_lab2_check_finds_the_baseline_calls() -> None:
    """The same check on lab 2's starting point (stage 1) must find its pointer calls."""
    calls = calls_in_march(BUILD / "solution1" / "render")
    assert any("call   *" in c or "call *" in c for c in calls), calls


def fma_instructions(binary: Path) -> int:
    return len(re.findall(r"\bv?f(n?)m(add|sub)\w*\s", objdump(binary)))


def counted_fma(binary: Path) -> int:
    import json
    out = subprocess.run([str(binary), str(REPO / "scenes" / "mixed_10.json"), "-W", "16",
                          "-H", "9"], check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])["flops"]["fma"]


@pytest.mark.parametrize("stage", solution_stages())
def test_fused_multiply_adds_are_counted_exactly_where_they_run(stage: int) -> None:
    """No stage before 6 has an FMA instruction (no -mfma, and -std=c11 turns contraction
    off), so none may count one: FLOPS_MADD counts a multiplication and an addition."""
    from bench.common import Build, build
    has = fma_instructions(BUILD / f"solution{stage}" / "render")
    # the counting build is made here: no earlier test is sure to have made it
    counted = counted_fma(build(Build(stage, BUILD, count=True)))
    assert (has > 0) == (counted > 0), (
        f"stage {stage}: {has} FMA instructions in the binary, {counted} FMAs counted")


def ymm_instructions(binary: Path) -> int:
    return sum(1 for line in march_code(binary).splitlines() if "%ymm" in line)


def test_lab6_solution_marches_with_256_bit_vectors() -> None:
    assert ymm_instructions(solution_render(6)) >= 50


def test_lab6_check_finds_no_vectors_in_its_starting_point() -> None:
    assert ymm_instructions(BUILD / "solution5" / "render") == 0


def test_the_files_a_lesson_deletes_are_the_ones_the_grader_does_not_fill_in() -> None:
    """The grader gives a submission the starter's copy of a file it lacks, except the
    files its lab's `removes` names: exactly those the reference solution deletes."""
    from grader.config import load_rules

    rules = load_rules()
    for n in sorted(rules.labs):
        starter = REPO / "labs" / f"lab{n}"
        solution = REPO / "solutions" / f"lab{n}"
        if n == 1 or not starter.is_dir() or not solution.is_dir():
            continue
        deleted = {p.name for p in starter.glob("*.[ch]")} - {
            p.name for p in solution.glob("*.[ch]")}
        assert set(rules.lab(n).removes) == deleted, (
            f"lab {n}'s solution deletes {sorted(deleted)}; [labs.{n}] removes "
            f"{list(rules.lab(n).removes)}")
