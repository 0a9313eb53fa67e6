"""Static checks of a submission: its sources before the build, its binary after.

Sources (comments and string literals removed first):
- `#include` only of a literal "name.h" (no folders) or <path> (no leading /, no ..);
  no headers for threads, OpenMP or dynamic loading; no intrinsics headers or vector types
  before the lab that teaches them (lab 6);
- no inline assembly, no _Pragma, no pragma or attribute that changes code generation
  (GCC optimize/target, STDC FP_CONTRACT, ...): the compiler flags are the Makefile's;
- no threads, processes or system calls: fork, pthread_*, thrd_*, omp_*, exec*, system,
  popen, posix_spawn, syscall, sched_setaffinity, dlopen.
Binary (objdump and nm, run in the sandbox): no such functions imported, no syscall
instruction of its own; for a `ymm` lab, the count of 256-bit instructions in the lab's own
functions (the functions not defined in common/).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from grader.config import LabRules
from grader.csource import strip_comments
from grader.sandbox import Limits, Result, Sandbox

BANNED_HEADERS = {"pthread.h", "omp.h", "threads.h", "dlfcn.h", "spawn.h", "sys/syscall.h"}
INTRINSICS_HEADER = re.compile(r"(^|/)\w*intrin\.h$|^arm_neon\.h$")
# The functions that both the sources and the binary's imports may not name; each check adds
# its own (the sources: exact exec* names, not every word that starts with exec).
_BANNED_FUNCTIONS = (r"fork|vfork|clone|clone3|pthread_\w+|omp_\w+|GOMP_\w+|fexecve|popen|"
                     r"syscall|sched_setaffinity|dlopen|dlsym|setrlimit|ptrace")
BANNED_WORDS = re.compile(
    rf"\b(asm|__asm|__asm__|_Pragma|{_BANNED_FUNCTIONS}|thrd_\w+|exec[lv]p?e?|execvpe|"
    r"posix_spawnp?|prlimit)\b")
BANNED_CALLS = re.compile(r"\bsystem\s*\(")
VECTOR_WORDS = re.compile(r"\b(__m128\w*|__m256\w*|__m512\w*|__builtin_ia32_\w+|vector_size|"
                          r"__vector_size__|__builtin_shuffle\w*)\b")
CODEGEN_ATTRIBUTE = re.compile(
    r"__attribute__\s*\(\(.*?\b(__)?(optimize|target|target_clones|flatten)(__)?\b", re.S)
ALLOWED_PRAGMAS = re.compile(r"#\s*pragma\s+(once|GCC\s+(unroll|ivdep|diagnostic)|message)\b")
INCLUDE = re.compile(r"^\s*#\s*include\s*(.*)$", re.M)
PRAGMA = re.compile(r"^\s*#\s*pragma\b.*$", re.M)
QUOTED = re.compile(r'^"([A-Za-z0-9_.\-]+\.h)"\s*$')
ANGLED = re.compile(r"^<([A-Za-z0-9_./\-]+)>\s*$")

BANNED_IMPORTS = re.compile(
    rf"^({_BANNED_FUNCTIONS}|exec\w*|system|posix_spawn\w*|dlmopen|thrd_create|prlimit\w*)$")
SYSCALL_INSN = re.compile(r"\t(syscall|sysenter|int\s+\$0x80)\b")


@dataclass
class Findings:
    """What the checks found: problems make a submission INVALID; notes are informative."""

    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def _line(text: str, offset: int) -> int:
    return text.count("\n", 0, offset) + 1


def check_sources(sources: dict[str, bytes], rules: LabRules) -> Findings:
    """Check the submission's files against the rules of its lab."""
    found = Findings()
    for name, data in sorted(sources.items()):
        raw = data.decode("utf-8", "replace")
        code = strip_comments(raw)  # same length as raw: offsets agree
        for match in INCLUDE.finditer(code):
            literal = len(match.group(1).rstrip())  # comments after it are blanks in code
            target = raw[match.start(1):match.start(1) + literal].strip()
            where = f"{name}:{_line(raw, match.start())}"
            quoted, angled = QUOTED.match(target), ANGLED.match(target)
            if not quoted and not angled:
                found.problems.append(f"{where}: #include {target} is not a plain "
                                      '"file.h" or <header.h>')
                continue
            header = (quoted or angled).group(1)  # type: ignore[union-attr]
            if angled and (header.startswith("/") or ".." in header.split("/")):
                found.problems.append(f"{where}: #include <{header}> leaves the system headers")
            elif header in BANNED_HEADERS:
                found.problems.append(f"{where}: #include <{header}>: threads, processes and "
                                      "dynamic loading are not part of this course")
            elif INTRINSICS_HEADER.search(header) and not rules.intrinsics:
                found.problems.append(f"{where}: #include <{header}>: vector intrinsics come "
                                      "with lab 6")
        for match in PRAGMA.finditer(code):
            if not ALLOWED_PRAGMAS.match(match.group(0).strip()):
                found.problems.append(f"{name}:{_line(code, match.start())}: "
                                      f"{match.group(0).strip()}: pragmas that change code "
                                      "generation are not allowed (the flags are the "
                                      "Makefile's)")
        for match in CODEGEN_ATTRIBUTE.finditer(code):
            found.problems.append(f"{name}:{_line(code, match.start())}: attribute "
                                  f"{match.group(2)}: changes code generation")
        for pattern, why in ((BANNED_WORDS, "threads, processes, system calls and inline "
                              "assembly are not allowed"), (BANNED_CALLS, "not allowed")):
            for match in pattern.finditer(code):
                found.problems.append(f"{name}:{_line(code, match.start())}: "
                                      f"{match.group(0).strip()}: {why}")
        if not rules.intrinsics:
            for match in VECTOR_WORDS.finditer(code):
                found.problems.append(f"{name}:{_line(code, match.start())}: {match.group(0)}: "
                                      "vector types and intrinsics come with lab 6")
    return found


def common_functions(common_dir: Path) -> set[str]:
    """Names of the functions that common/*.c and common/*.h define (roughly, by pattern)."""
    names: set[str] = set()
    definition = re.compile(r"^[A-Za-z_][\w \t\*]*?\b([A-Za-z_]\w*)\s*\([^;{]*\)\s*(\{|$)",
                            re.M)
    for path in list(common_dir.glob("*.c")) + list(common_dir.glob("*.h")):
        for match in definition.finditer(strip_comments(path.read_text(errors="replace"))):
            names.add(match.group(1))
    return names


def ymm_by_function(disassembly: str, exclude: set[str]) -> dict[str, int]:
    """Instructions with a %ymm operand, per function, leaving out the excluded names."""
    counts: dict[str, int] = {}
    current = ""
    for line in disassembly.splitlines():
        head = re.match(r"^[0-9a-f]+ <([^>]+)>:$", line)
        if head:
            current = head.group(1).split(".")[0]
            continue
        if "%ymm" in line and current and current not in exclude:
            counts[current] = counts.get(current, 0) + 1
    return counts


def disassemble(sandbox: Sandbox, binary: Path, cwd: Path, limits: Limits) -> Result:
    """objdump -d of a binary, run in the sandbox; a renderer's listing runs to megabytes."""
    return sandbox.run(["objdump", "-d", "--no-show-raw-insn", str(binary)], cwd, limits,
                       output_cap=64 << 20)


def check_binary(sandbox: Sandbox, binary: Path, cwd: Path, limits: Limits) -> tuple[
        Findings, str]:
    """Imports and own instructions of a built renderer; returns findings and disassembly."""
    found = Findings()
    nm = sandbox.run(["nm", "-D", "--undefined-only", str(binary)], cwd, limits)
    for line in nm.stdout.splitlines():
        symbol = line.split()[-1].split("@")[0] if line.split() else ""
        if BANNED_IMPORTS.match(symbol):
            found.problems.append(f"the renderer calls {symbol}(): threads, processes and "
                                  "system calls are not allowed")
    dump = disassemble(sandbox, binary, cwd, limits)
    if not dump.ok:
        found.problems.append(f"objdump could not read the renderer ({dump.describe()})")
        return found, ""
    for line in dump.stdout.splitlines():
        if SYSCALL_INSN.search(line):
            found.problems.append(f"the renderer makes its own system calls: {line.strip()}")
            break
    return found, dump.stdout
