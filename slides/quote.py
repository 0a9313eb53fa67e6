"""quote.py: cut named definitions out of C sources, as they are, for the slides.

A definition is found by name at the top level of a file: a function, a struct or a
typedef, a variable with an initialiser, or a #define. What comes back is a run of whole
lines of the file, unchanged, starting with the comment block directly above the
definition (no blank line between) and ending with the line that closes it. So a quote is
always a substring of its file, and a slide can never show code that is not in the repo.

    quote(path, name)            the lines of one definition
    diff_lines(old, new)         a unified diff of two quotes, as one hunk with full context
    split(lines, max_lines)      consecutive parts of a long quote, cut where a reader can
                                 stop (before a comment, after a blank line or a brace)
"""

from __future__ import annotations

import bisect
import difflib
import re
from dataclasses import dataclass
from pathlib import Path

# comments and literals blanked, lengths kept: braces and semicolons in them do not count
from grader.csource import strip_comments

IDENT = re.compile(r"[A-Za-z_]\w*")


class QuoteError(ValueError):
    """A name that is not defined exactly once, or a file that cannot be read."""


@dataclass(frozen=True)
class Definition:
    name: str
    kind: str        # "function", "type", "variable", "macro" or "declaration"
    first: int       # 0-based index of its first line, its comment included
    start: int       # 0-based index of the line where the definition itself starts
    end: int         # 0-based index one past its last line


def before_bracket(text: str) -> str:
    """text up to its first '[', '=' or '(' (a declarator's name is the last word there)."""
    cut = [p for p in (text.find("["), text.find("="), text.find("(")) if p >= 0]
    return text[:min(cut)] if cut else text


def _name_of(chunk: str) -> tuple[str, str] | None:
    """(name, kind) of one top-level chunk of blanked code, or None for none."""
    head = chunk.strip()
    if head.startswith("#"):
        m = re.match(r"#\s*define\s+([A-Za-z_]\w*)", head)
        return (m.group(1), "macro") if m else None
    depth, first_paren, first_brace = 0, -1, -1
    for i, c in enumerate(head):
        if c == "(" and depth == 0 and first_paren < 0 and first_brace < 0:
            first_paren = i
        if c == "{":
            if first_brace < 0:
                first_brace = i
            depth += 1
        elif c == "}":
            depth -= 1
    words = head.split()
    if words and words[0] == "typedef":
        pointer = re.search(r"\(\s*\*\s*([A-Za-z_]\w*)\s*\)", head)
        if first_brace < 0 and pointer:  # typedef R (*NAME)(...);
            return pointer.group(1), "type"
        names = IDENT.findall(head[head.rfind("}") + 1:] if "}" in head else head)
        if not names:
            return None
        return names[-1], ("type" if first_brace >= 0 or len(names) == 2 and
                           names[0] not in ("struct", "union", "enum") else "declaration")
    if words and words[0] == "extern":
        names = IDENT.findall(before_bracket(head))
        return (names[-1], "declaration") if names else None
    if words and words[0] in ("struct", "union", "enum") and first_brace >= 0 and (
            first_paren < 0 or first_paren > first_brace):
        names = IDENT.findall(head[:first_brace])
        return (names[1], "type") if len(names) > 1 else None
    before = head[:first_paren] if first_paren >= 0 else head
    eq = before.find("=")
    if eq >= 0 or first_paren < 0:  # a variable: the identifier before '[' or '='
        cut = min(p for p in (before.find("["), eq, len(before)) if p >= 0)
        names = IDENT.findall(before[:cut])
        return (names[-1], "variable") if names else None
    names = IDENT.findall(before)
    if not names:
        return None
    if first_brace < 0:
        return (names[-1], "declaration")
    return (names[-1], "function")


def definitions(text: str) -> list[Definition]:
    """Every top-level definition in a C file, in file order."""
    lines = text.split("\n")
    offsets, pos = [], 0
    for line in lines:
        offsets.append(pos)
        pos += len(line) + 1
    code = strip_comments(text)
    defs: list[Definition] = []
    i, n = 0, len(code)
    while i < n:
        if code[i].isspace():
            i += 1
            continue
        start = i
        if code[i] == "#":  # a preprocessor line, with its continuations
            while i < n and code[i] != "\n":
                if code[i] == "\\" and i + 1 < n and code[i + 1] == "\n":
                    i += 1
                i += 1
        else:  # a declaration: up to ';' at depth 0, or a function body's closing brace
            depth = 0
            while i < n:
                c = code[i]
                if c in "({[":
                    depth += 1
                elif c in ")}]":
                    depth -= 1
                    if c == "}" and depth == 0:
                        head = code[start:i]
                        top = head.split()
                        aggregate = top and top[0] in ("typedef", "struct", "union", "enum")
                        if not aggregate and "=" not in head[:head.find("{")]:
                            i += 1
                            break  # a function definition ends with its body
                elif c == ";" and depth == 0:
                    i += 1
                    break
                i += 1
        chunk = code[start:i]
        found = _name_of(chunk)
        if found:
            name, kind = found
            first_line = bisect.bisect_right(offsets, start) - 1
            last_line = bisect.bisect_right(offsets, max(start, i - 1)) - 1
            defs.append(Definition(name, kind, _comment_above(lines, first_line), first_line,
                                   last_line + 1))
    return defs


def _comment_above(lines: list[str], start: int) -> int:
    """First line of the comment block that ends on the line just above `start`."""
    j = start - 1
    if j < 0:
        return start
    if lines[j].rstrip().endswith("*/"):
        k = j
        while k >= 0 and "/*" not in lines[k]:
            k -= 1
        if k >= 0 and lines[k].lstrip().startswith("/*"):
            return k
        return start
    k = j
    while k >= 0 and lines[k].lstrip().startswith("//"):
        k -= 1
    return k + 1


def find(text: str, name: str, comment: bool = True) -> tuple[int, int]:
    """(first, end) line indices of the one definition of `name`; a declaration (a
    prototype, an extern, a forward typedef) only where the file has no definition."""
    named = [d for d in definitions(text) if d.name == name]
    hits = [d for d in named if d.kind != "declaration"] or named
    if len(hits) != 1:
        raise QuoteError(f"{name}: defined {len(hits)} times, expected once")
    d = hits[0]
    return (d.first if comment else d.start), d.end


def read(path: Path) -> str:
    try:
        return Path(path).read_text(encoding="utf-8")
    except OSError as error:
        raise QuoteError(f"{path}: {error.strerror or error}") from None


def quote(path: Path, name: str, comment: bool = True) -> list[str]:
    """The lines of the definition of `name` in `path`, exactly as in the file.
    `A..B` is the run of lines from definition A (its comment included) to the end of B."""
    text = read(path)
    lines = text.split("\n")
    first_name, _, last_name = name.partition("..")
    try:
        first, end = find(text, first_name, comment)
        if last_name:
            _, end = find(text, last_name, comment)
    except QuoteError as error:
        raise QuoteError(f"{path}: {error}") from None
    if end <= first:
        raise QuoteError(f"{path}: {name}: {last_name} comes before {first_name}")
    return lines[first:end]


def diff_lines(old: list[str], new: list[str]) -> list[str]:
    """One hunk, full context: every line of both quotes, prefixed ' ', '-' or '+'."""
    context = max(len(old), len(new))
    out = list(difflib.unified_diff(old, new, lineterm="", n=context))
    return [line for line in out[2:] if not line.startswith("@@")]


def diff_sides(lines: list[str]) -> tuple[list[str], list[str]]:
    """The old and the new text a diff from diff_lines() was made of."""
    old = [ln[1:] for ln in lines if ln[:1] in (" ", "-")]
    new = [ln[1:] for ln in lines if ln[:1] in (" ", "+")]
    return old, new


def _cut_quality(lines: list[str], k: int, prefixed: bool) -> int:
    """How good a place line k is to start a new part (higher is better, 0 is poor).
    prefixed: the lines are a diff's, each behind one column of ' ', '-' or '+'."""
    def text(line: str) -> str:
        return (line[1:] if prefixed else line).strip()
    line, prev = text(lines[k]), text(lines[k - 1])
    if prev == "" or line.startswith("/*") or line.startswith("//"):
        return 3
    if prev.endswith("}") or prev.endswith(";") or prev.endswith("*/"):
        return 1
    return 0


def split(lines: list[str], max_lines: int, prefixed: bool = False) -> list[list[str]]:
    """Consecutive parts of at most max_lines lines that together are `lines`: as few parts
    as possible, each cut at the best place near an even share."""
    if len(lines) <= max_lines:
        return [lines]
    parts = -(-len(lines) // max_lines)
    out, begin = [], 0
    for p in range(parts - 1):
        remaining = len(lines) - begin
        share = -(-remaining // (parts - p))
        lo = max(begin + 1, len(lines) - max_lines * (parts - p - 1))
        hi = min(begin + max_lines, len(lines) - 1)
        best = max(range(lo, hi + 1),
                   key=lambda k: (_cut_quality(lines, k, prefixed), -abs(k - begin - share)))
        out.append(lines[begin:best])
        begin = best
    out.append(lines[begin:])
    return out
