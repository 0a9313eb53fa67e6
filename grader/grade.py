"""Grade submissions of one lab: a Session holds what all submissions share.

Shared, built once: the trusted starter, reference solution and baseline builds, the scenes
(public, and hidden ones for batch and Gradescope), their reference pictures, the starter's
pictures and work metrics, and (batch) the reference solution's measured speedups.

Per submission, in order, each step ending the grade when it fails:
1. the archive and the static source checks (INVALID);
2. the build in the sandbox, normal and counting (BUILD_FAIL); the binary checks (INVALID);
3. every scene's picture, then the unit tests (INCORRECT, CRASH, TIMEOUT);
4. the work metrics from the counting builds and the timing against the starter (SLOW, OK).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from grader import __version__, answers, build, files, imageio, marchcalls, measure, refs, score
from grader import static, unittests
from grader.compare import compare, write_diff_images
from grader.config import STATIC_METRICS, LabRules, Layout, Rules, common_names
from grader.extract import Submission
from grader.sandbox import Limits, Result, Sandbox
from grader.scenes import Scene, hidden_scenes, public_scenes, seeds

MiB = 1 << 20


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


def _metrics(stdout: str) -> dict[str, Any]:
    """The last JSON object line of a counting build's output."""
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


def work_value(metric: str, data: dict[str, Any]) -> float:
    """A per-step work metric from a counting build's JSON line."""
    work = data["work"]
    steps = float(work["steps"])
    if steps <= 0:
        raise ValueError("no steps counted")
    march = data["flops"]["march"]
    numerator = {"march_flops_per_step": lambda: march["total"],
                 "march_sqrt_per_step": lambda: march["sqrt"],
                 "exact_evals_per_step": lambda: work["exact_evals"],
                 "mvm_per_step": lambda: work["mvm"],
                 "bound_evals_per_step": lambda: work["bound_evals"]}[metric]()
    return float(numerator) / steps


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
        self.joint = joint  # measure the solution beside each submission (single grading)
        self.log = log or (lambda message: None)
        self.cache = layout.cache
        self.calibration: dict[str, Any] | None = None
        self._starter_work: dict[str, float] = {}
        self._solution_work: dict[str, float] = {}
        self._refs: dict[str, tuple[np.ndarray, str]] = {}
        self._starter_pics: dict[str, np.ndarray] = {}
        self._starter_sources: dict[str, bytes] = {}  # what a submission lacks comes from here
        self._starter_ymm: tuple[set[str], int] | None = None  # common/ names, starter's count
        t = rules.timing
        self.timing_rules = replace(
            t, warmup=t.warmup if settings.warmup is None else settings.warmup,
            rounds=settings.rounds or t.rounds, reruns=t.reruns if settings.reruns is None
            else settings.reruns, clock=settings.clock or t.clock,
            max_spread=t.max_spread if settings.max_spread is None else settings.max_spread)
        lim = rules.limits
        run_s = settings.run_s or lim.run_s
        self.run_limits = Limits(wall_s=run_s, cpu_s=int(run_s) + 1,
                                 memory_bytes=lim.memory_mib * MiB,
                                 file_bytes=lim.file_mib * MiB, processes=1)
        self.build_limits = Limits(wall_s=lim.build_s, cpu_s=int(lim.build_s),
                                   memory_bytes=2 * lim.memory_mib * MiB,
                                   file_bytes=4 * lim.file_mib * MiB,
                                   processes=lim.processes)
        self.test_limits = replace(self.build_limits, wall_s=lim.test_s, cpu_s=int(lim.test_s))
        self.target = f"lab{lab}"
        self.trusted: Trusted | None = None
        self.scenes: list[Scene] = []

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
        s = self.settings
        self.scenes = public_scenes(self.layout, self.rules, s.scenes, s.timing_scenes, s.size)
        if s.hidden:
            hidden_dir = private_dir(self.cache / "hidden")
            hidden = hidden_scenes(self.layout, hidden_dir, limit=s.hidden_limit)
            if s.timing_scenes is not None:
                hidden = [replace(h, timing=h.name in s.timing_scenes) for h in hidden]
            self.scenes += hidden
        if not self.scenes:
            raise ValueError("no scenes to grade on")
        for scene in self.scenes if pictures else []:
            self.log(f"reference picture of {scene.label}")
            picture, _ = self.reference(scene)
            if baseline is not None:  # the baseline's picture must itself be right
                refs.check_baseline(self.layout, self.cache, scene, picture,
                                    self.rules.tiers["tight"])
            if len(self.lab_rules.tiers) > 1:
                self.starter_picture(scene)
        self._prepare_work()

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

    def _trusted_work(self, render: Path, scene: Scene, metric: str) -> float:
        width, height = self._count_size()
        run = subprocess.run([str(render), str(scene.path), "-W", str(width), "-H",
                              str(height)], capture_output=True, text=True, check=True)
        return work_value(metric, _metrics(run.stdout))

    def _prepare_work(self) -> None:
        metric = self.lab_rules.work_metric
        assert self.trusted is not None
        if metric is None or metric in STATIC_METRICS:
            return
        for scene in self.timing_scenes:
            self._starter_work[scene.key] = self._trusted_work(self.trusted.starter.count,
                                                               scene, metric)
            if self.trusted.solution is not None:
                self._solution_work[scene.key] = self._trusted_work(
                    self.trusted.solution.count, scene, metric)

    def reference_work_ratio(self) -> float | None:
        """Geometric mean over the timing scenes of solution / starter work metric."""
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
        with _sandbox_dirs(self.sandbox) as dirs:
            starter = _install(dirs, "starter", self.trusted.starter.render)
            solution = _install(dirs, "solution", self.trusted.solution.render)
            with measure.exclusive():
                for scene in self.timing_scenes:
                    self.log(f"calibrating on {scene.label}")
                    timing = self._alternate({"starter": starter, "solution": solution},
                                             scene, dirs["run"])
                    out["scenes"][scene.key] = {"scene": scene.label,
                                                "speedup": timing.speedup("solution",
                                                                          "starter"),
                                                "timing": timing.as_dict()}
        self.calibration = out
        return out

    def _alternate(self, renders: dict[str, Path], scene: Scene, run_dir: Path
                   ) -> measure.Timing:
        argv = _stage_scene(run_dir, scene)

        def runner(render: Path) -> measure.Runner:
            return lambda: self.sandbox.run([str(render), *argv], run_dir, self.run_limits)

        t = self.timing_rules
        return measure.alternate({name: runner(path) for name, path in renders.items()},
                                 t.warmup, t.rounds, t.max_spread, t.reruns, t.clock)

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
            "static": {}, "build": {}, "unit_tests": {}, "scenes": [], "speed": {},
            "work": {}, "settings": self.settings.changed(),
        }
        notable = [n for n in sub.ignored
                   if n.endswith((".c", ".h", ".mk")) or n.split("/")[-1] == "Makefile"]
        if notable:
            shown = ", ".join(notable[:8]) + (" ..." if len(notable) > 8 else "")
            report["messages"].append(
                f"ignored: {shown} (the grader takes only the *.c and *.h of the lab folder, "
                f"{sub.folder or '.'}, and uses its own Makefile, common/ and tests/)")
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
        found = static.check_sources(sub.sources, self.lab_rules)
        report["static"] = {"problems": found.problems}
        if not found.ok:
            messages.extend(found.problems[:20])
            return "INVALID"
        with _sandbox_dirs(self.sandbox) as dirs:
            tree = build.assemble(self.layout, dirs["src"], f"labs/{self.target}", sub.sources)
            self.sandbox.own_tree(tree)
            binary, log = build.build_in_sandbox(self.sandbox, tree, self.target,
                                                 self.build_limits)
            report["build"] = {"ok": binary is not None, "log": _tail(log), "status":
                               log.describe(), "flags": binary.flags if binary else ""}
            if binary is None:
                errors = [line for line in (log.stdout + log.stderr).splitlines()
                          if "error" in line or "undefined reference" in line]
                shown = "\n".join(errors[:6]) if errors else _tail(log, 1500)
                messages.append(f"the build failed ({log.describe()}):\n{shown}")
                return "TIMEOUT" if log.timed_out else "BUILD_FAIL"
            found, disassembly = static.check_binary(self.sandbox, binary.render, tree,
                                                     self.build_limits)
            report["static"]["binary"] = found.problems
            if not found.ok:
                messages.extend(found.problems)
                return "INVALID"
            if self.lab_rules.work_metric == "ymm":
                report["work"] = self._ymm(disassembly, dirs)
            elif self.lab_rules.work_metric == "calls":
                report["work"] = self._calls(disassembly)
            failure = self._correctness(report, binary, tree, dirs["run"], out_dir)
            if failure is not None or not self._all_correct(report):
                return failure or "INCORRECT"
            failure = self._work(report, binary, dirs["run"])
            if failure is not None:
                return failure
            return self._speed(report, binary, dirs)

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

    def _ymm(self, disassembly: str, dirs: dict[str, Path]) -> dict[str, Any]:
        exclude, base = self._starter_ymm or self._count_starter_ymm(dirs)
        counts = static.ymm_by_function(disassembly, exclude)
        total = sum(counts.values())
        need = max(self.lab_rules.ymm_min, 2 * base)
        top = sorted(counts.items(), key=lambda kv: -kv[1])[:6]
        return {"metric": "ymm", "count": total, "starter_count": base, "needed": need,
                "functions": dict(top), "fraction": 1.0 if total >= need else 0.0}

    def _calls(self, disassembly: str) -> dict[str, Any]:
        """Lab 2's check: the calls left in the march (grader/marchcalls.py)."""
        left = marchcalls.calls_in_march(disassembly,
                                         static.common_functions(self.layout.root / "common"))
        return {"metric": "calls", "count": len(left), "calls": left[:10],
                "fraction": 0.0 if left else 1.0}

    def _answers_template(self) -> Path | None:
        """The lab's questions: the pristine starter's ANSWERS.md, else the lab folder's."""
        for folder in (self.layout.starter_dir(self.lab), self.layout.student_dir(self.lab)):
            if folder is not None and (folder / answers.FILE).is_file():
                return folder / answers.FILE
        return None

    def _count_starter_ymm(self, dirs: dict[str, Path]) -> tuple[set[str], int]:
        """common/'s function names and the starter's ymm count, kept once objdump has read
        the starter: they are the same for every submission."""
        assert self.trusted is not None
        exclude = static.common_functions(self.layout.root / "common")
        starter_dump = static.disassemble(
            self.sandbox, _install(dirs, "starter", self.trusted.starter.render), dirs["run"],
            self.build_limits)
        counted = exclude, sum(static.ymm_by_function(starter_dump.stdout, exclude).values())
        if starter_dump.ok:
            self._starter_ymm = counted
        return counted

    def _correctness(self, report: dict[str, Any], binary: build.Binary, tree: Path,
                     run_dir: Path, out_dir: Path) -> str | None:
        messages: list[str] = report["messages"]
        worst: str | None = None
        for scene in self.scenes:
            entry = self._picture(scene, binary.render, run_dir, out_dir)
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
        if worst != "TIMEOUT" and self.settings.unit_tests and build.unit_tests_available(
                self.layout, self.target):
            tests = unittests.run(self.sandbox, tree, self.target, self.test_limits)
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

    def _picture(self, scene: Scene, render: Path, run_dir: Path, out_dir: Path
                 ) -> dict[str, Any]:
        entry: dict[str, Any] = {"scene": scene.name, "size": scene.size,
                                 "hidden": scene.hidden, "timing": scene.timing,
                                 "passed": False, "run_status": "OK"}
        out = run_dir / "out.ppm"
        result = self.sandbox.run([str(render), *_stage_scene(run_dir, scene), "-o",
                                   "out.ppm"], run_dir, self.run_limits)
        entry["run"] = result.describe()
        entry["seconds_wall"] = round(result.wall_s, 4)
        if not result.ok:
            entry["run_status"] = "TIMEOUT" if result.timed_out or (
                result.signal == signal.SIGXCPU) else "CRASH"
            entry["stderr"] = result.stderr.strip()[-300:]
            entry["reason"] = result.describe()
            return entry
        try:
            image = imageio.decode_ppm(files.read_untrusted(out), "out.ppm")
        except (OSError, ValueError) as error:
            entry["run_status"] = "CRASH"
            entry["reason"] = f"no readable picture: {error}"
            entry["run"] = entry["reason"]
            return entry
        finally:
            _remove(out)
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

    def _work(self, report: dict[str, Any], binary: build.Binary, run_dir: Path
              ) -> str | None:
        metric = self.lab_rules.work_metric
        if metric is None or metric in STATIC_METRICS:
            return None
        ratios = []
        per_scene: dict[str, Any] = {}
        ref_ratios = []
        for scene in self.timing_scenes:
            argv = _stage_scene(run_dir, scene, self._count_size())
            result = self.sandbox.run([str(binary.count), *argv], run_dir, self.run_limits)
            if not result.ok:
                report["messages"].append(f"counting build on {scene.label}: "
                                          f"{result.describe()}")
                return "TIMEOUT" if result.timed_out else "CRASH"
            starter = self._starter_work[scene.key]
            try:
                value = work_value(metric, _metrics(result.stdout))
            except (ValueError, KeyError, TypeError) as error:
                report["messages"].append(f"counting build on {scene.label}: no work "
                                          f"counters ({error})")
                value = float("nan")
            row: dict[str, Any] = {"student": value, "starter": starter}
            if starter > 0 and value == value:
                row["ratio"] = value / starter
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
        ratio = score.geomean(ratios) if ratios else float("nan")
        fraction = score.work_fraction(ratio, target, rules.work_slack) if ratios else 0.0
        report["work"] = {"metric": metric, "scenes": per_scene, "ratio": ratio,
                          "target_ratio": target, "target_from": source,
                          "fraction": fraction}
        return None

    def _speed(self, report: dict[str, Any], binary: build.Binary, dirs: dict[str, Path]
               ) -> str | None:
        assert self.trusted is not None
        starter = _install(dirs, "starter", self.trusted.starter.render)
        solution = None
        if self.joint and self.trusted.solution is not None:
            solution = _install(dirs, "solution", self.trusted.solution.render)
        speedups, targets = [], []
        floor, fraction = self.rules.speed_floor, self.rules.reference_fraction
        by_label = {row["scene"] + " " + row["size"]: row for row in report["scenes"]}
        renders = {"student": binary.render, "starter": starter}
        if solution is not None:
            renders["solution"] = solution
        gated = bool((report["unit_tests"].get("lesson") or {}).get("failed")) and (
            not self.lab_rules.milestones)  # a lab's milestones earn points, gate nothing
        try:
            with measure.exclusive():
                for scene in self.timing_scenes:
                    self.log(f"timing {report['submission']} on {scene.label}")
                    timing = self._alternate(renders, scene, dirs["run"])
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
                    row = by_label[scene.label]
                    row["time"] = {k: timing.best(k) for k in timing.samples}
                    row["measure"] = timing.as_dict()
                    row.update(speedup=speedup, reference_speedup=reference, target=target,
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
        except measure.RunFailed as error:
            report["messages"].append(f"a timed run failed: {error}")
            return "TIMEOUT" if error.result.timed_out else "CRASH"
        if not speedups:
            report["speed"] = {"fraction": 1.0 if self.lab_rules.points["speed"] == 0
                               else 0.0}
            return None
        g, t, frac = score.speed_fraction(speedups, targets, floor)
        report["speed"] = {"geomean_speedup": g, "geomean_target": t, "floor": floor,
                           "fraction": frac, "clock":
                           self.timing_rules.clock, "target_from": (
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


# ---- sandbox folders ---------------------------------------------------------------------

@contextlib.contextmanager
def _sandbox_dirs(sandbox: Sandbox) -> Iterator[dict[str, Path]]:
    top = Path(tempfile.mkdtemp(prefix="grade-", dir=sandbox.base))
    os.chmod(top, 0o711)  # the sandbox user may pass through, not list
    try:
        dirs = {"top": top, "src": top / "src", "run": sandbox.own(top / "run"),
                "bin": top / "bin"}
        dirs["bin"].mkdir(mode=0o755)
        yield dirs
    finally:
        sandbox.kill_leftovers()
        files.remove_tree(top)


def _stage_scene(run_dir: Path, scene: Scene, size: tuple[int, int] | None = None
                 ) -> list[str]:
    """Copy the scene into the run folder as scene.json; the renderer's arguments for it.

    size: the picture's (width, height), when not the scene's own (the counting runs).
    """
    width, height = size or (scene.width, scene.height)
    files.write_fresh(run_dir / "scene.json", scene.path.read_bytes())
    return ["scene.json", "-W", str(width), "-H", str(height)]


def _install(dirs: dict[str, Path], name: str, render: Path) -> Path:
    """A root-owned copy of a trusted binary that the sandbox user may run, not change."""
    target = dirs["bin"] / name / "render"
    if not target.is_file():
        target.parent.mkdir(mode=0o755, exist_ok=True)
        shutil.copy2(render, target)
        os.chmod(target, 0o755)
    return target


def _remove(path: Path) -> None:
    try:
        path.unlink()
    except (FileNotFoundError, IsADirectoryError, PermissionError):
        pass


def _tail(result: Result, chars: int = 4000) -> str:
    return (result.stdout + result.stderr)[-chars:]


def environment(session: Session) -> dict[str, Any]:
    """What a report records about where and how it was made."""
    import platform
    import sys

    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    trusted = session.trusted
    return {
        "grader_version": __version__, "python": sys.version.split()[0],
        "platform": platform.platform(), "cpu": cpu, "cpus": os.cpu_count(),
        "compiler": build.compiler_version(), "cc": build.compiler(),
        "flags": {"starter": trusted.starter.flags if trusted else "",
                  "solution": trusted.solution.flags if trusted and trusted.solution else None},
        "tolerances": {"path": str(session.rules.path.name), "version": session.rules.version,
                       "sha256": session.rules.sha256},
        "timing": asdict(session.timing_rules),
        "scenes": seeds(session.scenes), "sandbox": session.sandbox.describe(),
        "common_ignored_names": sorted(common_names(session.layout)),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
