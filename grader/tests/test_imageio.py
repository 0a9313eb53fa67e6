"""Tests of grader.imageio: round trips, PFM orientation and byte order, malformed files."""

from __future__ import annotations

import struct
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from grader import imageio

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
PAPER_REFERENCE = SHARED / "paper-scenes" / "reference"


def random_u8(height: int = 7, width: int = 11, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (height, width, 3), dtype=np.uint8)


def random_f32(height: int = 7, width: int = 11, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (rng.standard_normal((height, width, 3)) * 1000).astype(np.float32)


def test_ppm_round_trip_keeps_every_byte(tmp_path: Path) -> None:
    img = random_u8()
    path = imageio.write_ppm(tmp_path / "a.ppm", img)
    back = imageio.read_ppm(path)
    assert back.dtype == np.uint8 and back.shape == (7, 11, 3)
    np.testing.assert_array_equal(back, img)


def test_ppm_header_is_plain_p6(tmp_path: Path) -> None:
    img = random_u8(2, 3)
    data = (imageio.write_ppm(tmp_path / "a.ppm", img)).read_bytes()
    assert data.startswith(b"P6\n3 2\n255\n")
    assert len(data) == len(b"P6\n3 2\n255\n") + 2 * 3 * 3


def test_ppm_first_bytes_are_top_left_pixel(tmp_path: Path) -> None:
    img = np.zeros((2, 2, 3), dtype=np.uint8)
    img[0, 0] = (10, 20, 30)
    img[0, 1] = (40, 50, 60)
    data = imageio.encode_ppm(img)
    assert data[11:17] == bytes([10, 20, 30, 40, 50, 60])


def test_ppm_header_comments_and_spacing_are_accepted() -> None:
    pixels = bytes(range(12))
    data = b"P6 # made by hand\n2   2\t# size\n255\n" + pixels
    img = imageio.decode_ppm(data)
    assert img.shape == (2, 2, 3)
    assert img.tobytes() == pixels


def test_pfm_round_trip_keeps_every_float(tmp_path: Path) -> None:
    img = random_f32()
    img[0, 0] = (np.inf, -np.inf, 0.0)
    img[1, 2, 1] = np.nan
    for little in (True, False):
        back = imageio.read_pfm(imageio.write_pfm(tmp_path / "a.pfm", img, little))
        assert back.dtype == np.float32 and back.shape == img.shape
        np.testing.assert_array_equal(back, img)


def test_pfm_stores_bottom_row_first_and_reads_top_row_first(tmp_path: Path) -> None:
    # Hand-built file: two rows of one pixel; the first stored row is the bottom one.
    bottom, top = (1.0, 2.0, 3.0), (4.0, 5.0, 6.0)
    data = b"PF\n1 2\n-1.0\n" + struct.pack("<6f", *bottom, *top)
    path = tmp_path / "rows.pfm"
    path.write_bytes(data)
    img = imageio.read_pfm(path)
    assert tuple(img[0, 0]) == top
    assert tuple(img[1, 0]) == bottom
    assert imageio.encode_pfm(img) == data


def test_pfm_scale_sign_selects_byte_order() -> None:
    values = (1.5, -2.25, 1e-3)
    little = imageio.decode_pfm(b"PF\n1 1\n-1.0\n" + struct.pack("<3f", *values))
    big = imageio.decode_pfm(b"PF\n1 1\n1.0\n" + struct.pack(">3f", *values))
    np.testing.assert_array_equal(little[0, 0], np.array(values, dtype=np.float32))
    np.testing.assert_array_equal(big[0, 0], np.array(values, dtype=np.float32))
    # The same bytes read with the other byte order give other numbers.
    swapped = imageio.decode_pfm(b"PF\n1 1\n1.0\n" + struct.pack("<3f", *values))
    assert not np.array_equal(swapped, little)


def test_pfm_writer_marks_byte_order_in_the_scale() -> None:
    img = np.ones((1, 1, 3), dtype=np.float32)
    assert imageio.encode_pfm(img, little_endian=True).startswith(b"PF\n1 1\n-1.0\n")
    assert imageio.encode_pfm(img, little_endian=False).startswith(b"PF\n1 1\n1.0\n")
    assert imageio.encode_pfm(img, little_endian=False).endswith(struct.pack(">3f", 1, 1, 1))


@pytest.mark.parametrize("read, name, data, message", [
    *((imageio.read_ppm, "broken_image.ppm", data, message) for data, message in [
        (b"P3\n1 1\n255\n0 0 0\n", "not a binary PPM"),
        (b"P5\n1 1\n255\n\x00", "not a binary PPM"),
        (b"P6\n2 2\n65535\n" + bytes(24), "maxval 65535"),
        (b"P6\n2 2\n15\n" + bytes(12), "maxval 15"),
        (b"P6\n2 2\n255\n" + bytes(11), "truncated pixel data"),
        (b"P6\n2 2\n", "truncated header"),
        (b"P6\n2 x\n255\n" + bytes(12), "not an integer"),
        (b"P6\n0 2\n255\n", "must be positive"),
        (b"", "not a binary PPM"),
    ]),
    *((imageio.read_pfm, "broken_float.pfm", data, message) for data, message in [
        (b"P6\n1 1\n-1.0\n" + bytes(12), "not a colour PFM"),
        (b"Pf\n1 1\n-1.0\n" + bytes(4), "greyscale PFM"),
        (b"PF\n2 2\n-1.0\n" + bytes(47), "truncated pixel data"),
        (b"PF\n2 2\n0\n" + bytes(48), "non-zero"),
        (b"PF\n2 2\nabc\n" + bytes(48), "not a number"),
        (b"PF\n2\n", "truncated header"),
    ]),
])
def test_malformed_image_raises_naming_the_file(tmp_path: Path,
                                                read: Callable[[Path], np.ndarray], name: str,
                                                data: bytes, message: str) -> None:
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(ValueError, match=message) as caught:
        read(path)
    assert name in str(caught.value)


def test_png_round_trip(tmp_path: Path) -> None:
    img = random_u8(5, 9)
    path = imageio.write_png(tmp_path / "a.png", img)
    assert path.read_bytes().startswith(b"\x89PNG")
    np.testing.assert_array_equal(imageio.read_png(path), img)


def test_read_image_picks_the_format_from_the_bytes(tmp_path: Path) -> None:
    img = random_u8()
    imageio.write_ppm(tmp_path / "ppm_named.png", img)
    np.testing.assert_array_equal(imageio.read_image(tmp_path / "ppm_named.png"), img)
    floats = random_f32()
    imageio.write_pfm(tmp_path / "b.pfm", floats)
    np.testing.assert_array_equal(imageio.read_image(tmp_path / "b.pfm"), floats)
    (tmp_path / "c.bin").write_bytes(b"GIF89a")
    with pytest.raises(ValueError, match="c.bin"):
        imageio.read_image(tmp_path / "c.bin")


def test_writers_reject_wrong_dtype_or_shape(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="uint8"):
        imageio.write_ppm(tmp_path / "a.ppm", np.zeros((2, 2, 3), dtype=np.float32))
    with pytest.raises(ValueError, match="float32"):
        imageio.write_pfm(tmp_path / "a.pfm", np.zeros((2, 2, 3), dtype=np.float64))
    with pytest.raises(ValueError, match="H x W x 3"):
        imageio.write_png(tmp_path / "a.png", np.zeros((2, 2), dtype=np.uint8))
    assert list(tmp_path.iterdir()) == []


def test_write_replaces_atomically_and_leaves_no_temporary_file(tmp_path: Path) -> None:
    target = tmp_path / "out.ppm"
    target.write_bytes(b"old contents")
    imageio.write_ppm(target, random_u8())
    assert [p.name for p in tmp_path.iterdir()] == ["out.ppm"]
    np.testing.assert_array_equal(imageio.read_ppm(target), random_u8())
    assert target.stat().st_mode & 0o777 != 0o600  # not the temporary file's private mode


def test_failed_write_keeps_the_old_file_and_removes_the_temporary(tmp_path: Path,
                                                                   monkeypatch) -> None:
    target = tmp_path / "out.ppm"
    target.write_bytes(b"old contents")

    def failing_replace(src: str, dst: str) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(imageio.os, "replace", failing_replace)
    with pytest.raises(OSError, match="disk full"):
        imageio.write_ppm(target, random_u8())
    assert [p.name for p in tmp_path.iterdir()] == ["out.ppm"]
    assert target.read_bytes() == b"old contents"


@pytest.mark.skipif(not PAPER_REFERENCE.is_dir(),
                    reason=f"paper reference images not found at {PAPER_REFERENCE}")
def test_reads_the_published_reference_images() -> None:
    paths = sorted(PAPER_REFERENCE.glob("*.ppm"))
    assert paths
    for path in paths:
        img = imageio.read_ppm(path)
        assert img.shape == (270, 480, 3), path
        assert 0 < img.mean() < 255, path  # a picture, not a blank or a wrong offset
        np.testing.assert_array_equal(imageio.decode_ppm(imageio.encode_ppm(img)), img)
