"""The written questions: labs/labN/ANSWERS.md, collected for the instructor, never scored.

A lab's ANSWERS.md holds its questions as numbered headings (`## 1. ...`), each followed by
a placeholder line (`(your answer)`) that the student replaces. The grader takes the file
from the submission's lab folder (extract.py), reports how many questions were answered and
keeps the text in the report; a batch collects every submission's answers, question by
question, in OUT/answers.md.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

FILE = "ANSWERS.md"
PLACEHOLDER = "(your answer)"
MAX_TEXT = 64 << 10  # characters kept in a report
QUESTION = re.compile(r"^##\s+(\d+)\.\s*(.*)$", re.M)


def sections(text: str) -> list[tuple[str, str, str]]:
    """(number, question, answer) of each `## N. question` heading, in order."""
    heads = list(QUESTION.finditer(text))
    out = []
    for i, m in enumerate(heads):
        end = heads[i + 1].start() if i + 1 < len(heads) else len(text)
        answer = text[m.end():end].strip()
        out.append((m.group(1), m.group(2).strip(), answer))
    return out


def answered(answer: str) -> bool:
    """An answer is there when something other than the placeholder and quoted hints is."""
    kept = [ln for ln in answer.splitlines()
            if ln.strip() and ln.strip() != PLACEHOLDER and not ln.lstrip().startswith(">")]
    return bool(kept)


def summary(data: bytes | None, template: Path | None) -> dict[str, Any]:
    """What a report holds about the answers: present, questions, answered, the text."""
    questions = len(sections(template.read_text(encoding="utf-8"))) if (
        template is not None and template.is_file()) else None
    if data is None:
        return {"file": FILE, "present": False, "questions": questions, "answered": 0,
                "text": ""}
    text = data.decode("utf-8", "replace")[:MAX_TEXT]
    found = sections(text)
    return {"file": FILE, "present": True, "questions": questions or len(found),
            "answered": sum(answered(a) for _, _, a in found), "text": text}


def line(info: dict[str, Any] | None) -> str | None:
    """The report's line about the answers, or None when the lab has no questions."""
    if not info or not info.get("questions"):
        return None
    if not info.get("present"):
        return (f"answers: no {FILE} in the submission ({info['questions']} questions; "
                "not scored, your instructor reads them)")
    return (f"answers: {info['answered']}/{info['questions']} questions answered in "
            f"{FILE} (not scored, your instructor reads them)")


def collect(reports: list[dict[str, Any]], lab: int) -> str:
    """OUT/answers.md of a batch: every submission's answer, question by question."""
    by_question: dict[str, tuple[str, list[tuple[str, str]]]] = {}
    missing = []
    for rep in sorted(reports, key=lambda r: r["submission"]):
        info = rep.get("answers") or {}
        if not info.get("present"):
            missing.append(rep["submission"])
            continue
        for number, question, answer in sections(info.get("text", "")):
            title, rows = by_question.setdefault(number, (question, []))
            rows.append((rep["submission"], answer if answered(answer) else "(no answer)"))
    out = [f"# Lab {lab}: the written answers", "",
           f"{len(reports)} submissions; not scored by the grader. Each question, then every "
           "submission's answer.", ""]
    if missing:
        out += [f"No {FILE}: " + ", ".join(missing), ""]
    for number in sorted(by_question, key=int):
        question, rows = by_question[number]
        out += [f"## {number}. {question}", ""]
        for name, answer in rows:
            quoted = "\n".join("> " + ln if ln else ">" for ln in answer.splitlines())
            out += [f"**{name}**", "", quoted, ""]
    return "\n".join(out).rstrip() + "\n"
