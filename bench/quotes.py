"""The READMEs' measured figures, quoted from one measured table (docs/measured/).

A page quotes a figure of the table by its key: `<!--m KEY-->TEXT<!--/m-->`. The comments
do not show when Markdown is rendered; TEXT is the table's text for KEY. Which table the
pages quote is named in docs/measured/QUOTED.

    python -m bench.quotes --check        every quote against the quoted table (exit 1)
    python -m bench.quotes [--table T]    rewrite every quote from T (default: the quoted
                                          table) and name T in QUOTED

Pages: README.md, labs/README.md, labs/*/README.md and grader/README.md. In the lab pages a
time (`0.52 s`) or a factor (`1.28x`) outside a quote, a code block or a code span is an
error too: a measurement is quoted, never typed.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MEASURED = ROOT / "docs" / "measured"
QUOTED = MEASURED / "QUOTED"
QUOTE = re.compile(r"<!--m ([\w.\-]+)-->(.*?)<!--/m-->", re.S)
# measurements typed by hand: a time in seconds or milliseconds, or a factor like 1.28x
TYPED = re.compile(r"(?<![\w.])\d+(?:\.\d+)?\s?(?:ms|s)\b(?!-)|(?<![\w.])\d+\.\d+x\b")
FENCE = re.compile(r"^\s*(```|~~~)")


def pages(root: Path = ROOT) -> list[Path]:
    found = [root / "README.md", root / "labs" / "README.md", root / "grader" / "README.md"]
    found += sorted((root / "labs").glob("lab*/README.md"))
    return [p for p in found if p.is_file()]


def typed_checked(path: Path, root: Path = ROOT) -> bool:
    """Pages where a typed measurement is an error: the lab pages and the overviews."""
    rel = path.relative_to(root).as_posix()
    return rel in ("README.md", "labs/README.md") or re.fullmatch(r"labs/lab\d+/README.md",
                                                                   rel) is not None


def quoted_table(root: Path = ROOT) -> Path:
    name = (root / "docs" / "measured" / "QUOTED").read_text(encoding="utf-8").strip()
    return root / "docs" / "measured" / name


def load(path: Path) -> dict:
    data = json.loads(path.read_text(encoding="utf-8"))
    if data.get("quick"):
        raise ValueError(f"{path}: a --quick table measures nothing worth quoting")
    return data


@dataclass
class Quote:
    path: Path
    line: int
    key: str
    text: str


def in_code(text: str) -> list[tuple[int, int]]:
    """The spans of fenced blocks and `code spans`: a quote shown there is an example."""
    spans, pos, fence = [], 0, None
    for line in text.splitlines(True):
        if FENCE.match(line):
            if fence is None:
                fence = pos
            else:
                spans.append((fence, pos + len(line)))
                fence = None
        elif fence is None:
            spans += [(pos + m.start(), pos + m.end()) for m in re.finditer(r"`[^`]*`", line)]
        pos += len(line)
    return spans


def live(text: str) -> list[re.Match]:
    """The quotes of a page, those in code left out."""
    code = in_code(text)
    return [m for m in QUOTE.finditer(text)
            if not any(a <= m.start() < b for a, b in code)]


def quotes(path: Path) -> list[Quote]:
    text = path.read_text(encoding="utf-8")
    return [Quote(path, text.count("\n", 0, m.start()) + 1, m.group(1), m.group(2))
            for m in live(text)]


def typed(path: Path) -> list[tuple[int, str]]:
    """(line, text) of each measurement typed outside quotes, code blocks and code spans."""
    out, fenced = [], False
    text = QUOTE.sub(lambda m: "\n" * m.group(0).count("\n"), path.read_text(encoding="utf-8"))
    for number, line in enumerate(text.split("\n"), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if fenced:
            continue
        bare = re.sub(r"`[^`]*`", "", re.sub(r"<!--.*?-->", "", line))
        out += [(number, m.group(0)) for m in TYPED.finditer(bare)]
    return out


def check(root: Path = ROOT, table: Path | None = None) -> list[str]:
    """Every problem with the pages' quotes, as 'file:line: message'."""
    table = table or quoted_table(root)
    figures = load(table)["figures"]
    problems = []
    for page in pages(root):
        rel = page.relative_to(root)
        for q in quotes(page):
            if q.key not in figures:
                problems.append(f"{rel}:{q.line}: {q.key}: not in {table.name}")
            elif q.text != figures[q.key]["text"]:
                problems.append(f"{rel}:{q.line}: {q.key} is {figures[q.key]['text']!r} in "
                                f"{table.name}, the page says {q.text!r}")
        if typed_checked(page, root):
            for line, found in typed(page):
                problems.append(f"{rel}:{line}: {found!r} typed by hand: quote it from the "
                                "measured table (<!--m KEY-->...<!--/m-->)")
    return problems


def rewrite(root: Path, table: Path) -> int:
    """Every quote's text from the table; returns how many changed."""
    figures = load(table)["figures"]
    changed = 0
    for page in pages(root):
        text = page.read_text(encoding="utf-8")
        parts, last = [], 0
        for m in live(text):
            key = m.group(1)
            if key not in figures:
                raise KeyError(f"{page.relative_to(root)}: {key} is not in {table.name}")
            changed += figures[key]["text"] != m.group(2)
            parts += [text[last:m.start()], f"<!--m {key}-->{figures[key]['text']}<!--/m-->"]
            last = m.end()
        new = "".join(parts) + text[last:]
        if new != text:
            page.write_text(new, encoding="utf-8")
    (root / "docs" / "measured" / "QUOTED").write_text(table.name + "\n", encoding="utf-8")
    return changed


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--table", type=Path, default=None)
    args = ap.parse_args(argv)
    try:
        if args.check:
            problems = check(ROOT, args.table)
            for p in problems:
                print(p)
            print(f"quotes: {len(problems)} problems" if problems else
                  "quotes: every page agrees with the measured table")
            return 1 if problems else 0
        table = (args.table or quoted_table(ROOT)).resolve()
        n = rewrite(ROOT, table)
        print(f"quotes: {n} figures changed; the pages quote {table.relative_to(ROOT)}")
        return 0
    except (OSError, ValueError, KeyError) as error:
        print(f"quotes: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
