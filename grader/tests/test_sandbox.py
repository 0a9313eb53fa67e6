"""The sandbox: identity, limits, timeouts, fork bombs, what a run can see, write and keep."""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from grader import sandbox
from grader.sandbox import Limits, Workspace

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
SPAWN = r"""
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>
#include <linux/sched.h>
extern char **environ;
static void *work(void *arg) { return arg; }
static void report(const char *what, long ok) { printf("%s=%s\n", what, ok ? "yes" : "no"); }
int main(void) {
    pthread_t t;
    int made = pthread_create(&t, 0, work, 0) == 0;
    if (made) pthread_join(t, 0);
    report("thread", made);
    pid_t p = fork();
    if (p == 0) _exit(0);
    report("fork", p > 0);
    p = vfork();
    if (p == 0) _exit(0);
    report("vfork", p > 0);
    char *argv[] = {"true", 0};
    pid_t child;
    report("posix_spawn", posix_spawn(&child, "/bin/true", 0, 0, argv, environ) == 0);
    report("system", system("exit 0") == 0);
    struct clone_args args;
    memset(&args, 0, sizeof args);
    args.exit_signal = SIGCHLD;
    long c = syscall(SYS_clone3, &args, sizeof args);
    if (c == 0) _exit(0);
    report("clone3", c > 0);
    printf("clone3_errno=%s\n", c < 0 ? strerrorname_np(errno) : "-");
    c = syscall(SYS_clone, SIGCHLD, 0, 0, 0, 0);
    if (c == 0) _exit(0);
    report("clone", c > 0);
    int fd = open("/bin/true", O_RDONLY | O_CLOEXEC);
    fflush(stdout);
    syscall(SYS_execveat, fd, "", argv, environ, AT_EMPTY_PATH);
    report("execveat", 0);
    fflush(stdout);
    execve("/bin/true", argv, environ);
    report("execve", 0);
    printf("execve_errno=%s\n", strerrorname_np(errno));
    return 0;
}
"""
SHM = r"""
#include <stdio.h>
#include <sys/ipc.h>
#include <sys/shm.h>
int main(void) {
    int id = shmget(0x5ea1, 4096, IPC_CREAT | 0600);
    printf("%s %d\n", id >= 0 ? "made" : "none", id);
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


@pytest.fixture(scope="module")
def programs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Test programs, compiled into a root-only folder (the runs get read-only views)."""
    folder = tmp_path_factory.mktemp("programs")
    os.chmod(folder, 0o700)
    out = {}
    for name, source in (("bomb", BOMB), ("once", FORK_ONCE), ("hog", HOG), ("shm", SHM),
                         ("spawn", SPAWN)):
        (folder / f"{name}.c").write_text(source)
        subprocess.run(["cc", "-O1", "-pthread", "-o", str(folder / name),
                        str(folder / f"{name}.c")], check=True)
        out[name] = folder / name
    return out


def _run(box: sandbox.Sandbox, argv: list[str], limits: Limits,
         ws: Workspace | None = None) -> sandbox.Result:
    return box.run(argv, limits, ws or Workspace())


@ROOT_ONLY
def test_runs_as_an_unprivileged_user(box: sandbox.Sandbox) -> None:
    result = _run(box, ["id", "-u"], Limits(wall_s=5))
    assert result.ok and int(result.stdout) == box.identity.uid != 0
    assert box.identity.dedicated and box.identity.name.startswith("sphere-grader")


def test_environment_holds_path_only(box: sandbox.Sandbox) -> None:
    result = _run(box, ["env"], Limits(wall_s=5))
    names = {line.split("=", 1)[0] for line in result.stdout.splitlines()}
    assert names <= {"PATH", "PWD", "SHLVL", "_"}
    assert "PATH" in names


def test_timeout_kills_the_whole_group(box: sandbox.Sandbox) -> None:
    start = time.monotonic()
    result = _run(box, ["sh", "-c", "sleep 100 & sleep 100 & wait"],
                  Limits(wall_s=1, processes=8))
    assert result.timed_out and not result.ok
    assert time.monotonic() - start < 5
    if box.identity.dedicated:
        assert sandbox.user_tasks(box.identity.uid) == 0


@ROOT_ONLY
def test_fork_bomb_is_contained(box: sandbox.Sandbox, programs: dict[str, Path]) -> None:
    start = time.monotonic()
    result = box.run(["../bin/bomb"], Limits(wall_s=3, processes=16),
                     Workspace(programs={"bomb": programs["bomb"]}))
    assert time.monotonic() - start < 10
    assert sandbox.user_tasks(box.identity.uid) == 0, "every process of the user was killed"
    if result.ok:
        assert int(result.stdout.split()[1]) < 16


@ROOT_ONLY
def test_renders_cannot_fork(box: sandbox.Sandbox, programs: dict[str, Path]) -> None:
    ws = Workspace(programs={"once": programs["once"]})
    result = box.run(["../bin/once"], Limits(wall_s=5, processes=1), ws)
    assert result.ok and result.stdout.strip() == "fork=-1"
    result = box.run(["../bin/once"], Limits(wall_s=5, processes=4), ws)
    assert "fork=1" in result.stdout


def test_file_size_is_limited(box: sandbox.Sandbox) -> None:
    result = box.run(["sh", "-c", "head -c 4000000 /dev/zero > big"],
                     Limits(wall_s=5, file_bytes=1 << 20), Workspace(collect=("big",)))
    assert not result.ok
    assert len(result.files.get("big", b"")) <= 1 << 20


def test_memory_is_limited(box: sandbox.Sandbox, programs: dict[str, Path]) -> None:
    result = box.run(["../bin/hog"], Limits(wall_s=10, memory_bytes=256 << 20),
                     Workspace(programs={"hog": programs["hog"]}))
    assert result.returncode == 3 and "no memory" in result.stdout


def test_cpu_time_is_limited(box: sandbox.Sandbox) -> None:
    result = _run(box, ["sh", "-c", "while :; do :; done"], Limits(wall_s=10, cpu_s=1))
    assert not result.ok and not result.timed_out
    assert "CPU" in result.describe() or result.signal is not None


def _cpus_of_a_run(box: sandbox.Sandbox) -> str:
    result = _run(box, ["grep", "Cpus_allowed_list", "/proc/self/status"], Limits(wall_s=5))
    return result.stdout.split()[-1]


def test_a_timing_phase_pins_its_runs_to_its_cores(box: sandbox.Sandbox) -> None:
    if not box.all_cpus:
        pytest.skip("no CPU affinity here")
    last = box.all_cpus[-1]
    with box.pinned([last]):
        assert _cpus_of_a_run(box) == str(last)
        assert os.sched_getaffinity(0) == {last}, "the grader's own checks stay there too"
    assert os.sched_getaffinity(0) == set(box.all_cpus)


def test_other_runs_keep_off_a_core_being_timed(box: sandbox.Sandbox,
                                                tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    if len(box.all_cpus) < 2:
        pytest.skip("one CPU: nothing to keep off")
    monkeypatch.setenv("SPHERE_GRADER_CORE_LOCKS", str(tmp_path))
    held = box.all_cpus[0]
    free = ",".join(str(c) for c in box.all_cpus[1:])
    with sandbox.open_lock(sandbox.core_lock_path(held)) as handle:
        import fcntl
        fcntl.flock(handle, fcntl.LOCK_EX)
        assert sandbox.held_cpus(box.all_cpus) == {held}
        listed = _cpus_of_a_run(box)
    assert held not in _expand(listed) and _expand(listed) == _expand(free)
    assert _expand(_cpus_of_a_run(box)) == set(box.all_cpus)


def _expand(listing: str) -> set[int]:
    out: set[int] = set()
    for part in listing.split(","):
        low, _, high = part.partition("-")
        out |= set(range(int(low), int(high or low) + 1))
    return out


def _spawn(box: sandbox.Sandbox, programs: dict[str, Path], limits: Limits) -> dict[str, str]:
    result = box.run(["../bin/spawn"], limits, Workspace(programs={"spawn": programs["spawn"]}))
    assert result.ok, result.describe() + result.stderr
    return dict(line.split("=", 1) for line in result.stdout.split())


def test_the_process_policy_allows_threads_and_no_process(box: sandbox.Sandbox,
                                                          programs: dict[str, Path]) -> None:
    """The threaded lab's renders: threads up to RLIMIT_NPROC; fork, vfork, posix_spawn,
    system, clone3 and clone without CLONE_THREAD refused; no exec after the run's own."""
    if not box.process_policy:
        pytest.skip("no seccomp filter here: " + "; ".join(box.missing()))
    seen = _spawn(box, programs, Limits(wall_s=10, processes=8, new_processes=False))
    assert seen["thread"] == "yes"
    for what in ("fork", "vfork", "posix_spawn", "system", "clone3", "clone", "execveat",
                 "execve"):
        assert seen[what] == "no", what
    assert seen["clone3_errno"] == "ENOSYS" and seen["execve_errno"] == "EPERM"
    if box.identity.dedicated:
        assert sandbox.user_tasks(box.identity.uid) == 0


def test_without_threads_the_policy_refuses_both(box: sandbox.Sandbox,
                                                 programs: dict[str, Path]) -> None:
    """Every other lab's renders: RLIMIT_NPROC 1 as before, so a thread fails too."""
    if not box.process_policy or not box.identity.dedicated:
        pytest.skip("needs the filter and a sandbox user")
    seen = _spawn(box, programs, Limits(wall_s=10, processes=1, new_processes=False))
    assert {k: v for k, v in seen.items() if not k.endswith("errno")} == {
        k: "no" for k in ("thread", "fork", "vfork", "posix_spawn", "system", "clone3",
                          "clone", "execveat", "execve")}


@ROOT_ONLY
def test_builds_may_still_start_processes(box: sandbox.Sandbox,
                                          programs: dict[str, Path]) -> None:
    seen = _spawn(box, programs, Limits(wall_s=10, processes=16))
    assert seen["fork"] == seen["posix_spawn"] == seen["thread"] == "yes"


def test_inputs_are_read_only_and_outputs_come_back(box: sandbox.Sandbox,
                                                    tmp_path: Path) -> None:
    tree = tmp_path / "tree"
    tree.mkdir()
    (tree / "a.txt").write_text("trusted\n")
    ws = Workspace(files={"scene.json": b"{}"}, trusted={"tree": tree},
                   collect=("out.txt", "scene.json", "link.txt", "sub/deep.txt"))
    script = ("cat tree/a.txt > out.txt; echo x >> scene.json; echo y > tree/a.txt; "
              "ln -s /etc/passwd link.txt; mkdir sub; echo deep > sub/deep.txt; true")
    result = box.run(["sh", "-c", script], Limits(wall_s=5, processes=8), ws)
    assert result.files["out.txt"] == b"trusted\n"
    assert result.files["sub/deep.txt"] == b"deep\n"
    assert (tree / "a.txt").read_text() == "trusted\n"
    if box.identity.dedicated:
        assert "scene.json" in result.missing  # root's, not the run's: never collected
    assert "link.txt" in result.missing  # a link is never followed


@ROOT_ONLY
def test_hidden_folders_and_private_files_cannot_be_read(
        box: sandbox.Sandbox, tmp_path_factory: pytest.TempPathFactory) -> None:
    hidden = Path(box.notes[-1])
    private = sandbox.private_dir(tmp_path_factory.mktemp("private") / "cache")
    (private / "ref.ppm").write_text("P6\n")
    os.chmod(private / "ref.ppm", 0o644)
    for path in (hidden / "secret.txt", private / "ref.ppm"):
        result = _run(box, ["cat", str(path)], Limits(wall_s=5))
        assert not result.ok and "secret" not in result.stdout and "P6" not in result.stdout


@ROOT_ONLY
def test_only_the_system_folders_are_visible(box: sandbox.Sandbox, tmp_path: Path) -> None:
    if not box.namespace:
        pytest.skip("no mount namespace on this machine")
    other = tmp_path / "other-batch"  # a folder nobody named: invisible all the same
    other.mkdir()
    (other / "student.c").write_text("int secret;\n")
    os.chmod(tmp_path, 0o755)
    os.chmod(other, 0o755)
    result = _run(box, ["sh", "-c", f"ls /; cat {other}/student.c"], Limits(wall_s=5,
                                                                          processes=4))
    assert "secret" not in result.stdout
    assert set(result.stdout.split()) <= {"bin", "dev", "etc", "lib", "lib32", "lib64",
                                          "libx32", "proc", "sbin", "tmp", "usr"}


@ROOT_ONLY
def test_nothing_a_run_writes_is_left_for_the_next(box: sandbox.Sandbox) -> None:
    marker = f"sphere-sandbox-test-{os.getpid()}"
    places = ["/tmp", "/var/tmp", "/dev/shm", "/run/lock"]
    write = "; ".join(f"echo x > {p}/{marker} 2>/dev/null" for p in places)
    _run(box, ["sh", "-c", write + "; true"], Limits(wall_s=5, processes=4))
    read = "; ".join(f"cat {p}/{marker} 2>/dev/null" for p in places)
    result = _run(box, ["sh", "-c", read + "; true"], Limits(wall_s=5, processes=4))
    assert "x" not in result.stdout
    for place in places:
        assert not Path(place, marker).exists(), place


@ROOT_ONLY
def test_ipc_objects_do_not_outlive_a_run(box: sandbox.Sandbox,
                                          programs: dict[str, Path]) -> None:
    ws = Workspace(programs={"shm": programs["shm"]})
    first = box.run(["../bin/shm"], Limits(wall_s=5), ws)
    assert first.ok and first.stdout.startswith("made")
    uid = str(box.identity.uid)
    for line in Path("/proc/sysvipc/shm").read_text().splitlines()[1:]:
        assert line.split()[7] != uid, "a shared memory segment of the sandbox user is left"


@ROOT_ONLY
def test_no_network(box: sandbox.Sandbox) -> None:
    if "network" not in box.namespaces:
        pytest.skip("no network namespace on this machine")
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    server.settimeout(3)
    port = server.getsockname()[1]
    got: list[bytes] = []

    def accept() -> None:
        try:
            conn, _ = server.accept()
            got.append(conn.recv(100))
        except OSError:
            pass

    listener = threading.Thread(target=accept)
    listener.start()
    _run(box, ["sh", "-c", f"echo leak > /dev/tcp/127.0.0.1/{port}; "
               f"bash -c 'echo leak > /dev/tcp/127.0.0.1/{port}'; true"],
         Limits(wall_s=5, processes=4))
    listener.join()
    server.close()
    assert not got


@ROOT_ONLY
def test_other_processes_are_out_of_sight(box: sandbox.Sandbox) -> None:
    if "pid" not in box.namespaces:
        pytest.skip("no PID namespace on this machine")
    result = _run(box, ["sh", "-c", "ls /proc | grep -c '^[0-9]'"], Limits(wall_s=5,
                                                                            processes=4))
    assert int(result.stdout) <= 3  # the shell, ls and grep: not the grader's


@ROOT_ONLY
def test_files_and_bytes_a_run_writes_are_capped(box: sandbox.Sandbox) -> None:
    if not box.namespace:
        pytest.skip("no capped file system without a mount namespace")
    many = _run(box, ["sh", "-c", "i=0; while [ $i -lt 5000 ]; do echo > f$i || break; "
                      "i=$((i+1)); done; echo $i"], Limits(wall_s=20, processes=4, inodes=200))
    assert int(many.stdout) < 200
    big = _run(box, ["sh", "-c", "for i in 1 2 3 4; do head -c 3000000 /dev/zero > b$i || "
                     "break; done; du -sk . | cut -f1"],
               Limits(wall_s=20, processes=4, disk_bytes=4 << 20, file_bytes=8 << 20))
    assert int(big.stdout.split()[-1]) <= 4 << 10


@ROOT_ONLY
def test_leftover_processes_are_killed(box: sandbox.Sandbox) -> None:
    result = _run(box, ["sh", "-c", "setsid sleep 100 > /dev/null 2>&1 & echo started"],
                  Limits(wall_s=5, processes=8))
    assert "started" in result.stdout
    assert sandbox.user_tasks(box.identity.uid) == 0


@ROOT_ONLY
def test_users_of_the_pool_are_exclusive(box: sandbox.Sandbox) -> None:
    with sandbox.acquire() as other:
        assert other.identity.uid != box.identity.uid


@ROOT_ONLY
def test_locks_are_not_in_a_world_writable_folder() -> None:
    folder = sandbox.private_lock_dir()
    info = folder.stat()
    assert info.st_uid == 0 and not info.st_mode & 0o022
    assert not str(folder).startswith(("/tmp", "/var/tmp", "/dev/shm", "/run/lock"))


@ROOT_ONLY
def test_without_namespaces_the_missing_protections_are_named(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(sandbox.NO_NAMESPACE, "1")
    visible = Path(tempfile.mkdtemp(prefix="sphere-sandbox-visible-"))
    os.chmod(visible, 0o755)  # like a checkout: readable by every user
    with contextlib.ExitStack() as stack:
        stack.callback(shutil.rmtree, visible, True)
        sb = stack.enter_context(sandbox.acquire(hidden=[visible]))
        assert sb.namespaces == ()
        missing = " ".join(sb.missing())
        for words in ("mount namespace", "network namespace", "PID namespace",
                      "IPC namespace", "capped file system", str(visible)):
            assert words in missing
        marker = f"/tmp/sphere-sandbox-scrub-{os.getpid()}"
        sb.run(["sh", "-c", f"echo x > {marker}"], Limits(wall_s=5, processes=4))
        assert not Path(marker).exists(), "what the user left in /tmp is removed"


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="no valgrind")
def test_under_valgrind_the_policy_lets_valgrind_start_and_nothing_after(
        box: sandbox.Sandbox, programs: dict[str, Path]) -> None:
    """A work run: valgrind's own execs (launcher, tool) go through, the guest's do not
    (valgrind cannot go on after a refused exec: it ends the run, exit status 101)."""
    if not box.process_policy:
        pytest.skip("no seccomp filter here")
    for execs in (2, 3, 4):
        limits = Limits(wall_s=60, processes=8, new_processes=False, execs=execs,
                        memory_bytes=4 << 30)
        if box.run(["valgrind", "-q", "--tool=none", "/bin/true"], limits).ok:
            break
    else:
        pytest.fail("valgrind does not start under the policy")
    ws = Workspace(programs={"spawn": programs["spawn"]})
    result = box.run(["valgrind", "-q", "--tool=none", "../bin/spawn"], limits, ws)
    seen = dict(line.split("=", 1) for line in result.stdout.split())
    assert seen["thread"] == "yes"
    for what in ("fork", "vfork", "posix_spawn", "system", "clone3", "clone"):
        assert seen[what] == "no", what
    assert "execve" not in seen and result.returncode == 101 and "EXEC FAILED" in result.stderr


def test_a_grader_waits_for_any_free_user_not_the_first(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """All users busy: the first to be free is taken (before, the wait was on the first
    user, and a tool holding it while waiting for a second would wait for ever)."""
    import fcntl
    monkeypatch.setattr(sandbox, "private_lock_dir", lambda: tmp_path)
    monkeypatch.setattr(sandbox, "USER_POOL", ("a", "b"))
    monkeypatch.setattr(sandbox, "_legacy_lock", lambda name: None)
    held = [sandbox.open_lock(tmp_path / f"{n}.lock") for n in ("a", "b")]
    for handle in held:
        fcntl.flock(handle, fcntl.LOCK_EX)
    got: list[int] = []
    waiter = threading.Thread(target=lambda: got.append(sandbox._lock_pool_user(0.02)[1]))
    waiter.start()
    time.sleep(0.2)
    assert not got
    held[1].close()  # b is free; a stays busy
    waiter.join(timeout=5)
    assert got == [1]
    held[0].close()
