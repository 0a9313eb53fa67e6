"""Reading submissions: folders and archives, safely, and only the lab's files."""

from __future__ import annotations

import io
import os
import stat
import tarfile
import zipfile
from pathlib import Path

from grader import extract

COMMON = {"params.h", "main.c", "vec3.h"}


def _zip(path: Path, entries: dict[str, bytes], links: dict[str, str] | None = None) -> Path:
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in entries.items():
            archive.writestr(name, data)
        for name, target in (links or {}).items():
            info = zipfile.ZipInfo(name)
            info.external_attr = (stat.S_IFLNK | 0o777) << 16
            archive.writestr(info, target)
    return path


def _tar(path: Path, entries: dict[str, bytes], links: dict[str, str] | None = None) -> Path:
    with tarfile.open(path, "w:gz") as archive:
        for name, data in entries.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            archive.addfile(info, io.BytesIO(data))
        for name, target in (links or {}).items():
            info = tarfile.TarInfo(name)
            info.type = tarfile.SYMTYPE
            info.linkname = target
            archive.addfile(info)
    return path


def test_flat_folder(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "march.c").write_text("int a;\n")
    (tmp_path / "sub" / "march.h").write_text("int b;\n")
    (tmp_path / "sub" / "params.h").write_text("#define MAX_STEPS 1\n")
    (tmp_path / "sub" / "notes.txt").write_text("hello\n")
    sub = extract.load(tmp_path / "sub", 3, COMMON)
    assert not sub.problems
    assert sorted(sub.sources) == ["march.c", "march.h"]
    assert sorted(sub.ignored) == ["notes.txt", "params.h"]
    assert sub.folder == "." and len(sub.digest) == 64


def test_nested_checkout_takes_labs_labn_only(tmp_path: Path) -> None:
    path = _zip(tmp_path / "alice.zip", {
        "repo/labs/lab3/march.c": b"int a;\n", "repo/labs/lab2/march.c": b"int old;\n",
        "repo/common/vec.h": b"#error\n", "repo/Makefile": b"OPT := -O0\n",
        "repo/solutions/lab3/march.c": b"int s;\n"})
    sub = extract.load(path, 3, COMMON)
    assert not sub.problems
    assert sub.folder == "repo/labs/lab3" and sub.sources == {"march.c": b"int a;\n"}
    assert "repo/Makefile" in sub.ignored and "repo/common/vec.h" in sub.ignored
    assert extract.submission_name(path) == "alice"


def test_single_subfolder_archive(tmp_path: Path) -> None:
    path = _tar(tmp_path / "bob.tar.gz", {"lab3/march.c": b"int a;\n",
                                          "lab3/scene.c": b"int b;\n"})
    sub = extract.load(path, 3, COMMON)
    assert not sub.problems and sorted(sub.sources) == ["march.c", "scene.c"]
    assert extract.submission_name(path) == "bob"


def test_same_files_same_digest(tmp_path: Path) -> None:
    a = _zip(tmp_path / "a.zip", {"march.c": b"int a;\n"})
    b = _tar(tmp_path / "b.tgz", {"x/march.c": b"int a;\n"})
    assert extract.load(a, 3, COMMON).digest == extract.load(b, 3, COMMON).digest


def test_unsafe_archives_are_invalid(tmp_path: Path) -> None:
    cases = [
        _zip(tmp_path / "dots.zip", {"../evil.c": b"int a;\n", "march.c": b"int b;\n"}),
        _zip(tmp_path / "abs.zip", {"/etc/evil.c": b"int a;\n"}),
        _zip(tmp_path / "link.zip", {"march.c": b"int a;\n"}, {"ref.ppm": "/etc/passwd"}),
        _tar(tmp_path / "link.tar.gz", {"march.c": b"int a;\n"}, {"ref.ppm": "/etc/shadow"}),
        _tar(tmp_path / "dots.tar.gz", {"a/../../evil.c": b"int a;\n"}),
        _zip(tmp_path / "big.zip", {"march.c": b"x" * (extract.MAX_FILE + 1)}),
    ]
    for path in cases:
        sub = extract.load(path, 3, COMMON)
        assert sub.problems and not sub.sources, path.name


def test_folder_with_a_link_is_invalid(tmp_path: Path) -> None:
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "march.c").write_text("int a;\n")
    os.symlink("/etc/passwd", tmp_path / "s" / "ref.h")
    assert extract.load(tmp_path / "s", 3, COMMON).problems


def test_garbage_and_empty_submissions_are_invalid(tmp_path: Path) -> None:
    (tmp_path / "junk.zip").write_bytes(b"not a zip")
    assert "unreadable" in extract.load(tmp_path / "junk.zip", 3, COMMON).problems[0]
    (tmp_path / "empty").mkdir()
    assert extract.load(tmp_path / "empty", 3, COMMON).problems == ["no C source files found"]


def test_which_entries_are_submissions(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / ".hidden").mkdir()
    (tmp_path / "b.zip").write_bytes(b"")
    (tmp_path / "c.tgz").write_bytes(b"")
    (tmp_path / "notes.txt").write_text("x")
    found = sorted(p.name for p in tmp_path.iterdir() if extract.is_submission(p))
    assert found == ["a", "b.zip", "c.tgz"]


def test_unreadable_archives_are_invalid_never_an_error(tmp_path: Path) -> None:
    """Whatever an entry holds, load() gives a Submission: INVALID with the reason."""
    import archives

    files = {"march.c": "int march;\n" * 50}
    for name, (suffix, make, what) in archives.ARCHIVES.items():
        path = tmp_path / f"{name}{suffix}"
        path.write_bytes(make(files))
        sub = extract.load(path, 3, COMMON)
        assert sub.problems and not sub.sources, (name, what)
        assert sub.problems[0].startswith(("unsafe submission", "unreadable submission"))
    folder = archives.write_bad_name_folder(tmp_path / "folder", files)
    sub = extract.load(folder, 3, COMMON)
    assert sub.problems and "not UTF-8" in sub.problems[0]


def test_source_names_must_be_plain_and_shadowing_names_are_ignored(tmp_path: Path) -> None:
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "march.c").write_text("int a;\n")
    (tmp_path / "s" / "stdio.h").write_text("/* would replace the system's */\n")
    sub = extract.load(tmp_path / "s", 3, COMMON | {"stdio.h"})
    assert not sub.problems and sorted(sub.sources) == ["march.c"]
    assert sub.ignored == ["stdio.h"]
    (tmp_path / "s" / "a b.c").write_text("int b;\n")
    assert "letters, digits" in extract.load(tmp_path / "s", 3, COMMON).problems[0]


def test_display_names_are_printable() -> None:
    assert extract.display_name("ok-name") == "ok-name"
    assert extract.display_name(os.fsdecode(b"bad\xff")) == "bad\\xff"
    assert extract.display_name("tab\there") == "tab\\x09here"
