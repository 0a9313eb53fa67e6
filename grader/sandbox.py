"""Run untrusted programs (a submission's build, tests and renderer) so they cannot hurt.

Every process runs
- as an unprivileged user from a small pool (`sphere-grader`, `sphere-grader2`, ...), created
  with useradd when missing, when the grader runs as root; otherwise as the grader's own user,
  with a warning (fine for a student grading their own code, not for untrusted code);
- in a new session, so a timeout kills its whole process group, and afterwards every process of
  the sandbox user is killed, so nothing it started survives the run;
- with resource limits set before exec: RLIMIT_CPU, RLIMIT_AS, RLIMIT_FSIZE, RLIMIT_NPROC (per
  user, so a fork bomb stops at the limit), RLIMIT_NOFILE, and no core files;
- with an environment holding PATH only;
- pinned to one CPU where the affinity mask allows (os.sched_setaffinity in the child);
- where the kernel allows it (root), in its own mount namespace with an empty, unreadable tmpfs
  over each hidden folder (the checkouts, solutions, other submissions, outputs) and a fresh
  tmpfs over /tmp, /var/tmp and /dev/shm, with only the sandbox's own folder (`base`) bound
  back; the grader's private cache is also 0700 root, unreadable even without the namespace.
Everything a sandboxed program needs (its tree, its scene, the trusted binaries it is timed
against) therefore lives under `Sandbox.base`.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import fcntl
import os
import pwd
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

USER_POOL = ("sphere-grader", "sphere-grader2", "sphere-grader3", "sphere-grader4")
SPARE_UID = 1_900_000_000  # the pool's fallback uids when useradd is impossible
SAFE_PATH = "/usr/local/bin:/usr/bin:/bin"
OUTPUT_CAP = 1 << 20  # bytes of stdout and stderr kept from one run

_CLONE_NEWNS = 0x00020000
_MS_NOSUID, _MS_NODEV, _MS_NOEXEC = 2, 4, 8
_MS_REC, _MS_PRIVATE = 16384, 1 << 18
_PR_SET_CHILD_SUBREAPER = 36

_libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)


@dataclass(frozen=True)
class Limits:
    """Resource limits of one run; wall_s is enforced by the grader, the rest by the kernel."""

    wall_s: float = 60.0
    cpu_s: int = 60
    memory_bytes: int = 2 << 30
    file_bytes: int = 256 << 20
    processes: int = 64
    open_files: int = 256


@dataclass
class Result:
    """What one run did. cpu_s is user + system time of the process and its waited children."""

    argv: list[str]
    returncode: int | None
    signal: int | None
    timed_out: bool
    wall_s: float
    cpu_s: float
    max_rss_kb: int
    stdout: str
    stderr: str

    @property
    def ok(self) -> bool:
        return self.returncode == 0 and not self.timed_out

    def describe(self) -> str:
        """A few words on how the run ended: 'exit status 1', 'killed by SIGSEGV', ..."""
        if self.timed_out:
            return f"timed out after {self.wall_s:.1f} s"
        if self.signal is not None:
            if self.signal == signal.SIGXCPU:
                return "ran out of CPU time (SIGXCPU)"
            return f"killed by {signal.Signals(self.signal).name}"
        return f"exit status {self.returncode}"


@dataclass(frozen=True)
class Identity:
    """The user sandboxed processes run as; dedicated is False for the grader's own user."""

    name: str
    uid: int
    gid: int
    dedicated: bool


def _ensure_user(name: str) -> pwd.struct_passwd:
    try:
        return pwd.getpwnam(name)
    except KeyError:
        pass
    subprocess.run(["useradd", "--system", "--user-group", "--no-create-home",
                    "--home-dir", "/nonexistent", "--shell", "/usr/sbin/nologin", name],
                   check=True, capture_output=True)
    return pwd.getpwnam(name)


def user_tasks(uid: int) -> int:
    """Number of tasks (threads count, as RLIMIT_NPROC counts them) owned by uid."""
    count = 0
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            if os.stat(f"/proc/{entry}").st_uid == uid:
                count += len(os.listdir(f"/proc/{entry}/task"))
        except OSError:
            continue
    return count


def _lock_dir() -> Path:
    path = Path(tempfile.gettempdir()) / "sphere-grader-locks"
    path.mkdir(mode=0o700, exist_ok=True)
    return path


PRIVATE_TMP = (b"/tmp", b"/var/tmp", b"/dev/shm")  # world-writable: a fresh tmpfs each run
_MS_BIND = 4096


def _mount(source: bytes, target: bytes, kind: bytes | None, flags: int,
           options: bytes | None) -> None:
    if _libc.mount(source, target, kind, flags, options) != 0:
        raise OSError(ctypes.get_errno(), f"mount {source!r} on {target!r}")


def _enter_namespace(hidden: Sequence[bytes], keep: bytes | None) -> None:
    """In the child: a private mount namespace.

    An empty mode-000 tmpfs covers each hidden folder; /tmp, /var/tmp and /dev/shm become
    fresh empty tmpfs (gone when the run ends), with `keep` (the sandbox folder, under /tmp)
    bound back at its place.
    """
    if _libc.unshare(_CLONE_NEWNS) != 0:
        raise OSError(ctypes.get_errno(), "unshare(CLONE_NEWNS)")
    _mount(b"none", b"/", None, _MS_REC | _MS_PRIVATE, None)
    kept = os.open(keep, os.O_PATH | os.O_DIRECTORY) if keep else None
    for path in hidden:
        _mount(b"tmpfs", path, b"tmpfs", _MS_NOSUID | _MS_NODEV | _MS_NOEXEC,
               b"size=4k,mode=000")
    for path in PRIVATE_TMP:
        if os.path.isdir(path):
            _mount(b"tmpfs", path, b"tmpfs", _MS_NOSUID | _MS_NODEV,
                   b"size=512m,mode=1777")
    if keep and kept is not None:
        os.makedirs(keep, mode=0o711, exist_ok=True)
        _mount(f"/proc/self/fd/{kept}".encode(), keep, None, _MS_BIND | _MS_REC, None)
        os.close(kept)


@dataclass
class Sandbox:
    """Runs commands under one identity with the limits and hiding described above."""

    identity: Identity
    base: Path
    hidden: list[Path] = field(default_factory=list)
    namespace: bool = False
    cpu: int | None = None
    notes: list[str] = field(default_factory=list)

    def describe(self) -> dict[str, object]:
        return {"user": self.identity.name, "uid": self.identity.uid,
                "dedicated_user": self.identity.dedicated, "mount_namespace": self.namespace,
                "hidden": [str(p) for p in self.hidden], "cpu": self.cpu,
                "private_tmp": self.namespace, "base": str(self.base),
                "notes": list(self.notes)}

    def own(self, path: Path, mode: int = 0o700) -> Path:
        """Make path (a folder, created if missing) belong to the sandbox user."""
        path.mkdir(parents=True, exist_ok=True)
        if self.identity.dedicated:
            os.chown(path, self.identity.uid, self.identity.gid)
        os.chmod(path, mode)
        return path

    def own_tree(self, path: Path) -> None:
        """Give a copied tree to the sandbox user (folders 0700, files 0600 or 0700)."""
        for folder, dirs, files in os.walk(path):
            for name in dirs + files:
                target = os.path.join(folder, name)
                if os.path.islink(target):
                    os.unlink(target)
                    continue
                if self.identity.dedicated:
                    os.chown(target, self.identity.uid, self.identity.gid)
        if self.identity.dedicated:
            os.chown(path, self.identity.uid, self.identity.gid)
        os.chmod(path, 0o700)

    def _preexec(self, limits: Limits, nproc: int) -> Callable[[], None]:
        hidden = [os.fsencode(p) for p in self.hidden]
        keep = os.fsencode(self.base)
        identity = self.identity
        cpu = self.cpu
        namespace = self.namespace

        def child() -> None:
            if namespace:
                _enter_namespace(hidden, keep)
            if cpu is not None:
                os.sched_setaffinity(0, {cpu})
            resource.setrlimit(resource.RLIMIT_CPU, (limits.cpu_s, limits.cpu_s + 1))
            resource.setrlimit(resource.RLIMIT_AS, (limits.memory_bytes, limits.memory_bytes))
            resource.setrlimit(resource.RLIMIT_FSIZE, (limits.file_bytes, limits.file_bytes))
            resource.setrlimit(resource.RLIMIT_NOFILE, (limits.open_files, limits.open_files))
            resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
            resource.setrlimit(resource.RLIMIT_NPROC, (nproc, nproc))
            os.umask(0o077)
            if identity.dedicated:
                os.setgroups([])
                os.setgid(identity.gid)
                os.setuid(identity.uid)

        return child

    def run(self, argv: Sequence[str], cwd: Path, limits: Limits,
            output_cap: int = OUTPUT_CAP) -> Result:
        """Run argv in cwd and wait for it, at most limits.wall_s seconds."""
        self.kill_leftovers()
        env = {"PATH": SAFE_PATH}
        nproc = limits.processes
        if not self.identity.dedicated:
            nproc += user_tasks(self.identity.uid)
        with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
            start = time.perf_counter()
            proc = subprocess.Popen(list(argv), cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                                    stdout=out, stderr=err, start_new_session=True,
                                    preexec_fn=self._preexec(limits, nproc))
            waited: list[tuple[float, int, resource.struct_rusage]] = []

            def wait() -> None:
                _, status, usage = os.wait4(proc.pid, 0)
                waited.append((time.perf_counter(), status, usage))

            waiter = threading.Thread(target=wait, daemon=True)
            waiter.start()
            waiter.join(limits.wall_s)
            timed_out = waiter.is_alive()
            if timed_out:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                waiter.join()
            proc.returncode = 0  # reaped above; keeps Popen from waiting again
            self.kill_leftovers()
            end, status, usage = waited[0]
            wall = end - start
            out.seek(0)
            err.seek(0)
            stdout = out.read(output_cap).decode("utf-8", "replace")
            stderr = err.read(output_cap).decode("utf-8", "replace")
        code = os.waitstatus_to_exitcode(status)
        return Result(
            argv=list(argv), returncode=code if code >= 0 else None,
            signal=-code if code < 0 else None, timed_out=timed_out, wall_s=wall,
            cpu_s=usage.ru_utime + usage.ru_stime, max_rss_kb=int(usage.ru_maxrss),
            stdout=stdout, stderr=stderr)

    def kill_leftovers(self) -> None:
        """Kill every process of the dedicated user (a no-op for the grader's own user)."""
        if not self.identity.dedicated:
            _reap()
            return
        uid, gid = self.identity.uid, self.identity.gid

        def become() -> None:
            os.setgroups([])
            os.setgid(gid)
            os.setuid(uid)

        for _ in range(50):
            _reap()
            if user_tasks(uid) == 0:
                return
            subprocess.run(["kill", "-KILL", "-1"], preexec_fn=become,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
            time.sleep(0.02)
        _reap()


def _reap() -> None:
    """Collect orphans that were re-parented to the grader (it is a child subreaper)."""
    while True:
        try:
            pid, _ = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return


def _pick_cpu() -> int | None:
    try:
        cpus = sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return None
    return cpus[-1] if cpus else None


def _namespace_works(hidden: list[Path], base: Path) -> bool:
    encoded = [os.fsencode(p) for p in hidden]
    keep = os.fsencode(base)
    try:
        subprocess.run(["ls", os.fsdecode(keep)], preexec_fn=lambda: _enter_namespace(
            encoded, keep), check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except (subprocess.SubprocessError, OSError):
        return False
    return True


def _lock_pool_user() -> tuple[TextIO, int]:
    """Hold the lock of the first free user of the pool; wait for the first when all are busy."""
    for index, name in enumerate(USER_POOL):
        handle = open(_lock_dir() / f"{name}.lock", "a+")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return handle, index
        except BlockingIOError:
            handle.close()
    handle = open(_lock_dir() / f"{USER_POOL[0]}.lock", "a+")
    fcntl.flock(handle, fcntl.LOCK_EX)
    return handle, 0


@contextlib.contextmanager
def acquire(hidden: Sequence[Path] = (), pin: bool = True) -> Iterator[Sandbox]:
    """A Sandbox for the duration of the block, holding one user of the pool exclusively.

    hidden: folders the sandboxed processes must not see (skipped when missing). pin: run on
    one CPU. As root, the user is one of USER_POOL (created when missing; a spare uid
    without a passwd entry when useradd fails); never root itself.
    """
    _libc.prctl(_PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)
    notes: list[str] = []
    tmp = Path(tempfile.gettempdir()).resolve()
    existing = [Path(p).resolve() for p in hidden if Path(p).is_dir()]
    existing = [p for p in existing if p != tmp and p not in tmp.parents]
    lock_file = None
    identity: Identity | None = None
    if os.geteuid() == 0:
        lock_file, index = _lock_pool_user()
        name = USER_POOL[index]
        try:
            entry = _ensure_user(name)
            identity = Identity(name, entry.pw_uid, entry.pw_gid, True)
        except (subprocess.CalledProcessError, FileNotFoundError, KeyError) as error:
            uid = SPARE_UID + index  # never root: a uid of its own, without a passwd entry
            identity = Identity(f"uid{uid}", uid, uid, True)
            notes.append(f"cannot create user {name} ({error}); running as uid {uid}")
    else:
        notes.append("not root: submissions run as the grader's own user, without a "
                     "separate identity (fine for your own code, not for others')")
    if identity is None:
        entry = pwd.getpwuid(os.getuid())
        identity = Identity(entry.pw_name, entry.pw_uid, entry.pw_gid, False)
    base = Path(tempfile.mkdtemp(prefix=f"sphere-{identity.name}-"))
    os.chmod(base, 0o711)  # the sandbox user may pass through, not list
    namespace = os.geteuid() == 0 and _namespace_works(existing, base)
    if not namespace:
        notes.append("no mount namespace: hidden folders are protected by permissions "
                     "only, and /tmp is shared")
    box = Sandbox(identity, base, existing, namespace, _pick_cpu() if pin else None, notes)
    try:
        box.kill_leftovers()
        yield box
    finally:
        with contextlib.suppress(Exception):
            box.kill_leftovers()
        shutil.rmtree(base, ignore_errors=True)
        if lock_file is not None:
            lock_file.close()


def private_dir(path: Path) -> Path:
    """Create path as a folder only its owner (the grader) can enter: 0700."""
    path.mkdir(parents=True, exist_ok=True)
    os.chmod(path, 0o700)
    return path


if __name__ == "__main__":  # a quick look at what this machine offers
    with acquire() as sandbox:
        print(sandbox.describe(), file=sys.stderr)
