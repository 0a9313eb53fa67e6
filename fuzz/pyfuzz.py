"""What the Python fuzz targets share: a memory limit, and one entry point for fuzzing and replay.

A target is a module with `check_one(data: bytes) -> None` that raises AssertionError (a broken
promise) or lets an unexpected exception through (a crash); returning means the input was
handled as promised. `main(check_one, setup, instrumented)` gives the module a command line:

    python fuzz/TARGET.py fuzz [libFuzzer flags] CORPUS [SEEDS...]   coverage-guided (atheris)
    python fuzz/TARGET.py replay FILE_OR_DIR...                      each input once
    python fuzz/TARGET.py check-limit                                the limit holds

Every mode first caps the address space (RLIMIT_AS, FUZZ_MEMORY_MB, default 1024 MiB): an input
that makes a reader allocate more than that fails with MemoryError, which is a crash like any
other exception. The limit is far above what any legitimate input needs (a picture or archive of
at most max_len bytes, an archive expanding to at most extract.MAX_TOTAL).
"""

from __future__ import annotations

import os
import resource
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

MEMORY_MB = int(os.environ.get("FUZZ_MEMORY_MB", "1024"))


def limit_memory(megabytes: int = MEMORY_MB) -> int:
    """Caps this process's address space; returns the limit in bytes as the kernel holds it."""
    limit = megabytes << 20
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY and hard < limit:
        limit = hard
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != limit:
        raise SystemExit(f"pyfuzz: RLIMIT_AS is {soft}, could not set {limit}")
    return limit


def check_limit(limit: int) -> None:
    """Shows that the limit bites: a buffer of the limit's size cannot be had."""
    try:
        buffer = bytearray(limit)
    except MemoryError:
        print(f"pyfuzz: memory limit {limit >> 20} MiB holds (a {limit >> 20} MiB buffer "
              "fails with MemoryError)")
        return
    del buffer
    raise SystemExit(f"pyfuzz: allocated {limit >> 20} MiB under a limit of that size")


def inputs(paths: list[str]) -> Iterator[Path]:
    for name in paths:
        path = Path(name)
        if path.is_dir():
            yield from sorted(p for p in path.rglob("*") if p.is_file())
        else:
            yield path


def replay(check_one: Callable[[bytes], None], paths: list[str]) -> int:
    count = 0
    for path in inputs(paths):
        try:
            check_one(path.read_bytes())
        except BaseException:
            print(f"pyfuzz: failed on {path}", file=sys.stderr)
            raise
        count += 1
    print(f"{Path(sys.argv[0]).name}: {count} inputs, every promise kept")
    return 0


def main(check_one: Callable[[bytes], None], setup: Callable[[], None],
         instrumented: list[str]) -> int:
    """The command line of a target. `setup` imports what it checks; when fuzzing, the
    modules named in `instrumented` (the grader's and the standard library's parsers that it
    drives) are imported under atheris, so their branches guide the fuzzer."""
    if len(sys.argv) < 2 or sys.argv[1] not in ("fuzz", "replay", "check-limit"):
        print(__doc__, file=sys.stderr)
        return 2
    mode, rest = sys.argv[1], sys.argv[2:]
    limit = limit_memory()
    if mode == "check-limit":
        check_limit(limit)
        return 0
    if mode == "replay":
        setup()
        return replay(check_one, rest)
    import atheris  # only fuzzing needs it

    already = sorted(m for m in instrumented if m in sys.modules)
    if already:
        raise SystemExit(f"pyfuzz: {already} imported before instrumentation")
    with atheris.instrument_imports(include=instrumented):
        setup()
    atheris.Setup([sys.argv[0], *rest], check_one)
    atheris.Fuzz()
    return 0
