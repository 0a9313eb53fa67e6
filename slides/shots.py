"""shots.py: fail when a screenshot of a slide is empty (one colour, or next to nothing on it).

usage: python slides/shots.py SHOT.png ...
"""

from __future__ import annotations

import sys
from pathlib import Path

from PIL import Image, ImageStat

MIN_INK = 0.004  # the fraction of pixels that must differ from the page's background


def ink(path: Path) -> float:
    """The fraction of pixels that differ from the most common colour."""
    with Image.open(path) as im:
        rgb = im.convert("RGB").resize((320, 180))
    colours = rgb.getcolors(320 * 180) or []
    background = max(colours)[0] if colours else 0
    return 1 - background / (320 * 180)


def main(argv: list[str]) -> int:
    if not argv:
        print("slides: no screenshots to check", file=sys.stderr)
        return 1
    bad = 0
    for name in argv:
        path = Path(name)
        try:
            share = ink(path)
            spread = max(ImageStat.Stat(Image.open(path).convert("L")).stddev)
        except OSError as error:
            print(f"slides: {path}: not a picture: {error}", file=sys.stderr)
            bad += 1
            continue
        if share < MIN_INK or spread < 1:
            print(f"slides: {path}: the page is empty ({100 * share:.2f}% of it drawn)",
                  file=sys.stderr)
            bad += 1
    print(f"slides: {len(argv) - bad} of {len(argv)} screenshots show a slide")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
