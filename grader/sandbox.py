"""Run untrusted programs (a submission's build, tests and renderer) so they cannot hurt.

Every run gets a workspace of its own, made fresh from trusted inputs, and gives back only the
files the grader asks for. The process runs
- as an unprivileged user from a small pool (`sphere-grader`, `sphere-grader2`, ...; created
  with useradd when missing) when the grader runs as root; otherwise as the grader's own user,
  and the report says it was not sandboxed;
- where the kernel allows (root with CAP_SYS_ADMIN), in new mount, PID, network, IPC and UTS
  namespaces, inside a root file system of its own: /usr, /etc (read-only) and the /bin, /lib
  links, a /dev of six devices, a fresh /proc that shows only the run's own processes, and a
  /tmp that is a fresh tmpfs capped in bytes and files (the workspace: /tmp/work, with the
  trusted programs read-only in /tmp/bin). Nothing else of the machine is visible, and
  everything the run wrote is gone when it ends;
- without those namespaces (Gradescope's Docker), in a fresh folder on disk that root made:
  files are protected by their permissions only, and after each run the grader removes what
  the user left in the world-writable folders and its System V IPC objects;
- with resource limits: RLIMIT_CPU, RLIMIT_AS, RLIMIT_FSIZE, RLIMIT_NPROC (per user, so a fork
  bomb stops at the limit), RLIMIT_NOFILE, no core files; with PATH as its only environment
  variable; on the CPUs no timing phase holds (or on the timing phase's own); in a session of
  its own, whose processes (and every other process of the sandbox user) are killed when the
  run ends;
- for a render (Limits.new_processes False), under a seccomp filter (libseccomp) installed
  before its exec, which no process can remove: fork, vfork and clone without CLONE_THREAD
  fail with EPERM, clone3 with ENOSYS (so that the C library falls back to clone, where
  the flags can be read), and every execve or execveat asks the helper, which lets the
  run's own first `execs` through and refuses the rest. Threads are possible up to
  RLIMIT_NPROC (1: none, in every lab but the threaded one); new processes never are.
A trusted helper process (root, forked from the grader) sets the workspace up, waits for the
program, measures it (wait4 of the program alone) and, once no process of the sandbox user is
left, reads the requested files with openat and O_NOFOLLOW from the workspace's directory
descriptor (regular files owned by the sandbox user only) and hands them over. The grader
itself never opens a path inside a folder the sandbox user could write.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import fcntl
import os
import pwd
import random
import resource  # loaded before any child runs: os.wait4 needs it, and a child cannot
# import anything once its root has changed
import select
import shutil
import signal
import socket
import stat
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

# The pool: four users, or one per CPU on a larger machine (a parallel batch holds one per job)
USER_POOL = tuple(f"sphere-grader{'' if i == 1 else i}"
                  for i in range(1, max(4, os.cpu_count() or 1) + 1))
SPARE_UID = 1_900_000_000  # the pool's fallback uids when useradd is impossible
SAFE_PATH = "/usr/local/bin:/usr/bin:/bin"
OUTPUT_CAP = 1 << 20  # bytes of stdout and stderr kept from one run
LOCK_DIR = Path("/run/sphere-grader")  # root's locks: not in a world-writable folder
NO_NAMESPACE = "SPHERE_GRADER_NO_NAMESPACE"  # "1": run as where namespaces are refused
# World-writable folders: without a mount namespace a run could keep state in them, so what
# the sandbox user left there is removed after every run.
SHARED_WRITABLE = ("/tmp", "/var/tmp", "/dev/shm", "/run/lock", "/dev/mqueue")

_CLONE_NEWNS, _CLONE_NEWUTS, _CLONE_NEWIPC = 0x00020000, 0x04000000, 0x08000000
_CLONE_NEWPID, _CLONE_NEWNET = 0x20000000, 0x40000000
NAMESPACES = {"mount": _CLONE_NEWNS, "pid": _CLONE_NEWPID, "network": _CLONE_NEWNET,
              "ipc": _CLONE_NEWIPC, "uts": _CLONE_NEWUTS}
_MS_RDONLY, _MS_NOSUID, _MS_NODEV, _MS_NOEXEC = 1, 2, 4, 8
_MS_REMOUNT, _MS_BIND, _MS_REC, _MS_PRIVATE = 32, 4096, 16384, 1 << 18
_MNT_DETACH = 2
_SYS_PIVOT_ROOT = 155  # x86-64
_PR_SET_PDEATHSIG, _PR_SET_CHILD_SUBREAPER = 1, 36
_DEVICES = (b"null", b"zero", b"full", b"random", b"urandom", b"tty")
_RECORD = struct.Struct("<iqqqq")  # wait status, utime us, stime us, maxrss kB, file count

_libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
_libc.syscall.restype = ctypes.c_long

# ---- the process policy: libseccomp, through ctypes --------------------------------------
# A render may make threads (up to RLIMIT_NPROC) but never a new process: the filter refuses
# fork, vfork and clone without CLONE_THREAD (EPERM), answers clone3 with ENOSYS (its flags
# are in memory, where a filter cannot look; the C library then falls back to clone), and
# sends every execve and execveat to the helper (user notification), which lets the run's
# own first exec (or valgrind's two) continue and refuses every later one with EPERM.
_SCMP_ACT_ALLOW, _SCMP_ACT_NOTIFY, _SCMP_ACT_ERRNO = 0x7FFF0000, 0x7FC00000, 0x00050000
_SCMP_CMP_MASKED_EQ = 7
_CLONE_THREAD = 0x00010000
_EPERM, _ENOSYS = 1, 38
_NOTIF_RECV, _NOTIF_SEND = 0xC0502100, 0xC0182101  # SECCOMP_IOCTL_NOTIF_{RECV,SEND}
_NOTIF_SIZE, _NOTIF_FLAG_CONTINUE = 80, 1
_RESPONSE = struct.Struct("<QqiI")  # struct seccomp_notif_resp: id, val, error, flags


class _ArgCmp(ctypes.Structure):
    _fields_ = [("arg", ctypes.c_uint), ("op", ctypes.c_int), ("datum_a", ctypes.c_uint64),
                ("datum_b", ctypes.c_uint64)]


def _load_seccomp() -> tuple[ctypes.CDLL | None, dict[str, int]]:
    """libseccomp and the numbers of the system calls the policy names (empty without it)."""
    try:
        lib = ctypes.CDLL(ctypes.util.find_library("seccomp") or "libseccomp.so.2",
                          use_errno=True)
    except OSError:
        return None, {}
    lib.seccomp_init.restype = ctypes.c_void_p
    lib.seccomp_init.argtypes = [ctypes.c_uint32]
    lib.seccomp_rule_add_array.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.c_int,
                                           ctypes.c_uint, ctypes.POINTER(_ArgCmp)]
    lib.seccomp_load.argtypes = [ctypes.c_void_p]
    lib.seccomp_notify_fd.argtypes = [ctypes.c_void_p]
    lib.seccomp_release.argtypes = [ctypes.c_void_p]
    lib.seccomp_syscall_resolve_name.argtypes = [ctypes.c_char_p]
    numbers = {name: lib.seccomp_syscall_resolve_name(name.encode())
               for name in ("fork", "vfork", "clone", "clone3", "execve", "execveat")}
    return lib, numbers


_seccomp, _SYSCALLS = _load_seccomp()


@dataclass(frozen=True)
class Limits:
    """Resource limits of one run; wall_s is enforced by the grader, the rest by the kernel.

    disk_bytes and inodes cap the run's writable file system (the workspace tmpfs)."""

    wall_s: float = 60.0
    cpu_s: int = 60
    memory_bytes: int = 2 << 30
    file_bytes: int = 256 << 20
    processes: int = 64
    open_files: int = 256
    disk_bytes: int = 512 << 20
    inodes: int = 8192
    new_processes: bool = True  # False: the process policy (threads only, `execs` execs)
    execs: int = 1  # execs the run itself makes (valgrind: its launcher and its tool)


@dataclass
class Workspace:
    """What one run starts with, and what it gives back.

    The run's current folder is `work/`; `programs` are trusted executables shown read-only as
    `../bin/NAME`. `files` are written into work/ and `trusted` (files or folders of the
    grader's pristine copy) shown there, all root-owned and read-only. `writable` are the
    folders under work/ that belong to the sandbox user ("." is work/ itself). `collect` are
    the files under work/ the grader gets back (regular files only, at most collect_bytes).
    """

    files: dict[str, bytes] = field(default_factory=dict)
    trusted: dict[str, Path] = field(default_factory=dict)
    programs: dict[str, Path] = field(default_factory=dict)
    writable: tuple[str, ...] = (".",)
    collect: tuple[str, ...] = ()
    collect_bytes: int = 64 << 20


@dataclass
class Result:
    """What one run did. cpu_s is user + system time of the program and its waited children."""

    argv: list[str]
    returncode: int | None
    signal: int | None
    timed_out: bool
    wall_s: float
    cpu_s: float
    max_rss_kb: int
    stdout: str
    stderr: str
    files: dict[str, bytes] = field(default_factory=dict)
    missing: dict[str, str] = field(default_factory=dict)  # collected file -> why it is not
    error: str = ""  # the sandbox itself failed (no status from the helper)

    @property
    def ok(self) -> bool:
        return self.returncode == 0 and not self.timed_out

    def describe(self) -> str:
        """A few words on how the run ended: 'exit status 1', 'killed by SIGSEGV', ..."""
        if self.timed_out:
            return f"timed out after {self.wall_s:.1f} s"
        if self.error:
            return f"could not be run: {self.error}"
        if self.signal is not None:
            if self.signal == signal.SIGXCPU:
                return "ran out of CPU time (SIGXCPU)"
            try:
                return f"killed by {signal.Signals(self.signal).name}"
            except ValueError:
                return f"killed by signal {self.signal}"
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


# ---- locks -------------------------------------------------------------------------------

def private_lock_dir() -> Path:
    """The folder of the grader's lock files: /run/sphere-grader as root, else a folder of
    the user's own under the temporary folder. Refused unless it is a real folder of the
    grader's user that nobody else can write (a planted link or folder is not used)."""
    fallback = Path(tempfile.gettempdir()) / f"sphere-grader-{os.geteuid()}"
    path = LOCK_DIR if os.geteuid() == 0 else fallback
    try:
        with contextlib.suppress(FileExistsError):
            os.mkdir(path, 0o700)
    except OSError:  # no /run here (a bare container): root's own folder in /tmp then
        path = fallback
        with contextlib.suppress(FileExistsError):
            os.mkdir(path, 0o700)
    info = os.lstat(path)
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.geteuid() or info.st_mode & 0o022:
        raise PermissionError(f"{path}: not a folder of uid {os.geteuid()} that only it can "
                              "write; refusing to keep locks there")
    return path


def _legacy_lock(name: str) -> TextIO | None:
    """Graders of earlier versions lock the pool in /tmp/sphere-grader-locks; while one may
    still run on this machine the same lock is held too, where it is a root-owned 0700 folder
    (so that no sandbox user could have planted it)."""
    folder = Path("/tmp/sphere-grader-locks")  # where they keep it, whatever our TMPDIR
    try:
        info = os.lstat(folder)
    except FileNotFoundError:
        return None
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != 0 or info.st_mode & 0o077:
        return None
    try:
        fd = os.open(folder / f"{name}.lock", os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o600)
    except OSError:
        return None
    return os.fdopen(fd, "r+")


def open_lock(path: Path) -> TextIO:
    """A lock file, opened without following a link and without changing its mode."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
    return os.fdopen(fd, "r+")


def core_lock_dir() -> Path:
    """The folder of the per-core timing locks ($SPHERE_GRADER_CORE_LOCKS chooses another)."""
    return Path(os.environ.get("SPHERE_GRADER_CORE_LOCKS", "") or private_lock_dir())


def core_lock_path(cpu: int) -> Path:
    """The lock a timing phase holds on a CPU it runs on (measure.cores())."""
    return core_lock_dir() / f"core{cpu}.lock"


def held_cpus(cpus: Sequence[int]) -> set[int]:
    """Those of cpus whose core lock a timing phase holds now (a glance: it may change)."""
    held = set()
    for cpu in cpus:
        try:
            handle = open_lock(core_lock_path(cpu))
        except OSError:
            continue
        with handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                held.add(cpu)
    return held


def _lock_pool_user(poll_s: float = 0.2) -> tuple[list[TextIO], int]:
    """Hold the lock of the first free user of the pool; when all are busy, wait until one
    is free (any one: a grader waiting for a given user while another is free would wait for
    nothing, and two phases of one tool, one holding a user while it waits for the other,
    would wait for ever)."""
    folder = private_lock_dir()
    while True:
        for index, name in enumerate(USER_POOL):
            handle = open_lock(folder / f"{name}.lock")
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.close()
                continue
            legacy = _legacy_lock(name)
            if legacy is not None:
                try:
                    fcntl.flock(legacy, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    legacy.close()
                    handle.close()
                    continue
            return [h for h in (handle, legacy) if h is not None], index
        time.sleep(poll_s * (0.5 + random.random()))


# ---- the child side: everything below runs in the forked helper, before exec --------------
# It may not import anything (after pivot_root the Python library is out of sight) and uses
# only os, ctypes and data prepared by the grader.

def _check(ret: int, what: str) -> None:
    if ret != 0:
        raise OSError(ctypes.get_errno(), what)


def _mount(source: bytes | None, target: bytes, kind: bytes | None, flags: int,
           options: bytes | None = None) -> None:
    _check(_libc.mount(source, target, kind, flags, options), f"mount {target!r}")


def _bind(source: bytes, target: bytes, exec_ok: bool) -> None:
    """A read-only bind of source (a file or a folder) on target."""
    _mount(source, target, None, _MS_BIND | _MS_REC)
    flags = _MS_BIND | _MS_REMOUNT | _MS_RDONLY | _MS_NOSUID | _MS_NODEV
    _mount(None, target, None, flags | (0 if exec_ok else _MS_NOEXEC))


@dataclass
class _Plan:
    """Everything the helper needs, prepared (as bytes) by the grader before the fork."""

    namespaces: int
    newroot: bytes            # namespace: the empty folder that becomes the run's root
    root: bytes               # the workspace as the grader made it (no namespace)
    hidden: list[bytes]       # folders to cover inside the bound system folders
    system: list[tuple[bytes, bytes | None]]  # (name, link target) of / entries shown
    files: list[tuple[bytes, bytes, int]]   # (path under work, data, mode)
    trusted: list[tuple[bytes, bytes, bool]]  # (path under work, source, is folder)
    programs: list[tuple[bytes, bytes]]     # (name under bin, source)
    folders: list[bytes]      # root-owned folders under work (parents of files)
    writable: list[bytes]     # user-owned folders under work ("." for work itself)
    collect: list[bytes]
    collect_bytes: int
    disk_bytes: int
    inodes: int
    uid: int
    gid: int
    dedicated: bool
    cpus: list[int] | None
    limits: list[tuple[int, int]]
    result_fd: int
    policy_fd: int = -1       # the process policy: the socket its listener comes back on
    execs: int = 1


def _write_file(dirfd: int, name: bytes, data: bytes, mode: int) -> None:
    fd = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, mode,
                 dir_fd=dirfd)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fchmod(fd, mode)
    finally:
        os.close(fd)


def _makedirs(dirfd: int, path: bytes, mode: int) -> None:
    parts = [p for p in path.split(b"/") if p and p != b"."]
    fd = os.dup(dirfd)
    try:
        for part in parts:
            with contextlib.suppress(FileExistsError):
                os.mkdir(part, mode, dir_fd=fd)
            nxt = os.open(part, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW, dir_fd=fd)
            os.close(fd)
            fd = nxt
    finally:
        os.close(fd)


def _copy_into(dirfd: int, name: bytes, source: bytes, mode: int) -> None:
    """Copy a trusted file (no namespace: no bind mounts) as root, read-only."""
    with open(source, "rb") as handle:
        _write_file(dirfd, name, handle.read(), mode)


def _copy_tree_into(dirfd: int, name: bytes, source: bytes) -> None:
    with contextlib.suppress(FileExistsError):
        os.mkdir(name, 0o755, dir_fd=dirfd)
    fd = os.open(name, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW, dir_fd=dirfd)
    try:
        for entry in os.scandir(source):
            if entry.is_symlink():
                continue
            if entry.is_dir():
                _copy_tree_into(fd, os.fsencode(entry.name), os.fsencode(entry.path))
            elif entry.is_file():
                exe = entry.stat().st_mode & 0o111
                _copy_into(fd, os.fsencode(entry.name), os.fsencode(entry.path),
                           0o555 if exe else 0o444)
    finally:
        os.close(fd)


def _stage(plan: _Plan, rootfd: int, use_binds: bool) -> None:
    """Build bin/ and work/ in the workspace (rootfd): root-owned, read-only inputs."""
    os.mkdir(b"bin", 0o755, dir_fd=rootfd)
    os.mkdir(b"work", 0o755, dir_fd=rootfd)
    binfd = os.open(b"bin", os.O_RDONLY | os.O_DIRECTORY, dir_fd=rootfd)
    work = os.open(b"work", os.O_RDONLY | os.O_DIRECTORY, dir_fd=rootfd)
    try:
        for name, source in plan.programs:
            if use_binds:
                _write_file(binfd, name, b"", 0o755)
            else:
                _copy_into(binfd, name, source, 0o555)
        for folder in plan.folders:
            _makedirs(work, folder, 0o755)
        for path, data, mode in plan.files:
            _write_file(work, path, data, mode)
        for path, source, is_dir in plan.trusted:
            if use_binds:
                if is_dir:
                    os.mkdir(path, 0o755, dir_fd=work)
                else:
                    _write_file(work, path, b"", 0o444)
            elif is_dir:
                _copy_tree_into(work, path, source)
            else:
                _copy_into(work, path, source, 0o444)
        for folder in plan.writable:
            if folder != b".":
                _makedirs(work, folder, 0o755)
            target = work if folder == b"." else os.open(
                folder, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW, dir_fd=work)
            try:
                os.fchmod(target, 0o700)
                if plan.dedicated:
                    os.fchown(target, plan.uid, plan.gid)
            finally:
                if target != work:
                    os.close(target)
    finally:
        os.close(binfd)
        os.close(work)


def _new_root(plan: _Plan) -> int:
    """Namespace: mount the run's root at plan.newroot, pivot into it; returns /tmp's fd."""
    top = plan.newroot
    _mount(b"tmpfs", top, b"tmpfs", _MS_NOSUID | _MS_NODEV, b"size=1m,nr_inodes=256,mode=0755")
    for name, link in plan.system:
        target = top + b"/" + name
        if link is not None:
            os.symlink(link, target)
        else:
            os.mkdir(target, 0o755)
            _bind(b"/" + name, target, True)
    for path in plan.hidden:  # a hidden folder inside a bound one: covered, empty
        _mount(b"tmpfs", top + path, b"tmpfs", _MS_NOSUID | _MS_NODEV | _MS_NOEXEC,
               b"size=4k,nr_inodes=2,mode=000")
    os.mkdir(top + b"/dev", 0o755)
    _mount(b"tmpfs", top + b"/dev", b"tmpfs", _MS_NOSUID | _MS_NOEXEC,
           b"size=64k,nr_inodes=64,mode=0755")
    devfd = os.open(top + b"/dev", os.O_RDONLY | os.O_DIRECTORY)
    try:
        for name in _DEVICES:
            if os.path.exists(b"/dev/" + name):
                _write_file(devfd, name, b"", 0o666)
                _mount(b"/dev/" + name, top + b"/dev/" + name, None, _MS_BIND)
    finally:
        os.close(devfd)
    for name, link in ((b"fd", b"/proc/self/fd"), (b"stdin", b"/proc/self/fd/0"),
                       (b"stdout", b"/proc/self/fd/1"), (b"stderr", b"/proc/self/fd/2")):
        os.symlink(link, top + b"/dev/" + name)
    os.mkdir(top + b"/dev/shm", 0o755)
    _mount(b"tmpfs", top + b"/dev/shm", b"tmpfs", _MS_NOSUID | _MS_NODEV | _MS_NOEXEC,
           b"size=16m,nr_inodes=64,mode=1777")
    os.mkdir(top + b"/proc", 0o555)
    os.mkdir(top + b"/tmp", 0o755)
    _mount(b"tmpfs", top + b"/tmp", b"tmpfs", _MS_NOSUID | _MS_NODEV | _MS_NOEXEC,
           b"size=%d,nr_inodes=%d,mode=1777" % (plan.disk_bytes, plan.inodes))
    rootfd = os.open(top + b"/tmp", os.O_RDONLY | os.O_DIRECTORY)
    _stage(plan, rootfd, True)
    for name, source in plan.programs:
        _bind(source, top + b"/tmp/bin/" + name, True)
    for path, source, _is_dir in plan.trusted:
        _bind(source, top + b"/tmp/work/" + path, False)
    os.mkdir(top + b"/.old", 0o700)
    _check(_libc.syscall(_SYS_PIVOT_ROOT, top, top + b"/.old"), "pivot_root")
    os.chdir(b"/")
    _check(_libc.umount2(b"/.old", _MNT_DETACH), "umount the old root")
    os.rmdir(b"/.old")
    _mount(None, b"/", None, _MS_BIND | _MS_REMOUNT | _MS_RDONLY | _MS_NOSUID | _MS_NODEV)
    return rootfd


def _kill_user(uid: int, gid: int) -> None:
    """Kill every process of uid (a no-namespace run may leave some), from a child as uid."""
    for _ in range(50):
        pid = os.fork()
        if pid == 0:
            try:
                os.setgroups([])
                os.setgid(gid)
                os.setuid(uid)
                os.kill(-1, signal.SIGKILL)
            finally:
                os._exit(0)
        os.waitpid(pid, 0)
        alive = False
        for entry in os.listdir(b"/proc"):
            if entry.isdigit():
                try:
                    if os.stat(b"/proc/" + entry).st_uid == uid:
                        alive = True
                        break
                except OSError:
                    pass
        if not alive:
            return


def _read_at(workfd: int, path: bytes, cap: int, uid: int | None) -> tuple[bytes | None, str]:
    """The bytes of work/path, walking from workfd without following any link."""
    parts = [p for p in path.split(b"/") if p and p != b"."]
    if not parts or b".." in parts:
        return None, "not a plain relative path"
    fd = os.dup(workfd)
    try:
        for part in parts[:-1]:
            try:
                nxt = os.open(part, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW, dir_fd=fd)
            except OSError as error:
                return None, f"{part.decode(errors='replace')}: {error.strerror}"
            os.close(fd)
            fd = nxt
        try:
            file_fd = os.open(parts[-1], os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK,
                              dir_fd=fd)
        except OSError as error:
            return None, error.strerror or "cannot open"
        try:
            info = os.fstat(file_fd)
            if not stat.S_ISREG(info.st_mode):
                return None, "not a regular file"
            if uid is not None and info.st_uid != uid:
                return None, "not written by the run"
            if info.st_nlink != 1:
                return None, "a hard link"
            if info.st_size > cap:
                return None, f"{info.st_size} bytes, more than {cap}"
            chunks = []
            left = cap + 1
            while left > 0:
                chunk = os.read(file_fd, min(left, 1 << 20))
                if not chunk:
                    break
                chunks.append(chunk)
                left -= len(chunk)
            data = b"".join(chunks)
            if len(data) > cap:
                return None, f"more than {cap} bytes"
            return data, ""
        finally:
            os.close(file_fd)
    finally:
        os.close(fd)


def _serve(listener: int, program: int, execs: int) -> None:
    """Answer the process policy's questions until the program has exited: its first `execs`
    execve/execveat calls continue (they are the sandbox's own, made before any code of the
    submission runs), every later one fails with EPERM."""
    pidfd = os.pidfd_open(program)
    poller = select.poll()
    poller.register(listener, select.POLLIN)
    poller.register(pidfd, select.POLLIN)
    granted = 0
    try:
        while True:
            events = dict(poller.poll())
            if pidfd in events:
                return
            mask = events.get(listener, 0)
            if mask & select.POLLIN:
                request = bytearray(_NOTIF_SIZE)
                try:
                    fcntl.ioctl(listener, _NOTIF_RECV, request, True)
                except OSError:  # the caller is gone (ENOENT) or a signal came
                    continue
                ident = struct.unpack_from("<Q", request)[0]
                if granted < execs:
                    granted += 1
                    reply = _RESPONSE.pack(ident, 0, 0, _NOTIF_FLAG_CONTINUE)
                else:
                    reply = _RESPONSE.pack(ident, 0, -_EPERM, 0)
                with contextlib.suppress(OSError):
                    fcntl.ioctl(listener, _NOTIF_SEND, reply)
            elif mask:  # no task uses the filter any more
                poller.unregister(listener)
    finally:
        os.close(pidfd)
        os.close(listener)


def _install_policy(channel: socket.socket) -> None:
    """In the program, before its exec: the filter, and its listener sent to the helper."""
    lib = _seccomp
    assert lib is not None
    ctx = lib.seccomp_init(_SCMP_ACT_ALLOW)
    if not ctx:
        raise OSError(ctypes.get_errno(), "seccomp_init")
    try:
        n = _SYSCALLS
        deny = _SCMP_ACT_ERRNO | _EPERM
        no_thread = (_ArgCmp * 1)(_ArgCmp(0, _SCMP_CMP_MASKED_EQ, _CLONE_THREAD, 0))
        rules = [(deny, n["fork"], None), (deny, n["vfork"], None),
                 (deny, n["clone"], no_thread), (_SCMP_ACT_ERRNO | _ENOSYS, n["clone3"], None),
                 (_SCMP_ACT_NOTIFY, n["execve"], None), (_SCMP_ACT_NOTIFY, n["execveat"], None)]
        for action, number, compare in rules:
            _check(lib.seccomp_rule_add_array(ctx, action, number, 1 if compare else 0,
                                              compare), "seccomp_rule_add")
        _check(lib.seccomp_load(ctx), "seccomp_load")
        listener = lib.seccomp_notify_fd(ctx)
        if listener < 0:
            raise OSError(-listener, "seccomp_notify_fd")
        socket.send_fds(channel, [b"n"], [listener])
    finally:
        lib.seccomp_release(ctx)
        channel.close()


def _helper(plan: _Plan, program: int, rootfd: int, channel: socket.socket | None) -> None:
    """The helper after the fork: wait for the program, measure it, hand back its files."""
    low = 3  # close the rest, Popen's error pipe among them: Popen returns at the exec
    keep = {plan.result_fd, rootfd} | ({channel.fileno()} if channel is not None else set())
    for fd in sorted(keep):
        os.closerange(low, fd)
        low = fd + 1
    os.closerange(low, 1 << 16)
    if channel is not None:  # the process policy: its listener, unless the program failed
        listener = -1
        try:
            _, fds, _, _ = socket.recv_fds(channel, 1, 1)
            listener = fds[0] if fds else -1
        except OSError:
            pass
        channel.close()
        if listener >= 0:
            _serve(listener, program, plan.execs)
    _, status, usage = os.wait4(program, 0)
    if not plan.namespaces and plan.dedicated:
        _kill_user(plan.uid, plan.gid)
    out = [_RECORD.pack(status, int(usage.ru_utime * 1e6), int(usage.ru_stime * 1e6),
                        int(usage.ru_maxrss), len(plan.collect))]
    work = os.open(b"work", os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW, dir_fd=rootfd)
    try:
        for path in plan.collect:
            data, why = _read_at(work, path, plan.collect_bytes,
                                 plan.uid if plan.dedicated else None)
            body = data if data is not None else why.encode()
            out.append(struct.pack("<iiq", len(path), 0 if data is not None else 1,
                                   len(body)) + path + body)
    finally:
        os.close(work)
    for chunk in out:
        view = memoryview(chunk)
        while view:
            view = view[os.write(plan.result_fd, view):]


def _child(plan: _Plan) -> None:
    """preexec_fn: runs in the forked child; the program execs in a grandchild."""
    rootfd = -1
    if plan.namespaces:
        _check(_libc.unshare(plan.namespaces), "unshare")
        _mount(b"none", b"/", None, _MS_REC | _MS_PRIVATE)
        rootfd = _new_root(plan)
    else:
        rootfd = os.open(plan.root, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
        _stage(plan, rootfd, False)
    channel = socket.socketpair() if plan.policy_fd >= 0 else None
    pid = os.fork()
    if pid != 0:
        try:
            if channel is not None:
                channel[1].close()
            _helper(plan, pid, rootfd, channel[0] if channel is not None else None)
        finally:
            os._exit(0)
    # the program: PID 1 of its namespace, if any
    os.close(plan.result_fd)
    if channel is not None:
        channel[0].close()
    if plan.namespaces & _CLONE_NEWPID:
        _mount(b"proc", b"/proc", b"proc", _MS_NOSUID | _MS_NODEV | _MS_NOEXEC)
    os.fchdir(rootfd)
    os.chdir(b"work")
    os.close(rootfd)
    if plan.cpus:
        os.sched_setaffinity(0, set(plan.cpus))
    for kind, value in plan.limits:
        resource.setrlimit(kind, (value, value + 1 if kind == resource.RLIMIT_CPU else value))
    os.umask(0o077)
    if plan.dedicated:
        os.setgroups([])
        os.setgid(plan.gid)
        os.setuid(plan.uid)
        _libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if channel is not None:  # last: nothing after it may fork
        _install_policy(channel[1])


# ---- the grader side ---------------------------------------------------------------------

def _system_entries() -> list[tuple[bytes, bytes | None]]:
    """The / entries a run sees: /usr and /etc bound read-only, /bin, /lib... as on the
    host (links where the host has links, bound folders otherwise)."""
    entries: list[tuple[bytes, bytes | None]] = []
    for name in ("usr", "etc", "bin", "sbin", "lib", "lib32", "lib64", "libx32"):
        path = "/" + name
        if os.path.islink(path):
            entries.append((name.encode(), os.fsencode(os.readlink(path))))
        elif os.path.isdir(path):
            entries.append((name.encode(), None))
    return entries


def _parse_result(data: bytes) -> tuple[tuple[int, float, float, int] | None,
                                        dict[str, bytes], dict[str, str]]:
    if len(data) < _RECORD.size:
        return None, {}, {}
    status, utime, stime, maxrss, count = _RECORD.unpack_from(data)
    pos = _RECORD.size
    got: dict[str, bytes] = {}
    missing: dict[str, str] = {}
    head = struct.Struct("<iiq")
    for _ in range(count):
        if pos + head.size > len(data):
            break
        length, failed, size = head.unpack_from(data, pos)
        pos += head.size
        name = data[pos:pos + length].decode()
        pos += length
        body = data[pos:pos + size]
        pos += size
        if failed:
            missing[name] = body.decode(errors="replace")
        else:
            got[name] = body
    return (status, utime / 1e6, stime / 1e6, maxrss), got, missing


@dataclass
class Sandbox:
    """Runs commands under one identity with the limits and isolation described above."""

    identity: Identity
    base: Path
    namespaces: tuple[str, ...] = ()
    hidden: list[Path] = field(default_factory=list)
    all_cpus: tuple[int, ...] = ()  # the CPUs the grader may use (empty: no affinity here)
    notes: list[str] = field(default_factory=list)
    exposed: list[str] = field(default_factory=list)  # hidden paths the user can read
    runs: int = 0
    cpus: frozenset[int] | None = None  # a timing phase's own CPUs, while it holds them
    process_policy: bool = False  # the seccomp filter works here (probed)

    def run_cpus(self) -> list[int] | None:
        """The CPUs of the next run: the timing phase's own while one holds its cores
        (pinned()), else every CPU no timing phase holds (all of them when every one is
        held), so that a build or a picture never runs on a core that is being timed."""
        if not self.all_cpus:
            return None
        if self.cpus:
            return sorted(self.cpus)
        held = held_cpus(self.all_cpus)
        return [c for c in self.all_cpus if c not in held] or list(self.all_cpus)

    @contextlib.contextmanager
    def pinned(self, cpus: Sequence[int]) -> Iterator[None]:
        """Runs (and the grader's own thread: its picture checks) on cpus for the block."""
        before = self.cpus
        self.cpus = frozenset(cpus)
        old = None
        with contextlib.suppress(AttributeError, OSError):
            old = os.sched_getaffinity(0)
            os.sched_setaffinity(0, set(cpus))
        try:
            yield
        finally:
            self.cpus = before
            if old is not None:
                with contextlib.suppress(OSError):
                    os.sched_setaffinity(0, old)

    @property
    def namespace(self) -> bool:
        return "mount" in self.namespaces

    def protections(self) -> dict[str, bool]:
        ns = set(self.namespaces)
        return {"dedicated_user": self.identity.dedicated,
                "private_root": "mount" in ns, "capped_tmpfs": "mount" in ns,
                "network_namespace": "network" in ns, "pid_namespace": "pid" in ns,
                "ipc_namespace": "ipc" in ns, "hidden_folders_unreadable": not self.exposed,
                "process_policy": self.process_policy}

    def missing(self) -> list[str]:
        """Each protection this sandbox lacks, in a sentence."""
        have = self.protections()
        why = {
            "dedicated_user": "not root: submissions run as the grader's own user (no "
                              "sandbox: they can change the grader's files)",
            "private_root": "no mount namespace: runs see the machine's files with their "
                            "permissions, and /tmp, /var/tmp, /dev/shm and /run/lock are "
                            "shared (emptied of the sandbox user's files after each run)",
            "capped_tmpfs": "no capped file system: only RLIMIT_FSIZE limits what a run "
                            "writes (per file), not the number of files",
            "network_namespace": "no network namespace: runs can reach the network",
            "pid_namespace": "no PID namespace: runs can see the machine's processes",
            "ipc_namespace": "no IPC namespace: System V IPC is shared (the sandbox user's "
                             "objects are removed after each run)",
            "hidden_folders_unreadable": "readable by submissions: " + ", ".join(
                self.exposed),
            "process_policy": "no seccomp filter (libseccomp or the kernel's user "
                              "notification missing): only RLIMIT_NPROC keeps renders from "
                              "starting processes, so where threads are allowed so is fork"}
        return [why[k] for k, ok in have.items() if not ok]

    def describe(self) -> dict[str, object]:
        return {"user": self.identity.name, "uid": self.identity.uid,
                "dedicated_user": self.identity.dedicated, "sandboxed":
                self.identity.dedicated, "namespaces": list(self.namespaces),
                "mount_namespace": self.namespace, "private_tmp": self.namespace,
                "protections": self.protections(), "missing": self.missing(),
                "hidden": [str(p) for p in self.hidden], "cpus": list(self.all_cpus),
                "base": str(self.base), "notes": list(self.notes)}

    def _limits(self, limits: Limits, nproc: int) -> list[tuple[int, int]]:
        res = resource
        return [(res.RLIMIT_CPU, limits.cpu_s), (res.RLIMIT_AS, limits.memory_bytes),
                (res.RLIMIT_FSIZE, limits.file_bytes), (res.RLIMIT_NOFILE, limits.open_files),
                (res.RLIMIT_CORE, 0), (res.RLIMIT_NPROC, nproc)]

    def _plan(self, ws: Workspace, limits: Limits, nproc: int, root: Path | None,
              result_fd: int) -> _Plan:
        enc = os.fsencode
        folders: set[bytes] = set()
        for path in [*ws.files, *ws.trusted]:
            parent = os.path.dirname(path)
            if parent:
                folders.add(enc(parent))
        hidden = []
        if self.namespaces:
            shown = [b"/" + name for name, link in _system_entries() if link is None]
            for path in self.hidden:
                p = enc(path)
                if any(p == s or p.startswith(s + b"/") for s in shown):
                    hidden.append(p)
        return _Plan(
            namespaces=sum(NAMESPACES[n] for n in self.namespaces),
            newroot=enc(self.base), root=enc(root) if root else b"", hidden=hidden,
            system=_system_entries(),
            files=[(enc(k), v, 0o444) for k, v in ws.files.items()],
            trusted=[(enc(k), enc(v), v.is_dir()) for k, v in ws.trusted.items()],
            programs=[(enc(k), enc(v)) for k, v in ws.programs.items()],
            folders=sorted(folders), writable=[enc(w) for w in ws.writable],
            collect=[enc(c) for c in ws.collect], collect_bytes=ws.collect_bytes,
            disk_bytes=limits.disk_bytes, inodes=limits.inodes, uid=self.identity.uid,
            gid=self.identity.gid, dedicated=self.identity.dedicated, cpus=self.run_cpus(),
            limits=self._limits(limits, nproc), result_fd=result_fd,
            policy_fd=0 if not limits.new_processes and self.process_policy else -1,
            execs=limits.execs)

    def run(self, argv: Sequence[str], limits: Limits, ws: Workspace | None = None,
            output_cap: int = OUTPUT_CAP) -> Result:
        """Run argv in a fresh workspace and wait for it, at most limits.wall_s seconds.

        argv runs in work/; the workspace's programs are ../bin/NAME."""
        ws = ws or Workspace()
        self.kill_leftovers()
        self.runs += 1
        env = {"PATH": SAFE_PATH}
        nproc = limits.processes
        if not self.identity.dedicated:
            nproc += user_tasks(self.identity.uid)
        executable = None  # the policy lets one exec through: no search along PATH
        if not limits.new_processes and self.process_policy and "/" not in argv[0]:
            executable = shutil.which(argv[0], path=SAFE_PATH) or argv[0]
        root = None
        if not self.namespaces:
            root = Path(tempfile.mkdtemp(prefix="ws-", dir=self.base))
            os.chmod(root, 0o711)
        try:
            with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err, \
                    tempfile.TemporaryFile() as res:
                plan = self._plan(ws, limits, nproc, root, res.fileno())
                start = time.perf_counter()
                proc = subprocess.Popen(list(argv), executable=executable, cwd="/", env=env,
                                        stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                                        start_new_session=True, pass_fds=(res.fileno(),),
                                        preexec_fn=lambda: _child(plan))
                waited: list[tuple[float, int, object]] = []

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
                end, _, helper_usage = waited[0]
                out.seek(0)
                err.seek(0)
                res.seek(0)
                stdout = out.read(output_cap).decode("utf-8", "replace")
                stderr = err.read(output_cap).decode("utf-8", "replace")
                record, got, missing = _parse_result(res.read())
        finally:
            if root is not None:
                self.kill_leftovers()
                shutil.rmtree(root, ignore_errors=True)
            if not self.namespaces and self.identity.dedicated:
                self.scrub()
        wall = end - start
        error = ""
        if record is None:
            usage = helper_usage
            cpu = usage.ru_utime + usage.ru_stime  # type: ignore[attr-defined]
            rss = int(usage.ru_maxrss)  # type: ignore[attr-defined]
            code, sig = None, None
            if not timed_out:
                error = "the sandbox helper gave no status"
        else:
            status, utime, stime, rss = record
            cpu = utime + stime
            exit_code = os.waitstatus_to_exitcode(status)
            code = exit_code if exit_code >= 0 else None
            sig = -exit_code if exit_code < 0 else None
        return Result(argv=list(argv), returncode=code, signal=sig, timed_out=timed_out,
                      wall_s=wall, cpu_s=cpu, max_rss_kb=rss, stdout=stdout, stderr=stderr,
                      files=got, missing=missing, error=error)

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

    def scrub(self) -> None:
        """Without a mount namespace: remove what the sandbox user left in the world-writable
        folders and its System V IPC objects, so that no run can keep state for the next.
        Walks from directory descriptors, never following a link."""
        uid = self.identity.uid
        for folder in dict.fromkeys([*SHARED_WRITABLE, tempfile.gettempdir()]):
            try:
                fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
            except OSError:
                continue
            try:
                for entry in os.scandir(fd):
                    try:
                        info = os.stat(entry.name, dir_fd=fd, follow_symlinks=False)
                    except OSError:
                        continue
                    if info.st_uid != uid:
                        continue
                    if stat.S_ISDIR(info.st_mode):
                        shutil.rmtree(entry.name, dir_fd=fd, ignore_errors=True)
                    else:
                        with contextlib.suppress(OSError):
                            os.unlink(entry.name, dir_fd=fd)
            finally:
                os.close(fd)
        if ipc_objects(uid):  # removed by their owner: root may lack CAP_SYS_ADMIN here
            gid = self.identity.gid

            def become() -> None:
                os.setgroups([])
                os.setgid(gid)
                os.setuid(uid)

            subprocess.run(["ipcrm", "--all"], preexec_fn=become, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, check=False)


def ipc_objects(uid: int) -> int:
    """How many System V shared memory segments, semaphore sets and message queues uid has."""
    count = 0
    for kind in ("shm", "sem", "msg"):
        try:
            lines = Path(f"/proc/sysvipc/{kind}").read_text().splitlines()
        except OSError:
            continue
        if not lines:
            continue
        head = lines[0].split()
        if "uid" not in head:
            continue
        column = head.index("uid")
        count += sum(1 for line in lines[1:]
                     if len(line.split()) > column and line.split()[column] == str(uid))
    return count


def _reap() -> None:
    """Collect orphans that were re-parented to the grader (it is a child subreaper)."""
    while True:
        try:
            pid, _ = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return


def _allowed_cpus() -> tuple[int, ...]:
    try:
        return tuple(sorted(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return ()


def _probe_policy(box: Sandbox) -> bool:
    """Whether the process policy's filter can be installed here (libseccomp, and a kernel
    with seccomp's user notification: Linux 5.5)."""
    if _seccomp is None or any(n < 0 for n in _SYSCALLS.values()):
        return False
    box.process_policy = True
    try:
        if box.run(["true"], Limits(wall_s=20, processes=1, new_processes=False)).ok:
            return True
    except (OSError, subprocess.SubprocessError):
        pass
    box.process_policy = False
    return False


def _probe_namespaces(box: Sandbox) -> tuple[str, ...]:
    """The namespaces this machine grants: the full set, else without the network one."""
    if os.environ.get(NO_NAMESPACE, "") not in ("", "0"):
        return ()
    for names in (("mount", "pid", "network", "ipc", "uts"), ("mount", "pid", "ipc", "uts")):
        box.namespaces = names
        try:
            if box.run(["true"], Limits(wall_s=20, processes=4)).ok:
                return names
        except (OSError, subprocess.SubprocessError):
            pass
    box.namespaces = ()
    return ()


_PROBE = 'for p do if [ -r "$p" ] && [ -x "$p" ]; then echo "$p"; fi; done'


def _probe_exposed(box: Sandbox, paths: Sequence[Path]) -> list[str]:
    """The hidden folders (or their files) that a run can read."""
    if not paths:
        return []
    result = box.run(["sh", "-c", _PROBE, "sh", *[str(p) for p in paths]],
                     Limits(wall_s=20, processes=4))
    return [line for line in result.stdout.splitlines() if line]


def _remove_stale_bases(name: str) -> None:
    """Folders of an earlier grader of this pool user that did not end cleanly (we hold the
    user's lock, so nothing uses them): another submission's files could be in them."""
    tmp = tempfile.gettempdir()
    for entry in os.scandir(tmp):
        if entry.name.startswith(f"sphere-{name}-") and entry.is_dir(follow_symlinks=False):
            with contextlib.suppress(OSError):
                if entry.stat(follow_symlinks=False).st_uid == 0:
                    shutil.rmtree(entry.path, ignore_errors=True)


@contextlib.contextmanager
def acquire(hidden: Sequence[Path] = (), pin: bool = True) -> Iterator[Sandbox]:
    """A Sandbox for the duration of the block, holding one user of the pool exclusively.

    hidden: folders the sandboxed processes must not see (the checkouts, the submissions,
    the outputs): outside the run's own root anyway with namespaces; without, their
    readability is probed and reported. pin: run on the CPUs no timing phase holds. As
    root, the user is one of USER_POOL (created when missing; a spare uid without a passwd
    entry when useradd fails); never root itself.
    """
    _libc.prctl(_PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)
    notes: list[str] = []
    existing = [Path(p).resolve() for p in hidden if Path(p).exists()]
    locks: list[TextIO] = []
    identity: Identity | None = None
    index = 0
    if os.geteuid() == 0:
        locks, index = _lock_pool_user()
        name = USER_POOL[index]
        try:
            entry = _ensure_user(name)
            identity = Identity(name, entry.pw_uid, entry.pw_gid, True)
        except (subprocess.CalledProcessError, FileNotFoundError, KeyError) as error:
            uid = SPARE_UID + index  # never root: a uid of its own, without a passwd entry
            identity = Identity(f"uid{uid}", uid, uid, True)
            notes.append(f"cannot create user {name} ({error}); running as uid {uid}")
        _remove_stale_bases(identity.name)
    if identity is None:
        entry = pwd.getpwuid(os.getuid())
        identity = Identity(entry.pw_name, entry.pw_uid, entry.pw_gid, False)
    base = Path(tempfile.mkdtemp(prefix=f"sphere-{identity.name}-"))
    os.chmod(base, 0o711)  # without namespaces the sandbox user passes through, not lists
    box = Sandbox(identity, base, (), existing, _allowed_cpus() if pin else (), notes)
    try:
        box.kill_leftovers()
        if os.geteuid() == 0:
            box.namespaces = _probe_namespaces(box)
        box.process_policy = _probe_policy(box)
        if identity.dedicated:
            box.exposed = _probe_exposed(box, existing)
        box.notes.extend(box.missing())
        yield box
    finally:
        with contextlib.suppress(Exception):
            box.kill_leftovers()
        shutil.rmtree(base, ignore_errors=True)
        for handle in locks:
            handle.close()


def private_dir(path: Path) -> Path:
    """Create path as a folder only its owner (the grader) can enter: 0700."""
    path.mkdir(parents=True, exist_ok=True)
    os.chmod(path, 0o700)
    return path


if __name__ == "__main__":  # a quick look at what this machine offers
    with acquire() as sandbox:
        print(sandbox.describe(), file=sys.stderr)
