"""grader.answers: the written questions, counted and collected, never scored."""

from __future__ import annotations

from pathlib import Path

import pytest

from grader import answers

REPO = Path(__file__).resolve().parents[2]
TEMPLATES = sorted((REPO / "labs").glob("lab*/ANSWERS.md"))


@pytest.mark.parametrize("path", TEMPLATES, ids=lambda p: p.parent.name)
def test_every_lab_asks_3_to_5_questions_none_answered(path: Path) -> None:
    found = answers.sections(path.read_text())
    assert 3 <= len(found) <= 5, f"{path}: {len(found)} questions"
    assert [n for n, _, _ in found] == [str(i) for i in range(1, len(found) + 1)]
    for number, title, answer in found:
        assert title and answers.PLACEHOLDER in answer, f"{path}: question {number}"
        assert not answers.answered(answer), f"{path}: question {number} has an answer"
    info = answers.summary(path.read_bytes(), path)
    assert info["questions"] == len(found) and info["answered"] == 0


def test_answers_count_and_the_line_says_so(tmp_path: Path) -> None:
    template = tmp_path / "ANSWERS.md"
    template.write_text("# Q\n\n## 1. One\n\n> Why?\n\n(your answer)\n\n"
                        "## 2. Two\n\n> How?\n\n(your answer)\n")
    text = template.read_text().replace("(your answer)", "Because.", 1)
    info = answers.summary(text.encode(), template)
    assert (info["present"], info["questions"], info["answered"]) == (True, 2, 1)
    assert answers.line(info).startswith("answers: 1/2 questions answered")
    missing = answers.summary(None, template)
    assert not missing["present"] and "no ANSWERS.md" in answers.line(missing)
    assert answers.line(answers.summary(None, None)) is None


def test_a_batch_collects_them_question_by_question(tmp_path: Path) -> None:
    template = tmp_path / "ANSWERS.md"
    template.write_text("## 1. One\n\n(your answer)\n\n## 2. Two\n\n(your answer)\n")
    a = template.read_text().replace("(your answer)", "Alpha.", 1)
    reps = [{"submission": "bob", "answers": answers.summary(a.encode(), template)},
            {"submission": "amy", "answers": answers.summary(None, template)}]
    text = answers.collect(reps, 3)
    assert text.startswith("# Lab 3: the written answers")
    assert "No ANSWERS.md: amy" in text
    one = text.index("## 1. One")
    assert text.index("**bob**", one) < text.index("> Alpha.") < text.index("## 2. Two")
    assert "(no answer)" in text[text.index("## 2. Two"):]


def test_the_submission_s_answers_are_taken_from_its_lab_folder(tmp_path: Path) -> None:
    from grader import extract

    sub = tmp_path / "sub" / "labs" / "lab3"
    sub.mkdir(parents=True)
    (sub / "march.c").write_text("int x;\n")
    (sub / "ANSWERS.md").write_text("## 1. One\n\nMine.\n")
    (tmp_path / "sub" / "ANSWERS.md").write_text("not the lab folder's\n")
    got = extract.load(tmp_path / "sub", 3, set())
    assert got.answers == b"## 1. One\n\nMine.\n" and "ANSWERS.md" not in got.sources
    assert "labs/lab3/ANSWERS.md" not in got.ignored and "ANSWERS.md" in got.ignored
    before = got.digest
    (sub / "ANSWERS.md").write_text("## 1. One\n\nMine, changed.\n")
    assert extract.load(tmp_path / "sub", 3, set()).digest != before  # graded again
