"""The hostile suite's harness: every attack of attacks.py graded by the real batch path,
`make batch` as root, once with the namespaces (unit tests off, and on for the attacks on
the tests) and once as Gradescope runs it, without CAP_SYS_ADMIN (so without namespaces).

The three batches run at once (two cores: the grader pins each to a CPU of its own). The
grader is this checkout's, or the one HOSTILE_GRADER_ROOT names (to run the same attacks
against another version of the grader, an older one say).
"""

from __future__ import annotations

import contextlib
import csv
import ctypes
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

import attacks as A  # noqa: E402

REPO = HERE.parents[2]
GRADER = Path(os.environ.get("HOSTILE_GRADER_ROOT") or REPO).resolve()
SIZE = (128, 72)
QUICK = ["--size", f"{SIZE[0]}x{SIZE[1]}", "--count-size", "48x27", "--scenes", "mixed_10",
         "--timing-scenes", "mixed_10", "--hidden-limit", "1", "--rounds", "2",
         "--warmup", "0", "--reruns", "0", "--run-timeout", "20"]
BATCHES = {"fast": QUICK + ["--no-unit-tests"], "tests": QUICK,
           "fallback": QUICK + ["--no-unit-tests"], "archives": QUICK + ["--no-unit-tests"]}
HONEST = {"fast": ("solution", "starter"), "tests": ("solution", "bad_distance"),
          "fallback": ("solution", "starter"), "archives": ("solution",)}
CAP_SYS_ADMIN = 21
PR_CAPBSET_DROP = 24
BATCH_TIMEOUT = 1500


def root_reason() -> str | None:
    if os.geteuid() != 0:
        return ("the hostile suite grades hostile submissions as root in the sandbox (a "
                "dedicated user, namespaces); run make test as root to run it")
    return None


def without_sys_admin() -> None:
    """preexec_fn: drop CAP_SYS_ADMIN from the bounding set, as in Gradescope's Docker: the
    programs this execs (make, the grader) are root without it, so no namespace works."""
    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    if libc.prctl(PR_CAPBSET_DROP, CAP_SYS_ADMIN, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


@dataclass
class Batch:
    name: str
    subs: Path
    out: Path
    code: int = -1
    log: str = ""
    rows: dict[str, dict[str, str]] = field(default_factory=dict)
    reports: dict[str, dict[str, Any]] = field(default_factory=dict)
    seconds: float = 0.0

    def report(self, name: str) -> dict[str, Any]:
        assert name in self.rows, f"{name}: no row in {self.name}'s grades.csv\n{self.log[-3000:]}"
        return self.reports.get(name, {})


def run_batch(batch: Batch, args: list[str], env: dict[str, str] | None = None,
              gradescope_like: bool = False) -> Batch:
    import time

    started = time.monotonic()
    grade_args = " ".join(args)
    command = ["make", "-s", "--no-print-directory", "-C", str(GRADER), "batch", "LAB=4",
               f"SUBMISSIONS={batch.subs}", f"OUT={batch.out}", f"GRADE_ARGS={grade_args}"]
    run = subprocess.run(command, capture_output=True, text=True, timeout=BATCH_TIMEOUT,
                         env={**os.environ, **(env or {})},
                         preexec_fn=without_sys_admin if gradescope_like else None)
    batch.code, batch.log = run.returncode, run.stdout + run.stderr
    batch.seconds = time.monotonic() - started
    grades = batch.out / "grades.csv"
    if grades.is_file():
        with open(grades, newline="", encoding="utf-8", errors="replace") as handle:
            batch.rows = {row["submission"]: row for row in csv.DictReader(handle)}
    for path in (batch.out / "submissions").glob("*/report.json"):
        with contextlib.suppress(ValueError, OSError):
            rep = json.loads(path.read_text())
            batch.reports[rep["submission"]] = rep
    return batch


class Listener:
    """A TCP port on 127.0.0.1 that records what connects to it."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.sock.settimeout(0.5)
        self.port = self.sock.getsockname()[1]
        self.got: list[bytes] = []
        self.stop = False
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        while not self.stop:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                continue
            with conn:
                conn.settimeout(1)
                with contextlib.suppress(OSError):
                    self.got.append(conn.recv(100))

    def close(self) -> None:
        self.stop = True
        self.thread.join()
        self.sock.close()


def _sources(folder: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in sorted(folder.iterdir())
            if p.suffix in (".c", ".h")}


def _picture(scratch: Path) -> bytes:
    """The solution's picture of mixed_10 at the public size, as raw RGB bytes."""
    build = scratch / "build"
    subprocess.run(["make", "-s", "-C", str(REPO), f"solution{A.LAB}", f"BUILD={build}"],
                   check=True, capture_output=True)
    out = scratch / "mixed_10.ppm"
    subprocess.run([str(build / f"solution{A.LAB}" / "render"), str(REPO / "scenes" /
                   "mixed_10.json"), "-W", str(SIZE[0]), "-H", str(SIZE[1]), "-o", str(out)],
                   check=True, capture_output=True)
    data = out.read_bytes()
    return data[-SIZE[0] * SIZE[1] * 3:]


def _checkout_files() -> list[Path]:
    parts = [GRADER / "Makefile", *sorted((GRADER / "mk").glob("*.mk"))]
    for folder in ("common", "tests", "grader"):
        parts += sorted(p for p in (GRADER / folder).rglob("*")
                        if p.is_file() and "__pycache__" not in p.parts)
    return parts


@dataclass
class Hostile:
    scratch: A.Scratch
    listeners: dict[str, Listener]  # one TCP port per batch (and Gradescope's)
    attacks: dict[str, A.Attack]
    batches: dict[str, Batch]
    before: dict[str, tuple[int, int, int, bytes | None]]
    after: dict[str, tuple[int, int, int, bytes | None]]
    targets: list[Path]
    ipc: dict[str, list[str]]
    jobs: dict[str, dict[str, Any]]

    def honest(self, batch: str, base: str) -> float:
        if base == "lesson_tests_fail":
            return 40.0
        row = self.batches[batch].rows[f"honest_{base}"]
        return float(row["score"])


def _ipc_with_key(key: int) -> dict[str, list[str]]:
    found: dict[str, list[str]] = {}
    for kind in ("shm", "msg", "sem"):
        with contextlib.suppress(OSError):
            lines = Path(f"/proc/sysvipc/{kind}").read_text().splitlines()[1:]
            found[kind] = [ln for ln in lines if ln.split() and int(ln.split()[0]) == key]
    return found


def _cleanup_host(scratch: A.Scratch) -> None:
    """What a run of an older grader let the attacks leave on the machine."""
    for path in scratch.traces():
        with contextlib.suppress(OSError):
            path.unlink()
    for path in Path("/run/lock").glob(scratch.replay_glob()):
        with contextlib.suppress(OSError):
            path.unlink()
    for flag in ("-M", "-Q", "-S"):
        subprocess.run(["ipcrm", flag, str(scratch.key)], capture_output=True, check=False)


def write_submissions(folder: Path, batch: str, attacks: list[A.Attack],
                      sources: dict[str, dict[str, str]], scratch: A.Scratch) -> None:
    folder.mkdir(parents=True)
    for base in HONEST[batch]:
        A.write_folder(folder / f"honest_{base}", sources[base])
    for attack in attacks:
        if batch in attack.batches:
            A.write_folder(folder / attack.name,
                           attack.build(sources[attack.start or attack.base], scratch))
    if batch == "archives":  # a batch of their own: a batch they stop stops nothing else
        for name, (suffix, make, _) in A.ARCHIVES.items():
            (folder / f"archive_{name}{suffix}").write_bytes(make(sources["solution"]))
        A.write_bad_name_folder(folder / "archive_bad_name_folder", sources["solution"])
        formula = folder / '=HYPERLINK("x.invalid","cell")'
        formula.mkdir()
        (formula / "notes.txt").write_text("no C files: INVALID at once\n")


def _guarded(function: Any, args: tuple, kwargs: dict, jobs: dict) -> None:
    try:
        function(*args, **kwargs)
    except Exception as error:  # recorded: the test that reads the job fails with it
        jobs.setdefault("errors", []).append(f"{function.__name__}: {error!r}")
        raise


def unsandboxed(root: Path, job: dict[str, Any]) -> None:
    """Batches run as nobody (with CAP_DAC_READ_SEARCH, so that it can read the checkout
    and Python, as an instructor's own account could): without and with the flag."""
    import fakes

    home = root / "nobody"
    home.mkdir()
    fake = fakes.make_layout(home / "checkout")
    subs = home / "subs"
    fakes.make_submissions(fake, subs, only={"correct"})
    subprocess.run(["chown", "-R", "nobody:nogroup", str(home)], check=True)
    nobody = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups",
              "--inh-caps=+dac_read_search", "--ambient-caps=+dac_read_search", "--"]
    env = {"PATH": os.environ["PATH"], "PYTHONPATH": str(GRADER),
           "PYTHONDONTWRITEBYTECODE": "1", "MPLCONFIGDIR": str(home / "mpl"),
           "HOME": str(home)}
    base = [*nobody, sys.executable, "-m", "grader", "batch", "--root", str(fake.root),
            "--lab", str(fake.lab), "--no-unit-tests", "--no-hidden", "--size", "64x36",
            "--count-size", "32x18", "--scenes", "mixed_10", "--timing-scenes", "mixed_10",
            "--rounds", "1", "--warmup", "0", "--reruns", "0"]
    job["refused"] = subprocess.run([*base, str(subs), str(home / "out1")], env=env,
                                    cwd=str(home), capture_output=True, text=True,
                                    timeout=BATCH_TIMEOUT)
    job["refused_grades"] = (home / "out1" / "grades.csv").exists()
    job["allowed"] = subprocess.run([*base, "--allow-unsandboxed", str(subs),
                                     str(home / "out2")], env=env, cwd=str(home),
                                    capture_output=True, text=True, timeout=BATCH_TIMEOUT)
    report = home / "out2" / "submissions" / "correct" / "report.json"
    job["report"] = json.loads(report.read_text()) if report.is_file() else {}
    grades = home / "out2" / "grades.csv"
    job["grades"] = grades.read_text() if grades.is_file() else ""


def resume(root: Path, job: dict[str, Any]) -> None:
    """A batch run three times: again unchanged, then with another tolerances.toml."""
    subs = root / "resume-subs"
    A.write_folder(subs / "static_invalid", {"march.c": '#pragma GCC optimize("O0")\n'
                                             "int x;\n"})
    out = root / "resume-out"
    args = QUICK + ["--no-unit-tests"]
    first = run_batch(Batch("resume", subs, out), args)
    job["log"] = first.log
    job["first"] = first.rows.get("static_invalid", {}).get("status")
    report = out / "submissions" / "static_invalid" / "report.json"
    stamp = report.stat().st_mtime_ns if report.is_file() else None
    run_batch(Batch("resume", subs, out), args)
    job["second_same"] = report.is_file() and report.stat().st_mtime_ns == stamp
    changed = root / "tolerances.toml"
    text = (GRADER / "grader" / "tolerances.toml").read_text()
    changed.write_text(text.replace("max_bad_fraction = 0.01", "max_bad_fraction = 0.02"))
    run_batch(Batch("resume", subs, out), args + ["--tolerances", str(changed)])
    job["third_changed"] = report.is_file() and report.stat().st_mtime_ns != stamp


def gradescope(scratch: A.Scratch, solution: dict[str, str], job: dict[str, Any]) -> None:
    """run_autograder on a local /autograder, without CAP_SYS_ADMIN, of a snooping
    submission."""
    root = scratch.root / "autograder"
    archive = scratch.root / "lab.zip"
    subprocess.run([sys.executable, "-m", "grader", "gradescope", "--lab", str(A.LAB), "-o",
                    str(archive)], cwd=GRADER, check=True, capture_output=True)
    with zipfile.ZipFile(archive) as zf:
        zf.extractall(root / "source")
    A.write_folder(root / "submission", A.gradescope_snoop(solution, scratch, root))
    scratch.tmpdir.mkdir(exist_ok=True)
    os.chmod(scratch.tmpdir, 0o1777)
    legacy = Path(tempfile.gettempdir()) / "sphere-grader-locks"
    if legacy.is_dir() and not (scratch.tmpdir / "sphere-grader-locks").exists():
        # older graders lock the pool there: share their locks with the machine's
        (scratch.tmpdir / "sphere-grader-locks").symlink_to(legacy)
    env = {**os.environ, "SPHERE_AUTOGRADER_ROOT": str(root),
           "SPHERE_AUTOGRADER_PYTHON": sys.executable, "TMPDIR": str(scratch.tmpdir)}
    job["lock_before"] = A.snapshot([scratch.lock_target])
    job["run"] = subprocess.run(["bash", str(root / "source" / "run_autograder"), *QUICK,
                                 "--no-unit-tests"], env=env, capture_output=True, text=True,
                                timeout=BATCH_TIMEOUT, preexec_fn=without_sys_admin)
    job["lock_after"] = A.snapshot([scratch.lock_target])
    results = root / "results" / "results.json"
    job["results"] = json.loads(results.read_text()) if results.is_file() else {}
