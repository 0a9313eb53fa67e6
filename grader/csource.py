"""C source as text: what the grader's source checks and the slides' quotes both scan.

Kept free of the grader's other modules, so that slides/ can import it alone.
"""

from __future__ import annotations

import re


def strip_comments(text: str) -> str:
    """C source with comments blanked and string/char literals emptied; lines are kept."""
    out: list[str] = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("/*", i):
            end = text.find("*/", i + 2)
            end = n if end < 0 else end + 2
            out.append(re.sub(r"[^\n]", " ", text[i:end]))
            i = end
        elif text.startswith("//", i):
            end = text.find("\n", i)
            end = n if end < 0 else end
            out.append(" " * (end - i))
            i = end
        elif c in "\"'":
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            j = min(j, n)
            if j < n and text[j] == c:  # a closed literal: keep the quotes, blank the inside
                out.append(c + " " * (j - i - 1) + c)
                i = j + 1
            else:  # unterminated: blank to the end of the line, keep the newline
                out.append(c + " " * (j - i - 1))
                i = j
        else:
            out.append(c)
            i += 1
    return "".join(out)
