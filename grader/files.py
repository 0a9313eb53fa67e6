"""File operations on folders that untrusted code can write to.

A sandboxed process may leave a symbolic link where the grader expects its output, hoping that
the grader (perhaps root) reads or writes through it. These helpers never follow a link in the
last component, accept regular files only, and cap what they read.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
from pathlib import Path

MAX_READ = 64 << 20


def read_untrusted(path: Path, max_bytes: int = MAX_READ) -> bytes:
    """The bytes of a regular file (not a link) of at most max_bytes; OSError otherwise."""
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise OSError(f"{path}: not a regular file")
        if info.st_size > max_bytes:
            raise OSError(f"{path}: {info.st_size} bytes, more than {max_bytes}")
        chunks = []
        while True:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                break
            chunks.append(chunk)
        return b"".join(chunks)
    finally:
        os.close(fd)


def write_fresh(path: Path, data: bytes, mode: int = 0o644) -> None:
    """Replace whatever is at path (a link, a file) by a new regular file holding data."""
    try:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
    except FileNotFoundError:
        pass
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, mode)
    with os.fdopen(fd, "wb") as handle:
        handle.write(data)


def copy_tree(src: Path, dst: Path, suffixes: tuple[str, ...] | None = None) -> None:
    """Copy the regular files of a trusted tree (no links), optionally only some suffixes."""
    for folder, dirs, files in os.walk(src):
        dirs[:] = [d for d in dirs if d not in ("__pycache__", ".pytest_cache")]
        rel = Path(folder).relative_to(src)
        for name in files:
            source = Path(folder) / name
            if source.is_symlink() or (suffixes and source.suffix not in suffixes):
                continue
            target = dst / rel / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)


def digest_files(paths: list[Path], extra: str = "") -> str:
    """SHA-256 over the names and contents of files (sorted), plus a string."""
    h = hashlib.sha256(extra.encode())
    for path in sorted(paths):
        h.update(str(path.name).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def remove_tree(path: Path) -> None:
    """Delete a sandbox folder, whatever its owner and modes left inside."""
    if not path.exists():
        return

    def retry(func, name, _exc):  # type: ignore[no-untyped-def]
        os.chmod(os.path.dirname(name), 0o700)
        func(name)

    shutil.rmtree(path, onerror=retry)
