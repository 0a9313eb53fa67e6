"""Read and write the renderer's image files: binary PPM (P6), PFM, and PNG.

Every array is H x W x 3 with the top row first: uint8 for PPM and PNG, float32 for PFM.
Every write goes to a temporary file in the target's folder and is renamed over the target,
so a reader never sees a half-written image, even when a run is interrupted.
"""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

PathLike = str | os.PathLike[str]

_WHITESPACE = b" \t\n\r\v\f"


def atomic_write_bytes(path: PathLike, data: bytes) -> Path:
    """Write `data` to `path` through a temporary file in the same folder and os.replace.

    The temporary file is removed when writing fails. The result gets the permissions a
    plain open() would give (0666 less the umask), not the 0600 of a temporary file.
    """
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    fd, tmp_name = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_name, 0o666 & ~umask)
        os.replace(tmp_name, target)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        raise
    return target


def _header_tokens(data: bytes, count: int, path: PathLike) -> tuple[list[bytes], int]:
    """Split the first `count` header tokens off a Netpbm-style header.

    '#' starts a comment that runs to the end of the line. Returns the tokens and the offset
    just past the single whitespace byte that ends the last token, where pixel data begins.
    """
    tokens: list[bytes] = []
    pos = 0
    size = len(data)
    while len(tokens) < count:
        while pos < size and (data[pos] in _WHITESPACE or data[pos] == ord("#")):
            if data[pos] == ord("#"):
                while pos < size and data[pos] not in b"\r\n":
                    pos += 1
            else:
                pos += 1
        start = pos
        while pos < size and data[pos] not in _WHITESPACE and data[pos] != ord("#"):
            pos += 1
        if start == pos:
            raise ValueError(f"{path}: truncated header ({len(tokens)} of {count} fields)")
        tokens.append(data[start:pos])
    if pos >= size or data[pos] not in _WHITESPACE:
        raise ValueError(f"{path}: header does not end with a whitespace byte")
    return tokens, pos + 1


def _positive_int(token: bytes, what: str, path: PathLike) -> int:
    try:
        value = int(token.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        raise ValueError(f"{path}: {what} {token!r} is not an integer") from None
    if value <= 0:
        raise ValueError(f"{path}: {what} must be positive, got {value}")
    return value


def _header(data: bytes, magic: bytes, kind: str, path: PathLike
            ) -> tuple[int, int, bytes, int]:
    """Width, height, the fourth header token and the pixel offset of a Netpbm-style file.

    The magic is checked before the header is split (a clear message for a wrong format)
    and again as a token (it must stand alone: b"P61 1 255" is not a PPM).
    """
    if data[:2] != magic:
        raise ValueError(f"{path}: not a {kind} (magic {data[:2]!r}, expected {magic!r})")
    tokens, offset = _header_tokens(data, 4, path)
    if tokens[0] != magic:
        raise ValueError(f"{path}: not a {kind} (magic {tokens[0]!r}, expected {magic!r})")
    width = _positive_int(tokens[1], "width", path)
    height = _positive_int(tokens[2], "height", path)
    return width, height, tokens[3], offset


def _pixels(data: bytes, offset: int, width: int, height: int, channel_bytes: int,
            path: PathLike) -> bytes:
    """The bytes of width x height RGB pixels from offset; ValueError when they are short."""
    expected = width * height * 3 * channel_bytes
    pixels = data[offset:offset + expected]
    if len(pixels) < expected:
        raise ValueError(
            f"{path}: truncated pixel data ({len(pixels)} of {expected} bytes "
            f"for {width}x{height})")
    return pixels


def _check_rgb(img: np.ndarray, dtype: type, path: PathLike) -> None:
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"{path}: expected an H x W x 3 array, got shape {img.shape}")
    if img.shape[0] == 0 or img.shape[1] == 0:
        raise ValueError(f"{path}: image has no pixels (shape {img.shape})")
    if img.dtype != dtype:
        raise ValueError(f"{path}: expected dtype {np.dtype(dtype)}, got {img.dtype}")


def decode_ppm(data: bytes, path: PathLike = "<bytes>") -> np.ndarray:
    """Decode binary PPM (P6, maxval 255) bytes into an H x W x 3 uint8 array.

    Bytes after the first image are ignored, as Netpbm allows several images in one stream.
    """
    width, height, maxval_token, offset = _header(data, b"P6", "binary PPM", path)
    maxval = _positive_int(maxval_token, "maxval", path)
    if maxval != 255:
        raise ValueError(f"{path}: maxval {maxval} is not supported, expected 255 (8-bit)")
    pixels = _pixels(data, offset, width, height, 1, path)
    return np.frombuffer(pixels, dtype=np.uint8).reshape(height, width, 3).copy()


def read_ppm(path: PathLike) -> np.ndarray:
    """Read a binary PPM (P6, maxval 255) file as an H x W x 3 uint8 array, top row first."""
    return decode_ppm(Path(path).read_bytes(), path)


def encode_ppm(img: np.ndarray, path: PathLike = "<ppm>") -> bytes:
    """Encode an H x W x 3 uint8 array as binary PPM bytes; `path` names it in errors."""
    _check_rgb(img, np.uint8, path)
    height, width = img.shape[:2]
    return f"P6\n{width} {height}\n255\n".encode("ascii") + np.ascontiguousarray(img).tobytes()


def write_ppm(path: PathLike, img: np.ndarray) -> Path:
    """Write an H x W x 3 uint8 array as a binary PPM file, atomically."""
    return atomic_write_bytes(path, encode_ppm(img, path))


def decode_pfm(data: bytes, path: PathLike = "<bytes>") -> np.ndarray:
    """Decode colour PFM ("PF") bytes into an H x W x 3 float32 array, top row first.

    A negative scale means little-endian floats, a positive one big-endian. PFM stores the
    bottom row first; the rows are flipped so that row 0 of the result is the top of the image.
    """
    if data[:2] == b"Pf":
        raise ValueError(f"{path}: greyscale PFM ('Pf') is not supported, expected 'PF'")
    width, height, scale_token, offset = _header(data, b"PF", "colour PFM", path)
    try:
        scale = float(scale_token.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        raise ValueError(f"{path}: scale {scale_token!r} is not a number") from None
    if scale == 0.0 or not np.isfinite(scale):
        raise ValueError(f"{path}: scale must be finite and non-zero, got {scale}")
    dtype = np.dtype("<f4") if scale < 0 else np.dtype(">f4")
    pixels = _pixels(data, offset, width, height, 4, path)
    rows = np.frombuffer(pixels, dtype=dtype).reshape(height, width, 3)
    return rows[::-1].astype(np.float32)


def read_pfm(path: PathLike) -> np.ndarray:
    """Read a colour PFM file as an H x W x 3 float32 array, top row first."""
    return decode_pfm(Path(path).read_bytes(), path)


def encode_pfm(img: np.ndarray, little_endian: bool = True, path: PathLike = "<pfm>"
               ) -> bytes:
    """Encode an H x W x 3 float32 array (top row first) as colour PFM bytes."""
    _check_rgb(img, np.float32, path)
    height, width = img.shape[:2]
    scale = "-1.0" if little_endian else "1.0"
    dtype = np.dtype("<f4") if little_endian else np.dtype(">f4")
    header = f"PF\n{width} {height}\n{scale}\n".encode("ascii")
    return header + np.ascontiguousarray(img[::-1], dtype=dtype).tobytes()


def write_pfm(path: PathLike, img: np.ndarray, little_endian: bool = True) -> Path:
    """Write an H x W x 3 float32 array (top row first) as a colour PFM file, atomically."""
    return atomic_write_bytes(path, encode_pfm(img, little_endian, path))


def write_png(path: PathLike, img: np.ndarray) -> Path:
    """Write an H x W x 3 uint8 array as a PNG file, atomically."""
    _check_rgb(img, np.uint8, path)
    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(img)).save(buffer, format="PNG")
    return atomic_write_bytes(path, buffer.getvalue())


def read_png(path: PathLike) -> np.ndarray:
    """Read a PNG (or any image Pillow knows) as an H x W x 3 uint8 array."""
    return _decode_png(path, path)


# What Pillow raises on a broken file, besides OSError: ValueError and SyntaxError from its
# parsers (a short chunk), and DecompressionBombError for a size far beyond any render.
_PILLOW_ERRORS = (OSError, ValueError, SyntaxError, EOFError, Image.DecompressionBombError)


def _decode_png(source: PathLike | io.BytesIO, path: PathLike) -> np.ndarray:
    try:
        with Image.open(source) as image:
            return np.asarray(image.convert("RGB"), dtype=np.uint8).copy()
    except _PILLOW_ERRORS as error:
        raise ValueError(f"{path}: cannot read image: {error}") from None


def read_image(path: PathLike) -> np.ndarray:
    """Read a PPM, PFM or PNG file, chosen by its first bytes rather than its name."""
    data = Path(path).read_bytes()
    if data[:2] == b"P6":
        return decode_ppm(data, path)
    if data[:2] in (b"PF", b"Pf"):
        return decode_pfm(data, path)
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return _decode_png(io.BytesIO(data), path)  # the bytes already read
    raise ValueError(f"{path}: unknown image format (first bytes {data[:8]!r})")
