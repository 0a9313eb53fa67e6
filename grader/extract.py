"""Read one submission (a folder, .zip, .tar.gz or .tgz) into memory, safely.

Nothing of an archive is written to disk here: entries are read into memory under limits on
their number and size (declared and actually decompressed), and an entry with an absolute
path, a `..` component, a link, a device or a name that is not UTF-8 text makes the
submission INVALID, as does an archive that cannot be read at all (encrypted, an unsupported
compression method, corrupt data, ...): `load` never raises. Of what remains only the *.c and
*.h files of the lab folder are kept: `labs/labN/` where the submission has one, else the
shallowest folder with C files; their names must be plain (letters, digits, `_`, `.`, `-`). A
file named like one the build finds on the include path (common/'s, the tests' headers, the
system headers) is ignored, since it would stand in for it, and so is everything else (a
Makefile, common/, tests/): the grader builds with its own copies. The
lab folder's ANSWERS.md (the written questions) is kept beside the sources, as text for
the instructor: it is never built.
"""

from __future__ import annotations

import bz2
import gzip
import hashlib
import io
import os
import re
import stat
import tarfile
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

MAX_FILES = 2000
MAX_TOTAL = 32 << 20  # bytes, all entries together
MAX_FILE = 4 << 20
MAX_SOURCES = 64
# The most bytes read out of a tar's compression, headers and padding included: the entries'
# MAX_TOTAL and as much again for their headers and folders.
MAX_TAR_STREAM = 2 * MAX_TOTAL
ARCHIVE_SUFFIXES = (".tar.gz", ".tgz", ".zip", ".tar")
PLAIN_SOURCE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*\.[ch]$")


@dataclass
class Submission:
    name: str
    sources: dict[str, bytes] = field(default_factory=dict)
    ignored: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    folder: str = ""
    digest: str = ""
    answers: bytes | None = None  # the lab folder's ANSWERS.md, if any


class Unsafe(Exception):
    pass


class Unreadable(Exception):
    pass


# What reading broken archive bytes raises, besides what the zipfile and tarfile modules
# raise themselves: OSError (gzip's and bz2's errors among them), EOFError for a stream cut
# short, zlib's own error for corrupt deflate data, NotImplementedError for a zip feature
# Python lacks (a newer zip version, a compression method), UnicodeDecodeError for a zip
# entry name flagged UTF-8 that is not.
UNREADABLE = (Unreadable, OSError, zipfile.BadZipFile, tarfile.TarError, EOFError, zlib.error,
              NotImplementedError, UnicodeDecodeError)


def display_name(text: str) -> str:
    """A name as text that can be printed and written anywhere: bytes that are not UTF-8
    (a file name is bytes) and control characters are escaped."""
    raw = os.fsencode(text)
    decoded = raw.decode("utf-8", "backslashreplace")
    return "".join(c if c.isprintable() else f"\\x{ord(c):02x}" for c in decoded)


def submission_name(entry: Path) -> str:
    name = display_name(entry.name)
    for suffix in ARCHIVE_SUFFIXES:
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name


def is_submission(entry: Path) -> bool:
    if entry.name.startswith("."):
        return False
    return (entry.is_dir() and not entry.is_symlink()) or (
        entry.is_file() and entry.name.endswith(ARCHIVE_SUFFIXES))


def _utf8_name(name: str) -> str:
    """The name, if it is text: tarfile and os.walk hand bytes that are not UTF-8 over as
    surrogates, which no report, digest or compiler command can write."""
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        raise Unreadable(f"{name!r}: a name that is not UTF-8") from None
    return name


def _safe_name(name: str) -> str:
    if not name:  # zipfile's is_dir() fails on it
        raise Unsafe("an entry without a name")
    _utf8_name(name)
    if any(not c.isprintable() for c in name):
        raise Unsafe(f"the name {display_name(name)!r} holds control characters")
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
            raise Unsafe(f"{name!r}: {size} bytes, more than {MAX_FILE}")
        if self.total > MAX_TOTAL:
            raise Unsafe(f"more than {MAX_TOTAL} bytes in all")


def _read_folder(root: Path) -> dict[str, bytes]:
    entries: dict[str, bytes] = {}
    budget = _Budget()
    for folder, dirs, names in os.walk(root, followlinks=False):
        for name in dirs + names:
            full = Path(folder) / name
            info = full.lstat()
            rel = _safe_name(str(full.relative_to(root)))
            if stat.S_ISLNK(info.st_mode):
                raise Unsafe(f"{rel!r} is a symbolic link")
            if stat.S_ISDIR(info.st_mode):
                continue
            if not stat.S_ISREG(info.st_mode):
                raise Unsafe(f"{rel!r} is not a regular file")
            budget.take(rel, info.st_size)
            fd = os.open(full, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
            with os.fdopen(fd, "rb") as handle:
                data = handle.read(MAX_FILE + 1)
            if len(data) > MAX_FILE:
                raise Unsafe(f"{rel!r} grew beyond {MAX_FILE} bytes")
            entries[rel] = data
    return entries


def _read_zip(path: Path) -> dict[str, bytes]:
    entries: dict[str, bytes] = {}
    budget = _Budget()
    actual = 0
    with zipfile.ZipFile(path) as archive:
        for info in archive.infolist():
            name = _safe_name(info.filename)
            mode = info.external_attr >> 16
            if stat.S_ISLNK(mode):
                raise Unsafe(f"{name!r} is a symbolic link")
            if info.is_dir():
                continue
            if stat.S_IFMT(mode) not in (0, stat.S_IFREG):  # 0: written without a type
                raise Unsafe(f"{name!r} is not a regular file")
            budget.take(name, info.file_size)
            if info.flag_bits & 0x1:  # zipfile would raise RuntimeError, wanting a password
                raise Unreadable(f"{name!r} is encrypted")
            if info.compress_type == zipfile.ZIP_LZMA:  # its header sets its memory (to 4 GiB)
                raise Unsafe(f"{name!r} is LZMA-compressed (use deflate)")
            with archive.open(info) as handle:
                data = handle.read(MAX_FILE + 1)
            if len(data) > MAX_FILE:
                raise Unsafe(f"{name!r} expands beyond {MAX_FILE} bytes")
            actual += len(data)
            if actual > MAX_TOTAL:
                raise Unsafe(f"more than {MAX_TOTAL} bytes in all (decompressed)")
            entries[name] = data
    return entries


class _Capped(io.RawIOBase):
    """A stream of at most `cap` bytes: tarfile reads a long-name or pax header whole, and its
    size is the archive's to choose, so a tiny compressed archive could ask for gigabytes."""

    def __init__(self, stream: io.BufferedIOBase, cap: int) -> None:
        self.stream, self.left = stream, cap

    def readable(self) -> bool:
        return True

    def readinto(self, buffer) -> int:
        if self.left <= 0:
            raise Unsafe(f"more than {MAX_TAR_STREAM} bytes of tar stream")
        data = self.stream.read(min(len(buffer), self.left))
        self.left -= len(data)
        buffer[:len(data)] = data
        return len(data)


def _tar_stream(raw: io.BufferedReader) -> io.BufferedIOBase:
    """gzip, bzip2 or no compression, by the first bytes; not xz, whose header sets the
    memory its decoder takes (up to 1.5 GiB)."""
    magic = raw.peek(3)[:3]
    if magic[:2] == b"\x1f\x8b":
        return gzip.GzipFile(fileobj=raw)
    if magic == b"BZh":
        return bz2.BZ2File(raw)
    return raw


def _read_tar(path: Path) -> dict[str, bytes]:
    entries: dict[str, bytes] = {}
    budget = _Budget()
    with open(path, "rb") as raw, tarfile.open(
            fileobj=_Capped(_tar_stream(raw), MAX_TAR_STREAM), mode="r|") as archive:
        for member in archive:
            name = _safe_name(member.name)
            if member.issym() or member.islnk():
                raise Unsafe(f"{name!r} is a link")
            if member.isdir():
                continue
            if not member.isfile():
                raise Unsafe(f"{name!r} is not a regular file")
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


def load(entry: Path, lab: int, reserved_names: set[str]) -> Submission:
    """Read a submission; problems (unsafe, unreadable or empty) make it INVALID. Never
    raises: whatever an entry holds gives a Submission.

    reserved_names: file names the lab folder may not use (they are ignored)."""
    sub = Submission(submission_name(entry))
    try:
        if entry.is_dir():
            entries = _read_folder(entry)
        elif entry.name.endswith(".zip"):
            entries = _read_zip(entry)
        else:
            entries = _read_tar(entry)
    except Unsafe as error:
        sub.problems.append(f"unsafe submission: {' '.join(str(error).split())}")
        return sub
    except UNREADABLE as error:
        # one line, whatever the library's message holds
        sub.problems.append(f"unreadable submission: {' '.join(str(error).split())}")
        return sub
    except Exception as error:  # anything else a library raises on hostile bytes
        text = " ".join(display_name(str(error)).split())[:200]
        sub.problems.append(f"unreadable submission: {type(error).__name__}: {text}")
        return sub
    folder = _lab_folder(entries, lab)
    if folder is None:
        sub.problems.append("no C source files found")
        return sub
    sub.folder = folder
    digest = hashlib.sha256()
    for name in sorted(entries):
        path = PurePosixPath(name)
        in_lab = str(path.parent) == folder and path.suffix in (".c", ".h")
        if in_lab and not PLAIN_SOURCE.match(path.name):
            sub.problems.append(f"{name!r}: a source file's name must be letters, digits, _, "
                                ". and - only")
            continue
        if in_lab and path.name not in reserved_names:
            sub.sources[path.name] = entries[name]
            digest.update(path.name.encode() + b"\0" + entries[name] + b"\0")
        elif str(path.parent) == folder and path.name == "ANSWERS.md":
            sub.answers = entries[name]  # new answers grade again on a resumed batch
            digest.update(b"ANSWERS.md\0" + entries[name] + b"\0")
        else:
            sub.ignored.append(name)
    if not sub.sources and not sub.problems:  # every C file is named like a reserved one
        sub.problems.append(f"no C source files found in {folder} besides those named like "
                            "common/'s, the tests' or a system header, which the grader "
                            "ignores")
    if len(sub.sources) > MAX_SOURCES:
        sub.problems.append(f"more than {MAX_SOURCES} source files")
    if sub.problems:
        sub.sources = {}
    sub.digest = digest.hexdigest()
    return sub
