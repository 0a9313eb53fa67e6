"""The entry points a student or an instructor types first: each one sets up what it needs,
or stops with one line that names the command which does (`make deps`).

Missing packages are simulated, not uninstalled: a build whose compiler finds no system
headers (EXTRA_CFLAGS=-nostdinc, with a folder holding only cJSON's header where Criterion's
must be missing), and a Python that does not exist where the environment must be made.
"""

from __future__ import annotations

import platform
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from renderkit import REPO


def make(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run(["make", "--no-print-directory", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def lines(run: subprocess.CompletedProcess) -> list[str]:
    return [ln for ln in (run.stdout + run.stderr).splitlines() if ln.strip()]


@pytest.mark.parametrize("goal", ["lab3", "solution2", "grade", "bench", "slides", "batch"])
def test_a_build_without_cjson_stops_in_one_line_naming_make_deps(goal: str,
                                                                 tmp_path: Path) -> None:
    run = make(goal, f"BUILD={tmp_path}/build", "EXTRA_CFLAGS=-nostdinc", "LAB=3",
               f"SUBMISSIONS={tmp_path}", f"OUT={tmp_path}/out")
    assert run.returncode != 0
    said = lines(run)
    assert len(said) == 1, said
    assert "libcjson-dev is missing" in said[0] and "make deps" in said[0], said[0]
    assert not (tmp_path / "build").exists(), "it built something first"


def test_unit_tests_without_criterion_stop_in_one_line_naming_make_deps(
        tmp_path: Path) -> None:
    only_cjson = tmp_path / "include"
    (only_cjson / "cjson").mkdir(parents=True)
    header = Path("/usr/include/cjson/cJSON.h")
    if not header.is_file():
        pytest.skip(f"{header} is not where Debian puts it")
    shutil.copy2(header, only_cjson / "cjson" / "cJSON.h")
    builtin = subprocess.run(["cc", "-print-file-name=include"], capture_output=True,
                             text=True).stdout.strip()  # the compiler's own stddef.h
    flags = f"EXTRA_CFLAGS=-nostdinc -I{only_cjson} -I{builtin}"
    run = make("unit-lab3", f"BUILD={tmp_path}/build", flags)
    said = lines(run)
    assert run.returncode != 0 and len(said) == 1, said
    assert "libcriterion-dev is missing" in said[0] and "make deps" in said[0], said[0]
    # a renderer needs no Criterion: the same flags get past the check (the build itself
    # then fails on the missing C library headers, which only -nostdinc took away)
    run = make("-n", "lab3", f"BUILD={tmp_path}/build", flags)
    assert run.returncode == 0, lines(run)


def test_grading_without_a_python_environment_makes_it_or_names_make_deps(
        tmp_path: Path) -> None:
    run = make("grade", "LAB=3", f"VENV={tmp_path}/venv", f"PYTHON={tmp_path}/no-python3")
    assert run.returncode != 0
    said = [ln for ln in lines(run) if not ln.startswith("make")]
    assert len(said) == 1, lines(run)
    assert "no-python3 not found" in said[0] and "make deps" in said[0], said[0]


def test_setting_up_is_never_refused_for_what_it_installs(tmp_path: Path) -> None:
    """make deps and make test install the packages: the check must not stop them."""
    for goal in ("deps", "test", "venv", "help"):
        run = make("-n", goal, f"BUILD={tmp_path}/build", "EXTRA_CFLAGS=-nostdinc")
        assert f"make {goal}:" not in run.stdout + run.stderr, (goal, lines(run)[:3])


def test_make_help_lists_every_target_the_readmes_name() -> None:
    """`make help` is where a new user looks first: every `make X` of the top README's
    first screen and of the included makefiles' headers is in it."""
    run = make("help")
    assert run.returncode == 0, lines(run)
    def goals(text: str, pattern: str) -> set[str]:  # lab3 and labN are one goal: labN
        return {re.sub(r"\d+$", "N", g) for g in re.findall(pattern, text)}

    listed = goals(run.stdout, r"make ([a-zA-Z][a-zA-Z0-9-]*)")
    readme = (REPO / "README.md").read_text(encoding="utf-8").split("## Layout")[0]
    named = goals(readme, r"`make ([a-z][a-z0-9-]*)")
    named |= {"demo", "bench", "batch", "slides", "stress", "check", "check-threads",
              "valgrind", "fuzz"}
    assert named <= listed, sorted(named - listed)


def test_every_stage_builds_with_clang_as_the_stress_matrix_and_fuzzing_do(
        tmp_path: Path) -> None:
    """`make stress` (bench/matrix.py) and `make fuzz` build the stages with clang, which
    `make deps` installs with its OpenMP runtime: a threaded stage must build and run with it
    too (without libomp-dev it stops at omp.h)."""
    from bench import common
    assert shutil.which("clang"), "no clang: make deps installs it"
    stages = [n for n in common.existing_stages() if common.runs_here(n)]  # make builds these
    for n in stages:
        run = make(f"solution{n}", "CC=clang", f"BUILD={tmp_path}")
        assert run.returncode == 0, f"stage {n} with clang: {lines(run)[-3:]}"
    for n in filter(common.threaded_stage, stages):
        out = subprocess.run([str(tmp_path / f"solution{n}" / "render"),
                              str(REPO / "scenes" / "mixed_10.json"), "-W", "64", "-H", "36",
                              "--threads", "2", "-o", str(tmp_path / f"{n}.ppm")],
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 0 and '"threads": 2' in out.stdout, out.stderr


def test_sanitizer_runs_go_without_address_randomisation_where_they_may(
        tmp_path: Path) -> None:
    """The sanitizer runtimes of gcc 12 and clang 14 do not start on a kernel that
    randomises mappings with 32 bits (vm.mmap_rnd_bits): make check's unit tests and
    renders, make check-threads and make fuzz-replay run theirs under `setarch -R`
    wherever setarch may turn randomisation off."""
    arch = platform.machine()
    may = subprocess.run(["setarch", arch, "-R", "true"], capture_output=True).returncode == 0
    prefix = f"setarch {arch} -R "
    check = make("-n", "check", "DEBUG=1", f"BUILD={tmp_path}")
    replay = make("-n", "fuzz-replay", f"BUILD={tmp_path}")
    assert check.returncode == 0 and replay.returncode == 0, lines(check) + lines(replay)
    said = "\n".join(lines(check) + lines(replay))
    if not may:
        assert "setarch" not in said
        return
    runs = [f"{prefix}{tmp_path}/solution1-debug/test_unit",  # make check's unit tests
            f'r="{prefix}{tmp_path}/solution$n-debug/render"',  # and its renders
            f"{prefix}$r fuzz/regressions/scene/"]  # make fuzz-replay
    from bench import common
    if any(common.threaded_stage(n) and common.runs_here(n) for n in common.existing_stages()):
        runs.append(f"{prefix}$r $scene -W 67")  # make check-threads, from make check
    missing = [run for run in runs if run not in said]
    assert not missing, missing
