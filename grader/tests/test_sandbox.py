"""The sandbox: identity, limits, timeouts, fork bombs, hidden folders, private /tmp."""

from __future__ import annotations

import os
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from grader import sandbox
from grader.sandbox import Limits

ROOT_ONLY = pytest.mark.skipif(os.geteuid() != 0, reason="needs root: a sandbox user")

BOMB = r"""
#include <stdio.h>
#include <unistd.h>
int main(void) {
    int made = 0;
    for (int i = 0; i < 2000; i++) {
        pid_t p = fork();
        if (p == 0) { for (;;) fork(); }
        if (p > 0) made++;
    }
    printf("made %d\n", made);
    return 0;
}
"""
FORK_ONCE = r"""
#include <stdio.h>
#include <unistd.h>
int main(void) { printf("fork=%d\n", fork() < 0 ? -1 : 1); return 0; }
"""
HOG = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
int main(void) {
    size_t n = (size_t)3 << 30;
    char *p = malloc(n);
    if (!p) { puts("no memory"); return 3; }
    memset(p, 1, n);
    return 0;
}
"""


@pytest.fixture(scope="module")
def box(tmp_path_factory: pytest.TempPathFactory) -> Iterator[sandbox.Sandbox]:
    hidden = tmp_path_factory.mktemp("hidden")
    (hidden / "secret.txt").write_text("secret\n")
    os.chmod(hidden, 0o755)  # readable by anyone: only the namespace can hide it
    os.chmod(hidden / "secret.txt", 0o644)
    with sandbox.acquire(hidden=[hidden]) as sb:
        sb.notes.append(str(hidden))
        yield sb


def _program(box: sandbox.Sandbox, name: str, source: str) -> Path:
    src = box.base / f"{name}.c"
    src.write_text(source)
    subprocess.run(["cc", "-O1", "-o", str(box.base / name), str(src)], check=True)
    os.chmod(box.base / name, 0o755)
    return box.base / name


def _cwd(box: sandbox.Sandbox, name: str) -> Path:
    return box.own(box.base / f"{name}.d", 0o700)


@ROOT_ONLY
def test_runs_as_an_unprivileged_user(box: sandbox.Sandbox) -> None:
    result = box.run(["id", "-u"], _cwd(box, "id"), Limits(wall_s=5))
    assert result.ok and int(result.stdout) == box.identity.uid != 0
    assert box.identity.dedicated and box.identity.name.startswith("sphere-grader")


def test_environment_holds_path_only(box: sandbox.Sandbox) -> None:
    result = box.run(["env"], _cwd(box, "env"), Limits(wall_s=5))
    names = {line.split("=", 1)[0] for line in result.stdout.splitlines()}
    assert names <= {"PATH", "PWD", "SHLVL", "_"}
    assert "PATH" in names


def test_timeout_kills_the_whole_group(box: sandbox.Sandbox) -> None:
    start = time.monotonic()
    result = box.run(["sh", "-c", "sleep 100 & sleep 100 & wait"], _cwd(box, "sleep"),
                     Limits(wall_s=1, processes=8))
    assert result.timed_out and not result.ok
    assert time.monotonic() - start < 5
    if box.identity.dedicated:
        assert sandbox.user_tasks(box.identity.uid) == 0


@ROOT_ONLY
def test_fork_bomb_is_contained(box: sandbox.Sandbox) -> None:
    bomb = _program(box, "bomb", BOMB)
    start = time.monotonic()
    result = box.run([str(bomb)], _cwd(box, "bomb"), Limits(wall_s=3, processes=16))
    assert time.monotonic() - start < 10
    assert sandbox.user_tasks(box.identity.uid) == 0, "every process of the user was killed"
    if result.ok:
        assert int(result.stdout.split()[1]) < 16


@ROOT_ONLY
def test_renders_cannot_fork(box: sandbox.Sandbox) -> None:
    once = _program(box, "once", FORK_ONCE)
    result = box.run([str(once)], _cwd(box, "once"), Limits(wall_s=5, processes=1))
    assert result.ok and result.stdout.strip() == "fork=-1"
    result = box.run([str(once)], _cwd(box, "once"), Limits(wall_s=5, processes=4))
    assert "fork=1" in result.stdout


def test_file_size_is_limited(box: sandbox.Sandbox) -> None:
    cwd = _cwd(box, "fsize")
    result = box.run(["sh", "-c", "head -c 4000000 /dev/zero > big"], cwd,
                     Limits(wall_s=5, file_bytes=1 << 20))
    assert not result.ok
    assert (cwd / "big").stat().st_size <= 1 << 20


def test_memory_is_limited(box: sandbox.Sandbox) -> None:
    hog = _program(box, "hog", HOG)
    result = box.run([str(hog)], _cwd(box, "hog"), Limits(wall_s=10, memory_bytes=256 << 20))
    assert result.returncode == 3 and "no memory" in result.stdout


def test_cpu_time_is_limited(box: sandbox.Sandbox) -> None:
    result = box.run(["sh", "-c", "while :; do :; done"], _cwd(box, "spin"),
                     Limits(wall_s=10, cpu_s=1))
    assert not result.ok and not result.timed_out
    assert "CPU" in result.describe() or result.signal is not None


def test_pinned_to_one_cpu(box: sandbox.Sandbox) -> None:
    if box.cpu is None:
        pytest.skip("no CPU affinity here")
    result = box.run(["grep", "Cpus_allowed_list", "/proc/self/status"], _cwd(box, "cpu"),
                     Limits(wall_s=5))
    assert result.stdout.split()[-1] == str(box.cpu)


@ROOT_ONLY
def test_hidden_folders_and_private_files_cannot_be_read(
        box: sandbox.Sandbox, tmp_path_factory: pytest.TempPathFactory) -> None:
    hidden = Path(box.notes[-1])
    private = sandbox.private_dir(tmp_path_factory.mktemp("private") / "cache")
    (private / "ref.ppm").write_text("P6\n")
    os.chmod(private / "ref.ppm", 0o644)
    cwd = _cwd(box, "read")
    for path in (hidden / "secret.txt", private / "ref.ppm"):
        result = box.run(["cat", str(path)], cwd, Limits(wall_s=5))
        assert not result.ok and "secret" not in result.stdout and "P6" not in result.stdout


@ROOT_ONLY
def test_tmp_is_private_to_each_run(box: sandbox.Sandbox) -> None:
    if not box.namespace:
        pytest.skip("no mount namespace on this machine")
    marker = Path("/tmp") / f"sphere-sandbox-test-{os.getpid()}"
    result = box.run(["sh", "-c", f"echo x > {marker} && cat {marker}"], _cwd(box, "tmp"),
                     Limits(wall_s=5))
    assert result.ok and result.stdout.strip() == "x"
    assert not marker.exists()


@ROOT_ONLY
def test_leftover_processes_are_killed(box: sandbox.Sandbox) -> None:
    result = box.run(["sh", "-c", "setsid sleep 100 > /dev/null 2>&1 & echo started"],
                     _cwd(box, "daemon"), Limits(wall_s=5, processes=8))
    assert "started" in result.stdout
    assert sandbox.user_tasks(box.identity.uid) == 0


@ROOT_ONLY
def test_users_of_the_pool_are_exclusive(box: sandbox.Sandbox) -> None:
    with sandbox.acquire() as other:
        assert other.identity.uid != box.identity.uid
