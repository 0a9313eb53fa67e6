"""deck.py: expand the slide sources (slides/decks/*.md) into Marp markdown.

usage: python slides/deck.py --out build/slides/md [--metrics build/slides/data/metrics.json]
                             [DECK.md ...]

Every source gives two decks: the lecture, before the lab (the idea, the starter, what to
measure, the paper's effect), and the review, after the deadline (the solution's code and
its measured effect): build/slides/md/NAME-lecture.md and NAME-review.md, or NAME.md alone
when the two are the same. A slide holding the line `<!-- review -->` is in the review only,
one holding `<!-- lecture -->` in the lecture only; every other slide is in both. The
lecture of lab N (labN.md; intro.md comes before lab 1) may quote no code that the student
of lab N writes: a {{code}} from solutions/labM, M >= N, must be lines of the starter
labs/labN as well, a {{diff}} may not lead into such a solution, and {{effect}} is the
review's; the build stops otherwise.

A source is Marp markdown with placeholders in double braces. On a line of its own:

    {{code FILE NAME}}            the definition NAME in FILE (quote.py), as it is, in a
                                  fenced C block; a long one continues on further slides
    {{diff OLD NEW NAME}}         NAME in OLD and in NEW as a unified diff, both whole
    {{effect N [KEY ...]}}        the measured numbers of stage N beside stage N-1 (review)
    {{starter N}}                 what lab N starts from: stage N-1's numbers, the counter
                                  the lab is graded on, the paper's effect (lecture)
    {{ladder}}                    every stage's numbers in one table
    {{picture N}}                 stage N's picture beside its changes from stage N-1
    {{steps}}                     the baseline picture beside the step heat map
    {{figure NAME}}               a diagram drawn by figures.py

and inside text: {{m KEY N}} (a metric of stage N), {{x KEY A B}} (stage A's KEY over stage
B's, as a factor), {{q KEY}} (a figure of the measured table, docs/measured/),
{{tol KEY.PATH}} (a value of grader/tolerances.toml), {{lesson N}}, {{tier NAME}} (the labs
of a picture tier), {{scene}}, {{size}}, {{how}} (where the numbers come from), {{cpu}};
{{source}} on a line of its own makes the slide's footer say where its numbers come from.
FILE paths are relative to the repository root. A placeholder that cannot be resolved stops
the build: a slide never shows a stale or made-up value.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(1, str(Path(__file__).resolve().parents[1]))  # the repository: grader.csource

import quote  # noqa: E402  (beside this file)
from bench.common import sig3  # noqa: E402  (the measured table's format of a figure)

ROOT = Path(__file__).resolve().parent.parent
DECKS = Path(__file__).resolve().parent / "decks"
TOLERANCES = ROOT / "grader" / "tolerances.toml"

# The layout of theme/lab.css, in pixels: the content box and the code's metrics.
CONTENT_W, CONTENT_H = 1280 - 2 * 56, 720 - 34 - 46
HEADING_H = 38 * 1.25 + 14
TEXT_LINE_H = 26 * 1.45
TEXT_CHARS = 78           # characters of running text in one line of the content box
CODE_TEXT_RATIO = 18 * 1.25 / TEXT_LINE_H  # a literal code line, in lines of text
CODE_LINE = 1.25          # line height in em
CODE_CHAR = 0.602         # advance of DejaVu Sans Mono in em
CODE_PAD_W, CODE_PAD_H = 1.6, 1.0 + 16 / 18  # padding (em), margins (em at 18 px)
CODE_MAX_PX, CODE_MIN_PX = 24, 16

PLACEHOLDER = re.compile(r"\{\{\s*([^{}]*?)\s*\}\}")
FENCE = re.compile(r"^(`{3,}|~{3,})")

METRIC_NAMES = {
    "seconds": "time",
    "flops": "flops (weighted)",
    "march_flops": "flops in the march",
    "sqrt": "square roots",
    "exact_evals": "exact distances",
    "bound_evals": "enclosing-sphere tests",
    "mvm": "matrix-vector products",
    "steps": "march steps",
    "flops_per_cycle": "flops per cycle",
}
EFFECT_ROWS = ("seconds", "flops", "sqrt", "exact_evals", "bound_evals", "mvm", "steps")
# The grader's work metric of a lab (tolerances.toml) and the counter it divides by steps.
WORK_METRIC_KEY = {"march_flops_per_step": "march_flops", "march_sqrt_per_step": "sqrt",
                   "exact_evals_per_step": "exact_evals", "mvm_per_step": "mvm",
                   "bound_evals_per_step": "bound_evals"}


class DeckError(ValueError):
    """A placeholder that cannot be resolved; the message says where."""


@dataclass
class Context:
    """What the placeholders read: the measurements (None: no measurement available,
    allowed only where a deck needs none) and the grader's tolerances."""

    metrics: dict[str, Any] | None
    tolerances: dict[str, Any]
    root: Path = ROOT
    quotes: list[dict[str, Any]] = field(default_factory=list)  # every quote made, for tests
    version: str = "review"  # "lecture" (before the lab) or "review" (after the deadline)
    lab: int | None = None   # the deck's lab (labN.md); the lecture hides its solution

    def figure(self, key: str) -> str:
        """A figure of the measured table (the text the READMEs quote)."""
        figures = (self.metrics or {}).get("figures")
        if figures is None:
            raise DeckError("no measured table (slides/measure.py reads docs/measured/)")
        if key not in figures:
            raise DeckError(f"the measured table has no figure {key}")
        return str(figures[key]["text"])

    def measured(self, key: str) -> dict[str, Any]:
        if not self.metrics:
            raise DeckError("no measurements (run slides/measure.py first)")
        return self.metrics[key]

    @property
    def numbers(self) -> dict[str, Any]:
        return self.measured("numbers")

    @property
    def pictures(self) -> dict[str, Any]:
        return self.measured("pictures")

    def stage(self, n: int) -> dict[str, Any] | None:
        return self.numbers["stages"].get(str(n))

    def value(self, key: str, n: int) -> float | None:
        s = self.stage(n)
        if s is None:
            return None
        if key not in s and key not in METRIC_NAMES:
            raise DeckError(f"unknown metric {key!r}")
        v = s.get(key)
        return None if v is None else float(v)

    def lesson(self, n: int) -> str:
        try:
            return str(self.tolerances["labs"][str(n)]["lesson"])
        except KeyError:
            raise DeckError(f"grader/tolerances.toml has no [labs.{n}] lesson") from None

    def ladder(self) -> list[int]:
        if self.metrics:
            return [int(s) for s in self.metrics["ladder"]]
        return sorted(int(k) for k in self.tolerances.get("labs", {}))


# --------------------------------------------------------------------------- formatting

def fmt_count(v: float | None) -> str:
    if v is None:
        return "n/a"
    for unit, scale in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if abs(v) >= scale:
            return f"{sig3(v / scale)} {unit}"
    return f"{int(v)}" if v == int(v) else sig3(v)


def fmt_seconds(v: float | None) -> str:
    if v is None:
        return "n/a"
    return f"{sig3(v * 1000)} ms" if v < 1 else f"{sig3(v)} s"


def fmt_metric(key: str, v: float | None) -> str:
    if key == "seconds":
        return fmt_seconds(v)
    if key == "flops_per_cycle":
        return "n/a" if v is None else f"{v:.2f}"
    return fmt_count(v)


def fmt_factor(x: float) -> str:
    return f"{sig3(x)}×"


def change(key: str, old: float | None, new: float | None) -> str:
    """How a metric moved from the old stage to the new, in words."""
    if old is None or new is None:
        return ""
    if old == new or old and abs(new / old - 1) < 0.005:
        return "unchanged" if old == new else "about the same"
    if old == 0:
        return "new"
    if new == 0:
        return "none left"
    down, up = {"seconds": ("faster", "slower"),
                "flops_per_cycle": ("lower", "higher")}.get(key, ("fewer", "more"))
    return f"{fmt_factor(old / new)} {down}" if new < old else f"{fmt_factor(new / old)} {up}"


# --------------------------------------------------------------------------- code blocks

@dataclass
class Slide:
    lines: list[str]

    @property
    def heading(self) -> str:
        for line in self.lines:
            if line.startswith("# "):
                return line[2:].strip()
        return ""

    def text_lines(self) -> int:
        """Lines of running text the slide shows besides its heading and placeholders,
        wrapped as the theme wraps them: how much room a code block must leave free."""
        lines, fenced, block = 0.0, False, ""
        items: list[str] = []
        for line in self.lines + [""]:
            s = line.strip()
            if FENCE.match(s):
                fenced = not fenced
                lines += 0.5
                continue
            if fenced:
                lines += CODE_TEXT_RATIO
                continue
            starts = re.match(r"([-*+]|\d+\.)\s", s) or s.startswith("|")
            if not s or starts or s.startswith("# ") or s.startswith("<"):
                if block:
                    items.append(block)
                block = ""
            if not s or s.startswith("# ") or s.startswith("<"):
                continue
            if PLACEHOLDER.fullmatch(s) and s.split()[0].lstrip("{") in BLOCKS:
                continue
            block = f"{block} {s}" if block else s
        for text in items:
            lines += max(1, -(-len(PLACEHOLDER.sub("0000", text)) // TEXT_CHARS))
        return lines


def room_height(text_lines: float) -> float:
    """Pixels left for code on a slide below its heading and text_lines of text."""
    return CONTENT_H - HEADING_H - TEXT_LINE_H * text_lines


def code_font(lines: list[str], text_lines: float) -> tuple[int, int]:
    """(font px, most lines per slide) for a code block on a slide with text_lines of text."""
    room_h = room_height(text_lines)
    cols = max([len(line) for line in lines] + [40])
    by_width = CONTENT_W / (CODE_CHAR * cols + CODE_PAD_W)
    font = min(CODE_MAX_PX, by_width)
    per_slide = int((room_h / CODE_MIN_PX - CODE_PAD_H) / CODE_LINE)
    if per_slide < 4:
        raise DeckError(f"no room for code below {text_lines:.0f} lines of text")
    return int(font), per_slide


def fence_for(lines: list[str]) -> str:
    longest = max([len(m.group(0)) for ln in lines if (m := re.match(r"\s*(`+)", ln))] + [0])
    return "`" * max(3, longest + 1)


def code_slides(lines: list[str], lang: str, slide: Slide, prefixed: bool) -> str:
    """The block, split over as many slides as its length needs (all but the first are
    'continued' slides with the same heading)."""
    text_lines = slide.text_lines()
    _, per_slide = code_font(lines, text_lines)
    parts = quote.split(lines, per_slide, prefixed=prefixed)
    out = []
    for k, part in enumerate(parts):
        if k:
            out.append(f"\n---\n\n# {slide.heading} (continued)\n")
            text_lines = 0
        font, _ = code_font(part, text_lines)
        font = min(font, int(room_height(text_lines) / ((len(part) + CODE_PAD_H) * CODE_LINE)))
        fence = fence_for(part)
        out.append(f"<style scoped>pre {{ font-size: {font}px; }}</style>\n\n"
                   f"{fence}{lang}\n" + "\n".join(part) + f"\n{fence}")
    return "\n".join(out)


def block_code(ctx: Context, slide: Slide, args: list[str]) -> str:
    if len(args) != 2:
        raise DeckError("usage: {{code FILE NAME}}")
    path, name = args
    lines = quote.quote(ctx.root / path, name)
    if ctx.version == "lecture" and not lecture_may_show(ctx, path, lines):
        raise DeckError(f"{path} {name} is code that lab {ctx.lab} asks for: quote it on a "
                        "review slide (<!-- review -->)")
    ctx.quotes.append({"kind": "code", "file": path, "name": name, "lines": lines})
    return code_slides(lines, "c", slide, prefixed=False)


def solution_stage(path: str) -> int | None:
    """N for a file of solutions/labN/, else None."""
    m = re.fullmatch(r"solutions/lab(\d+)/[^/]+", path)
    return int(m.group(1)) if m else None


def lecture_may_show(ctx: Context, path: str, lines: list[str]) -> bool:
    """Whether the lecture of ctx.lab may quote these lines of path: anything but a
    solution at or past the lab, unless the lab's starter holds the very same lines."""
    stage = solution_stage(path)
    if ctx.lab is None or stage is None or stage < ctx.lab:
        return True
    starter = ctx.root / "labs" / f"lab{ctx.lab}" / Path(path).name
    if not starter.is_file():
        return False
    text = starter.read_text(encoding="utf-8").split("\n")
    return any(text[i:i + len(lines)] == lines for i in range(len(text) - len(lines) + 1))


def block_diff(ctx: Context, slide: Slide, args: list[str]) -> str:
    if len(args) != 3:
        raise DeckError("usage: {{diff OLD NEW NAME}}")
    old_path, new_path, name = args
    stage = solution_stage(new_path)
    if ctx.version == "lecture" and ctx.lab is not None and stage is not None and (
            stage >= ctx.lab):
        raise DeckError(f"a diff into {new_path} shows what lab {ctx.lab} asks for: put it "
                        "on a review slide (<!-- review -->)")
    old = quote.quote(ctx.root / old_path, name)
    new = quote.quote(ctx.root / new_path, name)
    lines = quote.diff_lines(old, new)
    if not any(ln[:1] in "+-" for ln in lines):
        raise DeckError(f"{name} is the same in {old_path} and {new_path}: nothing to show")
    ctx.quotes.append({"kind": "diff", "old": old_path, "new": new_path, "name": name,
                       "lines": lines})
    return code_slides(lines, "diff", slide, prefixed=True)


# --------------------------------------------------------------------------- tables

def not_measured(ctx: Context, stages: list[int]) -> str:
    missing = [s for s in stages if ctx.stage(s) is None]
    if not missing:
        return ""
    names = ", ".join(f"stage {s}" for s in missing)
    return (f"\n\n{names}: not measured, its renderer cannot run on this machine "
            f"(`make bench` on one that can fills `build/bench/results.csv`).")


def block_effect(ctx: Context, slide: Slide, args: list[str]) -> str:
    if not args or any(a not in METRIC_NAMES for a in args[1:]):
        raise DeckError("usage: {{effect N [EXTRA_METRIC ...]}}")
    n = int(args[0])
    if ctx.version == "lecture" and ctx.lab is not None and n >= ctx.lab:
        raise DeckError(f"stage {n}'s measured effect is the review's: use {{{{starter "
                        f"{n}}}}} in the lecture, or mark the slide <!-- review -->")
    keys = EFFECT_ROWS + tuple(args[1:])
    ladder = ctx.ladder()
    prev = ladder[ladder.index(n) - 1] if ladder.index(n) > 0 else None
    lab = ctx.tolerances.get("labs", {}).get(str(n), {})
    graded = WORK_METRIC_KEY.get(lab.get("work_metric", ""))
    rows = []
    if prev is None:
        rows.append("| | stage 1 | per march step |")
        rows.append("| --- | ---: | ---: |")
        steps = ctx.value("steps", n)
        for key in keys:
            v = ctx.value(key, n)
            per = "" if key in ("seconds", "steps") or v is None or not steps else \
                fmt_count(v / steps)
            rows.append(f"| {METRIC_NAMES[key]} | {fmt_metric(key, v)} | {per} |")
    else:
        rows.append(f"| | stage {prev} | stage {n} | |")
        rows.append("| --- | ---: | ---: | --- |")
        for key in keys:
            a, b = ctx.value(key, prev), ctx.value(key, n)
            name = METRIC_NAMES[key]
            moved = change(key, a, b)
            if key == "seconds" or key == graded:
                name, moved = f"**{name}**", f"**{moved}**" if moved else ""
            rows.append(f"| {name} | {fmt_metric(key, a)} | {fmt_metric(key, b)} | {moved} |")
    note = ""
    if graded:
        note = (f"\n\nIn bold: the time and the counter lab {n} is graded on, "
                f"`{lab['work_metric']}`.")
    elif lab.get("work_metric") == "ymm":
        note = (f"\n\nLab {n}'s work points come from the binary instead: at least "
                f"{lab.get('ymm_min', 'some')} 256-bit instructions in its own functions.")
    return ("\n".join(rows) + note
            + not_measured(ctx, [s for s in (prev, n) if s is not None]))


def block_starter(ctx: Context, slide: Slide, args: list[str]) -> str:
    """What lab N starts from: stage N-1's numbers, per step too, the graded counter, and
    the paper's effect of the step (the measured table's paper.xN)."""
    if len(args) != 1:
        raise DeckError("usage: {{starter N}}")
    n = int(args[0])
    ladder = ctx.ladder()
    if n not in ladder or ladder.index(n) == 0:
        raise DeckError(f"lab {n} has no starter stage in the ladder {ladder}")
    prev = ladder[ladder.index(n) - 1]
    lab = ctx.tolerances.get("labs", {}).get(str(n), {})
    graded = WORK_METRIC_KEY.get(lab.get("work_metric", ""))
    steps = ctx.value("steps", prev)
    rows = [f"| | stage {prev}, your starter | per march step |", "| --- | ---: | ---: |"]
    for key in EFFECT_ROWS:
        v = ctx.value(key, prev)
        per = "" if key in ("seconds", "steps") or v is None or not steps else \
            fmt_count(v / steps)
        name = f"**{METRIC_NAMES[key]}**" if key in ("seconds", graded) else METRIC_NAMES[key]
        rows.append(f"| {name} | {fmt_metric(key, v)} | {per} |")
    figures = (ctx.metrics or {}).get("figures", {})
    paper = figures.get(f"paper.x{n}")
    note = f"\n\nThe paper measured {paper['text']} for this step." if paper else ""
    if graded:
        note += f" Graded: the time, and `{lab['work_metric']}` (in bold)."
    elif lab.get("work_metric"):
        note += f" Graded: the time, and the `{lab['work_metric']}` check of the binary."
    return "\n".join(rows) + note + not_measured(ctx, [prev])


def block_ladder(ctx: Context, slide: Slide, args: list[str]) -> str:
    rows = ["| stage | lesson | time | vs previous | vs stage 1 | flops | exact distances |",
            "| ---: | --- | ---: | ---: | ---: | ---: | ---: |"]
    ladder = ctx.ladder()
    first = ctx.value("seconds", ladder[0])
    prev_t = None
    for n in ladder:
        t = ctx.value("seconds", n)
        vs_prev = fmt_factor(prev_t / t) if t and prev_t else ""
        vs_first = fmt_factor(first / t) if t and first else ""
        rows.append(f"| {n} | {ctx.lesson(n)} | {fmt_seconds(t)} | {vs_prev} | {vs_first} | "
                    f"{fmt_count(ctx.value('flops', n))} | "
                    f"{fmt_count(ctx.value('exact_evals', n))} |")
        prev_t = t
    return "\n".join(rows) + not_measured(ctx, ladder)


# --------------------------------------------------------------------------- pictures

def _pixels(cmp: dict[str, Any]) -> str:
    pct = 100 * cmp["bad"] / cmp["pixels"]
    return f"{cmp['changed']} pixels changed, {cmp['bad']} ({pct:.2f}%) beyond the tolerance"


def block_picture(ctx: Context, slide: Slide, args: list[str]) -> str:
    if len(args) != 1:
        raise DeckError("usage: {{picture N}}")
    n = int(args[0])
    pics = ctx.pictures
    p = pics["stages"].get(str(n))
    if p is None:
        return (f"Stage {n}'s renderer cannot run on this machine, so its picture is not "
                "rendered here.")
    if "vs_prev" not in p:
        return block_steps(ctx, slide, [])
    tol = ctx.metrics["tolerance"]
    lab = ctx.tolerances.get("labs", {}).get(str(n), {})
    tiers = ctx.tolerances.get("picture", {})
    prev_rule = ""
    if lab.get("tier") in tiers and tiers[lab["tier"]].get("against") == "starter":
        prev_rule = f" (allowed: {100 * tiers[lab['tier']]['max_bad_fraction']:.3g}%)"
    first = min(int(s) for s in pics["stages"])
    against_first = ""
    if "vs_first" in p and n - 1 != first:
        against_first = (f"; against stage {first}: {_pixels(p['vs_first'])} (allowed: "
                         f"{100 * tol['max_bad_fraction']:.3g}%)")
    elif n - 1 == first:
        prev_rule = prev_rule or f" (allowed: {100 * tol['max_bad_fraction']:.3g}%)"
    return (f"<!-- _class: pictures -->\n\n"
            f"| ![w:560](img/stage{n}.png) | ![w:560](img/diff{n}.png) |\n"
            f"| --- | --- |\n"
            f"| stage {n}: `{pics['scene']}` at {pics['width']}×{pics['height']}, "
            f"{p['nonfinite']} non-finite pixels "
            f"| amber: changed, red: \\|ΔR\\| + \\|ΔG\\| + \\|ΔB\\| > {tol['threshold']}. "
            f"Against stage {n - 1}: {_pixels(p['vs_prev'])}{prev_rule}{against_first} |")


def block_steps(ctx: Context, slide: Slide, args: list[str]) -> str:
    pics = ctx.pictures
    first = min(int(s) for s in pics["stages"])
    pixels = pics["width"] * pics["height"]
    mean = pics["primary_steps"] / pixels
    return (f"<!-- _class: pictures -->\n\n"
            f"| ![w:560](img/stage{first}.png) | ![w:560](img/steps.png) |\n"
            f"| --- | --- |\n"
            f"| stage {first}, `{pics['scene']}` ({pics['objects']} objects) at "
            f"{pics['width']}×{pics['height']}; {100 * pics['hits'] / pixels:.0f}% of the "
            f"pixels hit an object | march steps of each camera ray (bright: many): "
            f"{mean:.1f} on average, every one of them a distance to every object |")


def block_figure(ctx: Context, slide: Slide, args: list[str]) -> str:
    if len(args) != 1 or not re.fullmatch(r"[a-z-]+", args[0]):
        raise DeckError("usage: {{figure NAME}}")
    return f"![w:1000](img/{args[0]}.png)"


def block_source(ctx: Context, slide: Slide, args: list[str]) -> str:
    """The slide's footer: where its numbers come from."""
    n = ctx.numbers
    text = f"{n['scene']}, {n['width']}×{n['height']}: {n['how']}"
    return f"<!-- _footer: {json.dumps(text)} -->"


BLOCKS = {"source": block_source, "code": block_code, "diff": block_diff, "effect": block_effect,
          "starter": block_starter, "ladder": block_ladder, "picture": block_picture,
          "steps": block_steps, "figure": block_figure}


# --------------------------------------------------------------------------- inline

def tol_value(ctx: Context, dotted: str) -> Any:
    node: Any = ctx.tolerances
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise DeckError(f"grader/tolerances.toml has no {dotted}")
        node = node[part]
    return node


def inline(ctx: Context, words: list[str]) -> str:
    head, args = words[0], words[1:]
    if head == "m" and len(args) == 2:
        return fmt_metric(args[0], ctx.value(args[0], int(args[1])))
    if head == "x" and len(args) == 3:
        a, b = ctx.value(args[0], int(args[1])), ctx.value(args[0], int(args[2]))
        return "n/a" if not a or not b else fmt_factor(a / b)
    if head == "q" and len(args) == 1:
        return ctx.figure(args[0])
    if head == "tol" and len(args) == 1:
        v = tol_value(ctx, args[0])
        if isinstance(v, float) and args[0].endswith("fraction"):
            return f"{100 * v:.3g}%"
        return str(v)
    if head == "tier" and len(args) == 1:
        labs = ctx.tolerances.get("labs", {})
        found = [k for k in sorted(labs, key=int) if labs[k].get("tier") == args[0]]
        if not found:
            raise DeckError(f"no lab of tier {args[0]!r} in grader/tolerances.toml")
        return ", ".join(found[:-1]) + (" and " if len(found) > 1 else "") + found[-1]
    if head == "lesson" and len(args) == 1:
        return ctx.lesson(int(args[0]))
    if head == "scene" and not args:
        return f"`{ctx.numbers['scene']}` ({ctx.numbers['objects']} objects)"
    if head == "size" and not args:
        return f"{ctx.numbers['width']}×{ctx.numbers['height']}"
    if head == "how" and not args:
        return str(ctx.numbers["how"])
    if head == "cpu" and not args:
        return str(ctx.numbers.get("cpu", "unknown CPU"))
    raise DeckError(f"unknown placeholder {{{{{' '.join(words)}}}}}")


# --------------------------------------------------------------------------- decks

def split_slides(text: str) -> tuple[str, list[Slide]]:
    """(front matter with its fences, slides) of a Marp source."""
    lines = text.split("\n")
    front = ""
    if lines and lines[0] == "---":
        end = lines.index("---", 1)
        front = "\n".join(lines[:end + 1])
        lines = lines[end + 1:]
    slides, current, fenced = [], [], False
    for line in lines:
        if FENCE.match(line.strip()):
            fenced = not fenced
        if line == "---" and not fenced:
            slides.append(Slide(current))
            current = []
        else:
            current.append(line)
    slides.append(Slide(current))
    return front, slides


VERSIONS = ("lecture", "review")
VERSION_MARK = re.compile(r"^<!--\s*(lecture|review)\s*-->$")


def slide_version(slide: Slide) -> str | None:
    """The version a slide is marked for, or None for both."""
    marks = {m.group(1) for line in slide.lines if (m := VERSION_MARK.match(line.strip()))}
    if len(marks) > 1:
        raise DeckError(f"slide {slide.heading!r} is marked both lecture and review")
    return marks.pop() if marks else None


def deck_lab(name: str) -> int | None:
    """The lab of a deck: labN.md is lab N, intro.md comes before lab 1, others none."""
    m = re.fullmatch(r"lab(\d+)\.md", name)
    return int(m.group(1)) if m else 1 if name == "intro.md" else None


def expand(text: str, ctx: Context, name: str = "deck") -> str:
    """The Marp markdown of one source, in ctx.version."""
    front, slides = split_slides(text)
    out_slides = []
    for number, slide in enumerate(slides, 1):
        try:
            version = slide_version(slide)
        except DeckError as error:
            raise DeckError(f"{name}, slide {number}: {error}") from None
        if version is not None and version != ctx.version:
            continue
        out, fenced = [], False
        for line in slide.lines:
            if VERSION_MARK.match(line.strip()):
                continue
            where = f"{name}, slide {number}"
            if FENCE.match(line.strip()):
                fenced = not fenced
            if fenced:
                out.append(line)
                continue
            m = PLACEHOLDER.fullmatch(line.strip())
            words = m.group(1).split() if m else []
            try:
                if words and words[0] in BLOCKS:
                    out.append(BLOCKS[words[0]](ctx, slide, words[1:]))
                else:
                    out.append(PLACEHOLDER.sub(lambda mm: inline(ctx, mm.group(1).split()),
                                               line))
            except (DeckError, quote.QuoteError, ValueError, KeyError) as error:
                raise DeckError(f"{where}: {line.strip()}: {error}") from None
        out_slides.append("\n".join(out))
    body = "\n---\n".join(out_slides)
    return (front + "\n" if front else "") + body


def load_tolerances(path: Path = TOLERANCES) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise DeckError(f"{path}: {error.strerror}") from None


def title_of(markdown: str) -> str:
    for line in markdown.split("\n"):
        if line.startswith("# "):
            return re.sub(r"[*_`]", "", line[2:]).strip()
    return ""


INDEX = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>Sphere-tracing lab: slides</title>
<style>body{{font:18px/1.5 system-ui,sans-serif;max-width:46em;margin:3em auto;color:#1e2838}}
a{{color:#1f3b66}} li{{margin:.3em 0}} p{{color:#5a6474}}</style></head><body>
<h1>Sphere-tracing lab: the lecture decks</h1>
<ul>
{items}
</ul>
<p>Keys in a deck: arrows or space to move, <b>f</b> full screen, <b>p</b> presenter view.
Numbers: {how}.</p>
</body></html>
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="folder of the Marp markdown")
    ap.add_argument("--metrics", type=Path, default=None)
    ap.add_argument("--index", type=Path, default=None, help="also write this index.html")
    ap.add_argument("decks", nargs="*", type=Path)
    args = ap.parse_args(argv)
    metrics = json.loads(args.metrics.read_text(encoding="utf-8")) if args.metrics else None
    tolerances = load_tolerances()
    decks = args.decks or sorted(DECKS.glob("*.md"))
    args.out.mkdir(parents=True, exist_ok=True)
    items, written, quotes = [], set(), 0
    try:
        for src in decks:
            text = src.read_text(encoding="utf-8")
            made = {}
            for version in VERSIONS:
                ctx = Context(metrics, tolerances, version=version, lab=deck_lab(src.name))
                made[version] = expand(text, ctx, f"{src.name} ({version})")
                quotes += len(ctx.quotes)
            if made["lecture"] == made["review"]:
                names = {src.stem: made["review"]}
                links = f'<a href="{src.stem}.html">{title_of(made["review"])}</a>'
            else:
                names = {f"{src.stem}-{v}": md for v, md in made.items()}
                links = (f'{title_of(made["lecture"])}: <a href="{src.stem}-lecture.html">'
                         f'lecture</a> (before the lab) · <a href="{src.stem}-review.html">'
                         'review</a> (after the deadline: the solution)')
            for stem, md in names.items():
                target = args.out / f"{stem}.md"
                if not target.exists() or target.read_text(encoding="utf-8") != md:
                    target.write_text(md, encoding="utf-8")  # untouched when unchanged
                written.add(target.name)
            items.append(f"<li>{links}</li>")
    except DeckError as error:
        print(f"slides: {error}", file=sys.stderr)
        return 1
    for stale in args.out.glob("*.md"):  # a deck renamed or no longer in two versions
        if stale.name not in written and not args.decks:
            stale.unlink()
    if args.index:
        how = ctx.numbers["how"] if metrics else "none"
        args.index.write_text(INDEX.format(items="\n".join(items), how=how), encoding="utf-8")
    print(f"slides: {len(decks)} sources, {len(written)} decks, {quotes} quotes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
