"""figures.py: the two diagrams of the slides, drawn with Pillow at build time.

sphere_tracing(out)    a ray marched through a 2D scene: at every step the circle of the
                       distance to the nearest shape, inside which the ray cannot hit
enclosing_sphere(out)  early termination: a shape whose enclosing circle lies beyond the
                       nearest distance found so far is skipped; one whose circle reaches
                       inside it gets its exact distance
"""

from __future__ import annotations

import math
from pathlib import Path

from PIL import Image, ImageDraw, ImageFont

W, H, SS = 960, 440, 3  # output size; drawn SS times larger, then reduced (anti-aliasing)
INK, SHAPE, STEP, RAY, HIT, SKIP = ((30, 40, 60), (70, 110, 170), (240, 150, 40),
                                    (30, 40, 60), (210, 40, 40), (175, 180, 190))


def _font(px: int) -> ImageFont.ImageFont:
    try:
        return ImageFont.load_default(size=px * SS)
    except TypeError:  # a Pillow without FreeType: the fixed bitmap font
        return ImageFont.load_default()


class Canvas:
    """World coordinates (x right, y up) mapped onto the supersampled image."""

    def __init__(self, x0: float, x1: float, y0: float) -> None:
        self.scale = W * SS / (x1 - x0)
        self.x0, self.y1 = x0, y0 + H * SS / self.scale
        self.img = Image.new("RGB", (W * SS, H * SS), "white")
        self.d = ImageDraw.Draw(self.img)

    def px(self, x: float, y: float) -> tuple[float, float]:
        return (x - self.x0) * self.scale, (self.y1 - y) * self.scale

    def circle(self, c: tuple[float, float], r: float, outline=None, fill=None,
               width: float = 1.5) -> None:
        x, y = self.px(*c)
        rr = r * self.scale
        self.d.ellipse((x - rr, y - rr, x + rr, y + rr), outline=outline, fill=fill,
                       width=max(1, round(width * SS)))

    def line(self, a, b, fill, width: float = 2.0) -> None:
        self.d.line((*self.px(*a), *self.px(*b)), fill=fill, width=max(1, round(width * SS)))

    def polygon(self, points, fill=None, outline=None) -> None:
        self.d.polygon([self.px(*p) for p in points], fill=fill, outline=outline)

    def dot(self, c, r_px: float, fill) -> None:
        x, y = self.px(*c)
        r = r_px * SS
        self.d.ellipse((x - r, y - r, x + r, y + r), fill=fill)

    def text(self, c, s: str, px: int = 22, fill=INK, anchor: str = "mm") -> None:
        self.d.text(self.px(*c), s, font=_font(px), fill=fill, anchor=anchor)

    def save(self, out: Path) -> None:
        self.img.resize((W, H), Image.LANCZOS).save(out)


def _box_corners(c, half, angle):
    ca, sa = math.cos(angle), math.sin(angle)
    pts = []
    for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        x, y = sx * half[0], sy * half[1]
        pts.append((c[0] + ca * x - sa * y, c[1] + sa * x + ca * y))
    return pts


def _sd_box(p, c, half, angle):
    dx, dy = p[0] - c[0], p[1] - c[1]
    ca, sa = math.cos(-angle), math.sin(-angle)
    x, y = abs(ca * dx - sa * dy) - half[0], abs(sa * dx + ca * dy) - half[1]
    return math.hypot(max(x, 0), max(y, 0)) + min(max(x, y), 0)


def sphere_tracing(out: Path) -> None:
    cv = Canvas(-1.4, 12.4, -2.9)
    circles = [((1.9, -1.0), 0.55), ((4.3, 2.0), 1.0), ((3.6, -1.8), 0.75),
               ((7.6, 1.9), 0.9)]
    box = ((9.6, -0.9), (1.1, 0.8), 0.35)

    def nearest(p):
        d = [math.dist(p, c) - r for c, r in circles] + [_sd_box(p, *box)]
        return min(d), d.index(min(d))

    for c, r in circles:
        cv.circle(c, r, fill=SHAPE)
    cv.polygon(_box_corners(*box), fill=SHAPE)
    eye, angle = (0.0, 0.3), -0.1
    direction = (math.cos(angle), math.sin(angle))
    t, points = 0.0, []
    for _ in range(60):
        p = (eye[0] + t * direction[0], eye[1] + t * direction[1])
        d, which = nearest(p)
        points.append((p, d, which))
        if d < 1e-3 or t > 14:
            break
        t += d
    for p, d, _ in points[:-1]:
        cv.circle(p, d, outline=STEP, width=1.6)
    cv.line(eye, points[-1][0], RAY, 2.5)
    for p, _, _ in points[:-1]:
        cv.dot(p, 4.5, INK)
    # one step's radius, drawn towards the shape that sets it
    k = next(i for i, (_, _, w) in enumerate(points[1:-1], 1) if w < len(circles))
    p, d, which = points[k]
    c = circles[which][0]
    u = ((c[0] - p[0]) / math.dist(p, c), (c[1] - p[1]) / math.dist(p, c))
    tip = (p[0] + d * u[0], p[1] + d * u[1])
    cv.line(p, tip, STEP, 2.5)
    cv.text(((p[0] + tip[0]) / 2 + 0.25, (p[1] + tip[1]) / 2), "d", 26, INK, "lm")
    cv.dot(points[-1][0], 7, HIT)
    cv.dot(eye, 7, INK)
    cv.text((eye[0], eye[1] + 0.45), "camera", 22)
    cv.text((points[-1][0][0] - 0.1, points[-1][0][1] + 0.55), "hit", 22, HIT)
    cv.text((5.5, -2.6), f"{len(points) - 1} steps; no surface lies inside a circle, so the "
            "ray may advance by its radius d", 21)
    cv.save(out)


def enclosing_sphere(out: Path) -> None:
    cv = Canvas(-0.9, 12.1, -3.1)
    p = (1.4, 0.0)
    near = ((3.9, 1.0), 0.8)  # the nearest shape so far: a sphere
    best = math.dist(p, near[0]) - near[1]
    far_box = ((9.0, 1.1), (0.9, 0.6), 0.5)
    close_box = ((3.0, -1.9), (0.7, 0.45), -0.4)
    r_far, r_close = math.hypot(*far_box[1]), math.hypot(*close_box[1])
    assert math.dist(p, far_box[0]) - r_far >= best > math.dist(p, close_box[0]) - r_close
    cv.circle(p, best, outline=STEP, fill=(253, 240, 220), width=2.0)
    cv.circle(near[0], near[1], fill=SHAPE)
    cv.circle(far_box[0], r_far, outline=SKIP, width=2.0)
    cv.polygon(_box_corners(*far_box), fill=SKIP)
    cv.circle(close_box[0], r_close, outline=SHAPE, width=2.0)
    cv.polygon(_box_corners(*close_box), fill=SHAPE)
    cv.line(p, far_box[0], SKIP, 1.5)
    cv.dot(p, 7, INK)
    cv.text((p[0] - 0.1, p[1] - 0.45), "p", 24)
    cv.text((p[0], p[1] + best + 0.35), "nearest distance so far", 22, (170, 100, 20))
    cv.text((far_box[0][0], far_box[0][1] - r_far - 0.4),
            "enclosing circle beyond it: skipped", 22, (120, 125, 135))
    cv.text((close_box[0][0] + r_close + 0.3, close_box[0][1]),
            "enclosing circle reaches inside: exact distance", 22, SHAPE, "lm")
    cv.save(out)


if __name__ == "__main__":
    import sys
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
    sphere_tracing(folder / "sphere-tracing.png")
    enclosing_sphere(folder / "enclosing-sphere.png")
