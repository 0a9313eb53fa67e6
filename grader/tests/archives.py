"""Submissions that cannot be read: archives of every kind of damage, and a folder with a
file name that is not UTF-8. The extract tests and the hostile suite both use them."""

from __future__ import annotations

import io
import os
import tarfile
import zipfile
from collections.abc import Callable
from pathlib import Path


def _zip_bytes(entries: dict[str, bytes], method: int = zipfile.ZIP_DEFLATED) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", method) as archive:
        for name, data in entries.items():
            archive.writestr(name, data)
    return buffer.getvalue()


def archive_encrypted(files: dict[str, str]) -> bytes:
    data = bytearray(_zip_bytes({"march.c": files["march.c"].encode()}))
    # set the "encrypted" flag in the local and the central header
    for signature, offset in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        pos = data.find(signature)
        data[pos + offset] |= 1
    return bytes(data)


def archive_method(files: dict[str, str], method: int = 9) -> bytes:
    """Deflate64 (9), which Python's zipfile cannot read."""
    data = bytearray(_zip_bytes({"march.c": files["march.c"].encode()}))
    for signature, offset in ((b"PK\x03\x04", 8), (b"PK\x01\x02", 10)):
        pos = data.find(signature)
        data[pos + offset:pos + offset + 2] = method.to_bytes(2, "little")
    return bytes(data)


def archive_corrupt(files: dict[str, str]) -> bytes:
    data = bytearray(_zip_bytes({"march.c": (files["march.c"] * 4).encode()}))
    start = data.find(b"PK\x03\x04") + 30 + len("march.c")
    for i in range(start + 10, start + 60):
        data[i] ^= 0x5A
    return bytes(data)


def archive_bad_utf8(files: dict[str, str]) -> bytes:
    data = bytearray(_zip_bytes({"march_\u00e9.c": files["march.c"].encode()}))
    for signature, name_at, flag_at in ((b"PK\x03\x04", 30, 6), (b"PK\x01\x02", 46, 8)):
        pos = data.find(signature)
        data[pos + flag_at + 1] |= 0x08  # bit 11: the names are UTF-8
        name = data.find("march_\u00e9".encode(), pos)
        data[name + 6:name + 8] = b"\xff\xfe"  # not UTF-8
    return bytes(data)


def archive_tar_bad_name(files: dict[str, str]) -> bytes:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz", format=tarfile.GNU_FORMAT) as archive:
        for name, text in {**files, "x\udcff.c": "int x;\n"}.items():
            info = tarfile.TarInfo(name)
            data = text.encode()
            info.size = len(data)
            archive.addfile(info, io.BytesIO(data))
    return buffer.getvalue()


def archive_truncated(files: dict[str, str]) -> bytes:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as archive:
        for name, text in files.items():
            info = tarfile.TarInfo(name)
            data = text.encode()
            info.size = len(data)
            archive.addfile(info, io.BytesIO(data))
    whole = buffer.getvalue()
    return whole[: len(whole) // 2]


def archive_bomb(files: dict[str, str]) -> bytes:
    return _zip_bytes({"march.c": files["march.c"].encode(), "zeros.c": b"\0" * (40 << 20)})


ARCHIVES: dict[str, tuple[str, Callable[[dict[str, str]], bytes], str]] = {
    "encrypted": (".zip", archive_encrypted, "an encrypted zip"),
    "deflate64": (".zip", archive_method, "a zip whose compression method zipfile lacks"),
    "corrupt_deflate": (".zip", archive_corrupt, "corrupt deflate data"),
    "bad_utf8_zip": (".zip", archive_bad_utf8, "a zip whose UTF-8 names are not UTF-8"),
    "bad_name_tar": (".tar.gz", archive_tar_bad_name, "a tar with a non-UTF-8 .c name"),
    "truncated_tar": (".tar.gz", archive_truncated, "a tar.gz cut in half"),
    "zip_bomb": (".zip", archive_bomb, "a zip expanding to 40 MB"),
}


def write_folder(dest: Path, files: dict[str, str]) -> Path:
    dest.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (dest / name).write_text(text)
    return dest


def write_bad_name_folder(dest: Path, files: dict[str, str]) -> Path:
    write_folder(dest, files)
    with open(os.path.join(os.fsencode(dest), b"bad\xff.c"), "wb") as handle:
        handle.write(b"int bad;\n")
    return dest
