"""The READMEs against the measured table and the code: what a page says must be true.

- every measured figure is quoted from the table (docs/measured/QUOTED), and says what the
  table says; a lab page types no time or speedup by hand;
- the untouched starter's status and score are what the grader's own scoring gives the
  starter (whose lab tests really fail: they are built and run here);
- the points each lab README gives are tolerances.toml's, and so are the overview's tables;
- every lab has a time estimate, the same in its README and in labs/README.md, and 3 to 5
  written questions;
- every test a README names exists, and every instruction it names is in the binary.
Any lab folder is picked up: a new lab is checked as soon as it lands.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest

from bench import quotes
from grader import score
from grader.config import load_rules
from renderkit import BUILD, REPO, solution_render

LABS = sorted(int(p.name[3:]) for p in (REPO / "labs").glob("lab*") if p.is_dir()
              and (p / "README.md").is_file())
RULES = load_rules()


def readme(n: int) -> str:
    return (REPO / "labs" / f"lab{n}" / "README.md").read_text()


def prose(text: str) -> str:
    """The text outside fenced code blocks, lines joined (a sentence may wrap)."""
    out, fenced = [], False
    for line in text.split("\n"):
        if quotes.FENCE.match(line):
            fenced = not fenced
        elif not fenced:
            out.append(line)
    return re.sub(r"\s+", " ", quotes.QUOTE.sub(lambda m: m.group(2), "\n".join(out)))


# ----------------------------------------------------------------------------- figures

def test_every_quoted_figure_is_the_measured_table_s() -> None:
    problems = quotes.check(REPO)
    assert not problems, "\n".join(problems[:20])


def test_the_quoted_table_says_where_when_and_how_it_was_measured() -> None:
    data = quotes.load(quotes.quoted_table(REPO))
    machine = data["machine"]
    assert machine["cpu"] and machine["cpus"] and machine["compiler"]
    assert re.fullmatch(r"\d{4}-\d\d-\d\d", data["date"])
    assert data["command"].startswith("make measured") and not data["quick"]
    table_md = quotes.quoted_table(REPO).with_suffix(".md")
    assert table_md.is_file(), f"{table_md} (written beside the table) is missing"
    for key, figure in data["figures"].items():
        assert figure["text"] and figure["what"], key


def test_a_page_that_contradicts_the_table_fails(tmp_path: Path) -> None:
    """The check itself: a changed figure, an unknown key and a typed time are each found."""
    root = tmp_path / "repo"
    (root / "labs" / "lab9").mkdir(parents=True)
    shutil.copytree(REPO / "docs" / "measured", root / "docs" / "measured")
    table = quotes.load(quotes.quoted_table(REPO))["figures"]
    key, text = next(iter(table.items()))
    page = root / "labs" / "lab9" / "README.md"
    page.write_text(f"ok <!--m {key}-->{text['text']}<!--/m-->, `0.5 s` in code\n")
    assert quotes.check(root) == []
    page.write_text(f"x <!--m {key}-->9.99x<!--/m--> <!--m no.such.key-->1<!--/m-->\n"
                    "stage 1 takes 0.52 s here, 1.31x faster\n")
    found = quotes.check(root)
    assert any(key in p and "9.99x" in p for p in found)
    assert any("no.such.key" in p for p in found)
    assert any("'0.52 s' typed" in p for p in found) and any("'1.31x' typed" in p
                                                              for p in found)
    with pytest.raises(KeyError, match="no.such.key"):
        quotes.rewrite(root, quotes.quoted_table(REPO))
    page.write_text(f"x <!--m {key}-->9.99x<!--/m-->\n")
    assert quotes.rewrite(root, quotes.quoted_table(REPO)) == 1
    assert page.read_text() == f"x <!--m {key}-->{text['text']}<!--/m-->\n"


# ----------------------------------------------------------------------------- statuses

def lab_tests_fail_on_the_starter(n: int) -> bool:
    """Build and run tests/labN against the untouched starter (counting build)."""
    program = BUILD / f"lab{n}-count" / f"test_lab{n}"
    build = subprocess.run(["make", "--no-print-directory", "-C", str(REPO), str(program),
                            f"BUILD={BUILD}"], capture_output=True, text=True)
    if build.returncode != 0:
        return True  # the starter lacks what the tests call: they fail to build
    run = subprocess.run([str(program)], cwd=REPO, capture_output=True, text=True,
                         timeout=300)
    return run.returncode != 0


# "about": the timing of an untouched starter against itself may earn a hair of speed
STARTER_CLAIM = re.compile(r"untouched starter is `([A-Z_]+)` with (?:about )?(\d+) of (\d+)")


@pytest.mark.parametrize("n", [n for n in LABS if n >= 2])
def test_the_starter_s_status_and_score_are_the_grader_s(n: int) -> None:
    """The starter is stage N-1 (scripts/sync-labs.py --check): its pictures and common
    tests pass (test_render.py, make test's unit-labN); it gains no speed and moves no
    work metric; its lab tests, built and run here, fail. The grader's scoring says the
    rest."""
    claims = STARTER_CLAIM.findall(prose(readme(n)))
    assert claims, f"labs/lab{n}/README.md says nowhere: The untouched starter is `STATUS` " \
                   "with about P of 100"
    lab = RULES.lab(n)
    has_tests = any((REPO / "tests" / f"lab{n}").glob("*.c"))
    failing = has_tests and lab_tests_fail_on_the_starter(n)
    assert failing or not has_tests, f"tests/lab{n} pass on the untouched starter"
    milestones = None
    if lab.milestones:
        milestones = score.milestone_results(lab.milestone_list(), [],
                                             ["the lab's tests did not build"]
                                             if failing else [])
    points = score.combine(lab.points, [(6, 6), (59, 59)], 0.0, 0.0,
                           gate=bool(milestones) or not failing, milestones=milestones)
    status = score.status(None, points, lab.points)
    for said, value, out_of in claims:
        assert (said, float(value), float(out_of)) == (status, round(points.total),
                                                      lab.max_score), (
            f"labs/lab{n}/README.md: the untouched starter is `{said}` with {value} of "
            f"{out_of}; the grader gives it `{status}` with {points.total:g} of "
            f"{lab.max_score:g}")


# ----------------------------------------------------------------------------- points

POINTS_CLAIM = re.compile(r"\*\*(Correctness|Milestones|Speed|Work) \((\d+) points\)")


@pytest.mark.parametrize("n", LABS)
def test_the_points_a_readme_gives_are_tolerances_toml_s(n: int) -> None:
    lab = RULES.lab(n)
    claims = POINTS_CLAIM.findall(prose(readme(n)))
    if n == 1:
        assert "100 points" in prose(readme(n)) and lab.points["correctness"] == 100
        return
    assert claims, f"labs/lab{n}/README.md states no points"
    said = {part.lower(): float(value) for part, value in claims}
    want = {k: v for k, v in lab.points.items() if v}
    assert said == want, f"labs/lab{n}/README.md: {said}, grader/tolerances.toml: {want}"


def points_table(text: str) -> dict[int, dict[str, float]]:
    """The rows `| lab | correctness | milestones | speed | work |` of a page's table."""
    rows = {}
    for line in text.split("\n"):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 5 and re.fullmatch(r"\d+(, \d+)*", cells[0]):
            values = {k: float(c) if c else 0.0 for k, c in zip(
                ("correctness", "milestones", "speed", "work"), cells[1:5])
                if re.fullmatch(r"\d*", c)}
            if len(values) == 4:
                for lab in cells[0].split(", "):
                    rows[int(lab)] = values
    return rows


@pytest.mark.parametrize("page", ["labs/README.md", "grader/README.md"])
def test_the_overviews_points_tables_are_tolerances_toml_s(page: str) -> None:
    table = points_table((REPO / page).read_text())
    assert set(table) == set(RULES.labs), f"{page}: labs {sorted(table)}"
    for n, said in table.items():
        want = {k: RULES.lab(n).points.get(k, 0.0) for k in said}
        assert said == want, f"{page}, lab {n}: {said}, grader/tolerances.toml: {want}"


def test_lab_readmes_quote_the_handout_targets_of_tolerances_toml() -> None:
    labs = tomllib.loads((REPO / "grader" / "tolerances.toml").read_text())["labs"]
    checked = 0
    for n, rules in labs.items():
        if not (REPO / "labs" / f"lab{n}" / "README.md").is_file():
            continue
        text = readme(int(n))
        for key in ("speed_target", "work_target_ratio"):
            quoted = re.findall(rf"`{key} = ([0-9.]+)`", text)
            if key in rules:
                assert quoted, f"labs/lab{n}/README.md does not quote {key}"
            else:
                assert not quoted, f"labs/lab{n}/README.md quotes a {key} the lab has not"
            for value in quoted:
                assert float(value) == rules[key], (
                    f"labs/lab{n}/README.md says {key} = {value}, "
                    f"grader/tolerances.toml has {rules[key]}")
                checked += 1
    assert checked >= 5


# ----------------------------------------------------------------------------- size

TIME = re.compile(r"\*\*Time:\*\* (about \d+ to \d+ hours)")


@pytest.mark.parametrize("n", LABS)
def test_every_lab_says_how_long_it_takes_and_the_overview_agrees(n: int) -> None:
    found = TIME.findall(readme(n))
    assert len(found) == 1, f"labs/lab{n}/README.md: no `**Time:** about A to B hours` line"
    row = [ln for ln in (REPO / "labs" / "README.md").read_text().split("\n")
           if ln.startswith(f"| [{n}](lab{n}/README.md) |")]
    assert row and found[0] in row[0], f"labs/README.md's row of lab {n} says {row}"


@pytest.mark.parametrize("n", LABS)
def test_every_lab_asks_written_questions_and_says_where(n: int) -> None:
    from grader import answers

    path = REPO / "labs" / f"lab{n}" / "ANSWERS.md"
    assert path.is_file(), f"{path} is missing"
    assert 3 <= len(answers.sections(path.read_text())) <= 5
    assert "ANSWERS.md" in readme(n)


# ----------------------------------------------------------------------------- names

def named_tests() -> dict[str, set[str]]:
    """suite -> the names of the C tests in tests/ (those a KIND_TESTS-style macro makes
    too), and 'py' -> the pytest functions of tests/*.py."""
    names: dict[str, set[str]] = {}
    for path in (REPO / "tests").rglob("*.c"):
        text = path.read_text()
        for suite, name in re.findall(r"Test\(\s*(\w+)\s*,\s*(\w+)", text):
            names.setdefault(suite, set()).add(name)
        for macro, param, body in re.findall(r"#define (\w+)\((\w+)[^)]*\)((?:.*\\\n)*.*)",
                                             text):
            made = re.findall(rf"Test\(\s*{param}\s*,\s*(\w+)", body)
            for suite in re.findall(rf"^{macro}\(\s*(\w+)", text, re.M):
                names.setdefault(suite, set()).update(made)
    for path in (REPO / "tests").glob("*.py"):
        names.setdefault("py", set()).update(re.findall(r"^def (test_\w+)", path.read_text(),
                                                        re.M))
    return names


@pytest.mark.parametrize("n", LABS)
def test_every_test_a_readme_names_exists(n: int) -> None:
    names = named_tests()
    text = readme(n)
    named = re.findall(r"`(\w+)::(\w+)`", text)
    named += [("py", m) for m in re.findall(r"`(?:tests/test_\w+\.py::)?(test_\w+)`", text)]
    assert named, f"labs/lab{n}/README.md names no test"
    missing = [f"{s}::{t}" for s, t in named if t not in names.get(s, set())]
    assert not missing, f"labs/lab{n}/README.md names tests that do not exist: {missing}"


# an SSE or AVX instruction in backticks: sqrtss, vsqrtps, vtestps, vcmplt_oqps, vmovmskps
MNEMONIC = re.compile(r"`(v?(?:sqrt|rsqrt|rcp|test|cmp[a-z_]*|mov[a-z]*|blendv?|min|max|add|sub"
                      r"|mul|div|andn?|x?or|f?n?m(?:add|sub)\d*|perm[a-z0-9]*|shuf|broadcast"
                      r"|cvt[a-z0-9]*)(?:ps|ss|pd|sd))`")


def mnemonics(stage: int) -> set[str]:
    out = subprocess.run(["objdump", "-d", "--no-show-raw-insn", str(solution_render(stage))],
                         check=True, capture_output=True, text=True).stdout
    return {m.group(1) for m in re.finditer(r"^\s+[0-9a-f]+:\s+(?:notrack\s+)?(\w+)", out,
                                            re.M)}


@pytest.mark.parametrize("n", LABS)
def test_every_instruction_a_readme_points_at_is_in_the_code(n: int) -> None:
    """A profiling hint that names an instruction (`vtestps`, `sqrtss`) names one that the
    lab's reference or its starter has."""
    named = set(MNEMONIC.findall(prose(readme(n))))
    if not named:
        return
    have = mnemonics(n)
    if n > 1:
        have |= mnemonics(n - 1)
    assert named <= have, f"labs/lab{n}/README.md points at {sorted(named - have)}, which " \
                          f"neither stage {n} nor its starter has"
