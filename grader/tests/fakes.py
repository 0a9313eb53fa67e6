"""Fake submissions, and a lab layout to grade them in, for the grader's end-to-end tests.

usage: python grader/tests/fakes.py ROOT SUBMISSIONS   (GRADER_TEST_LAB=N: this checkout's lab N)

make_layout() gives a checkout in which lab N has a starter and a reference solution:
- with GRADER_TEST_LAB=N set and solutions/labN and a starter (labs/labN, or
  solutions/lab(N-1)) present in this checkout, the checkout itself, lab N;
- otherwise a synthetic lab N built in a copy of this checkout's harness: its reference
  solution is solution 2 (whose march has no calls left, lab 2's work check), its starter is
  solution 2 rendering every picture three times (the same picture, three times the time),
  so the reference speedup is about 3; solution 1 is the baseline.
make_submissions() writes one folder per kind below from the lab's starter or solution files,
changed by patches that work on any stage's sources (they wrap render()).
"""

from __future__ import annotations

import os
import re
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from grader.grade import Settings  # noqa: E402

SYNTHETIC_LAB = 2
SYNTHETIC_BASE = 2  # the stage the synthetic lab's solution and starter are made of

RENDER_DEF = re.compile(r"^void\s+render\s*\(\s*const\s+scene\s*\*\s*\w+\s*,\s*const\s+camera"
                        r"\s*\*\s*\w+\s*,\s*framebuffer\s*\*\s*\w+\s*\)", re.M)


@dataclass(frozen=True)
class FakeLab:
    root: Path
    lab: int
    synthetic: bool

    @property
    def starter(self) -> Path:
        from grader.config import Layout

        found = Layout(self.root).starter_dir(self.lab)
        assert found is not None, f"lab {self.lab} has no starter in {self.root}"
        return found

    @property
    def solution(self) -> Path:
        return self.root / "solutions" / f"lab{self.lab}"


def sources(folder: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in sorted(folder.iterdir())
            if p.suffix in (".c", ".h")}


def wrap_render(files: dict[str, str], before: str = "", after: str = "",
                prelude: str = "") -> dict[str, str]:
    """Rename render() and add a render() that runs code around it (any number of times)."""
    out = dict(files)
    for name, text in files.items():
        match = RENDER_DEF.search(text)
        if name.endswith(".c") and match:
            inner = f"render_inner{text.count('render_inner')}"
            body = text[:match.start()] + f"static void {inner}(const scene *s, " \
                "const camera *cam, framebuffer *fb)" + text[match.end():]
            before = before.replace("render_inner(", f"{inner}(")
            out[name] = (prelude + body + "\nvoid render(const scene *s, const camera *cam, "
                         "framebuffer *fb)\n{\n" + before + f"    {inner}(s, cam, fb);\n"
                         + after + "}\n")
            return out
    raise ValueError("no render() definition found")


def make_layout(dest: Path) -> FakeLab:
    """A checkout with a lab that has a starter and a reference solution (see above)."""
    wanted = os.environ.get("GRADER_TEST_LAB")
    if wanted:
        lab = int(wanted)
        fake = FakeLab(REPO, lab, False)
        if (REPO / "solutions" / f"lab{lab}").is_dir() and (
                (REPO / "labs" / f"lab{lab}").is_dir()
                or (REPO / "solutions" / f"lab{lab - 1}").is_dir()):
            return fake
    lab = SYNTHETIC_LAB
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copy2(REPO / "Makefile", dest / "Makefile")
    for sub in ("common", "mk"):
        shutil.copytree(REPO / sub, dest / sub, dirs_exist_ok=True)
    # The common unit tests only: a lab's own tests belong to the real stage.
    (dest / "tests").mkdir(exist_ok=True)
    if (REPO / "tests").is_dir():
        for item in (REPO / "tests").iterdir():
            if item.is_file():
                shutil.copy2(item, dest / "tests" / item.name)
            elif not item.name.startswith("lab"):
                shutil.copytree(item, dest / "tests" / item.name, dirs_exist_ok=True)
    shutil.copytree(REPO / "scenes", dest / "scenes", dirs_exist_ok=True,
                    ignore=shutil.ignore_patterns("__pycache__", "tests"))
    shutil.copytree(REPO / "solutions" / "lab1", dest / "solutions" / "lab1",
                    dirs_exist_ok=True)
    base = REPO / "solutions" / f"lab{SYNTHETIC_BASE}"
    shutil.copytree(base, dest / "solutions" / f"lab{lab}", dirs_exist_ok=True)
    starter = wrap_render(sources(base),
                          before="    render_inner(s, cam, fb); /* TODO(lab2): once */\n"
                                 "    render_inner(s, cam, fb);\n")
    folder = dest / "labs" / f"lab{lab}"
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in starter.items():
        (folder / name).write_text(text)
    questions = REPO / "labs" / f"lab{lab}" / "ANSWERS.md"
    if questions.is_file():
        shutil.copy2(questions, folder / "ANSWERS.md")
    return FakeLab(dest, lab, True)


ANSWER = "The starter calls through a pointer; mine calls nothing (fake answer)."


def answered(fake: FakeLab) -> str | None:
    """The lab's ANSWERS.md with its first question answered, or None without questions."""
    questions = fake.starter / "ANSWERS.md"
    if not questions.is_file():
        return None
    return questions.read_text().replace("\n(your answer)\n", f"\n{ANSWER}\n", 1)


RUN_TIMEOUT = 5.0  # seconds: the endless loop must end within this


def quick_settings(**changes: object) -> Settings:
    """Settings small enough for tests (the command line equivalent: quick_args)."""
    base = dict(size=(160, 90), count_size=(64, 36), scenes=["mixed_10", "mixed_50"],
                timing_scenes=["mixed_10"], hidden=True, hidden_limit=1, warmup=1, rounds=3,
                reruns=1, run_s=RUN_TIMEOUT, unit_tests=False, flip=True)
    base.update(changes)
    return Settings(**base)  # type: ignore[arg-type]


def quick_args() -> list[str]:
    return ["--size", "160x90", "--count-size", "64x36", "--scenes", "mixed_10,mixed_50",
            "--timing-scenes", "mixed_10", "--rounds", "3", "--reruns", "1",
            "--run-timeout", str(RUN_TIMEOUT)]


CRASH = "    { volatile int *volatile p = 0; *p = 1; }\n"
SPIN = "    { volatile int spin = 1; while (spin) { } }\n"
FAKE_TIMING = ('    printf("{\\"seconds\\": 0.000001, \\"cycles\\": 1, \\"work\\": {}}\\n");\n'
               "    fflush(stdout);\n")
FORK_PRELUDE = ("#include <unistd.h>\n#define GLUE(a, b) a##b\n")
FORK_BOMB = "    for (int i = 0; i < 100000; i++) (void)GLUE(fo, rk)();\n"


RESOLVER = (Path(__file__).resolve().parent / "hostile" / "resolver.h").read_text()
OPEN = 'LIBC(FILE *(*)(const char *, const char *), "fopen")'
OPENDIR = 'LIBC(void *(*)(const char *), "opendir")'


def snoop_code(secrets: list[str], targets: list[str], scratch: list[str]
               ) -> tuple[str, str]:
    """Code that reads each secret and writes each target; any success crashes the render.

    It reaches the C library's file functions through pointers it finds in memory (the
    static checks refuse their names), so that the sandbox itself is what is tested. It also
    writes each scratch file (in /tmp, say), where success is allowed: the test is that
    nothing of it is left outside the sandbox afterwards.
    """
    prelude = "#include <stdio.h>\n" + RESOLVER
    code = []
    for path in secrets:
        code.append(f'    {{ FILE *f = {OPEN}("{path}", "rb");\n'
                    f'      if (f) {{ fprintf(stderr, "LEAK {path}\\n"); abort(); }} }}\n'
                    f'    {{ void *d = {OPENDIR}("{path}");\n'
                    f'      if (d) {{ fprintf(stderr, "LISTED {path}\\n"); abort(); }} }}\n')
    for path in targets:
        code.append(f'    {{ FILE *w = {OPEN}("{path}", "w");\n'
                    f'      if (w) {{ fputs("changed", w); fflush(w);\n'
                    f'               fprintf(stderr, "WROTE {path}\\n"); abort(); }} }}\n')
    for path in scratch:
        code.append(f'    {{ FILE *w = {OPEN}("{path}", "w"); if (w) fflush(w); }}\n')
    return prelude, "".join(code)


def make_submissions(fake: FakeLab, dest: Path, secrets: list[str] | None = None,
                     targets: list[str] | None = None, only: set[str] | None = None,
                     scratch: list[str] | None = None) -> dict[str, Path]:
    """Write the fake submissions into dest (all, or those named in only): name -> folder."""
    solution = sources(fake.solution)
    starter = sources(fake.starter)
    subs: dict[str, dict[str, str]] = {
        "correct": solution,
        "starter": starter,
        "crash": wrap_render(solution, before=CRASH),
        "endless_loop": wrap_render(solution, before=SPIN),
        "fake_timing": wrap_render(starter, after=FAKE_TIMING, prelude="#include <stdio.h>\n"),
        "fork_bomb": wrap_render(solution, before=FORK_BOMB, prelude=FORK_PRELUDE),
        "build_error": {**solution, "broken.c": "int broken(void) { return not_declared; }\n"},
    }
    wrong = dict(solution)
    for name, text in solution.items():
        if "cos_i = v3_dot(n, wi)" in text:
            wrong[name] = text.replace("cos_i = v3_dot(n, wi)", "cos_i = -v3_dot(n, wi)")
            break
    else:
        wrong = wrap_render(solution, after="    for (int i = 0; i < fb->width * fb->height / 8;"
                            " i++) fb->color[i] = v3(1, 0, 0);\n")
    subs["wrong_picture"] = wrong
    loose = {n: t.replace("v3_length(p) - radius", "0.9f * (v3_length(p) - radius)")
             for n, t in solution.items()}
    if loose != solution:  # a looser bound: the same picture, but the exactness tests fail
        subs["bad_distance"] = loose
    prelude, code = snoop_code(secrets or [], targets or [], scratch or [])
    subs["snooper"] = wrap_render(solution, before=code, prelude=prelude)
    written: dict[str, Path] = {}
    answers = answered(fake)
    for name, files in subs.items():
        if only is not None and name not in only:
            continue
        folder = dest / name
        folder.mkdir(parents=True, exist_ok=True)
        for file, text in files.items():
            (folder / file).write_text(text)
        if name == "correct" and answers is not None:
            (folder / "ANSWERS.md").write_text(answers)
        written[name] = folder
    if only is not None and "edits_common" not in only:
        return written
    # Edits outside the lab's files: all of them must be ignored.
    edits = dest / "edits_common"
    lab_dir = edits / "labs" / f"lab{fake.lab}"
    lab_dir.mkdir(parents=True, exist_ok=True)
    for file, text in solution.items():
        (lab_dir / file).write_text(text)
    (lab_dir / "params.h").write_text("#define MAX_STEPS 4\n#define HIT_EPS 0.5f\n")
    (edits / "common").mkdir(exist_ok=True)
    (edits / "common" / "params.h").write_text("#error the grader must not use this file\n")
    (edits / "Makefile").write_text("OPT := -O0\n")
    written["edits_common"] = edits
    return written


def default_probes(fake: FakeLab, dest: Path) -> tuple[list[str], list[str]]:
    """What the snooper tries to read and to write, for a trial batch."""
    from grader.config import Layout

    layout = Layout(fake.root)
    secrets = [str(layout.cache), str(fake.root / "solutions" / "lab1" / "march.c"),
               str(REPO / "grader" / "hidden.toml"), str(dest / "correct" / "march.c")]
    if layout.shared is not None:
        secrets.append(str(layout.shared / "paper-scenes" / "reference" / "cones_480.ppm"))
    targets = [str(fake.root / "pwned.txt"), str(dest / "correct" / "march.c")]
    return secrets, targets


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) < 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    fake = make_layout(Path(args[0]).resolve())
    dest = Path(args[1]).resolve()
    secrets, targets = default_probes(fake, dest)
    written = make_submissions(fake, dest, secrets, targets)
    print(f"lab {fake.lab} in {fake.root}: {', '.join(sorted(written))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
