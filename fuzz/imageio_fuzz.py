"""Fuzz target: the grader's image readers (grader/imageio.py) on bytes a submission wrote.

Each input goes to decode_ppm, decode_pfm and read_image (which picks PPM, PFM or PNG from the
first bytes). Each must give a picture or a clear error, nothing else:
  - a ValueError whose message is one line that starts with the file's name;
  - or an H x W x 3 array of the reader's type (uint8, float32), H and W at least 1, never
    more pixels than the bytes could hold, that encodes back to the same pixels.
Any other exception (IndexError, MemoryError under the harness's memory limit, ...) is a
crash. Run it through fuzz/run.py (`make fuzz`); `python fuzz/imageio_fuzz.py replay FILE...`
checks inputs once.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import pyfuzz  # noqa: E402  (puts the repository on sys.path)

import numpy as np  # noqa: E402

NAME = "fuzzed_image"
imageio = None  # grader.imageio, imported by setup() (under atheris when fuzzing)
_folder: Path | None = None


def setup() -> None:
    global imageio, _folder
    from grader import imageio as module

    imageio = module
    _folder = Path(tempfile.mkdtemp(prefix="imageio_fuzz."))


def _check_error(error: ValueError, name: str) -> None:
    message = str(error)
    assert message.startswith(f"{name}: "), f"message does not name the file: {message!r}"
    assert len(message) > len(name) + 2, f"message says nothing: {message!r}"
    assert "\n" not in message and "\r" not in message, f"message is not one line: {message!r}"


def _check_picture(img: object, dtypes: tuple[type, ...], data: bytes) -> None:
    assert isinstance(img, np.ndarray), f"returned {type(img).__name__}, not an array"
    assert img.ndim == 3 and img.shape[2] == 3, f"shape {img.shape}, not H x W x 3"
    assert img.shape[0] >= 1 and img.shape[1] >= 1, f"shape {img.shape} has no pixels"
    assert img.dtype in dtypes, f"dtype {img.dtype}, expected one of {dtypes}"
    if img.dtype == np.uint8:
        back = imageio.decode_ppm(imageio.encode_ppm(img))
        assert np.array_equal(back, img), "PPM round trip changed the pixels"
    else:
        assert img.size * 4 <= len(data), f"{img.shape} floats from {len(data)} bytes"
        back = imageio.decode_pfm(imageio.encode_pfm(img))
        assert np.array_equal(back, img, equal_nan=True), "PFM round trip changed the pixels"


def check_one(data: bytes) -> None:
    for decode, dtype in ((imageio.decode_ppm, np.uint8), (imageio.decode_pfm, np.float32)):
        try:
            img = decode(data, NAME)
        except ValueError as error:
            _check_error(error, NAME)
            continue
        if dtype == np.uint8:
            assert img.size <= len(data), f"{img.shape} bytes of pixels from {len(data)}"
        _check_picture(img, (dtype,), data)
    path = _folder / NAME
    path.write_bytes(data)
    try:
        img = imageio.read_image(path)
    except ValueError as error:
        _check_error(error, str(path))
        return
    _check_picture(img, (np.uint8, np.float32), data)


if __name__ == "__main__":
    sys.exit(pyfuzz.main(check_one, setup, ["grader.imageio", "PIL"]))
