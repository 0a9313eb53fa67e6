"""Fuzz target: reading a submission (grader/extract.py) from hostile bytes.

Each input is tried three ways, as the grader meets submissions: as `sub.zip`, as
`sub.tar.gz` (which tarfile opens whatever its compression), and as a folder made from the
members that tarfile can read of it (files, folders, symbolic and hard links, fifos, names
that are not UTF-8). extract.load must return a Submission, never raise, and:
  - INVALID (problems): each problem is one line of text, and nothing was kept;
  - or valid: every kept source is a plain *.c or *.h name outside common/, at most
    MAX_SOURCES of them and MAX_TOTAL bytes in all, with a SHA-256 digest;
and the grader's writing of the kept sources (files.write_fresh into a fresh lab folder, as
build.assemble does) creates files in that folder and nowhere else. The folder a submission
came from is left as it was. The memory limit of fuzz/pyfuzz.py turns an archive that expands
without bound into a MemoryError, a crash.
"""

from __future__ import annotations

import io
import os
import shutil
import stat
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import pyfuzz  # noqa: E402  (puts the repository on sys.path)

COMMON = {"params.h", "main.c", "vec3.h", "scene_desc.h"}
LAB = 3
MAX_MEMBERS = 64  # of a folder made from an input (a harness limit, not extract's)
MAX_MEMBER_BYTES = 1 << 16

extract = files = tarfile = None  # imported by setup() (under atheris when fuzzing)
_work: Path | None = None


def setup() -> None:
    global extract, files, tarfile, _work
    import tarfile as tar_module
    import gzip  # noqa: F401  (imported here to be instrumented when fuzzing)
    import zipfile  # noqa: F401

    from grader import extract as extract_module
    from grader import files as files_module

    extract, files, tarfile = extract_module, files_module, tar_module
    _work = Path(tempfile.mkdtemp(prefix="extract_fuzz."))


def _one_line(text: object, what: str) -> None:
    assert isinstance(text, str) and text, f"{what} is not a non-empty string: {text!r}"
    assert "\n" not in text and "\r" not in text, f"{what} is more than one line: {text!r}"


def _check_submission(sub: object) -> None:
    assert isinstance(sub, extract.Submission), f"returned {type(sub).__name__}"
    for problem in sub.problems:
        _one_line(problem, "a problem")
    if sub.problems:
        return
    assert sub.sources, "valid, but no source kept"
    assert len(sub.sources) <= extract.MAX_SOURCES, f"{len(sub.sources)} sources kept"
    assert sum(map(len, sub.sources.values())) <= extract.MAX_TOTAL, "more than MAX_TOTAL"
    assert len(sub.digest) == 64, f"digest {sub.digest!r}"
    for name, data in sub.sources.items():
        assert isinstance(name, str) and isinstance(data, bytes), f"source {name!r}"
        assert name not in ("", ".", "..") and "/" not in name and "\0" not in name, (
            f"source name {name!r} is not a plain file name")
        assert name.endswith((".c", ".h")), f"source {name!r} is not *.c or *.h"
        assert name not in COMMON, f"source {name!r} would shadow common/"


def _check_writes(sub) -> None:
    """Writes the sources as the grader does and checks where they landed."""
    if sub.problems:
        return
    root = _work / "tree"
    lab_dir = root / "labs" / f"lab{LAB}"
    lab_dir.mkdir(parents=True)
    try:
        for name, data in sub.sources.items():
            files.write_fresh(lab_dir / name, data)
        found = {str(p.relative_to(root)) for p in root.rglob("*") if not p.is_dir()}
        wanted = {f"labs/lab{LAB}/{name}" for name in sub.sources}
        assert found == wanted, f"writing the sources made {sorted(found - wanted)}"
        for name in sub.sources:
            assert (lab_dir / name).resolve().parent == lab_dir.resolve(), name
    finally:
        shutil.rmtree(root)


def _load(path: Path):
    sub = extract.load(path, LAB, COMMON)
    _check_submission(sub)
    _check_writes(sub)
    return sub


def _materialize(data: bytes, root: Path) -> bool:
    """A folder from the members tarfile reads of `data`; False when there are none.

    The harness's own writes stay inside root: names lose `..`, `.` and leading slashes.
    Everything else a hostile folder may hold is made as it is: links to anywhere, fifos,
    names of any bytes."""
    try:
        archive = tarfile.open(fileobj=io.BytesIO(data), mode="r:*")
        members = []
        for member in archive:
            members.append((member, archive.extractfile(member).read(MAX_MEMBER_BYTES)
                            if member.isfile() else b""))
            if len(members) >= MAX_MEMBERS:
                break
    except Exception:  # what tarfile makes of bytes is not under test here
        return False
    made = False
    for member, content in members:
        parts = [p for p in os.fsencode(member.name).split(b"/") if p not in (b"", b".", b"..")]
        if not parts:
            continue
        target = os.path.join(os.fsencode(root), *parts[:8])
        try:
            os.makedirs(os.path.dirname(target), exist_ok=True)
            if member.isdir():
                os.makedirs(target, exist_ok=True)
            elif member.issym():
                os.symlink(os.fsencode(member.linkname), target)
            elif member.islnk():
                source = os.path.join(os.fsencode(root), *[
                    p for p in os.fsencode(member.linkname).split(b"/")
                    if p not in (b"", b".", b"..")] or [b"."])
                os.link(source, target)
            elif member.isfifo() or member.ischr() or member.isblk():
                os.mkfifo(target)
            else:
                with open(target, "wb") as handle:
                    handle.write(content)
            made = True
        except OSError:  # a name too long, a clash of a file and a folder: skip it
            continue
    return made


def _snapshot(root: Path) -> list[tuple[bytes, int, int, bytes]]:
    entries = []
    for folder, dirs, names in os.walk(os.fsencode(root)):
        for name in sorted(dirs + names):
            full = os.path.join(folder, name)
            info = os.lstat(full)
            content = b""
            if stat.S_ISREG(info.st_mode):
                with open(full, "rb") as handle:
                    content = handle.read()
            elif stat.S_ISLNK(info.st_mode):
                content = os.readlink(full)
            entries.append((full, info.st_mode, info.st_size, content))
    return sorted(entries)


def check_one(data: bytes) -> None:
    for name in ("sub.zip", "sub.tar.gz"):
        path = _work / name
        path.write_bytes(data)
        try:
            _load(path)
        finally:
            path.unlink()
    folder = _work / "sub"
    try:
        if _materialize(data, folder):
            before = _snapshot(folder)
            _load(folder)
            assert _snapshot(folder) == before, "reading the folder changed it"
    finally:
        if os.path.lexists(folder):
            shutil.rmtree(folder)


if __name__ == "__main__":
    sys.exit(pyfuzz.main(check_one, setup, ["grader.extract", "grader.files", "zipfile",
                                            "tarfile", "gzip"]))
