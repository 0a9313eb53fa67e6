"""Where things are (Layout) and what decides a grade (Rules, read from tolerances.toml)."""

from __future__ import annotations

import hashlib
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

PACKAGE = Path(__file__).resolve().parent
TOLERANCES = PACKAGE / "tolerances.toml"
HIDDEN = PACKAGE / "hidden.toml"
# executed instructions (valgrind), see grader/work.py; calls: lab 2's check of the binary
# (grader/marchcalls.py); ymm: a check of the binary whose instructions must also run
WORK_METRICS = ("instructions_per_step", "sqrt_per_step", "ymm", "calls")
STATIC_METRICS = ("ymm", "calls")  # checks of the binary, not ratios of counters
CLOCKS = ("cpu", "wall")


def sha256_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def grader_digest() -> str:
    """SHA-256 of the grader's code and rule files: a grade made by other code is stale."""
    h = hashlib.sha256()
    for path in sorted(PACKAGE.glob("*.py")) + sorted(PACKAGE.glob("*.toml")):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


@dataclass(frozen=True)
class Tier:
    """A picture tolerance: bad pixels have |dR|+|dG|+|dB| > threshold."""

    name: str
    against: str  # "baseline" (solution 1's picture) or "starter" (the lab's starter's)
    threshold: int
    max_bad_fraction: float


@dataclass(frozen=True)
class Milestone:
    """A part of a lab graded on its own: a Criterion suite of tests/labN and its points."""

    suite: str
    title: str
    points: float


@dataclass(frozen=True)
class LabRules:
    """What lab N is graded on."""

    lab: int
    lesson: str
    tiers: tuple[Tier, ...]
    points: dict[str, float]
    speed_target: float | None
    work_metric: str | None
    work_target_ratio: float | None
    ymm_min: int
    intrinsics: bool
    milestones: tuple[Milestone, ...] = ()
    removes: tuple[str, ...] = ()  # starter files the lesson deletes: never filled in
    clock: str | None = None  # the lab's own timing clock ("wall" for a threaded lab)
    threads: int = 0  # threads allowed in its renders (0: none), and the cores a timing gets

    @property
    def timing_cores(self) -> int:
        """How many dedicated cores a timing phase of this lab holds."""
        return max(1, self.threads)

    def milestone_list(self) -> list[tuple[str, str, float]]:
        return [(m.suite, m.title, m.points) for m in self.milestones]

    @property
    def max_score(self) -> float:
        return sum(self.points.values())


@dataclass(frozen=True)
class Timing:
    clock: str
    warmup: int
    rounds: int
    max_spread: float
    reruns: int


@dataclass(frozen=True)
class Limits:
    build_s: float
    test_s: float
    run_s: float
    memory_mib: int
    file_mib: int
    processes: int
    threads: int = 16  # RLIMIT_NPROC of a threaded lab's renders: its threads, never a process


@dataclass(frozen=True)
class Rules:
    """The tolerance file, parsed, with its identity (path, version, SHA-256)."""

    path: Path
    version: str
    sha256: str
    speed_floor: float
    reference_fraction: float
    work_fraction: float
    work_slack: float
    timing: Timing
    limits: Limits
    size: tuple[int, int]
    count_size: tuple[int, int]
    public: tuple[str, ...]
    timing_scenes: tuple[str, ...]
    labs: dict[int, LabRules] = field(default_factory=dict)
    tiers: dict[str, Tier] = field(default_factory=dict)  # [picture.NAME], by name

    def lab(self, number: int) -> LabRules:
        if number not in self.labs:
            raise ValueError(f"{self.path.name} has no [labs.{number}]")
        return self.labs[number]


def _pair(value: Any, what: str) -> tuple[int, int]:
    if not (isinstance(value, list) and len(value) == 2 and all(
            isinstance(v, int) and v > 0 for v in value)):
        raise ValueError(f"{what}: expected [width, height], got {value!r}")
    return int(value[0]), int(value[1])


def load_rules(path: Path = TOLERANCES) -> Rules:
    """Parse the tolerance file; raises ValueError on a missing or malformed value."""
    data = tomllib.loads(path.read_text())
    try:
        tiers = {name: Tier(name, str(t["against"]), int(t["threshold"]),
                            float(t["max_bad_fraction"]))
                 for name, t in data["picture"].items()}
        points = {k: float(v) for k, v in data["points"].items()}
        labs: dict[int, LabRules] = {}
        for key, lab in data["labs"].items():
            number = int(key)
            tier = str(lab.get("tier", "standard"))
            chosen = (tiers["standard"],) if tier == "standard" else (
                tiers["standard"], tiers[tier])
            metric = lab.get("work_metric")
            if metric is not None and metric not in WORK_METRICS:
                raise ValueError(f"[labs.{key}] work_metric {metric!r} is unknown")
            milestones = tuple(Milestone(str(m["suite"]), str(m.get("title", m["suite"])),
                                         float(m["points"]))
                               for m in lab.get("milestones", []))
            lab_points = {**points, **{k: float(v) for k, v in lab.get("points", {}).items()}}
            if milestones:
                total = sum(m.points for m in milestones)
                if abs(lab_points.get("milestones", total) - total) > 1e-9:
                    raise ValueError(f"[labs.{key}] points.milestones is "
                                     f"{lab_points['milestones']:g}, its milestones add up to "
                                     f"{total:g}")
                lab_points["milestones"] = total
            clock = lab.get("clock")
            if clock is not None and clock not in CLOCKS:
                raise ValueError(f"[labs.{key}] clock {clock!r} is not one of {CLOCKS}")
            threads = lab.get("threads", 0)
            if not isinstance(threads, int) or isinstance(threads, bool) or threads < 0:
                raise ValueError(f"[labs.{key}] threads: expected a count, got {threads!r}")
            labs[number] = LabRules(
                lab=number, lesson=str(lab.get("lesson", "")), tiers=chosen,
                points=lab_points, speed_target=lab.get("speed_target"), work_metric=metric,
                work_target_ratio=lab.get("work_target_ratio"),
                ymm_min=int(lab.get("ymm_min", 32)), intrinsics=bool(lab.get("intrinsics")),
                milestones=milestones, removes=tuple(str(f) for f in lab.get("removes", [])),
                clock=clock, threads=threads)
        timing = data["timing"]
        limits = data["limits"]
        scenes = data["scenes"]
        speed = data["speed"]
        return Rules(
            path=path, version=str(data["version"]), sha256=sha256_file(path),
            speed_floor=float(speed["floor"]),
            reference_fraction=float(speed["reference_fraction"]),
            work_fraction=float(speed["work_fraction"]), work_slack=float(speed["work_slack"]),
            timing=Timing(str(timing["clock"]), int(timing["warmup"]), int(timing["rounds"]),
                          float(timing["max_spread"]), int(timing["reruns"])),
            limits=Limits(float(limits["build_s"]), float(limits["test_s"]),
                          float(limits["run_s"]), int(limits["memory_mib"]),
                          int(limits["file_mib"]), int(limits["processes"]),
                          int(limits.get("threads", 16))),
            size=_pair(scenes["size"], "scenes.size"),
            count_size=_pair(scenes["count_size"], "scenes.count_size"),
            public=tuple(scenes["public"]), timing_scenes=tuple(scenes["timing"]), labs=labs,
            tiers=tiers)
    except KeyError as error:
        raise ValueError(f"{path}: missing {error}") from None


@dataclass(frozen=True)
class Layout:
    """The folders of a checkout: the instructor's repository or a student handout."""

    root: Path

    @staticmethod
    def find(start: Path | None = None) -> Layout:
        """The checkout holding this grader (or `start`): the folder with the Makefile."""
        here = (start or PACKAGE.parent).resolve()
        for folder in (here, *here.parents):
            if (folder / "Makefile").is_file() and (folder / "common").is_dir():
                return Layout(folder)
        raise FileNotFoundError(f"no checkout (Makefile and common/) at or above {here}")

    @property
    def build(self) -> Path:
        return self.root / "build"

    @property
    def cache(self) -> Path:
        """Private folder (0700) of references, trusted builds and hidden scenes."""
        return self.build / "grade" / "cache"

    @property
    def shared(self) -> Path | None:
        path = self.root.parent / "shared"
        return path if path.is_dir() else None

    @property
    def handout_refs(self) -> Path:
        return self.root / "grader" / "refs"

    def paper_dir(self) -> Path | None:
        """The paper's scenes: ../shared/paper-scenes, or scenes/paper in a handout."""
        if self.shared is not None and (self.shared / "paper-scenes").is_dir():
            return self.shared / "paper-scenes"
        local = self.root / "scenes" / "paper"
        return local if local.is_dir() else None

    def published_refs(self) -> Path | None:
        paper = self.paper_dir()
        path = paper / "reference" if paper is not None else None
        return path if path is not None and path.is_dir() else None

    def student_dir(self, lab: int) -> Path:
        return self.root / "labs" / f"lab{lab}"

    def starter_dir(self, lab: int) -> Path | None:
        """The lab's pristine starting point.

        A handout's pristine copy (grader/starter/labN), else labs/labN, else stage N-1's
        solution, which labs/labN is by definition (plus comments).
        """
        for path in (self.root / "grader" / "starter" / f"lab{lab}",
                     self.root / "labs" / f"lab{lab}",
                     self.root / "solutions" / f"lab{lab - 1}"):
            if path.is_dir() and any(path.glob("*.c")):
                return path
        return None

    def solution_dir(self, lab: int) -> Path | None:
        path = self.root / "solutions" / f"lab{lab}"
        return path if path.is_dir() and any(path.glob("*.c")) else None

    def baseline_dir(self) -> Path | None:
        return self.solution_dir(1)

    def last_lab(self) -> int | None:
        """The lab named last in `make labN` (build/last-lab, which the Makefile writes
        even when the lab was up to date), else the one whose render is newest."""
        recorded = self.build / "last-lab"
        try:
            text = recorded.read_text().strip()
            if text.isdigit() and (self.build / f"lab{text}" / "render").exists():
                return int(text)
        except OSError:
            pass
        best: tuple[float, int] | None = None
        for render in self.build.glob("lab*/render"):
            match = re.fullmatch(r"lab(\d+)", render.parent.name)
            if match:
                stamp = (render.stat().st_mtime, int(match.group(1)))
                best = stamp if best is None or stamp > best else best
        return best[1] if best else None


def common_names(layout: Layout) -> set[str]:
    """Names of the files of common/: a submission file with one of them is ignored."""
    return {p.name for p in (layout.root / "common").iterdir() if p.is_file()}
