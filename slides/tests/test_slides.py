"""Tests of the slide generator: every quoted line is the source's line, exactly.

They need neither Node nor Chromium nor a built renderer: the decks are expanded with made-up
measurements, and every code block of the result is checked against the files it names.
"""

from __future__ import annotations

import csv
import re
import sys
from pathlib import Path

import pytest

SLIDES = Path(__file__).resolve().parent.parent
ROOT = SLIDES.parent
sys.path.insert(0, str(SLIDES))

import deck  # noqa: E402  (slides/ is put on the path above)
import quote  # noqa: E402

DECKS = sorted((SLIDES / "decks").glob("*.md"))
BLOCK = re.compile(r"^(`{3,})(\w*)\n(.*?)\n\1$", re.S | re.M)


def fake_metrics(stages: list[int]) -> dict:
    """Measurements of the shape measure.py writes, with values no slide could confuse
    with real ones."""
    numbers = {str(s): {"seconds": 1.0 / s, "flops": 1e9 / s, "march_flops": 9e8 / s,
                        "sqrt": 1e6 / s, "steps": 1e6, "exact_evals": 5e7 / s,
                        "bound_evals": 5e7 if s >= 4 else 0, "mvm": 5e7 / s,
                        "normals": 1e4, "flops_per_cycle": 1.0 + s, "runs": 5}
               for s in stages}
    cmp = {"bad": 3, "changed": 30, "pixels": 129600, "max_diff": 9}
    pictures = {str(s): {"nonfinite": 0, "hits": 1000, "primary_steps": 20000}
                for s in stages}
    for s in stages[1:]:
        pictures[str(s)].update(vs_prev=cmp, vs_first=cmp)
    return {
        "ladder": stages, "stages": stages,
        "numbers": {"scene": "mixed_50", "objects": 51, "width": 240, "height": 135,
                    "how": "made up for a test", "cpu": "test CPU", "stages": numbers},
        "pictures": {"scene": "mixed_50", "width": 480, "height": 270, "objects": 51,
                     "hits": 1000, "primary_steps": 20000, "stages": pictures},
        "tolerance": {"threshold": 5, "max_bad_fraction": 0.01},
    }


@pytest.fixture(scope="module")
def expanded() -> dict[str, tuple[str, deck.Context]]:
    """Every deck, expanded: name -> (markdown, the context that recorded its quotes)."""
    stages = [int(p.name[3:]) for p in sorted((ROOT / "solutions").glob("lab*"))]
    out = {}
    for src in DECKS:
        ctx = deck.Context(fake_metrics(stages), deck.load_tolerances())
        out[src.name] = (deck.expand(src.read_text(encoding="utf-8"), ctx, src.name), ctx)
    return out


def source_lines(path: Path) -> list[str]:
    return path.read_text(encoding="utf-8").split("\n")


def is_run_of_lines(lines: list[str], path: Path) -> bool:
    """True when `lines` appear, whole and in order, as consecutive lines of the file."""
    src = source_lines(path)
    n = len(lines)
    return any(src[i:i + n] == lines for i in range(len(src) - n + 1))


# ----------------------------------------------------------------------------- the decks

def test_there_are_decks_and_each_quotes_code() -> None:
    assert DECKS, "slides/decks/ has no deck"


@pytest.mark.parametrize("name", [p.name for p in DECKS])
def test_every_code_block_is_the_source_exactly(expanded, name: str) -> None:
    """The C blocks of a deck, in order, are its {{code}} quotes, each a run of whole lines
    of its file, and split over slides only between lines."""
    md, ctx = expanded[name]
    blocks = [(lang, body.split("\n")) for _, lang, body in BLOCK.findall(md)]
    c_blocks = [lines for lang, lines in blocks if lang == "c"]
    quotes = [q for q in ctx.quotes if q["kind"] == "code"]
    for q in quotes:
        path = ROOT / q["file"]
        assert q["lines"] == quote.quote(path, q["name"])
        assert is_run_of_lines(q["lines"], path), f"{q['file']} {q['name']}"
        taken: list[str] = []
        while len(taken) < len(q["lines"]):
            assert c_blocks, f"{q['file']} {q['name']}: fewer blocks than quoted lines"
            taken += c_blocks.pop(0)
        assert taken == q["lines"], f"{q['file']} {q['name']}: the slides differ from it"
    assert not c_blocks, "a C block that no {{code}} placeholder made"


@pytest.mark.parametrize("name", [p.name for p in DECKS])
def test_every_diff_is_made_of_both_sources_exactly(expanded, name: str) -> None:
    md, ctx = expanded[name]
    d_blocks = [body.split("\n") for _, lang, body in BLOCK.findall(md) if lang == "diff"]
    for q in (q for q in ctx.quotes if q["kind"] == "diff"):
        taken: list[str] = []
        while len(taken) < len(q["lines"]):
            taken += d_blocks.pop(0)
        assert taken == q["lines"]
        old, new = quote.diff_sides(taken)
        assert old == quote.quote(ROOT / q["old"], q["name"])
        assert new == quote.quote(ROOT / q["new"], q["name"])
        assert is_run_of_lines(old, ROOT / q["old"]) and is_run_of_lines(new, ROOT / q["new"])
        assert any(line[:1] in "+-" for line in taken)
    assert not d_blocks


@pytest.mark.parametrize("name", [p.name for p in DECKS])
def test_code_fits_its_slide(expanded, name: str) -> None:
    """No quoted block needs a font below the readable minimum, in width or in height."""
    md, _ = expanded[name]
    for slide in md.split("\n---\n"):
        sizes = [int(s) for s in re.findall(r"pre \{ font-size: (\d+)px; \}", slide)]
        bodies = [b.split("\n") for _, lang, b in BLOCK.findall(slide) if lang in ("c", "diff")]
        assert len(sizes) == len(bodies)
        for size, body in zip(sizes, bodies):
            assert size >= deck.CODE_MIN_PX, f"{name}: {body[0]!r}... at {size}px"
            assert max(len(line) for line in body) * deck.CODE_CHAR * size <= deck.CONTENT_W


@pytest.mark.parametrize("src", DECKS, ids=lambda p: p.name)
def test_no_measurement_is_typed_into_a_deck(src: Path) -> None:
    """Times, factors and percentages come from placeholders, never from the source text."""
    text, fenced = [], False
    for line in src.read_text(encoding="utf-8").split("\n"):
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced:
            text.append(deck.PLACEHOLDER.sub("", line))
    typed = re.findall(r"\d[\d.]*\s*(?:ms\b|s\b|%|×(?!\s*\d)|x\b|[kMG]flops?\b|GHz)",
                       "\n".join(text))
    assert not typed, f"typed-in measurements: {typed}"


def test_the_generated_decks_have_no_placeholder_left(expanded) -> None:
    for name, (md, _) in expanded.items():
        assert "{{" not in md and "}}" not in md, name


# ----------------------------------------------------------------------------- quote.py

C_SOURCE = r"""/* demo.c: a file that tries the extractor. */
#include <stdio.h>

#define TWICE(x) \
    ((x) + (x))

/* A point. */
typedef struct {
    float x, y; /* a '}' in a comment */
} point;

struct pair {
    int a, b;
};

enum colour { RED, GREEN };

typedef float (*metric)(point a, point b);

int add(int a, int b); /* a prototype, then the definition */

// The sum, with braces in strings: "{" and '}'.
// Two comment lines.
int add(int a, int b)
{
    const char *s = "{ not a brace";
    char c = '}';
    (void)s, (void)c;
    return a + b;
}

static inline int one(void) { return 1; }

const int table[3] = {
    1, 2, 3,
};

static void twice(void) {}
static void twice2(void) {}
"""


@pytest.fixture
def demo(tmp_path: Path) -> Path:
    path = tmp_path / "demo.c"
    path.write_text(C_SOURCE, encoding="utf-8")
    return path


def lines_of(text: str) -> list[str]:
    return text.strip("\n").split("\n")


def test_a_function_comes_with_its_comment_and_not_its_prototype(demo: Path) -> None:
    assert quote.quote(demo, "add") == lines_of(C_SOURCE[C_SOURCE.index("// The sum"):
                                                          C_SOURCE.index("\nstatic inline")])


def test_a_typedef_struct_a_struct_an_enum_and_a_pointer_typedef(demo: Path) -> None:
    assert quote.quote(demo, "point") == ["/* A point. */", "typedef struct {",
                                          "    float x, y; /* a '}' in a comment */",
                                          "} point;"]
    assert quote.quote(demo, "pair") == ["struct pair {", "    int a, b;", "};"]
    assert quote.quote(demo, "colour") == ["enum colour { RED, GREEN };"]
    assert quote.quote(demo, "metric") == ["typedef float (*metric)(point a, point b);"]


def test_a_macro_a_one_line_function_and_an_initialised_table(demo: Path) -> None:
    assert quote.quote(demo, "TWICE") == ["#define TWICE(x) \\", "    ((x) + (x))"]
    assert quote.quote(demo, "one") == ["static inline int one(void) { return 1; }"]
    assert quote.quote(demo, "table") == ["const int table[3] = {", "    1, 2, 3,", "};"]


def test_a_range_runs_from_the_first_definition_to_the_end_of_the_last(demo: Path) -> None:
    assert quote.quote(demo, "twice..twice2") == ["static void twice(void) {}",
                                                  "static void twice2(void) {}"]
    with pytest.raises(quote.QuoteError):
        quote.quote(demo, "twice2..twice")


def test_a_name_that_is_missing_or_defined_twice_is_an_error(demo: Path,
                                                             tmp_path: Path) -> None:
    with pytest.raises(quote.QuoteError, match="defined 0 times"):
        quote.quote(demo, "nowhere")
    twice = tmp_path / "twice.c"
    twice.write_text("int f(void) { return 0; }\nint f(void) { return 1; }\n",
                     encoding="utf-8")
    with pytest.raises(quote.QuoteError, match="defined 2 times"):
        quote.quote(twice, "f")
    with pytest.raises(quote.QuoteError):
        quote.quote(tmp_path / "missing.c", "f")


def test_every_definition_of_every_stage_is_whole_lines_of_its_file() -> None:
    files = sorted((ROOT / "solutions").glob("lab*/*.[ch]"))
    assert files
    for path in files:
        text = path.read_text(encoding="utf-8")
        lines = text.split("\n")
        for d in quote.definitions(text):
            body = lines[d.start:d.end]
            assert body[0] and not body[0][0].isspace(), f"{path}: {d.name}"
            if d.kind in ("function", "type"):
                assert body[-1].rstrip().endswith(("}", "};", ";")), f"{path}: {d.name}"


def test_split_keeps_every_line_in_order_and_cuts_before_a_comment() -> None:
    lines = [f"    x{i} = {i};" for i in range(30)]
    lines[14] = "    /* the second half */"
    parts = quote.split(lines, 20)
    assert [ln for part in parts for ln in part] == lines
    assert all(len(part) <= 20 for part in parts)
    assert parts[1][0] == "    /* the second half */"
    assert quote.split(lines[:5], 20) == [lines[:5]]


def test_diff_lines_hold_both_sides_whole() -> None:
    old, new = ["a", "b", "c"], ["a", "B", "c", "d"]
    lines = quote.diff_lines(old, new)
    assert quote.diff_sides(lines) == (old, new)
    assert lines[0] == " a" and "-b" in lines and "+B" in lines and "+d" in lines


# ----------------------------------------------------------------------------- placeholders

def test_an_unknown_placeholder_stops_the_build() -> None:
    ctx = deck.Context(fake_metrics([1, 2]), deck.load_tolerances())
    with pytest.raises(deck.DeckError, match="slide 1"):
        deck.expand("# A\n\n{{nonsense 3}}\n", ctx)
    with pytest.raises(deck.DeckError):
        deck.expand("# A\n\n{{code solutions/lab1/sdf.c no_such_function}}\n", ctx)


def test_numbers_come_from_the_measurements() -> None:
    ctx = deck.Context(fake_metrics([1, 2]), deck.load_tolerances())
    md = deck.expand("{{m seconds 2}} {{x seconds 1 2}} {{m exact_evals 1}}", ctx)
    assert md == "500 ms 2.00× 50.0 M"
    table = deck.block_effect(ctx, deck.Slide([]), ["2"])
    assert "| **time** | 1.00 s | 500 ms | **2.00× faster** |" in table


def test_a_stage_that_was_not_measured_says_so() -> None:
    metrics = fake_metrics([1, 2])
    metrics["ladder"] = [1, 2, 3]
    ctx = deck.Context(metrics, deck.load_tolerances())
    assert "stage 3: not measured" in deck.block_effect(ctx, deck.Slide([]), ["3"])
    assert "n/a" in deck.block_ladder(ctx, deck.Slide([]), [])


# ----------------------------------------------------------------------------- results.csv

def test_numbers_from_results_csv_take_the_largest_mixed_scene(tmp_path: Path) -> None:
    pytest.importorskip("numpy")
    import measure
    path = tmp_path / "results.csv"
    cols = ["stage", "scene", "objects", "width", "height", "seconds", "gflops",
            "march_gflops", "flops_sqrt", "work_steps", "work_exact_evals",
            "work_bound_evals", "work_mvm", "work_normals", "flops_per_cycle", "runs"]
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for scene, objects in (("mixed_10", 11), ("mixed_90", 91), ("boxes_50", 51)):
            for stage in (1, 2):
                w.writerow([stage, scene, objects, 240, 135, 0.5 / stage, 2.0, 1.5, 10, 100,
                            1000, 0, 50, 5, 1.25, 2])
        w.writerow([1, "mixed_370", 371, 240, 135, 9, 9, 9, 9, 9, 9, 9, 9, 9, 9, 2])
    got = measure.numbers_from_csv(path, [1, 2])
    assert (got["scene"], got["objects"], got["width"]) == ("mixed_90", 91, 240)
    assert got["stages"]["2"]["seconds"] == 0.25
    assert got["stages"]["1"]["flops"] == 2_000_000_000
    assert got["stages"]["1"]["exact_evals"] == 1000
    assert measure.numbers_from_csv(path, [1, 2, 3]) is None
