"""Compare a rendered image with a reference image.

The pass rule is the published one: a pixel is bad when |dR| + |dG| + |dB| > 5 on 8-bit
values, and an image passes when at most 1% of its pixels are bad. PSNR and the mean FLIP
error are reported beside it to say how far off a picture is; they never decide a pass.
grader/METRICS.md explains each number.

Inputs are H x W x 3 arrays with the top row first: uint8 as read from a PPM or PNG, or
float32 as read from a PFM (already scaled by the renderer), which `to_u8` turns into the
bytes the renderer would have written.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from grader import imageio

DEFAULT_THRESHOLD = 5  # largest |dR|+|dG|+|dB| a pixel may have and still count as good
MAX_BAD_FRACTION = 0.01  # largest fraction of bad pixels an image may have and still pass
GAMMA = 0.45  # the renderer's 8-bit encoding: byte = trunc(clamp(value^0.45, 0, 1) * 255)


class BadPixel(NamedTuple):
    """The first pixel, in row-major order, that breaks the rule; colours are 8-bit RGB."""

    x: int
    y: int
    expected: tuple[int, int, int]
    got: tuple[int, int, int]


def _check_u8(img: np.ndarray, name: str) -> None:
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"{name}: expected an H x W x 3 array, got shape {img.shape}")
    if img.dtype != np.uint8:
        raise ValueError(f"{name}: expected uint8 pixels, got {img.dtype}")


def _check_pair(ref_u8: np.ndarray, img_u8: np.ndarray) -> None:
    _check_u8(ref_u8, "reference")
    _check_u8(img_u8, "image")
    if ref_u8.shape != img_u8.shape:
        raise ValueError(
            f"size mismatch: reference is {_size(ref_u8)}, image is {_size(img_u8)}")


def _size(img: np.ndarray) -> str:
    """Width x height, the way image sizes are spoken of on the command line."""
    return f"{img.shape[1]}x{img.shape[0]}" if img.ndim >= 2 else str(img.shape)


def to_u8(float_img: np.ndarray) -> np.ndarray:
    """Encode a float image (PFM values) to 8-bit exactly as the renderer does.

    byte = trunc(clamp(value^0.45, 0, 1) * 255). Negative values and NaN become 0 and +inf
    becomes 255, so count non-finite values with `nonfinite_count` before encoding.
    """
    values = np.nan_to_num(np.asarray(float_img, dtype=np.float32), nan=0.0, posinf=1.0,
                           neginf=0.0)
    encoded = np.clip(np.power(np.maximum(values, 0.0), np.float32(GAMMA)), 0.0, 1.0)
    return (encoded * np.float32(255.0)).astype(np.uint8)


def _rgb(pixel: np.ndarray) -> tuple[int, int, int]:
    return int(pixel[0]), int(pixel[1]), int(pixel[2])


def _as_u8(img: np.ndarray) -> np.ndarray:
    return img if img.dtype == np.uint8 else to_u8(img)


def pixel_rule(ref_u8: np.ndarray, img_u8: np.ndarray,
               threshold: int = DEFAULT_THRESHOLD) -> tuple[float, int, BadPixel | None]:
    """Apply the published rule: a pixel is bad when |dR| + |dG| + |dB| > threshold.

    Returns (fraction of bad pixels, count of bad pixels, first bad pixel in row-major
    order or None). Raises ValueError when the arrays are not two uint8 images of one size.
    """
    _check_pair(ref_u8, img_u8)
    diff = np.abs(ref_u8.astype(np.int16) - img_u8.astype(np.int16)).sum(axis=2)
    bad = diff > threshold
    count = int(np.count_nonzero(bad))
    first: BadPixel | None = None
    if count:
        flat_index = int(np.argmax(bad))  # argmax of booleans is the first True, row-major
        y, x = divmod(flat_index, bad.shape[1])
        first = BadPixel(x, y, _rgb(ref_u8[y, x]), _rgb(img_u8[y, x]))
    return count / bad.size, count, first


def psnr(ref_u8: np.ndarray, img_u8: np.ndarray) -> float:
    """Peak signal-to-noise ratio in dB over all channels, peak 255; inf when identical.

    PSNR = 10 log10(255^2 / MSE), MSE the mean squared difference over every channel value.
    """
    _check_pair(ref_u8, img_u8)
    diff = ref_u8.astype(np.float64) - img_u8.astype(np.float64)
    mse = float(np.mean(diff * diff))
    if mse == 0.0:
        return float("inf")
    return float(10.0 * np.log10(255.0 * 255.0 / mse))


def flip_mean(ref_u8: np.ndarray, img_u8: np.ndarray) -> float:
    """Mean NVIDIA FLIP error in LDR mode (0 for identical images, at most 1).

    Both images are taken as sRGB-encoded and viewed at FLIP's default 67 pixels per degree.
    """
    _check_pair(ref_u8, img_u8)
    import flip_evaluator  # imported here: it takes a moment and only this function needs it

    reference = ref_u8.astype(np.float32) / np.float32(255.0)
    test = img_u8.astype(np.float32) / np.float32(255.0)
    _, mean, _ = flip_evaluator.evaluate(reference, test, "LDR", applyMagma=False)
    return float(mean)


def nonfinite_count(float_img: np.ndarray) -> int:
    """Number of pixels with at least one NaN or infinite channel (0 for integer images)."""
    img = np.asarray(float_img)
    if not np.issubdtype(img.dtype, np.floating):
        return 0
    finite = np.isfinite(img)
    if img.ndim == 3:
        finite = finite.all(axis=2)
    return int(np.count_nonzero(~finite))


def compare(ref: np.ndarray, img: np.ndarray, threshold: int = DEFAULT_THRESHOLD,
            max_bad_fraction: float = MAX_BAD_FRACTION, with_flip: bool = True
            ) -> dict[str, Any]:
    """Compare an image with its reference and say whether it passes.

    Either image may be uint8 or float (PFM values, encoded with `to_u8` first). An image
    passes when the sizes match, no pixel is NaN or infinite, and at most `max_bad_fraction`
    of pixels break the rule. A size mismatch is reported as a failure, not raised.

    Keys: passed, reason (why it failed, or ""), ref_size and size ((width, height)),
    pixels, threshold, max_bad_fraction, bad_fraction, bad_count, first_bad (a dict with
    x, y, expected, got, or None), psnr (dB; inf when identical), flip (None when
    with_flip is False), nonfinite (count in `img`). The metric keys are None after a
    size mismatch.
    """
    ref_size = (int(ref.shape[1]), int(ref.shape[0])) if ref.ndim >= 2 else None
    size = (int(img.shape[1]), int(img.shape[0])) if img.ndim >= 2 else None
    result: dict[str, Any] = {
        "passed": False, "reason": "", "ref_size": ref_size, "size": size, "pixels": None,
        "threshold": threshold, "max_bad_fraction": max_bad_fraction, "bad_fraction": None,
        "bad_count": None, "first_bad": None, "psnr": None, "flip": None,
        "nonfinite": nonfinite_count(img),
    }
    if ref.ndim != 3 or img.ndim != 3 or ref.shape[2] != 3 or img.shape[2] != 3:
        result["reason"] = (f"not RGB images: reference shape {ref.shape}, "
                            f"image shape {img.shape}")
        return result
    if ref.shape != img.shape:
        result["reason"] = f"size mismatch: expected {_size(ref)}, got {_size(img)}"
        return result
    ref_u8 = _as_u8(ref)
    img_u8 = _as_u8(img)
    fraction, count, first = pixel_rule(ref_u8, img_u8, threshold)
    result["pixels"] = int(ref.shape[0] * ref.shape[1])
    result["bad_fraction"] = fraction
    result["bad_count"] = count
    if first is not None:
        result["first_bad"] = {"x": first.x, "y": first.y, "expected": list(first.expected),
                               "got": list(first.got)}
    result["psnr"] = psnr(ref_u8, img_u8)
    if with_flip:
        result["flip"] = flip_mean(ref_u8, img_u8)
    reasons = []
    if result["nonfinite"]:
        reasons.append(f"{result['nonfinite']} pixels are NaN or infinite")
    if fraction > max_bad_fraction:
        where = f"; first at ({first.x}, {first.y})" if first is not None else ""
        reasons.append(f"{100 * fraction:.3f}% of pixels differ by more than {threshold} "
                       f"(allowed {100 * max_bad_fraction:g}%){where}")
    result["reason"] = "; ".join(reasons)
    result["passed"] = not reasons
    return result


DIFF_GAIN = 8  # the difference image multiplies |ref - img| by this, so small errors show
DIM_FACTOR = 0.35  # the error map shows the reference in grey at this brightness


def write_diff_images(ref: np.ndarray, img: np.ndarray, out_prefix: str | os.PathLike[str],
                      threshold: int = DEFAULT_THRESHOLD) -> tuple[Path, Path]:
    """Write `<prefix>_diff.png` and `<prefix>_errmap.png`; return their paths.

    The diff image is |ref - img| per channel times DIFF_GAIN, clamped to 255. The error map
    is the reference in dimmed grey with the pixels that break the rule painted pure red.
    Float images are encoded with `to_u8` first. Raises ValueError when the sizes differ.
    """
    ref_u8 = _as_u8(ref)
    img_u8 = _as_u8(img)
    _check_pair(ref_u8, img_u8)
    delta = np.abs(ref_u8.astype(np.int16) - img_u8.astype(np.int16))
    diff = np.clip(delta * DIFF_GAIN, 0, 255).astype(np.uint8)

    grey = ref_u8.astype(np.float32) @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
    dimmed = (grey * np.float32(DIM_FACTOR)).astype(np.uint8)
    errmap = np.repeat(dimmed[:, :, None], 3, axis=2)
    errmap[delta.sum(axis=2) > threshold] = (255, 0, 0)

    prefix = os.fspath(out_prefix)
    diff_path = imageio.write_png(f"{prefix}_diff.png", diff)
    errmap_path = imageio.write_png(f"{prefix}_errmap.png", errmap)
    return diff_path, errmap_path
