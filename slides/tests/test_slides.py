"""Tests of the slide generator: every quoted line is the source's line, exactly, and the
lecture version of a lab's deck shows none of the code its students write.

They need neither Node nor Chromium nor a built renderer: the decks are expanded with made-up
measurements (and the measured table's figures, for {{q}}), in both versions, and every code
block of the result is checked against the files it names.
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
VERSIONS = deck.VERSIONS
EXPANDED = [f"{p.name}:{v}" for p in DECKS for v in VERSIONS]


def quoted_figures() -> dict:
    """The figures of the measured table the READMEs quote (docs/measured/QUOTED)."""
    import json
    quoted = ROOT / "docs" / "measured" / "QUOTED"
    table = quoted.parent / quoted.read_text(encoding="utf-8").strip()
    return json.loads(table.read_text(encoding="utf-8"))["figures"]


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
        "figures": quoted_figures(),
    }


@pytest.fixture(scope="module")
def expanded() -> dict[str, tuple[str, deck.Context]]:
    """Every deck in both versions: 'labN.md:lecture' -> (markdown, the context that
    recorded its quotes)."""
    stages = [int(p.name[3:]) for p in sorted((ROOT / "solutions").glob("lab*"))]
    out = {}
    for src in DECKS:
        for version in VERSIONS:
            ctx = deck.Context(fake_metrics(stages), deck.load_tolerances(), version=version,
                               lab=deck.deck_lab(src.name))
            out[f"{src.name}:{version}"] = (
                deck.expand(src.read_text(encoding="utf-8"), ctx, src.name), ctx)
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


@pytest.mark.parametrize("name", EXPANDED)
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


@pytest.mark.parametrize("name", EXPANDED)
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


@pytest.mark.parametrize("name", EXPANDED)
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
        assert "<!-- review -->" not in md and "<!-- lecture -->" not in md, name


# ----------------------------------------------------------------------------- two versions

LAB_DECKS = [p for p in DECKS if deck.deck_lab(p.name) is not None]


def lab_files(folder: Path) -> dict[str, list[str]]:
    return {p.name: p.read_text(encoding="utf-8").split("\n")
            for p in sorted(folder.glob("*.[ch]"))}


def written_by_the_student(lab: int) -> set[str]:
    """The code lines of solutions/labM (M >= lab) that the starter labs/lab{lab} lacks:
    what a student of the lab writes (or will write in a later lab)."""
    starter = {ln.strip() for lines in lab_files(ROOT / "labs" / f"lab{lab}").values()
               for ln in lines}
    out = set()
    for folder in sorted((ROOT / "solutions").glob("lab*")):
        if int(folder.name[3:]) < lab:
            continue
        for lines in lab_files(folder).values():
            for ln in lines:
                s = ln.strip()
                # a line that says something: not a brace, a blank or a bare comment mark
                if len(s) > 12 and s not in starter and not s.startswith(("/*", "*", "//")):
                    out.add(s)
    return out


@pytest.mark.parametrize("src", LAB_DECKS, ids=lambda p: p.name)
def test_the_lecture_shows_no_code_the_student_writes(expanded, src: Path) -> None:
    """No line of a lecture's code blocks is a line the lab's student must write: the
    solution's code that its starter lacks (every later solution's too)."""
    lab = deck.deck_lab(src.name)
    md, ctx = expanded[f"{src.name}:lecture"]
    secret = written_by_the_student(lab)
    shown = [ln.strip() for _, _, body in BLOCK.findall(md) for ln in body.split("\n")]
    shown += [ln[1:].strip() for ln in shown if ln[:1] in "+-"]  # diff lines, unprefixed
    leaked = sorted({ln for ln in shown if ln in secret})
    assert not leaked, f"{src.name} (lecture) shows lab {lab}'s solution: {leaked[:5]}"
    assert not any(q["kind"] == "diff" and deck.solution_stage(q["new"]) is not None and
                   deck.solution_stage(q["new"]) >= lab for q in ctx.quotes)
    assert "In bold: the time and the counter" not in md, "the lecture shows the effect"


@pytest.mark.parametrize("src", [p for p in LAB_DECKS if p.name != "intro.md"],
                         ids=lambda p: p.name)
def test_the_review_shows_the_solution_and_its_effect(expanded, src: Path) -> None:
    lab = deck.deck_lab(src.name)
    md, ctx = expanded[f"{src.name}:review"]
    secret = written_by_the_student(lab)
    shown = {ln.strip() for _, _, body in BLOCK.findall(md) for ln in body.split("\n")}
    shown |= {ln[1:].strip() for ln in shown if ln[:1] in "+-"}
    assert shown & secret, f"{src.name} (review) quotes none of lab {lab}'s solution"
    assert f"stage {lab}" in md


def test_a_lecture_that_quotes_the_solution_does_not_build() -> None:
    for version, fails in (("lecture", True), ("review", False)):
        ctx = deck.Context(fake_metrics([1, 2, 3, 4]), deck.load_tolerances(),
                           version=version, lab=4)
        for source in ("# A\n\n{{code solutions/lab4/sdf.h enclosing_radius}}\n",
                       "# A\n\n{{diff solutions/lab3/march.c solutions/lab4/march.c "
                       "nearest_of_kind}}\n", "# A\n\n{{effect 4}}\n"):
            if fails:
                with pytest.raises(deck.DeckError, match="review"):
                    deck.expand(source, ctx)
            else:
                deck.expand(source, ctx)
    # the starter's own code (stage 3's, unchanged in labs/lab4) is the lecture's to show
    ctx = deck.Context(fake_metrics([1, 2, 3, 4]), deck.load_tolerances(), version="lecture",
                       lab=4)
    assert "nearest_of_kind" in deck.expand(
        "# A\n\n{{code solutions/lab3/march.c nearest_of_kind}}\n", ctx)


def test_slides_marked_for_one_version_appear_only_there() -> None:
    source = "# both\n\n---\n\n# L\n\n<!-- lecture -->\n\n---\n\n# R\n\n<!-- review -->\n"
    ctx = deck.Context(fake_metrics([1, 2]), deck.load_tolerances())
    lecture = deck.expand(source, deck.Context(ctx.metrics, ctx.tolerances, version="lecture"))
    review = deck.expand(source, ctx)
    assert "# L" in lecture and "# R" not in lecture and "# both" in lecture
    assert "# R" in review and "# L" not in review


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


# ----------------------------------------------------------------------------- the table

def test_numbers_come_from_the_measured_table(tmp_path: Path) -> None:
    pytest.importorskip("numpy")
    import json

    import measure
    what = "minimum CPU time: stage 1 on mixed_50, 320x180, 6 builds alternating"
    figures = {"cpu.mixed_50.1": {"value": 0.5, "text": "0.500 s", "what": what},
               "cpu.mixed_50.2": {"value": 0.25, "text": "0.250 s", "what": what},
               "fpc.1": {"value": 2.5, "text": "2.50", "what": ""},
               "c.1.flops": {"value": 2e9, "text": "2e9", "what": ""},
               "c.2.exact_evals": {"value": 1000, "text": "1000", "what": ""}}
    path = tmp_path / "m.json"
    path.write_text(json.dumps({"machine": {"cpu": "a CPU"}, "date": "2030-01-01",
                                "command": "make measured", "figures": figures}))
    got = measure.numbers_from_table(path, [1, 2, 3])
    assert (got["width"], got["height"], got["cpu"]) == (320, 180, "a CPU")
    assert set(got["stages"]) == {"1", "2"}, "stage 3 was not measured: left out"
    assert got["stages"]["2"]["seconds"] == 0.25
    assert got["stages"]["1"]["flops"] == 2e9 and got["stages"]["1"]["flops_per_cycle"] == 2.5
    assert got["stages"]["2"]["exact_evals"] == 1000 and got["stages"]["2"]["mvm"] is None
    assert "make measured of 2030-01-01" in got["how"]
