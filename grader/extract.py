"""Read one submission (a folder, .zip, .tar.gz or .tgz) into memory, safely.

Nothing of an archive is written to disk here: entries are read into memory under limits on
their number and size, and an entry with an absolute path, a `..` component, a link or a
device makes the submission INVALID. Of what remains only the *.c and *.h files of the lab
folder are kept: `labs/labN/` where the submission has one, else the shallowest folder with
C files. A file named like a file of common/ is ignored (it would shadow it), and so is
everything else (a Makefile, common/, tests/): the grader builds with its own copies.
"""

from __future__ import annotations

import hashlib
import os
import stat
import tarfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

MAX_FILES = 2000
MAX_TOTAL = 32 << 20  # bytes, all entries together
MAX_FILE = 4 << 20
MAX_SOURCES = 64
ARCHIVE_SUFFIXES = (".tar.gz", ".tgz", ".zip", ".tar")


@dataclass
class Submission:
    name: str
    sources: dict[str, bytes] = field(default_factory=dict)
    ignored: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    folder: str = ""
    digest: str = ""


class Unsafe(Exception):
    pass


def submission_name(entry: Path) -> str:
    name = entry.name
    for suffix in ARCHIVE_SUFFIXES:
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name


def is_submission(entry: Path) -> bool:
    if entry.name.startswith("."):
        return False
    return (entry.is_dir() and not entry.is_symlink()) or (
        entry.is_file() and entry.name.endswith(ARCHIVE_SUFFIXES))


def _safe_name(name: str) -> str:
    path = PurePosixPath(name.replace("\\", "/"))
    if path.is_absolute() or name.startswith("/"):
        raise Unsafe(f"absolute path {name!r}")
    if any(part == ".." for part in path.parts):
        raise Unsafe(f"path {name!r} leaves the submission")
    return str(path)


class _Budget:
    def __init__(self) -> None:
        self.files = 0
        self.total = 0

    def take(self, name: str, size: int) -> None:
        self.files += 1
        self.total += size
        if self.files > MAX_FILES:
            raise Unsafe(f"more than {MAX_FILES} files")
        if size > MAX_FILE:
            raise Unsafe(f"{name}: {size} bytes, more than {MAX_FILE}")
        if self.total > MAX_TOTAL:
            raise Unsafe(f"more than {MAX_TOTAL} bytes in all")


def _read_folder(root: Path) -> dict[str, bytes]:
    entries: dict[str, bytes] = {}
    budget = _Budget()
    for folder, dirs, names in os.walk(root, followlinks=False):
        for name in dirs + names:
            full = Path(folder) / name
            info = full.lstat()
            rel = str(full.relative_to(root))
            if stat.S_ISLNK(info.st_mode):
                raise Unsafe(f"{rel} is a symbolic link")
            if stat.S_ISDIR(info.st_mode):
                continue
            if not stat.S_ISREG(info.st_mode):
                raise Unsafe(f"{rel} is not a regular file")
            budget.take(rel, info.st_size)
            entries[rel] = full.read_bytes()
    return entries


def _read_zip(path: Path) -> dict[str, bytes]:
    entries: dict[str, bytes] = {}
    budget = _Budget()
    with zipfile.ZipFile(path) as archive:
        for info in archive.infolist():
            name = _safe_name(info.filename)
            mode = info.external_attr >> 16
            if stat.S_ISLNK(mode):
                raise Unsafe(f"{name} is a symbolic link")
            if info.is_dir():
                continue
            if stat.S_IFMT(mode) not in (0, stat.S_IFREG):  # 0: written without a type
                raise Unsafe(f"{name} is not a regular file")
            budget.take(name, info.file_size)
            with archive.open(info) as handle:
                data = handle.read(MAX_FILE + 1)
            if len(data) > MAX_FILE:
                raise Unsafe(f"{name} expands beyond {MAX_FILE} bytes")
            entries[name] = data
    return entries


def _read_tar(path: Path) -> dict[str, bytes]:
    entries: dict[str, bytes] = {}
    budget = _Budget()
    with tarfile.open(path, "r:*") as archive:
        for member in archive:
            name = _safe_name(member.name)
            if member.issym() or member.islnk():
                raise Unsafe(f"{name} is a link")
            if member.isdir():
                continue
            if not member.isfile():
                raise Unsafe(f"{name} is not a regular file")
            budget.take(name, member.size)
            handle = archive.extractfile(member)
            entries[name] = handle.read() if handle is not None else b""
    return entries


def _lab_folder(entries: dict[str, bytes], lab: int) -> str | None:
    folders = sorted({str(PurePosixPath(n).parent) for n in entries
                      if n.endswith((".c", ".h"))}, key=lambda f: (f.count("/"), f))
    wanted = f"labs/lab{lab}"
    for folder in folders:
        if folder == wanted or folder.endswith("/" + wanted):
            return folder
    with_c = [f for f in folders if any(PurePosixPath(n).parent == PurePosixPath(f)
                                        and n.endswith(".c") for n in entries)]
    return with_c[0] if with_c else None


def load(entry: Path, lab: int, common_names: set[str]) -> Submission:
    """Read a submission; problems (unsafe or empty) make it INVALID."""
    sub = Submission(submission_name(entry))
    try:
        if entry.is_dir():
            entries = _read_folder(entry)
        elif entry.name.endswith(".zip"):
            entries = _read_zip(entry)
        else:
            entries = _read_tar(entry)
    except Unsafe as error:
        sub.problems.append(f"unsafe submission: {error}")
        return sub
    except (OSError, zipfile.BadZipFile, tarfile.TarError, EOFError) as error:
        sub.problems.append(f"unreadable submission: {error}")
        return sub
    folder = _lab_folder(entries, lab)
    if folder is None:
        sub.problems.append("no C source files found")
        return sub
    sub.folder = folder
    digest = hashlib.sha256()
    for name in sorted(entries):
        path = PurePosixPath(name)
        keep = (str(path.parent) == folder and path.suffix in (".c", ".h")
                and path.name not in common_names)
        if keep:
            sub.sources[path.name] = entries[name]
            digest.update(path.name.encode() + b"\0" + entries[name] + b"\0")
        else:
            sub.ignored.append(name)
    if len(sub.sources) > MAX_SOURCES:
        sub.problems.append(f"more than {MAX_SOURCES} source files")
    sub.digest = digest.hexdigest()
    return sub
