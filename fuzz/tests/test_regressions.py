"""The fuzz regression corpus, replayed: every input that once crashed a reader must now be
handled as promised. The Python targets run as `make fuzz` runs them (their own process, under
the harness's memory limit, without atheris); the scene loader's corpus is replayed by
`make fuzz-replay`, which `make test` runs before pytest."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
REGRESSIONS = ROOT / "fuzz" / "regressions"


def _replay(target: str, *paths: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(ROOT / "fuzz" / f"{target}_fuzz.py"), "replay",
                           *map(str, paths)], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("target", ["imageio", "extract"])
def test_regression_corpus_is_handled(target: str) -> None:
    files = sorted((REGRESSIONS / target).iterdir())
    assert files, f"fuzz/regressions/{target} is empty"
    run = _replay(target, REGRESSIONS / target)
    assert run.returncode == 0, run.stdout + run.stderr
    assert f"{len(files)} inputs, every promise kept" in run.stdout


def test_scene_regression_corpus_is_there() -> None:
    assert sorted((REGRESSIONS / "scene").iterdir()), "fuzz/regressions/scene is empty"


@pytest.mark.parametrize("target", ["imageio", "extract"])
def test_memory_limit_holds(target: str) -> None:
    run = subprocess.run([sys.executable, str(ROOT / "fuzz" / f"{target}_fuzz.py"),
                          "check-limit"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "fails with MemoryError" in run.stdout


def test_a_broken_promise_fails_the_replay(tmp_path: Path) -> None:
    """The replay is no rubber stamp: a checker that sees a wrong answer says so."""
    sys.path.insert(0, str(ROOT / "fuzz"))
    import imageio_fuzz

    imageio_fuzz.setup()
    with pytest.raises(AssertionError, match="does not name the file"):
        imageio_fuzz._check_error(ValueError("Truncated IHDR chunk"), "fuzzed_image")
    with pytest.raises(AssertionError, match="not one line"):
        imageio_fuzz._check_error(ValueError("fuzzed_image: two\nlines"), "fuzzed_image")
