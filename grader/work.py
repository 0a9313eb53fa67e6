"""Work metrics, counted from outside the submission's process: valgrind executes the renderer
on a synthetic CPU and counts the instructions it really runs (callgrind), so no counter,
annotation or printed line of the submission takes part.

Per lab one quantity must move, as the ratio student / starter of executed instructions per
step (the step count is the trusted starter's on the same scene and size: a correct stage
marches the same steps, so the ratio is one of totals):
- instructions_per_step: every executed instruction of the whole process (labs 2, 4, 5:
  inlining, skipped exact evaluations and one transform per ray all remove instructions);
- sqrt_per_step: executed square-root instructions (sqrtss, vsqrtps, rsqrtss, fsqrt, ... in
  the renderer and in the libraries it calls), lab 3;
- ymm (lab 6): the 256-bit instructions the lab's own functions execute, a check that the
  vector code counted in the binary is the code that runs.
Each run renders its picture too, which is checked like every other.
"""

from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

OUT = "callgrind.out"
SQRT = re.compile(r"^v?r?sqrt(ss|sd|ps|pd)$|^fsqrt$|^vrsqrt(14|28)(ss|sd|ps|pd)$")
_INSN = re.compile(r"^\s*([0-9a-f]+):\t(\S+)\s*(.*)$")
_HEAD = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
KIND_OF = {"instructions_per_step": "instructions", "sqrt_per_step": "sqrt", "ymm": "ymm"}
WHAT = {"instructions_per_step": "executed instructions per step",
        "sqrt_per_step": "executed square roots per step",
        "ymm": "executed 256-bit instructions per step in the lab's functions"}


def valgrind_argv(per_instruction: bool) -> list[str]:
    """valgrind's part of a work run's command line (the renderer's follows)."""
    return ["valgrind", "-q", "--tool=callgrind", f"--callgrind-out-file={OUT}", "--vgdb=no",
            "--dump-line=no", "--compress-strings=no", "--compress-pos=no",
            f"--dump-instr={'yes' if per_instruction else 'no'}"]


def total(text: str) -> int:
    """The total of executed instructions (callgrind's summary line)."""
    for line in text.splitlines():
        if line.startswith(("summary:", "totals:")):
            return int(line.split()[1])
    raise ValueError("no summary line in callgrind's output")


def per_instruction(text: str) -> dict[tuple[str, int], int]:
    """Executed count per (object, address), self cost only (a call's inclusive cost, on
    the line after calls=, is left out)."""
    counts: dict[tuple[str, int], int] = {}
    obj = ""
    skip = False
    for line in text.splitlines():
        if not line:
            continue
        c = line[0]
        if c == "0":
            if skip:
                skip = False
                continue
            parts = line.split()
            key = (obj, int(parts[0], 16))
            counts[key] = counts.get(key, 0) + int(parts[-1])
        elif line.startswith("ob="):
            obj = line[3:].strip()
        elif line.startswith("calls="):
            skip = True
    return counts


@dataclass
class Disassembly:
    """The classes of interest of an object's instructions: address -> (sqrt, ymm, function)."""

    sqrt: set[int] = field(default_factory=set)
    ymm: dict[int, str] = field(default_factory=dict)

    @staticmethod
    def of(listing: str) -> Disassembly:
        out = Disassembly()
        function = ""
        for line in listing.splitlines():
            head = _HEAD.match(line)
            if head:
                function = head.group(2).split(".")[0].split("@")[0]
                continue
            insn = _INSN.match(line)
            if not insn:
                continue
            address = int(insn.group(1), 16)
            if SQRT.match(insn.group(2)):
                out.sqrt.add(address)
            if "%ymm" in insn.group(3):
                out.ymm[address] = function
        return out


class Counter:
    """Turns callgrind outputs into counts; system libraries are disassembled once."""

    def __init__(self) -> None:
        self._libraries: dict[str, Disassembly] = {}

    def library(self, path: str) -> Disassembly:
        if path not in self._libraries:
            listing = ""
            if path.startswith("/") and Path(path).is_file():
                listing = subprocess.run(["objdump", "-d", "--no-show-raw-insn", path],
                                         capture_output=True, text=True, check=False).stdout
            self._libraries[path] = Disassembly.of(listing)
        return self._libraries[path]

    def count(self, kind: str, text: str, program: Disassembly,
              exclude: set[str] = frozenset()) -> int:  # type: ignore[assignment]
        """kind: instructions, sqrt or ymm (in the program's functions not in exclude)."""
        if kind == "instructions":
            return total(text)
        counts = per_instruction(text)
        n = 0
        for (obj, address), executed in counts.items():
            is_program = obj.endswith("/bin/render")
            if kind == "ymm":
                if is_program and program.ymm.get(address, None) not in (None, *exclude):
                    n += executed
            elif kind == "sqrt":
                table = program if is_program else self.library(obj)
                if address in table.sqrt:
                    n += executed
        return n
