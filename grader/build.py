"""Build trees: the grader's pristine Makefile, common/, mk/ and tests/ with one lab's files.

A submission contributes only the *.c and *.h files of its lab folder; everything that decides
how it is compiled comes from the grader's own copy (`Harness`, made once per session and
shown read-only to every build). A submission is built in the sandbox, in a workspace of its
own: the sources are root-owned and read-only there, only build/ is writable, and the grader
gets back the programs it asked for, which it hashes and keeps in its private store (root,
0700). Those copies are what later phases run: nothing the submission's code could change
after the build. The starter, the reference solution and the baseline (trusted sources) are
built by the grader into its private cache, keyed by a hash of everything that goes into them.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from grader import files
from grader.config import Layout
from grader.sandbox import Limits, Result, Sandbox, Workspace

HARNESS_PARTS = ("Makefile", "common", "mk", "tests", "scenes")


@dataclass(frozen=True)
class Binary:
    """A built renderer: the normal build, the counting build (trusted builds) and, for a
    submission, the test programs; each file's SHA-256."""

    render: Path
    count: Path | None
    flags: str
    tests: dict[str, Path] = field(default_factory=dict)
    sha256: dict[str, str] = field(default_factory=dict)

    @property
    def key(self) -> str:
        """The name of the build tree: target and content hash for a trusted build."""
        return self.render.parents[2].name


def compiler() -> str:
    return os.environ.get("CC", "cc")


def compiler_version() -> str:
    try:
        out = subprocess.run([compiler(), "--version"], capture_output=True, text=True,
                             check=False).stdout
    except OSError as error:
        return f"unavailable: {error}"
    return out.splitlines()[0] if out else "unknown"


@functools.cache  # /proc/cpuinfo holds a block per CPU: read it once
def cpu_field(name: str) -> str:
    """The value of the first `name` line of /proc/cpuinfo ("model name", "flags"), with its
    whitespace collapsed; "" where there is none (another OS, or no such line)."""
    try:
        lines = Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return ""
    for line in lines:
        key, _, value = line.partition(":")
        if key.strip() == name:
            return " ".join(value.split())
    return ""


def cpu_model() -> str:
    return cpu_field("model name")


def cpu_has(feature: str) -> bool:
    """Whether this CPU has an instruction-set feature, by its /proc/cpuinfo name ("avx2")."""
    return feature in cpu_field("flags").split()


def assemble(layout: Layout, dest: Path, folder: str, sources: dict[str, bytes]) -> Path:
    """Write a build tree into dest: pristine harness plus `sources` as dest/folder/*."""
    root = layout.root
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copy2(root / "Makefile", dest / "Makefile")
    for sub, suffixes in (("common", None), ("mk", (".mk",)), ("tests", None)):
        if (root / sub).is_dir():
            files.copy_tree(root / sub, dest / sub, suffixes)
    (dest / "scenes").mkdir(exist_ok=True)
    for scene in (root / "scenes").glob("*.json"):
        shutil.copy2(scene, dest / "scenes" / scene.name)
    lab_dir = dest / folder
    lab_dir.mkdir(parents=True, exist_ok=True)
    for name, data in sources.items():
        files.write_fresh(lab_dir / name, data)
    return dest


class Harness:
    """The grader's pristine copy of what a build of a submission needs (Makefile, common/,
    mk/*.mk, tests/, scenes/*.json), made once per session in the private store: later
    changes to the checkout cannot reach a grade half-way, and `digest` names it."""

    def __init__(self, layout: Layout, folder: Path) -> None:
        self.folder = assemble(layout, folder, "labs/.none", {})
        shutil.rmtree(self.folder / "labs")
        for path in sorted(self.folder.rglob("*")):
            os.chmod(path, 0o755 if path.is_dir() else 0o644)
        os.chmod(self.folder, 0o755)
        parts = sorted(p for p in self.folder.rglob("*") if p.is_file())
        digest = hashlib.sha256()
        for path in parts:
            digest.update(str(path.relative_to(self.folder)).encode() + b"\0" +
                          path.read_bytes() + b"\0")
        self.digest = digest.hexdigest()

    def workspace(self, folder: str, sources: dict[str, bytes], collect: tuple[str, ...],
                  collect_bytes: int = 64 << 20) -> Workspace:
        """A build's workspace: the harness read-only, the sources as folder/NAME (root-owned,
        read-only), build/ the only folder the build may write."""
        return Workspace(
            files={f"{folder}/{name}": data for name, data in sources.items()},
            trusted={part: self.folder / part for part in HARNESS_PARTS
                     if (self.folder / part).exists()},
            writable=("build",), collect=collect, collect_bytes=collect_bytes)


def read_sources(folder: Path) -> dict[str, bytes]:
    """The *.c and *.h files of a trusted folder."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())
            if p.suffix in (".c", ".h") and p.is_file()}


def make_args(target: str, count: bool) -> list[str]:
    args = ["make", "--no-print-directory", target, "BUILD=build", f"CC={compiler()}"]
    return args + (["COUNT=1"] if count else [])


def output_paths(tree: Path, target: str) -> Binary:
    flags_path = tree / "build" / target / "flags.txt"
    try:
        flags = files.read_untrusted(flags_path, 1 << 16).decode("utf-8", "replace").strip()
    except OSError:
        flags = ""
    return Binary(tree / "build" / target / "render", tree / "build" / f"{target}-count" /
                  "render", " ".join(flags.split()))


def keep(store: Path, name: str, data: bytes) -> tuple[Path, str]:
    """Store a program the sandbox built: root-owned, 0755 (runnable by the sandbox user
    through a read-only view, writable by nobody but root), in the private store."""
    path = store / name
    files.write_fresh(path, data, 0o755)
    return path, hashlib.sha256(data).hexdigest()


def test_programs(target: str, lesson: bool) -> dict[str, str]:
    """The test programs of `make unit-TARGET` (mk/test.mk's paths)."""
    number = "".join(c for c in target if c.isdigit())
    programs = {"common": f"build/{target}/test_unit"}
    if lesson:
        programs["lesson"] = f"build/{target}-count/test_lab{number}"
    return programs


def build_in_sandbox(sandbox: Sandbox, harness: Harness, target: str,
                     sources: dict[str, bytes], limits: Limits, store: Path,
                     tests: dict[str, str] | None = None) -> tuple[Binary | None, Result,
                                                                   Result | None]:
    """make TARGET in the sandbox, then (tests) make -k of the test programs, each in a
    fresh workspace; the programs are kept in `store`. Returns the binary (None when the
    renderer did not build), the renderer's build log and the tests' build log."""
    folder = f"labs/{target}"
    render, flags = f"build/{target}/render", f"build/{target}/flags.txt"
    result = sandbox.run(make_args(target, False), limits,
                         harness.workspace(folder, sources, (render, flags)))
    if not result.ok or render not in result.files:
        if result.ok:
            why = result.missing.get(render, "missing")
            result.stderr += f"\n{render} was not built ({why})"
            result.returncode = 2
        return None, result, None
    path, digest = keep(store, "render", result.files[render])
    flags_text = result.files.get(flags, b"").decode("utf-8", "replace")
    built: dict[str, Path] = {}
    sha = {"render": digest}
    log = None
    if tests:
        log = sandbox.run(["make", "-k", "--no-print-directory", *tests.values(),
                           "BUILD=build", f"CC={compiler()}"], limits,
                          harness.workspace(folder, sources, tuple(tests.values())))
        for group, relative in tests.items():
            if relative in log.files:
                built[group], sha[group] = keep(store, f"test-{group}", log.files[relative])
    return Binary(path, None, " ".join(flags_text.split()), built, sha), result, log


def preprocess(sandbox: Sandbox, harness: Harness, target: str, sources: dict[str, bytes],
               limits: Limits) -> tuple[dict[str, str], Result]:
    """What the compiler sees of the lab's files in its two builds (make preprocess-TARGET,
    mk/grade.mk): {"render": text, "count": text}, and the run."""
    wanted = {"render": f"build/preprocess/{target}.i",
              "count": f"build/preprocess/{target}-count.i"}
    result = sandbox.run(["make", "--no-print-directory", f"preprocess-{target}", "BUILD=build",
                          f"CC={compiler()}"], limits,
                         harness.workspace(f"labs/{target}", sources, tuple(wanted.values())),
                         output_cap=1 << 16)
    texts = {k: result.files[v].decode("utf-8", "replace") for k, v in wanted.items()
             if v in result.files}
    return texts, result


def trusted(layout: Layout, cache: Path, folder: str, target: str, source: Path) -> Binary:
    """Build trusted sources (a starter, a solution, the baseline) once, cached by hash."""
    sources = read_sources(source)
    harness = [layout.root / "Makefile", *sorted((layout.root / "common").iterdir())]
    key = files.digest_files(harness, f"{folder}|{target}|{compiler_version()}|" + "|".join(
        f"{name}:{files.digest_files([source / name])}" for name in sources))[:24]
    tree = cache / "builds" / f"{target}-{key}"
    binary = output_paths(tree, target)
    if binary.render.is_file() and binary.count is not None and binary.count.is_file():
        return binary
    cache.joinpath("builds").mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target}-", dir=cache / "builds"))
    try:
        assemble(layout, tmp, folder, sources)
        for count in (False, True):
            run = subprocess.run(make_args(target, count), cwd=tmp, capture_output=True,
                                 text=True, check=False)
            if run.returncode != 0:
                raise RuntimeError(f"building {source} as {target} failed:\n"
                                   f"{run.stdout[-2000:]}{run.stderr[-4000:]}")
        try:
            tmp.rename(tree)
        except OSError:  # another grader sharing the cache built it meanwhile: use theirs
            if not output_paths(tree, target).render.is_file():
                raise
    finally:
        if tmp.exists():
            files.remove_tree(tmp)
    return output_paths(tree, target)


def unit_tests_available(layout: Layout, target: str) -> bool:
    """Whether the checkout's Makefile has a unit-TARGET rule (mk/test.mk provides it)."""
    run = subprocess.run(["make", "-n", f"unit-{target}"], cwd=layout.root,
                         capture_output=True, text=True, check=False)
    return run.returncode == 0 or "No rule to make target" not in run.stderr
