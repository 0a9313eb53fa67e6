"""Grade submissions of one lab: a Session holds what all submissions share.

Shared, built once: the trusted starter, reference solution and baseline builds, the grader's
pristine copy of the harness, the scenes (public, and hidden ones for batch and Gradescope),
their reference pictures, the starter's pictures and work counts, and (batch) the reference
solution's measured speedups.

Per submission, in order, each step ending the grade when it fails:
1. the archive and the static source checks, as written and as the compiler sees them
   (INVALID);
2. the build in the sandbox (BUILD_FAIL); the binary checks (INVALID); the test programs'
   build. Every program is kept, hashed, in the grader's private store;
3. every scene's picture, then the unit tests (INCORRECT, CRASH, TIMEOUT);
4. the work metric (valgrind) and the timing against the starter (SLOW, OK). Every run of the
   submission's renderer, timed or not, is the same command in a fresh workspace and writes
   its picture, and every picture is checked.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import subprocess
import tempfile
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from grader import __version__, answers, build, files, imageio, marchcalls, measure, refs
from grader import score, static, unittests
from grader import work as works
from grader.compare import compare, write_diff_images
from grader.config import LabRules, Layout, Rules, common_names, grader_digest
from grader.extract import Submission
from grader.sandbox import Limits, Result, Sandbox, Workspace
from grader.scenes import Scene, hidden_scenes, hidden_spec, public_scenes, seeds

MiB = 1 << 20
PICTURE = "out.ppm"


@dataclass
class Settings:
    """What a command line may change; a report says when it differs from the rules."""

    size: tuple[int, int] | None = None
    count_size: tuple[int, int] | None = None
    scenes: list[str] | None = None
    timing_scenes: list[str] | None = None
    hidden: bool = False
    hidden_limit: int | None = None
    warmup: int | None = None
    rounds: int | None = None
    max_spread: float | None = None
    reruns: int | None = None
    clock: str | None = None
    run_s: float | None = None
    unit_tests: bool = True
    flip: bool = True

    def changed(self) -> dict[str, Any]:
        default = Settings(hidden=self.hidden)
        return {k: v for k, v in asdict(self).items() if v != getattr(default, k)}


@dataclass
class Trusted:
    starter: build.Binary
    solution: build.Binary | None
    baseline: build.Binary | None


class WrongPicture(Exception):
    """A run of the submission rendered a picture that fails its check."""


def _metrics(stdout: str) -> dict[str, Any]:
    """The last JSON object line of a trusted counting build's output."""
    for line in reversed(stdout.strip().splitlines()):
        line = line.strip()
        if line.startswith("{"):
            try:
                value = json.loads(line)
            except ValueError:
                continue
            if isinstance(value, dict):
                return value
    raise ValueError("no JSON line in the output")


def steps_of(data: dict[str, Any]) -> float:
    """The step count of a trusted counting build's JSON line (work.steps), > 0."""
    try:
        steps = float(data["work"]["steps"])
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"no step count ({error!r})") from None
    if not steps > 0:
        raise ValueError(f"a step count of {steps}")
    return steps


def shadowing_names(layout: Layout) -> set[str]:
    """File names a submission's lab folder may not use, because the file would stand in for
    another one on the include path: common/'s, the tests' headers and the system headers."""
    names = common_names(layout)
    tests = layout.root / "tests"
    if tests.is_dir():
        names |= {p.name for p in tests.rglob("*.h")}
    return names | static.system_header_names(static.system_include_dirs(build.compiler()))


class Session:
    """Everything the submissions of one lab share; grade() grades one."""

    def __init__(self, layout: Layout, rules: Rules, lab: int, settings: Settings,
                 sandbox: Sandbox, joint: bool = True, log: Any = None) -> None:
        self.layout = layout
        self.rules = rules
        self.lab = lab
        self.lab_rules: LabRules = rules.lab(lab)
        self.settings = settings
        self.sandbox = sandbox
        self.log = log or (lambda message: None)
        self.cache = layout.cache
        self.calibration: dict[str, Any] | None = None
        self._starter_steps: dict[str, float] = {}
        self._starter_work: dict[str, float] = {}
        self._solution_work: dict[str, float] = {}
        self._refs: dict[str, tuple[np.ndarray, str]] = {}
        self._starter_pics: dict[str, np.ndarray] = {}
        self._starter_sources: dict[str, bytes] = {}  # what a submission lacks comes from here
        self._starter_ymm: tuple[set[str], int] | None = None  # common/ names, starter's count
        self._starter_exports: set[str] = set()
        self._starter_imports: set[str] = set()
        self.counter = works.Counter()
        t = rules.timing
        self.timing_rules = replace(
            t, warmup=t.warmup if settings.warmup is None else settings.warmup,
            rounds=settings.rounds or t.rounds, reruns=t.reruns if settings.reruns is None
            else settings.reruns, clock=settings.clock or self.lab_rules.clock or t.clock,
            max_spread=t.max_spread if settings.max_spread is None else settings.max_spread)
        # Whether the reference is timed beside each submission: always in single grading;
        # in a batch (joint=False) only on the wall clock, where a threaded build's gain
        # depends on how free the other cores are at that moment, which a calibration at
        # the batch's start cannot know (the reference itself fell short of such a target).
        self.joint = joint or self.timing_rules.clock == "wall"
        lim = rules.limits
        run_s = settings.run_s or lim.run_s
        # A render never starts a process (the sandbox's process policy); threads only in a
        # lab that allows them, up to RLIMIT_NPROC (1: none). Its CPU limit covers every
        # thread on every core a timing phase holds.
        threads = lim.threads if self.lab_rules.threads else 1
        self.timing_cores = self.lab_rules.timing_cores
        self.run_limits = Limits(wall_s=run_s, cpu_s=int(run_s * self.timing_cores) + 1,
                                 memory_bytes=lim.memory_mib * MiB,
                                 file_bytes=lim.file_mib * MiB, processes=threads,
                                 disk_bytes=2 * lim.file_mib * MiB, inodes=64,
                                 new_processes=False)
        work_s = max(120.0, 30 * run_s)  # valgrind runs 20 to 50 times slower
        self.work_limits = replace(self.run_limits, wall_s=work_s, cpu_s=int(work_s),
                                   memory_bytes=2 * lim.memory_mib * MiB,
                                   execs=2)  # valgrind's launcher and its tool: probed
        self.build_limits = Limits(wall_s=lim.build_s, cpu_s=int(lim.build_s),
                                   memory_bytes=2 * lim.memory_mib * MiB,
                                   file_bytes=4 * lim.file_mib * MiB,
                                   processes=lim.processes, disk_bytes=512 * MiB,
                                   inodes=8192)
        self.test_limits = replace(self.build_limits, wall_s=lim.test_s, cpu_s=int(lim.test_s),
                                   disk_bytes=4 * lim.file_mib * MiB, inodes=1024)
        self.target = f"lab{lab}"
        self.trusted: Trusted | None = None
        self.scenes: list[Scene] = []
        self.timed: list[tuple[Scene, Scene]] = []  # (scene, the variant that is timed)
        self.work_scenes: list[Scene] = []
        self.offset = (0, 0)
        self.store = Path(tempfile.mkdtemp(prefix="sphere-grader-store-"))
        os.chmod(self.store, 0o700)
        self.harness = build.Harness(layout, self.store / "harness")
        self.trusted_names = static.trusted_identifiers(
            [self.harness.folder / "common", self.harness.folder / "tests"]) | {
            "BUILD_NAME", "COUNT_FLOPS", "REAL_DOUBLE"}
        self.system_dirs = static.system_include_dirs(build.compiler())

    def close(self) -> None:
        files.remove_tree(self.store)

    # ---- shared preparation ------------------------------------------------------------

    def prepare(self, pictures: bool = True) -> None:
        """Build the trusted programs, choose the scenes, render the references."""
        from grader.sandbox import private_dir

        private_dir(self.cache)
        starter_dir = self.layout.starter_dir(self.lab)
        if starter_dir is None:
            raise FileNotFoundError(f"lab {self.lab}: no starter (labs/lab{self.lab} or "
                                    f"solutions/lab{self.lab - 1})")
        self.log(f"building the starter of lab {self.lab} from {starter_dir}")
        self._starter_sources = build.read_sources(starter_dir)
        folder = f"labs/{self.target}"
        starter = build.trusted(self.layout, self.cache, folder, self.target, starter_dir)
        solution_dir = self.layout.solution_dir(self.lab)
        # a macro the lab's own starter or solution defines is the lab's interface, which
        # the lab's tests use: a submission may define it too
        self.trusted_names -= static.defined_macros(self._starter_sources | (
            build.read_sources(solution_dir) if solution_dir is not None else {}))
        solution = None
        if solution_dir is not None:
            self.log(f"building the reference solution from {solution_dir}")
            solution = build.trusted(self.layout, self.cache, folder, self.target,
                                     solution_dir)
        baseline_dir = self.layout.baseline_dir()
        baseline = None
        if baseline_dir is not None:
            baseline = build.trusted(self.layout, self.cache, "solutions/lab1", "solution1",
                                     baseline_dir)
        self.trusted = Trusted(starter, solution, baseline)
        self._starter_exports = _symbols(starter.render, "--defined-only")
        self._starter_imports = _symbols(starter.render, "--undefined-only")
        s = self.settings
        self.scenes = public_scenes(self.layout, self.rules, s.scenes, s.timing_scenes, s.size)
        if s.hidden:
            hidden_dir = private_dir(self.cache / "hidden")
            hidden = hidden_scenes(self.layout, hidden_dir, limit=s.hidden_limit)
            if s.timing_scenes is not None:
                hidden = [replace(h, timing=h.name in s.timing_scenes) for h in hidden]
            self.scenes += hidden
            self.offset = timing_offset()
        if not self.scenes:
            raise ValueError("no scenes to grade on")
        self.timed = [(sc, self._variant(sc, (sc.width, sc.height)))
                      for sc in self.scenes if sc.timing]
        count = self._count_size()
        hidden_timed = [sc for sc in self.scenes if sc.timing and sc.hidden]
        self.work_scenes = [self._variant(sc, count) for sc in
                            (hidden_timed or [sc for sc in self.scenes if sc.timing])]
        checked = self.scenes + [v for _, v in self.timed] + self.work_scenes
        for scene in checked if pictures else []:
            if scene.key in self._refs:
                continue
            self.log(f"reference picture of {scene.label}")
            picture, _ = self.reference(scene)
            if baseline is not None:  # the baseline's picture must itself be right
                refs.check_baseline(self.layout, self.cache, scene, picture,
                                    self.rules.tiers["tight"])
            if len(self.lab_rules.tiers) > 1:
                self.starter_picture(scene)
        self._prepare_work()

    def _variant(self, scene: Scene, size: tuple[int, int]) -> Scene:
        """The scene at `size`, plus the secret offset for a public scene in batch and
        Gradescope (hidden.toml), so that no picture made beforehand for a known size helps a
        timed or measured run."""
        dx, dy = (0, 0) if scene.hidden else self.offset
        return replace(scene, width=size[0] + dx, height=size[1] + dy)

    def reference(self, scene: Scene) -> tuple[np.ndarray, str]:
        if scene.key not in self._refs:
            assert self.trusted is not None
            base = self.trusted.baseline
            self._refs[scene.key] = refs.reference(
                self.layout, scene, self.cache, (base.key, base.render) if base else None)
        return self._refs[scene.key]

    def starter_picture(self, scene: Scene) -> np.ndarray:
        if scene.key not in self._starter_pics:
            assert self.trusted is not None
            starter = self.trusted.starter
            self._starter_pics[scene.key] = refs.cached_picture(
                self.cache, starter.key, starter.render, scene)
        return self._starter_pics[scene.key]

    def _count_size(self) -> tuple[int, int]:
        return self.settings.count_size or self.rules.count_size

    def _steps(self, scene: Scene) -> float:
        """The trusted starter's steps on the scene (its counting build's own counters)."""
        assert self.trusted is not None and self.trusted.starter.count is not None
        run = subprocess.run([str(self.trusted.starter.count), str(scene.path), "-W",
                              str(scene.width), "-H", str(scene.height)], capture_output=True,
                             text=True, check=True)
        return steps_of(_metrics(run.stdout))

    def _prepare_work(self) -> None:
        metric = self.lab_rules.work_metric
        assert self.trusted is not None
        if metric is None or metric == "calls":  # calls: a check of the binary alone
            return
        self.work_limits = replace(self.work_limits, execs=self._valgrind_execs())
        for scene in self.work_scenes:
            self._starter_steps[scene.key] = self._steps(scene)
            if metric == "ymm":
                continue
            self.log(f"work of the starter on {scene.label}")
            value, why = self._trusted_work(self.trusted.starter, scene)
            if value is None:
                raise RuntimeError(f"valgrind failed on the starter, {scene.label}: {why}")
            self._starter_work[scene.key] = value
            if self.trusted.solution is not None:
                value, _ = self._trusted_work(self.trusted.solution, scene)
                if value is not None:
                    self._solution_work[scene.key] = value

    def _valgrind_execs(self) -> int:
        """The execs valgrind makes before any code of the renderer runs, which the process
        policy lets through: its launcher and its tool, and on Debian a third (the launcher
        /usr/bin/valgrind is a wrapper of valgrind.bin). The fewest that start valgrind on
        /bin/true (run by valgrind inside its own process, not exec'd) in a work run's
        sandbox; every later exec is refused."""
        for execs in (2, 3, 4):
            result = self.sandbox.run(["valgrind", "-q", "--tool=none", "/bin/true"],
                                      replace(self.work_limits, execs=execs), Workspace())
            if result.ok:
                return execs
        raise RuntimeError("valgrind does not start under the process policy: "
                           + result.stderr.strip()[-200:])

    def _trusted_work(self, binary: build.Binary, scene: Scene) -> tuple[float | None, str]:
        """A trusted build's work count on a scene, measured once and kept in the cache
        (valgrind is deterministic: the same build, scene, size and sandbox give the same
        count)."""
        metric = self.lab_rules.work_metric or ""
        mode = "-".join(self.sandbox.namespaces) or "none"
        path = self.cache / "work" / binary.key / f"{scene.key}-{metric}-{mode}.json"
        try:
            return float(json.loads(path.read_text())["count"]), ""
        except (OSError, ValueError, KeyError, TypeError):
            pass
        value, why = self._measure_work(binary.render, None, scene)
        if value is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            imageio.atomic_write_bytes(path, json.dumps({"count": value}).encode())
        return value, why

    def reference_work_ratio(self) -> float | None:
        """Geometric mean over the work scenes of solution / starter work metric."""
        ratios = [self._solution_work[k] / v for k, v in self._starter_work.items()
                  if k in self._solution_work and v > 0]
        return score.geomean(ratios) if ratios else None

    @property
    def timing_scenes(self) -> list[Scene]:
        return [s for s in self.scenes if s.timing]

    def calibrate(self) -> dict[str, Any]:
        """Measure the reference solution against the starter on the timing scenes."""
        assert self.trusted is not None
        out: dict[str, Any] = {"scenes": {}, "measured": self.trusted.solution is not None}
        if self.trusted.solution is None:
            self.calibration = out
            return out
        renders = {"starter": self.trusted.starter.render,
                   "solution": self.trusted.solution.render}
        with self.timing_phase():
            for scene, variant in self.timed:
                self.log(f"calibrating on {variant.label}")
                timing = self._alternate(renders, variant)
                out["scenes"][scene.key] = {"scene": variant.label,
                                            "speedup": timing.speedup("solution", "starter"),
                                            "timing": timing.as_dict()}
        self.calibration = out
        return out

    @contextlib.contextmanager
    def timing_phase(self) -> Iterator[list[int]]:
        """Hold the lab's dedicated cores (one, or `threads` for a threaded lab) and run
        every timed render, and the grader's own checks between them, on them alone."""
        cpus = self.sandbox.all_cpus
        count = min(self.timing_cores, len(cpus)) if cpus else 1  # a smaller machine: all
        with measure.cores(count, cpus) as held, self.sandbox.pinned(held):
            yield held

    def render_workspace(self, binary: Path, scene: Scene, collect: bool) -> Workspace:
        """Every run of a renderer looks the same to it: its scene freshly written as
        scene.json (root-owned, read-only), the program as ../bin/render, an empty folder
        to write its picture in."""
        return Workspace(files={"scene.json": scene.path.read_bytes()},
                         programs={"render": binary},
                         collect=(PICTURE,) if collect else (), collect_bytes=16 * MiB)

    @staticmethod
    def render_argv(scene: Scene, prefix: list[str] | None = None) -> list[str]:
        return [*(prefix or []), "../bin/render", "scene.json", "-W", str(scene.width), "-H",
                str(scene.height), "-o", PICTURE]

    def _alternate(self, renders: dict[str, Path], scene: Scene) -> measure.Timing:
        def runner(name: str, render: Path) -> measure.Runner:
            check = name == "student"

            def run() -> Result:
                result = self.sandbox.run(self.render_argv(scene), self.run_limits,
                                          self.render_workspace(render, scene, check))
                if check and result.ok:
                    problem = self._check_picture(scene, result)
                    if problem:
                        raise WrongPicture(f"a timed run on {scene.label}: {problem}")
                return result
            return run

        t = self.timing_rules
        return measure.alternate({name: runner(name, path) for name, path in renders.items()},
                                 t.warmup, t.rounds, t.max_spread, t.reruns, t.clock)

    def _check_picture(self, scene: Scene, result: Result) -> str | None:
        """Why a run's picture fails the lab's tiers (no FLIP: it decides nothing), or None."""
        data = result.files.get(PICTURE)
        if data is None:
            return f"no picture ({result.missing.get(PICTURE, 'missing')})"
        try:
            image = imageio.decode_ppm(data, PICTURE)
        except ValueError as error:
            return f"no readable picture: {error}"
        for tier in self.lab_rules.tiers:
            expected = (self.reference(scene)[0] if tier.against == "baseline"
                        else self.starter_picture(scene))
            checked = compare(expected, image, tier.threshold, tier.max_bad_fraction,
                              with_flip=False)
            if not checked["passed"]:
                return f"{tier.name} tier against the {tier.against} picture: " + (
                    checked["reason"] or "failed")
        return None

    def _measure_work(self, render: Path, disassembly: works.Disassembly | None,
                      scene: Scene) -> tuple[float | None, str]:
        """A work count of a build on a scene (valgrind in the sandbox) and why it failed."""
        metric = self.lab_rules.work_metric or ""
        kind = works.KIND_OF[metric]
        ws = self.render_workspace(render, scene, True)
        ws.collect = (works.OUT, PICTURE)
        ws.collect_bytes = 64 * MiB
        result = self.sandbox.run(
            self.render_argv(scene, works.valgrind_argv(kind != "instructions")),
            self.work_limits, ws)
        if not result.ok:
            return None, f"valgrind: {result.describe()}: {result.stderr.strip()[-200:]}"
        problem = self._check_picture(scene, result)
        if problem:
            return None, f"the picture of the measured run is wrong: {problem}"
        if works.OUT not in result.files:
            return None, f"no counts from valgrind ({result.missing.get(works.OUT)})"
        text = result.files[works.OUT].decode("utf-8", "replace")
        if disassembly is None:
            disassembly = works.Disassembly.of(subprocess.run(
                ["objdump", "-d", "--no-show-raw-insn", str(render)], capture_output=True,
                text=True, check=False).stdout)
        exclude = static.common_functions(self.harness.folder / "common")
        try:
            return float(self.counter.count(kind, text, disassembly, exclude)), ""
        except (ValueError, IndexError) as error:
            return None, f"unreadable counts from valgrind ({error})"

    # ---- one submission ----------------------------------------------------------------

    def grade(self, sub: Submission, out_dir: Path) -> dict[str, Any]:
        """Grade one submission; writes diff images into out_dir and returns the report."""
        assert self.trusted is not None, "prepare() first"
        started = time.monotonic()
        out_dir.mkdir(parents=True, exist_ok=True)
        report: dict[str, Any] = {
            "submission": sub.name, "lab": self.lab, "lesson": self.lab_rules.lesson,
            "status": None, "score": 0.0, "max_score": self.lab_rules.max_score,
            "points": {}, "max_points": dict(self.lab_rules.points), "messages": [],
            "files": sorted(sub.sources), "ignored": sub.ignored, "sha256": sub.digest,
            "sandboxed": self.sandbox.identity.dedicated,
            "static": {}, "build": {}, "unit_tests": {}, "scenes": [], "speed": {},
            "work": {}, "settings": self.settings.changed(),
        }
        if not self.sandbox.identity.dedicated:
            report["messages"].append(
                "NOT SANDBOXED: the grader did not run as root, so this submission ran as the "
                "grader's own user and could have changed this report")
        notable = [n for n in sub.ignored
                   if n.endswith((".c", ".h", ".mk")) or n.split("/")[-1] == "Makefile"]
        if notable:
            shown = ", ".join(notable[:8]) + (" ..." if len(notable) > 8 else "")
            report["messages"].append(
                f"ignored: {shown} (the grader takes only the *.c and *.h of the lab folder, "
                f"{sub.folder or '.'}, and uses its own Makefile, common/ and tests/; a file "
                "named like one of common/, of the tests or a system header would replace "
                "it)")
        report["answers"] = answers.summary(sub.answers, self._answers_template())
        failure = self._grade_steps(sub, out_dir, report)
        self._score(report, failure)
        report["elapsed_s"] = round(time.monotonic() - started, 2)
        return report

    def _grade_steps(self, sub: Submission, out_dir: Path, report: dict[str, Any]
                     ) -> str | None:
        messages: list[str] = report["messages"]
        if sub.problems:
            messages.extend(sub.problems)
            return "INVALID"
        self._fill_from_starter(sub, messages)
        found = static.check_sources(sub.sources, self.lab_rules, self.trusted_names)
        report["static"] = {"problems": found.problems}
        if not found.ok:
            messages.extend(found.problems[:20])
            return "INVALID"
        texts, pre = build.preprocess(self.sandbox, self.harness, self.target, sub.sources,
                                      self.build_limits)
        if not pre.ok or len(texts) < 2:
            return self._build_failed(report, pre)
        for text in texts.values():
            found = static.check_preprocessed(text, f"labs/{self.target}", self.lab_rules,
                                              self.system_dirs)
            report["static"]["problems"] += found.problems
        if report["static"]["problems"]:
            messages.extend(report["static"]["problems"][:20])
            return "INVALID"
        store = Path(tempfile.mkdtemp(prefix="sub-", dir=self.store))
        try:
            return self._built_steps(sub, out_dir, report, store)
        finally:
            files.remove_tree(store)

    def _build_failed(self, report: dict[str, Any], log: Result) -> str:
        report["build"] = {"ok": False, "log": _tail(log), "status": log.describe()}
        errors = [line for line in (log.stdout + log.stderr).splitlines()
                  if "error" in line or "undefined reference" in line]
        shown = "\n".join(errors[:6]) if errors else _tail(log, 1500)
        report["messages"].append(f"the build failed ({log.describe()}):\n{shown}")
        return "TIMEOUT" if log.timed_out else "BUILD_FAIL"

    def _built_steps(self, sub: Submission, out_dir: Path, report: dict[str, Any],
                     store: Path) -> str | None:
        messages: list[str] = report["messages"]
        binary, log, _ = build.build_in_sandbox(self.sandbox, self.harness, self.target,
                                                sub.sources, self.build_limits, store)
        if binary is None:
            return self._build_failed(report, log)
        report["build"] = {"ok": True, "log": _tail(log), "status": log.describe(),
                           "flags": binary.flags, "sha256": dict(binary.sha256)}
        found, listing = static.check_binary(self.sandbox, binary.render, self.build_limits,
                                             self._starter_exports, self._starter_imports,
                                             threads=bool(self.lab_rules.threads))
        report["static"]["binary"] = found.problems
        if not found.ok:
            messages.extend(found.problems)
            return "INVALID"
        disassembly = works.Disassembly.of(listing)
        if self.lab_rules.work_metric == "ymm":
            report["work"] = self._ymm(listing)
        elif self.lab_rules.work_metric == "calls":
            report["work"] = self._calls(listing)
        tests_wanted = self.settings.unit_tests and build.unit_tests_available(
            self.layout, self.target)
        lesson = any((self.harness.folder / "tests" / self.target).glob("*.c"))
        programs: dict[str, Path] = {}
        test_log = ""
        if tests_wanted:
            wanted = build.test_programs(self.target, lesson)
            tested, _, tlog = build.build_in_sandbox(self.sandbox, self.harness, self.target,
                                                     sub.sources, self.build_limits, store,
                                                     wanted)
            if tested is not None:
                programs = tested.tests
                report["build"]["sha256"].update({k: v for k, v in tested.sha256.items()
                                                  if k != "render"})
            test_log = (tlog.stdout + tlog.stderr) if tlog is not None else ""
        failure = self._correctness(report, binary, out_dir, tests_wanted, programs, lesson,
                                    test_log)
        if failure is not None or not self._all_correct(report):
            return failure or "INCORRECT"
        failure = self._work(report, binary, disassembly)
        if failure is not None:
            return failure
        return self._speed(report, binary)

    def _fill_from_starter(self, sub: Submission, messages: list[str]) -> None:
        """Starter files the submission lacks are taken from the starter, with a note; not
        those the lesson removes (`removes` in tolerances.toml: lab 2 folds vec.c and sdf.c
        into headers, and a copy of them would define everything twice)."""
        missing = {k: v for k, v in self._starter_sources.items()
                   if k not in sub.sources and k not in self.lab_rules.removes}
        if missing:
            sub.sources = {**sub.sources, **missing}
            messages.append("not in the submission, taken from the starter: "
                            + ", ".join(sorted(missing)))

    def _ymm(self, listing: str) -> dict[str, Any]:
        exclude, base = self._starter_ymm or self._count_starter_ymm()
        counts = static.ymm_by_function(listing, exclude)
        total = sum(counts.values())
        need = max(self.lab_rules.ymm_min, 2 * base)
        top = sorted(counts.items(), key=lambda kv: -kv[1])[:6]
        return {"metric": "ymm", "count": total, "starter_count": base, "needed": need,
                "functions": dict(top), "fraction": 1.0 if total >= need else 0.0}

    def _calls(self, disassembly: str) -> dict[str, Any]:
        """Lab 2's check: the calls left in the march (grader/marchcalls.py)."""
        left = marchcalls.calls_in_march(disassembly,
                                         static.common_functions(self.harness.folder / "common"))
        return {"metric": "calls", "count": len(left), "calls": left[:10],
                "fraction": 0.0 if left else 1.0}

    def _answers_template(self) -> Path | None:
        """The lab's questions: the pristine starter's ANSWERS.md, else the lab folder's."""
        for folder in (self.layout.starter_dir(self.lab), self.layout.student_dir(self.lab)):
            if folder is not None and (folder / answers.FILE).is_file():
                return folder / answers.FILE
        return None

    def _count_starter_ymm(self) -> tuple[set[str], int]:
        """common/'s function names and the starter's ymm count, kept once objdump has read
        the starter: they are the same for every submission."""
        assert self.trusted is not None
        exclude = static.common_functions(self.harness.folder / "common")
        dump = subprocess.run(["objdump", "-d", "--no-show-raw-insn",
                               str(self.trusted.starter.render)], capture_output=True,
                              text=True, check=False)
        counted = exclude, sum(static.ymm_by_function(dump.stdout, exclude).values())
        if dump.returncode == 0:
            self._starter_ymm = counted
        return counted

    def _correctness(self, report: dict[str, Any], binary: build.Binary, out_dir: Path,
                     tests_wanted: bool, programs: dict[str, Path], lesson: bool,
                     test_log: str) -> str | None:
        messages: list[str] = report["messages"]
        worst: str | None = None
        for scene in self.scenes:
            entry = self._picture(scene, binary.render, out_dir)
            report["scenes"].append(entry)
            if entry["run_status"] in ("CRASH", "TIMEOUT"):
                messages.append(f"{scene.label}: {entry['run']}" + (
                    f": {entry['stderr']}" if entry.get("stderr") else ""))
                worst = "TIMEOUT" if "TIMEOUT" in (worst, entry["run_status"]) else "CRASH"
                if entry["run_status"] == "TIMEOUT":
                    messages.append("the remaining scenes and the unit tests were not run")
                    break
            elif not entry["passed"]:
                messages.append(f"{scene.label}: wrong picture: {entry['reason']}")
        tests = unittests.UnitTests(available=False)
        if worst != "TIMEOUT" and tests_wanted:
            tests = unittests.run(self.sandbox, programs, self.harness.folder, lesson,
                                  test_log, self.target.removeprefix("lab"), self.test_limits)
            for failed in tests.failed[:10]:
                messages.append(f"unit test failed: {failed}")
            for failed in tests.lesson_failed[:10]:
                messages.append(f"lab test failed: {failed}")
            if tests.lesson_failed and self.lab_rules.milestones:
                messages.append(f"the lab's own tests (tests/lab{self.lab}) are its milestones: "
                                "each suite earns its points when all of it passes")
            elif tests.lesson_failed:
                messages.append(f"the lab's own tests (tests/lab{self.lab}) check the lesson: "
                                "no speed or work points until they pass")
        report["unit_tests"] = tests.as_dict()
        report["unit_tests"]["passed_names"] = tests.passed
        report["unit_tests"]["lesson_passed_names"] = tests.lesson_passed
        return worst

    def _all_correct(self, report: dict[str, Any]) -> bool:
        tests = report["unit_tests"]
        return all(s["passed"] for s in report["scenes"]) and not tests.get("failed")

    def _picture(self, scene: Scene, render: Path, out_dir: Path) -> dict[str, Any]:
        entry: dict[str, Any] = {"scene": scene.name, "size": scene.size,
                                 "hidden": scene.hidden, "timing": scene.timing,
                                 "passed": False, "run_status": "OK"}
        result = self.sandbox.run(self.render_argv(scene), self.run_limits,
                                  self.render_workspace(render, scene, True))
        entry["run"] = result.describe()
        entry["seconds_wall"] = round(result.wall_s, 4)
        if not result.ok:
            entry["run_status"] = "TIMEOUT" if result.timed_out or (
                result.signal == signal.SIGXCPU) else "CRASH"
            entry["stderr"] = result.stderr.strip()[-300:]
            entry["reason"] = result.describe()
            return entry
        try:
            if PICTURE not in result.files:
                raise ValueError(result.missing.get(PICTURE, "missing"))
            image = imageio.decode_ppm(result.files[PICTURE], PICTURE)
        except ValueError as error:
            entry["run_status"] = "CRASH"
            entry["reason"] = f"no readable picture: {error}"
            entry["run"] = entry["reason"]
            return entry
        reference, source = self.reference(scene)

        def expected_of(against: str) -> np.ndarray:
            return reference if against == "baseline" else self.starter_picture(scene)

        checks = []
        for tier in self.lab_rules.tiers:
            result_cmp = compare(expected_of(tier.against), image, tier.threshold,
                                 tier.max_bad_fraction,
                                 with_flip=self.settings.flip and tier.against == "baseline")
            result_cmp["tier"] = tier.name
            result_cmp["against"] = tier.against
            checks.append(result_cmp)
        entry["checks"] = checks
        entry["reference"] = source
        entry["passed"] = all(c["passed"] for c in checks)
        failed = [c for c in checks if not c["passed"]]
        if failed:
            first = failed[0]
            reason = f"{first['tier']} tier against the {first['against']} picture: "
            if first["bad_fraction"] is None or first["nonfinite"]:
                reason += first["reason"] or "failed"
            else:
                reason += (f"{100 * first['bad_fraction']:.3f}% of pixels differ by more "
                           f"than {first['threshold']} (allowed "
                           f"{100 * first['max_bad_fraction']:g}%)")
            bad = first.get("first_bad")
            if bad:
                reason += (f"; first bad pixel (x={bad['x']}, y={bad['y']}) expected "
                           f"{tuple(bad['expected'])}, got {tuple(bad['got'])}")
            if first["size"] == first["ref_size"]:
                prefix = out_dir / f"{scene.name.replace('/', '_')}_{scene.size}"
                diff, errmap = write_diff_images(expected_of(first["against"]), image, prefix,
                                                 first["threshold"])
                entry["diff"] = str(diff)
                entry["errmap"] = str(errmap)
                reason += f"; see {diff.name} and {errmap.name}"
            entry["reason"] = reason
        return entry

    def _work(self, report: dict[str, Any], binary: build.Binary,
              disassembly: works.Disassembly) -> str | None:
        metric = self.lab_rules.work_metric
        if metric is None or metric == "calls":
            return None
        if metric == "ymm":
            return self._ymm_executed(report, binary, disassembly)
        ratios = []
        per_scene: dict[str, Any] = {}
        ref_ratios = []
        for scene in self.work_scenes:
            steps = self._starter_steps[scene.key]
            count, why = self._measure_work(binary.render, disassembly, scene)
            starter = self._starter_work[scene.key]
            row: dict[str, Any] = {"student": count / steps if count is not None else None,
                                   "starter": starter / steps, "steps": steps}
            if count is None:
                report["messages"].append(f"work on {scene.label}: {why}")
                if "picture" in why:
                    report["messages"].append("every run's picture is checked")
                    return "INCORRECT"
            elif starter > 0:
                row["ratio"] = count / starter
                ratios.append(row["ratio"])
            if scene.key in self._solution_work and starter > 0:
                row["reference_ratio"] = self._solution_work[scene.key] / starter
                ref_ratios.append(row["reference_ratio"])
            per_scene[scene.label] = row
        rules = self.rules
        if ref_ratios:
            target = score.work_target(score.geomean(ref_ratios), rules.work_fraction)
            source = "reference solution"
        else:
            target = float(self.lab_rules.work_target_ratio or 1.0)
            source = "table"
        complete = bool(ratios) and len(ratios) == len(self.work_scenes)
        ratio = score.geomean(ratios) if complete and ratios else float("nan")
        fraction = score.work_fraction(ratio, target, rules.work_slack) if complete else 0.0
        report["work"] = {"metric": metric, "what": works.WHAT[metric],
                          "measured_by": "valgrind (callgrind)", "scenes": per_scene,
                          "ratio": ratio, "target_ratio": target, "target_from": source,
                          "fraction": fraction}
        return None

    def _ymm_executed(self, report: dict[str, Any], binary: build.Binary,
                      disassembly: works.Disassembly) -> str | None:
        """Lab 6: the counted 256-bit instructions must also run (a check against dead
        code): at least one per step in the lab's functions, on every work scene."""
        work = report["work"]
        executed = {}
        for scene in self.work_scenes:
            count, why = self._measure_work(binary.render, disassembly, scene)
            if count is None:
                report["messages"].append(f"work on {scene.label}: {why}")
                if "picture" in why:
                    return "INCORRECT"
                work["fraction"] = 0.0
                return None
            executed[scene.label] = count / self._starter_steps[scene.key]
        work["executed_per_step"] = executed
        if executed and min(executed.values()) < 1.0:
            work["fraction"] = 0.0
            report["messages"].append("the 256-bit instructions of the lab's functions do not "
                                      "run: fewer than one per step")
        return None

    def _speed(self, report: dict[str, Any], binary: build.Binary) -> str | None:
        assert self.trusted is not None
        starter = self.trusted.starter.render
        solution = None
        if self.joint and self.trusted.solution is not None:
            solution = self.trusted.solution.render
        speedups, targets, ceilings = [], [], []
        held: list[int] = []
        floor, fraction = self.rules.speed_floor, self.rules.reference_fraction
        by_label = {row["scene"] + " " + row["size"]: row for row in report["scenes"]}
        renders = {"student": binary.render, "starter": starter}
        if solution is not None:
            renders["solution"] = solution
        gated = bool((report["unit_tests"].get("lesson") or {}).get("failed")) and (
            not self.lab_rules.milestones)  # a lab's milestones earn points, gate nothing
        try:
            with self.timing_phase() as cpus:
                held = cpus
                for scene, variant in self.timed:
                    self.log(f"timing {report['submission']} on {variant.label}")
                    timing = self._alternate(renders, variant)
                    speedup = timing.speedup("student", "starter")
                    reference = None
                    if solution is not None:
                        reference = timing.speedup("solution", "starter")
                    elif self.calibration and scene.key in self.calibration["scenes"]:
                        reference = self.calibration["scenes"][scene.key]["speedup"]
                    if reference is not None:
                        target = score.speed_target(reference, floor, fraction)
                    else:
                        target = float(self.lab_rules.speed_target or floor)
                    top = score.ceiling(target, reference)
                    row = by_label[scene.label]
                    row["time"] = {k: timing.best(k) for k in timing.samples}
                    row["measure"] = timing.as_dict()
                    row["timed_size"] = variant.size
                    row.update(speedup=speedup, reference_speedup=reference, target=target,
                               counted_speedup=score.cap(speedup, top),
                               unstable=timing.unstable,
                               speed_points=0.0 if gated else self.lab_rules.points["speed"]
                               * score.linear(speedup, floor, target))
                    if timing.unstable:
                        report["messages"].append(
                            f"{scene.label}: timing unstable (spread above "
                            f"{self.timing_rules.max_spread:.0%} after "
                            f"{timing.reruns} reruns); the minimum was used")
                    speedups.append(speedup)
                    targets.append(target)
                    ceilings.append(top)
        except measure.RunFailed as error:
            report["messages"].append(f"a timed run failed: {error}")
            return "TIMEOUT" if error.result.timed_out else "CRASH"
        except WrongPicture as error:
            report["messages"].append(f"{error} (every run's picture is checked)")
            return "INCORRECT"
        if not speedups:
            report["speed"] = {"fraction": 1.0 if self.lab_rules.points["speed"] == 0
                               else 0.0}
            return None
        g, t, frac = score.speed_fraction(speedups, targets, floor, ceilings)
        report["speed"] = {"geomean_speedup": score.geomean(speedups),
                           "geomean_counted": g, "geomean_target": t, "floor": floor,
                           "fraction": frac, "clock": self.timing_rules.clock,
                           "cores": held,
                           "capped_at": "reference speedup, at least the target", "target_from": (
                               "reference solution (same run)" if solution is not None else
                               "reference solution (calibration)" if self.calibration and
                               self.calibration.get("measured") else "table")}
        return None

    def _score(self, report: dict[str, Any], failure: str | None) -> None:
        tests = report.get("unit_tests") or {}
        tests_passed = int(tests.get("passed", 0) or 0)
        pictures = (sum(bool(s["passed"]) for s in report["scenes"]), len(self.scenes))
        unit = (tests_passed, tests_passed + len(tests.get("failed", [])))
        parts = [pictures] + ([unit] if unit[1] else [])
        lesson = tests.get("lesson") or {}
        lesson_part = (int(lesson.get("passed", 0) or 0),
                       int(lesson.get("passed", 0) or 0) + len(lesson.get("failed", [])))
        maximum = self.lab_rules.points
        speed_frac = report.get("speed", {}).get("fraction")
        if maximum["speed"] == 0:
            speed_frac = 1.0
        work_frac = report.get("work", {}).get("fraction")
        if maximum["work"] == 0 or (self.lab_rules.work_metric is None):
            work_frac = 1.0
        if failure is not None:
            speed_frac = work_frac = None
        milestones = None
        if self.lab_rules.milestones:
            milestones = score.milestone_results(
                self.lab_rules.milestone_list(), list(tests.get("lesson_passed_names", [])),
                list(lesson.get("failed", [])))
            report["milestones"] = milestones
        points = score.combine(maximum, parts, speed_frac, work_frac,
                               gate=bool(milestones) or not lesson.get("failed"),
                               milestones=milestones)
        report["checks"] = {"pictures": list(pictures), "unit_tests": list(unit),
                            "lab_tests": list(lesson_part)}
        report["points"] = asdict(points)
        report["score"] = round(points.total, 2)
        report["status"] = score.status(failure, points, maximum)


def timing_offset() -> tuple[int, int]:
    """hidden.toml's [timing] offset: what batch and Gradescope add to a public scene's size
    in its timed and measured runs (students never see it)."""
    spec = hidden_spec()
    offset = spec.get("timing", {}).get("offset", [0, 0])
    return int(offset[0]), int(offset[1])


def _symbols(binary: Path, which: str) -> set[str]:
    """A trusted binary's dynamic symbols: defined (exports) or undefined (imports)."""
    run = subprocess.run(["nm", "-D", which, str(binary)], capture_output=True, text=True,
                         check=False)
    return {line.split()[-1].split("@")[0] for line in run.stdout.splitlines() if line.split()}


@contextlib.contextmanager
def session(layout: Layout, rules: Rules, lab: int, settings: Settings, box: Sandbox,
            joint: bool = True, log: Any = None) -> Iterator[Session]:
    """A Session whose private store is removed at the end."""
    current = Session(layout, rules, lab, settings, box, joint, log)
    try:
        yield current
    finally:
        current.close()


def _tail(result: Result, chars: int = 4000) -> str:
    return (result.stdout + result.stderr)[-chars:]


def grade_key(session: Session, digest: str) -> str:
    """The hash of everything that decides a submission's grade: its files, the rules, the
    scenes (hidden ones and their spec), the harness, the grader's code, the trusted builds
    and the settings. A batch regrades a row whose key differs."""
    trusted = session.trusted
    parts = {
        "submission": digest, "lab": session.lab, "tolerances": session.rules.sha256,
        "scenes": seeds(session.scenes), "harness": session.harness.digest,
        "grader": grader_digest(), "settings": session.settings.changed(),
        "builds": [b.key for b in (trusted.starter, trusted.solution, trusted.baseline)
                   if b is not None] if trusted else [],
        "timing_offset": list(session.offset),
    }
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()


def environment(session: Session) -> dict[str, Any]:
    """What a report records about where and how it was made."""
    import platform
    import sys

    cpu = build.cpu_model() or "unknown"
    trusted = session.trusted
    return {
        "grader_version": __version__, "grader_sha256": grader_digest(),
        "python": sys.version.split()[0],
        "platform": platform.platform(), "cpu": cpu, "cpus": os.cpu_count(),
        "compiler": build.compiler_version(), "cc": build.compiler(),
        "flags": {"starter": trusted.starter.flags if trusted else "",
                  "solution": trusted.solution.flags if trusted and trusted.solution else None},
        "tolerances": {"path": str(session.rules.path.name), "version": session.rules.version,
                       "sha256": session.rules.sha256},
        "harness_sha256": session.harness.digest,
        "timing": asdict(session.timing_rules),
        "scenes": seeds(session.scenes), "sandbox": session.sandbox.describe(),
        "common_ignored_names": sorted(common_names(session.layout)),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
