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

from renderkit import BUILD, REPO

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


def calls_in_march(binary: Path) -> list[str]:
    """Indirect calls and calls to vector helpers in the march functions."""
    return [line.strip() for line in march_code(binary).splitlines()
            if re.search(r"\bcall\s+\*|call\s+[0-9a-f]+ <v3_", line)]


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


def test_lab2_solution_leaves_no_calls_in_the_march() -> None:
    calls = calls_in_march(BUILD / "solution2" / "render")
    assert not calls, f"calls left in the stage 2 march: {calls[:5]}"


def test_lab2_check_finds_the_baseline_calls() -> None:
    """The same check on lab 2's starting point (stage 1) must find its pointer calls."""
    calls = calls_in_march(BUILD / "solution1" / "render")
    assert any("*" in c for c in calls), "no indirect call found in the stage 1 march"


def ymm_instructions(binary: Path) -> int:
    return sum(1 for line in march_code(binary).splitlines() if "%ymm" in line)


def test_lab6_solution_marches_with_256_bit_vectors() -> None:
    if not (BUILD / "solution6" / "render").exists():
        pytest.skip("stage 6 was not built (it needs a CPU with AVX2)")
    assert ymm_instructions(BUILD / "solution6" / "render") >= 50


def test_lab6_check_finds_no_vectors_in_its_starting_point() -> None:
    assert ymm_instructions(BUILD / "solution5" / "render") == 0


def test_lab_readmes_quote_the_grading_targets_of_tolerances_toml() -> None:
    """Each lab README names the handout targets; they must be the ones the grader uses."""
    import tomllib

    labs = tomllib.loads((REPO / "grader" / "tolerances.toml").read_text())["labs"]
    checked = 0
    for n, rules in labs.items():
        readme = (REPO / "labs" / f"lab{n}" / "README.md").read_text()
        for key in ("speed_target", "work_target_ratio"):
            quoted = re.findall(rf"`{key} = ([0-9.]+)`", readme)
            if key in rules:
                assert quoted, f"labs/lab{n}/README.md does not quote {key}"
            for value in quoted:
                assert float(value) == rules[key], (
                    f"labs/lab{n}/README.md says {key} = {value}, "
                    f"grader/tolerances.toml has {rules[key]}")
                checked += 1
    assert checked >= 5
