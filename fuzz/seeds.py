"""Seeds of the Python fuzz targets, made from the project's own writers (same bytes every run).

    python fuzz/seeds.py imageio DIR     small PPM, PFM (both byte orders) and PNG files
    python fuzz/seeds.py extract DIR     zip and tar submissions: good, nested, with links,
                                         absolute and `..` paths, a folder entry, a fifo, every
                                         compression, a name that is not UTF-8
"""

from __future__ import annotations

import io
import os
import stat
import sys
import tarfile
import zipfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from grader import imageio  # noqa: E402


def image_seeds() -> dict[str, bytes]:
    rng = np.random.default_rng(15)
    u8 = rng.integers(0, 256, (3, 4, 3), dtype=np.uint8)
    f32 = (rng.standard_normal((2, 3, 3)) * 100).astype(np.float32)
    f32[0, 0] = (np.inf, -np.inf, np.nan)
    png = io.BytesIO()
    from PIL import Image

    Image.fromarray(u8).save(png, format="PNG")
    return {
        "small.ppm": imageio.encode_ppm(u8),
        "comments.ppm": b"P6 # made by hand\n2   1\t# size\n255\n" + bytes(range(6)),
        "one.ppm": imageio.encode_ppm(np.zeros((1, 1, 3), np.uint8)),
        "little.pfm": imageio.encode_pfm(f32, little_endian=True),
        "big.pfm": imageio.encode_pfm(f32, little_endian=False),
        "greyscale.pfm": b"Pf\n1 1\n-1.0\n" + bytes(4),
        "small.png": png.getvalue(),
    }


def _zip(entries: dict[str, bytes], links: dict[str, str] | None = None,
         compression: int = zipfile.ZIP_DEFLATED) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression) as archive:
        for name, data in entries.items():
            archive.writestr(name, data)
        for name, target in (links or {}).items():
            info = zipfile.ZipInfo(name)
            info.external_attr = (stat.S_IFLNK | 0o777) << 16
            archive.writestr(info, target)
    return buffer.getvalue()


def _tar(entries: dict[str, bytes], special: list[tarfile.TarInfo] | None = None,
         mode: str = "w:gz") -> bytes:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode=mode, format=tarfile.GNU_FORMAT,
                      errors="surrogateescape") as archive:
        for name, data in entries.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            archive.addfile(info, io.BytesIO(data))
        for info in special or []:
            archive.addfile(info)
    return buffer.getvalue()


def _info(name: str, kind: bytes, link: str = "") -> tarfile.TarInfo:
    info = tarfile.TarInfo(name)
    info.type = kind
    info.linkname = link
    return info


def archive_seeds() -> dict[str, bytes]:
    lab = {"labs/lab3/march.c": b"int march;\n", "labs/lab3/scene.h": b"int s;\n",
           "Makefile": b"all:\n", "labs/lab3/params.h": b"#define X 1\n"}
    return {
        "flat.zip": _zip({"march.c": b"int a;\n", "notes.txt": b"hi\n"}),
        "nested.zip": _zip({"repo/" + k: v for k, v in lab.items()}),
        "stored.zip": _zip({"lab3/march.c": b"int a;\n"}, compression=zipfile.ZIP_STORED),
        "bzip2.zip": _zip({"march.c": b"int a;\n"}, compression=zipfile.ZIP_BZIP2),
        "lzma.zip": _zip({"march.c": b"int a;\n"}, compression=zipfile.ZIP_LZMA),
        "link.zip": _zip({"march.c": b"int a;\n"}, {"ref.h": "/etc/passwd"}),
        "dots.zip": _zip({"../evil.c": b"int a;\n", "march.c": b"int b;\n"}),
        "dir.zip": _zip({"lab3/": b"", "lab3/march.c": b"int a;\n"}),
        "flat.tar.gz": _tar({"march.c": b"int a;\n"}),
        "nested.tar.gz": _tar(lab),
        "plain.tar": _tar({"lab3/march.c": b"int a;\n"}, mode="w"),
        "bz2.tar": _tar({"lab3/march.c": b"int a;\n"}, mode="w:bz2"),
        "specials.tar.gz": _tar({"lab3/march.c": b"int a;\n"}, [
            _info("lab3/link.h", tarfile.SYMTYPE, "/etc/shadow"),
            _info("lab3/hard.h", tarfile.LNKTYPE, "lab3/march.c"),
            _info("lab3/fifo.c", tarfile.FIFOTYPE), _info("lab3/sub", tarfile.DIRTYPE)]),
        "longname.tar.gz": _tar({"a/" + "b" * 120 + "/march.c": b"int a;\n"}),
        "abs.tar.gz": _tar({"/etc/evil.c": b"int a;\n"}),
        "xz.tar": _tar({"lab3/march.c": b"int a;\n"}, mode="w:xz"),
        "not_utf8.tar.gz": _tar({"lab3/march.c": b"int a;\n",
                                 os.fsdecode(b"lab3/\xff.c"): b"int b;\n"}),
        "common_only.zip": _zip({"lab3/main.c": b"int main(void);\n"}),
    }


def main() -> int:
    if len(sys.argv) != 3 or sys.argv[1] not in ("imageio", "extract"):
        print(__doc__, file=sys.stderr)
        return 2
    out = Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    seeds = image_seeds() if sys.argv[1] == "imageio" else archive_seeds()
    for name, data in seeds.items():
        (out / name).write_bytes(data)
    return 0


if __name__ == "__main__":
    sys.exit(main())
