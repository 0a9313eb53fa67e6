"""Build trees: the grader's pristine Makefile, common/, mk/ and tests/ with one lab's files.

A submission contributes only the *.c and *.h files of its lab folder; everything that decides
how it is compiled comes from the grader's own checkout. Submissions are built in the sandbox;
the starter, the reference solution and the baseline (trusted sources) are built by the grader
into its private cache, keyed by a hash of everything that goes into them.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from grader import files
from grader.config import Layout
from grader.sandbox import Limits, Result, Sandbox


@dataclass(frozen=True)
class Binary:
    """A built renderer: the normal build and the counting build (COUNT=1)."""

    render: Path
    count: Path
    flags: str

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


def build_in_sandbox(sandbox: Sandbox, tree: Path, target: str, limits: Limits
                     ) -> tuple[Binary | None, Result]:
    """make TARGET and TARGET COUNT=1 as the sandbox user; None and the log on failure."""
    result = sandbox.run(make_args(target, False), tree, limits)
    if result.ok:
        result = sandbox.run(make_args(target, True), tree, limits)
    if not result.ok:
        return None, result
    binary = output_paths(tree, target)
    for path in (binary.render, binary.count):
        if path.is_symlink() or not path.is_file():
            result.stderr += f"\n{path.relative_to(tree)} was not built"
            return None, result
    return binary, result


def trusted(layout: Layout, cache: Path, folder: str, target: str, source: Path) -> Binary:
    """Build trusted sources (a starter, a solution, the baseline) once, cached by hash."""
    sources = read_sources(source)
    harness = [layout.root / "Makefile", *sorted((layout.root / "common").iterdir())]
    key = files.digest_files(harness, f"{folder}|{target}|{compiler_version()}|" + "|".join(
        f"{name}:{files.digest_files([source / name])}" for name in sources))[:24]
    tree = cache / "builds" / f"{target}-{key}"
    binary = output_paths(tree, target)
    if binary.render.is_file() and binary.count.is_file():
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
        if tree.exists():
            files.remove_tree(tree)
        tmp.rename(tree)
    finally:
        if tmp.exists():
            files.remove_tree(tmp)
    return output_paths(tree, target)


def unit_tests_available(layout: Layout, target: str) -> bool:
    """Whether the checkout's Makefile has a unit-TARGET rule (mk/test.mk provides it)."""
    run = subprocess.run(["make", "-n", f"unit-{target}"], cwd=layout.root,
                         capture_output=True, text=True, check=False)
    return run.returncode == 0 or "No rule to make target" not in run.stderr
