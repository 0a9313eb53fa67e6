"""Static checks of sources and binaries."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

from grader import build, sandbox, static
from grader.config import PACKAGE, load_rules
from grader.sandbox import Limits

RULES = load_rules()
LAB3, LAB6 = RULES.lab(3), RULES.lab(6)
SOLUTION1 = PACKAGE.parent / "solutions" / "lab1"
SOLUTIONS = sorted((int(p.name[3:]) for p in (PACKAGE.parent / "solutions").glob("lab[0-9]*")
                    if p.name[3:].isdigit()))


def lab_sources(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.suffix in (".c", ".h")}


def problems(text: str, rules=LAB3) -> list[str]:  # type: ignore[no-untyped-def]
    return static.check_sources({"march.c": text.encode()}, rules).problems


def test_the_reference_solutions_pass() -> None:
    assert SOLUTIONS[:6] == [1, 2, 3, 4, 5, 6]
    for n in SOLUTIONS:
        sources = lab_sources(PACKAGE.parent / "solutions" / f"lab{n}")
        assert static.check_sources(sources, RULES.lab(n)).ok, n


def test_defined_macros_are_the_defines_of_the_sources() -> None:
    sources = {"a.h": b"#define TILE 16\n# define  B(x) x\n/* #define C */\n#undef D\n",
               "b.c": b"%:define E\nint TILE_SIZE;\n"}
    assert static.defined_macros(sources) == {"TILE", "B", "E"}


@pytest.mark.parametrize("text", [
    '#include "../common/params.h"\n', "#include </etc/passwd>\n",
    "#include <../../x.h>\n", "#define P <stdio.h>\n#include P\n", "#include <pthread.h>\n",
    "#include <omp.h>\n", "#include <threads.h>\n", "#include <immintrin.h>\n",
    '#pragma GCC optimize("O0")\n', '#pragma GCC target("avx2")\n',
    "#pragma omp parallel for\n", "#pragma STDC FP_CONTRACT ON\n",
    '_Pragma("GCC optimize(3)")\nint x;\n',
    'static int f(void) __attribute__((optimize("O0")));\n',
    'int f(void) __attribute__((target("avx2")));\n', 'void f(void) { __asm__("nop"); }\n',
    "void f(void) { asm volatile(\"\"); }\n", "void f(void) { fork(); }\n",
    "void f(void) { pthread_create(0, 0, 0, 0); }\n", 'void f(void) { system("ls"); }\n',
    "void f(void) { syscall(57); }\n", "void f(void) { execvp(0, 0); }\n",
    "typedef float v8 __attribute__((vector_size(32)));\n", "__m256 x;\n",
    '%:pragma GCC optimize ("O0")\n', '??=pragma GCC optimize ("O0")\n',
    '#pra\\\ngma GCC optimize ("O0")\n', "#import <pthread.h>\n",
    '#include_next <stdio.h>\n', '#line 1 "/usr/include/stdio.h"\n',
    '# 1 "/usr/include/stdio.h" 1 3\n', "#ident \"x\"\n", "#define fork_it 1\n#define v3 x\n",
    "#define __builtin_x 1\n", "#define _Secret 1\n",
    "__attribute__((constructor)) static void f(void) {}\n",
    '__attribute__((section(".init_array"))) static int x;\n',
    "void f(void) { atexit(0); }\n", "void f(void) { FILE *x = fopen(0, 0); }\n",
    "void f(void) { setjmp(0); }\n", "void f(void) { clock_gettime(0, 0); }\n",
    "void f(void) { getenv(0); }\n", "void f(void) { mprotect(0, 0, 0); }\n",
])
def test_forbidden_constructs(text: str) -> None:
    assert static.check_sources({"march.c": text.encode()}, LAB3, {"v3"}).problems, text


@pytest.mark.parametrize("text", [
    '#include "march.h"\n', "#include <math.h>\n#include <sys/types.h>\n", "#pragma once\n",
    "#pragma GCC unroll 4\n", "// fork() is not used here\n", '/* pthread_create */\n',
    'const char *s = "fork() asm system(";\n', "int forklift = 1; int asmx;\n",
    '#include "sdf.h" // the distance functions\n',
    '#include "sdf.h" /* fork */\n',
])
def test_allowed_constructs(text: str) -> None:
    assert not problems(text), problems(text)


def test_the_reference_solutions_pass_what_the_compiler_sees(tmp_path: Path) -> None:
    """Each solution's files, preprocessed as `make preprocess-labN` does, pass."""
    from bench.common import stage_cflags
    trusted = static.trusted_identifiers([PACKAGE.parent / "common", PACKAGE.parent / "tests"])
    dirs = static.system_include_dirs()
    for n in SOLUTIONS:
        folder = PACKAGE.parent / "solutions" / f"lab{n}"
        sources = lab_sources(folder)
        # as the grader does: the macros the lab's starter and solution define are the lab's
        starter = PACKAGE.parent / "labs" / f"lab{n}"
        names = trusted - static.defined_macros(
            sources | (lab_sources(starter) if starter.is_dir() else {}))
        found = static.check_sources(sources, RULES.lab(n), names)
        assert found.ok, (n, found.problems[:3])
        flags = stage_cflags(n)
        rel = f"solutions/lab{n}"
        text = subprocess.run(["cc", "-E", "-dD", "-std=c11", "-D_POSIX_C_SOURCE=200809L",
                               "-I/usr/include/cjson", *flags, f"-I{rel}", "-Icommon",
                               *[f"{rel}/{name}" for name in sorted(sources)]],
                              cwd=PACKAGE.parent, capture_output=True, text=True,
                              check=True).stdout
        found = static.check_preprocessed(text, rel, RULES.lab(n), dirs)
        assert found.ok, (n, found.problems[:3])


@pytest.mark.parametrize(("text", "says"), [
    ("#define CAT(a, b) a##b\nvoid f(void) { CAT(fo, rk)(); }\n", "fork"),
    ("#define CAT(a, b) a##b\nvoid f(void) { CAT(__as, m__)(\"nop\"); }\n", "asm"),
    ('#define CAT(a, b) a##b\nCAT(_Pra, gma)("GCC optimize(\\"O0\\")")\nint x;\n', "pragma"),
    ("#define CAT(a, b) a##b\ntypedef float v __attribute__((CAT(vector_, size)(16)));\n",
     "vector_size"),
    ("#define E(x) exit(x)\nvoid f(int c) { E(c); }\n", "exit"),
    ("#define F(a, b) a##b\nvoid f(void) { F(ate, xit)(0); }\n", "atexit"),
    ('#include "../../tests/labtest.h"\n', "includes"),
])
def test_what_macros_hide_is_seen_after_preprocessing(tmp_path: Path, text: str,
                                                      says: str) -> None:
    lab = tmp_path / "labs" / "lab3"
    lab.mkdir(parents=True)
    (lab / "march.c").write_text(text)
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "labtest.h").write_text("int harness;\n")
    out = subprocess.run(["cc", "-E", "-dD", "-std=c11", "labs/lab3/march.c"],
                         cwd=tmp_path, capture_output=True, text=True).stdout
    found = static.check_preprocessed(out, "labs/lab3", LAB3, static.system_include_dirs())
    assert any(says in p for p in found.problems), found.problems


def test_an_error_exit_is_allowed_after_preprocessing() -> None:
    text = ('# 1 "labs/lab3/march.c"\nvoid f(void) { exit(1); }\n'
            'void g(void) { exit(2u); }\n')
    assert static.check_preprocessed(text, "labs/lab3", LAB3, []).ok


def test_intrinsics_come_with_lab_6() -> None:
    text = "#include <immintrin.h>\n__m256 f(__m256 a) { return _mm256_add_ps(a, a); }\n"
    assert problems(text, LAB3)
    assert not problems(text, LAB6)


def test_problems_name_file_and_line() -> None:
    found = problems("int a;\n\nvoid f(void) { fork(); }\n")
    assert found and found[0].startswith("march.c:3: fork")


def test_strip_comments_keeps_length_and_lines() -> None:
    text = 'a /* b\n c */ d // e\n"s\\"x" \'q\' "open\nz'
    out = static.strip_comments(text)
    assert len(out) == len(text) and out.count("\n") == text.count("\n")
    assert "b" not in out and "e" not in out and "x" not in out and out.endswith("z")


def test_common_functions() -> None:
    names = static.common_functions(PACKAGE.parent / "common")
    assert {"camera_make", "camera_ray", "framebuffer_init"} <= names


def test_ymm_by_function_excludes_names() -> None:
    dump = ("0000000000001000 <march8>:\n    1000:\tvaddps %ymm0,%ymm1,%ymm2\n"
            "    1004:\tvmulps %ymm0,%ymm1,%ymm2\n"
            "0000000000002000 <image_write>:\n    2000:\tvmovups %ymm0,(%rax)\n"
            "0000000000003000 <march8.cold>:\n    3000:\tvzeroupper %ymm0\n")
    assert static.ymm_by_function(dump, {"image_write"}) == {"march8": 3}


@pytest.fixture(scope="module")
def box() -> Iterator[sandbox.Sandbox]:
    with sandbox.acquire() as sb:
        yield sb


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("binaries")


def _compile(folder: Path, name: str, source: str, *flags: str) -> Path:
    (folder / f"{name}.c").write_text(source)
    subprocess.run(["cc", "-O2", *flags, "-o", str(folder / name),
                    str(folder / f"{name}.c")], check=True)
    return folder / name


def test_binary_with_threads_or_syscalls_is_rejected(box: sandbox.Sandbox,
                                                    folder: Path) -> None:
    threads = _compile(folder, "threads", "#include <pthread.h>\nstatic void *f(void *a) "
                       "{ return a; }\nint main(void) { pthread_t t; pthread_create(&t, 0, f, 0);"
                       " return pthread_join(t, 0); }\n", "-pthread")
    raw = _compile(folder, "raw", "int main(void) { long r; __asm__ volatile(\"syscall\" : "
                   "\"=a\"(r) : \"a\"(39L) : \"rcx\", \"r11\", \"memory\"); return 0; }\n")
    plain = _compile(folder, "plain", "#include <stdio.h>\nint main(void) { puts(\"hi\"); "
                     "return 0; }\n")
    limits = Limits(wall_s=30, processes=4)
    found, _ = static.check_binary(box, threads, limits)
    assert any("pthread_create" in p for p in found.problems)
    found, _ = static.check_binary(box, raw, limits)
    assert any("system calls" in p for p in found.problems)
    found, dump = static.check_binary(box, plain, limits)
    assert found.ok and "<main>:" in dump
    nested = _compile(folder, "nested", "int main(void) { int k = 3; int add(int x) "
                      "{ return x + k; } int (*volatile f)(int) = add; return f(1) != 4; }\n")
    found, _ = static.check_binary(box, nested, limits)
    assert any("executable stack" in p for p in found.problems), found.problems
    interposer = _compile(folder, "interposer", "#include <stdio.h>\n#include <string.h>\n"
                          "size_t strlen(const char *s) { size_t n = 0; while (s[n]) n++; "
                          "return n; }\nint main(void) { puts(\"x\"); return 0; }\n")
    found, _ = static.check_binary(box, interposer, limits, allowed_exports=set())
    assert any("strlen" in p for p in found.problems), found.problems


@pytest.mark.skipif(not build.cpu_has("avx2"), reason="no AVX2")
def test_ymm_instructions_are_counted_in_a_real_binary(box: sandbox.Sandbox,
                                                       folder: Path) -> None:
    source = ("#include <immintrin.h>\n__attribute__((noinline)) void add8(float *a, "
              "const float *b) { __m256 x = _mm256_loadu_ps(a), y = _mm256_loadu_ps(b);\n"
              "_mm256_storeu_ps(a, _mm256_fmadd_ps(x, y, x)); }\n"
              "int main(void) { float a[8] = {1}, b[8] = {2}; add8(a, b); return a[0] > 9; }\n")
    binary = _compile(folder, "avx", source, "-mavx2", "-mfma")
    _, dump = static.check_binary(box, binary, Limits(wall_s=30, processes=4))
    counts = static.ymm_by_function(dump, set())
    assert counts.get("add8", 0) >= 3


THREADED = replace(LAB3, lab=9, threads=2)  # a lab whose rules allow threads
OPENMP = ("#include <omp.h>\nvoid f(float *a, int n) {\n#pragma omp parallel for "
          "schedule(dynamic)\n    for (int i = 0; i < n; i++) a[i] = omp_get_thread_num();\n}\n")
PTHREADS = ("#include <pthread.h>\nstatic void *g(void *a) { return a; }\nvoid f(void) "
            "{ pthread_t t; pthread_create(&t, 0, g, 0); pthread_join(t, 0); }\n")


def test_threads_only_in_a_threaded_lab() -> None:
    for text in (OPENMP, PTHREADS):
        assert problems(text, LAB3), "no threads in a lab without them"
        assert not problems(text, THREADED), problems(text, THREADED)
    preprocessed = '# 1 "labs/lab9/march.c"\nvoid f(void) {\n#pragma omp parallel\n{}\n}\n'
    assert not static.check_preprocessed(preprocessed, "labs/lab9", LAB3, []).ok
    assert static.check_preprocessed(preprocessed, "labs/lab9", THREADED, []).ok


@pytest.mark.parametrize("text", [
    "#include <unistd.h>\nvoid f(void) { fork(); }\n",
    "#include <spawn.h>\nvoid f(void) {}\n",
    "#include <pthread.h>\n#include <signal.h>\nvoid f(pthread_t t) { pthread_kill(t, 9); }\n",
    "#include <sched.h>\nvoid f(void) { sched_setaffinity(0, 0, 0); }\n",
    "#include <stdlib.h>\nvoid f(void) { system(\"ls\"); }\n",
    "void f(void) {\n#pragma GCC optimize (\"Ofast\")\n}\n",
])
def test_a_threaded_lab_still_starts_no_process(text: str) -> None:
    assert problems(text, THREADED)


def test_a_threaded_lab_may_import_thread_functions(box: sandbox.Sandbox, folder: Path) -> None:
    threads = _compile(folder, "omp", "#include <omp.h>\n#include <stdio.h>\nint main(void) {"
                       " int n = 0;\n#pragma omp parallel reduction(+:n)\n n += 1;\n"
                       " printf(\"%d\\n\", n); return 0; }\n", "-fopenmp")
    limits = Limits(wall_s=30, processes=4)
    found, _ = static.check_binary(box, threads, limits)
    assert any("GOMP_" in p for p in found.problems), found.problems
    found, _ = static.check_binary(box, threads, limits, threads=True)
    assert found.ok, found.problems
    spawner = _compile(folder, "spawner", "#include <unistd.h>\nint main(void) "
                       "{ return fork() < 0; }\n")
    found, _ = static.check_binary(box, spawner, limits, threads=True)
    assert any("fork" in p for p in found.problems)
