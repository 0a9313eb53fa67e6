"""Tests of grader.compare on images built so that each answer is known in advance."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from skimage.metrics import peak_signal_noise_ratio

from grader import compare, imageio


def grey(value: int, height: int = 10, width: int = 20) -> np.ndarray:
    return np.full((height, width, 3), value, dtype=np.uint8)


def textured(seed: int = 0, height: int = 48, width: int = 64) -> np.ndarray:
    return np.random.default_rng(seed).integers(20, 236, (height, width, 3), dtype=np.uint8)


def test_rule_counts_a_pixel_exactly_at_the_threshold_as_good() -> None:
    ref = grey(100)
    img = ref.copy()
    img[3, 4] = (102, 102, 101)  # |d| sum = 5: at the threshold, still good
    fraction, count, first = compare.pixel_rule(ref, img)
    assert (fraction, count, first) == (0.0, 0, None)


def test_rule_counts_a_pixel_one_above_the_threshold_as_bad() -> None:
    ref = grey(100)
    img = ref.copy()
    img[3, 4] = (102, 102, 102)  # sum 6
    fraction, count, first = compare.pixel_rule(ref, img)
    assert count == 1
    assert fraction == pytest.approx(1 / 200)
    assert first == (4, 3, (100, 100, 100), (102, 102, 102))


def test_rule_sums_absolute_differences_of_both_signs() -> None:
    ref = grey(100)
    img = ref.copy()
    img[0, 0] = (98, 102, 98)  # -2 +2 -2: sum of absolutes 6, signed sum -2
    img[0, 1] = (94, 100, 100)  # one channel alone over the threshold
    _, count, first = compare.pixel_rule(ref, img)
    assert count == 2
    assert (first.x, first.y) == (0, 0)


def test_rule_does_not_wrap_around_on_uint8() -> None:
    ref = grey(0)
    img = grey(255)
    fraction, count, _ = compare.pixel_rule(ref, img)
    assert (fraction, count) == (1.0, 200)
    assert compare.pixel_rule(img, ref)[1] == 200


def test_first_bad_pixel_is_first_in_row_major_order() -> None:
    ref = grey(50)
    img = ref.copy()
    img[7, 1] = 0  # later row, earlier column
    img[2, 15] = 0
    img[2, 18] = 0
    _, count, first = compare.pixel_rule(ref, img)
    assert count == 3
    assert (first.x, first.y) == (15, 2)
    assert first.expected == (50, 50, 50) and first.got == (0, 0, 0)


def test_rule_threshold_is_a_parameter() -> None:
    ref = grey(100)
    img = ref.copy()
    img[0, 0] = (101, 101, 101)
    assert compare.pixel_rule(ref, img, threshold=2)[1] == 1
    assert compare.pixel_rule(ref, img, threshold=3)[1] == 0


def test_rule_refuses_mismatched_sizes_with_a_clear_message() -> None:
    with pytest.raises(ValueError, match="size mismatch: reference is 20x10, image is 20x9"):
        compare.pixel_rule(grey(0), grey(0, height=9))


def test_psnr_of_identical_images_is_infinite() -> None:
    assert compare.psnr(textured(), textured()) == math.inf


def test_psnr_of_a_known_perturbation_matches_the_formula() -> None:
    ref = grey(100)
    img = ref.copy()
    img[0, 0, 0] = 110  # one channel value off by 10 among 600
    mse = 100 / 600
    expected = 10 * math.log10(255 ** 2 / mse)
    assert compare.psnr(ref, img) == pytest.approx(expected, rel=1e-12)
    assert compare.psnr(ref, img) == pytest.approx(
        peak_signal_noise_ratio(ref, img, data_range=255), rel=1e-12)


def test_psnr_falls_as_the_error_grows() -> None:
    ref = textured()
    values = [compare.psnr(ref, np.clip(ref.astype(int) + k, 0, 255).astype(np.uint8))
              for k in (1, 4, 16)]
    assert values[0] > values[1] > values[2]
    assert values[0] == pytest.approx(20 * math.log10(255), rel=1e-12)  # MSE exactly 1


def test_flip_of_identical_images_is_zero() -> None:
    assert compare.flip_mean(textured(), textured()) == 0.0


def test_flip_grows_with_the_error() -> None:
    ref = textured()
    noise = np.random.default_rng(1).standard_normal(ref.shape)
    values = []
    for sigma in (2, 10, 40):
        img = np.clip(ref + sigma * noise, 0, 255).astype(np.uint8)
        values.append(compare.flip_mean(ref, img))
    assert 0.0 < values[0] < values[1] < values[2] <= 1.0


def test_nonfinite_count_counts_pixels_with_nan_or_inf() -> None:
    img = np.zeros((4, 5, 3), dtype=np.float32)
    assert compare.nonfinite_count(img) == 0
    img[0, 0, 0] = np.nan
    img[0, 0, 2] = np.nan  # same pixel: still one
    img[1, 2, 1] = np.inf
    img[3, 4, 0] = -np.inf
    assert compare.nonfinite_count(img) == 3
    assert compare.nonfinite_count(grey(7)) == 0


def test_to_u8_follows_the_renderer_encoding() -> None:
    values = np.array([[[0.0, 1.0, 2.0], [0.5, -1.0, np.nan]]], dtype=np.float32)
    encoded = compare.to_u8(values)
    expected = [[[0, 255, 255], [int(0.5 ** 0.45 * 255), 0, 0]]]
    np.testing.assert_array_equal(encoded, np.array(expected, dtype=np.uint8))


def test_compare_passes_identical_images() -> None:
    result = compare.compare(textured(), textured())
    assert result["passed"] is True and result["reason"] == ""
    assert result["bad_count"] == 0 and result["first_bad"] is None
    assert result["psnr"] == math.inf and result["flip"] == 0.0
    assert result["size"] == result["ref_size"] == (64, 48)
    assert result["pixels"] == 64 * 48


def test_compare_passes_at_one_percent_and_fails_just_above() -> None:
    ref = grey(80, height=10, width=100)  # 1000 pixels: 1% is 10 pixels
    img = ref.copy()
    img.reshape(-1, 3)[:10] = 0
    assert compare.compare(ref, img, with_flip=False)["passed"] is True
    img.reshape(-1, 3)[10] = 0
    result = compare.compare(ref, img, with_flip=False)
    assert result["passed"] is False
    assert result["bad_count"] == 11
    assert result["first_bad"] == {"x": 0, "y": 0, "expected": [80, 80, 80], "got": [0, 0, 0]}
    assert "1.100%" in result["reason"] and "(0, 0)" in result["reason"]
    assert result["flip"] is None


def test_compare_reports_a_size_mismatch_as_a_failure() -> None:
    result = compare.compare(grey(0, 10, 20), grey(0, 10, 21))
    assert result["passed"] is False
    assert result["reason"] == "size mismatch: expected 20x10, got 21x10"
    assert result["bad_fraction"] is None and result["psnr"] is None


def test_compare_reports_non_rgb_input_as_a_failure() -> None:
    result = compare.compare(grey(0), np.zeros((10, 20), dtype=np.uint8))
    assert result["passed"] is False and "not RGB" in result["reason"]


def test_compare_fails_a_float_image_with_nan_even_when_bytes_match() -> None:
    floats = np.full((10, 20, 3), 0.25, dtype=np.float32)
    ref = compare.to_u8(floats)
    floats[5, 5, 1] = np.nan  # encodes to 0 and ref is 136 there: one bad pixel of 200
    result = compare.compare(ref, floats, with_flip=False)
    assert result["bad_count"] == 1
    assert result["nonfinite"] == 1
    assert result["passed"] is False and "NaN" in result["reason"]


def test_write_diff_images_marks_bad_pixels_red(tmp_path: Path) -> None:
    ref = grey(200)
    img = ref.copy()
    img[2, 3] = (190, 200, 200)  # bad: sum 10
    img[4, 5] = (199, 200, 200)  # good: sum 1
    diff_path, errmap_path = compare.write_diff_images(ref, img, tmp_path / "case")
    assert diff_path == tmp_path / "case_diff.png"
    assert errmap_path == tmp_path / "case_errmap.png"
    diff = imageio.read_png(diff_path)
    errmap = imageio.read_png(errmap_path)
    assert tuple(diff[2, 3]) == (10 * compare.DIFF_GAIN, 0, 0)
    assert tuple(diff[4, 5]) == (compare.DIFF_GAIN, 0, 0)
    assert tuple(diff[0, 0]) == (0, 0, 0)
    assert tuple(errmap[2, 3]) == (255, 0, 0)
    red = np.all(errmap == (255, 0, 0), axis=2)
    assert np.count_nonzero(red) == 1
    dimmed = errmap[0, 0]
    assert dimmed[0] == dimmed[1] == dimmed[2] and 0 < dimmed[0] < 200
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case_diff.png", "case_errmap.png"]


def test_write_diff_images_refuses_mismatched_sizes(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="size mismatch"):
        compare.write_diff_images(grey(0), grey(0, 11), tmp_path / "x")
    assert list(tmp_path.iterdir()) == []
