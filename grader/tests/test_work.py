"""Work metrics counted by valgrind: callgrind's output, and a real count."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from grader import work

SAMPLE = """# callgrind format
version: 1
positions: instr
events: Ir
summary: 125

ob=/tmp/bin/render
fl=???
fn=main
0x1000 10
0x1004 20
calls=5 0x2000
0x1004 100
0x1008 5

ob=/usr/lib/x86_64-linux-gnu/libm.so.6
fn=sqrtf
0x2000 7
"""


def test_self_costs_leave_out_a_call_s_inclusive_line() -> None:
    counts = work.per_instruction(SAMPLE)
    assert counts[("/tmp/bin/render", 0x1004)] == 20  # not 120: the call's line is inclusive
    assert counts[("/tmp/bin/render", 0x1008)] == 5
    assert counts[("/usr/lib/x86_64-linux-gnu/libm.so.6", 0x2000)] == 7
    assert work.total(SAMPLE) == 125


def test_square_roots_and_ymm_are_told_from_the_disassembly() -> None:
    listing = ("0000000000001000 <march>:\n    1000:\tsqrtss %xmm0,%xmm0\n"
               "    1004:\tvaddps %ymm0,%ymm1,%ymm2\n    1008:\tret\n"
               "0000000000002000 <camera_ray>:\n    2000:\tvmulps %ymm0,%ymm1,%ymm2\n")
    table = work.Disassembly.of(listing)
    assert table.sqrt == {0x1000} and table.ymm == {0x1004: "march", 0x2000: "camera_ray"}
    counter = work.Counter()
    text = ("positions: instr\nsummary: 9\nob=/tmp/bin/render\n0x1000 3\n0x1004 4\n"
            "0x2000 2\n")
    assert counter.count("sqrt", text, table) == 3
    assert counter.count("ymm", text, table, {"camera_ray"}) == 4
    assert counter.count("instructions", text, table) == 9


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_executed_square_roots_are_counted(tmp_path: Path) -> None:
    source = tmp_path / "roots.c"
    source.write_text("#include <math.h>\n#include <stdio.h>\n#include <stdlib.h>\n"
                      "int main(int argc, char **argv) { (void)argc; int n = atoi(argv[1]);\n"
                      "double s = 0; for (int i = 1; i <= n; i++) s += sqrt((double)i);\n"
                      "printf(\"%f\\n\", s); return 0; }\n")
    binary = tmp_path / "bin" / "render"
    binary.parent.mkdir()
    subprocess.run(["cc", "-O2", "-fno-math-errno", "-o", str(binary), str(source), "-lm"],
                   check=True)
    listing = subprocess.run(["objdump", "-d", "--no-show-raw-insn", str(binary)],
                             capture_output=True, text=True, check=True).stdout
    table, counter, counts = work.Disassembly.of(listing), work.Counter(), {}
    for n in (1000, 3000):
        out = tmp_path / f"cg-{n}.out"
        argv = [a.replace(work.OUT, str(out)) for a in work.valgrind_argv(True)]
        subprocess.run([*argv, str(binary), str(n)], check=True, capture_output=True)
        text = out.read_text().replace(str(binary), "/tmp/bin/render")
        counts[n] = counter.count("sqrt", text, table)
    assert counts[3000] - counts[1000] == 2000  # one square root per iteration, exactly
