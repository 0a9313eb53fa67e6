"""Shared helpers of the benchmark tools: stages, builds, renders, metrics, tables.

Everything here is table-driven over the stages that exist: the Makefile's STAGES list,
filtered to the folders solutions/labN that are present. A new stage appears in every tool
as soon as its folder lands.
"""

from __future__ import annotations

import json
import math
import os
import re
import shlex
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # so that `python bench/x.py` finds the grader too
    sys.path.insert(0, str(ROOT))

BENCH_BUILD = ROOT / "build" / "bench"
SCENES_DIR = ROOT / "scenes"
GENERATED_SCENES = ROOT / "build" / "scenes"
PAPER_SCENES = ROOT.parent / "shared" / "paper-scenes"

# Peaks in flops per core cycle. Stages 1-5 run no fused multiply-add (no -mfma, and
# -std=c11 turns contraction off): two ports, an addition or a multiplication each per
# cycle. Stage 6's vector code fuses: two FMA ports, eight float lanes, two flops each.
SCALAR_PEAK = 2.0
AVX2_PEAK = 32.0
FLOP_KINDS = ("add", "mul", "fma", "div", "sqrt", "cmp", "other", "pow", "tan", "exp")
FLOP_WEIGHT = {"fma": 2, "pow": 30, "tan": 30, "exp": 30}  # the paper's weighting
FULL_SIZE = (480, 270)  # the benchmark's image: a quarter of the paper's 960x540 (README)
QUICK_SIZE = (240, 135)  # QUICK=1


# ----------------------------------------------------------------------------- stages

def makefile_stages(makefile: Path = ROOT / "Makefile") -> list[int]:
    """The stage numbers of the Makefile's `STAGES := ...` line."""
    text = makefile.read_text(encoding="utf-8")
    match = re.search(r"^STAGES\s*:?=\s*(.*)$", text, re.MULTILINE)
    if not match:
        raise RuntimeError(f"{makefile}: no STAGES line")
    return [int(tok) for tok in match.group(1).split()]


def existing_stages(requested: Iterable[int | str] | None = None) -> list[int]:
    """The stages to run: `requested` (or the Makefile's list) that have solutions/labN."""
    wanted = [int(s) for s in requested] if requested else makefile_stages()
    return [n for n in wanted if (ROOT / "solutions" / f"lab{n}").is_dir()]


def parse_stages_arg(text: str | None) -> list[int]:
    """'1 2 3' or '1,2,3' (from make's BENCH_STAGES) -> the existing ones among them."""
    if not text or not text.strip():
        return existing_stages()
    return existing_stages(tok for tok in re.split(r"[\s,]+", text.strip()) if tok)


def stage_cflags(stage: int, makefile: Path = ROOT / "Makefile") -> list[str]:
    """The flags the Makefile adds for one stage (STAGE_CFLAGS_N, e.g. -mavx2 -mfma)."""
    text = makefile.read_text(encoding="utf-8")
    match = re.search(rf"^STAGE_CFLAGS_{stage}\s*:?=\s*(.*)$", text, re.MULTILINE)
    return match.group(1).split() if match else []


def runs_here(stage: int, makefile: Path = ROOT / "Makefile") -> bool:
    """Whether this CPU runs stage N's build: one built with -mavx2 needs AVX2 (the
    Makefile builds no such stage elsewhere, and says so)."""
    from grader import build
    return "-mavx2" not in stage_cflags(stage, makefile) or build.cpu_has("avx2")


def threaded_stage(stage: int, makefile: Path = ROOT / "Makefile") -> bool:
    """Whether stage N's lesson is threads (its build adds -fopenmp): timed on one core it
    shows nothing of its lesson."""
    return "-fopenmp" in stage_cflags(stage, makefile)


def lesson_names(tolerances: Path = ROOT / "grader" / "tolerances.toml") -> dict[int, str]:
    """{N: lab N's lesson} from the grader's rules ([labs.N] lesson), the one place a
    stage is named."""
    import tomllib
    labs = tomllib.loads(tolerances.read_text(encoding="utf-8")).get("labs", {})
    return {int(n): lab["lesson"] for n, lab in labs.items() if "lesson" in lab}


def stage_sources(stage: int) -> list[Path]:
    folder = ROOT / "solutions" / f"lab{stage}"
    return sorted(folder.glob("*.[ch]")) + sorted((ROOT / "common").glob("*.[ch]"))


def stage_uses_macro(stage: int, macro: str) -> bool:
    """True when the macro name appears in the stage's sources or common/ (a knob exists)."""
    pattern = re.compile(rf"\b{re.escape(macro)}\b")
    return any(pattern.search(p.read_text(encoding="utf-8", errors="replace"))
               for p in stage_sources(stage))


def params_defaults(path: Path = ROOT / "common" / "params.h") -> dict[str, float]:
    """The numeric #define defaults of common/params.h: {'HIT_EPS': 0.001, ...}."""
    values: dict[str, float] = {}
    for match in re.finditer(r"^#define\s+([A-Z_][A-Z0-9_]*)\s+\(?([-+0-9.eE]+)f?\)?",
                             path.read_text(encoding="utf-8"), re.MULTILINE):
        try:
            values[match.group(1)] = float(match.group(2))
        except ValueError:
            pass
    return values


def footprint_eps(k: float, fov_deg: float, height: int) -> float:
    """Relative HIT_EPS whose threshold is k pixel footprints: k * 2 tan(fov/2) / height.

    A pixel at distance t covers 2 t tan(fov/2) / height world units, and the relative hit
    rule's threshold is HIT_EPS * t, so the two grow alike.
    """
    return k * 2.0 * math.tan(math.radians(fov_deg) / 2.0) / height


def scene_fov(scene: Path) -> float:
    return float(json.loads(Path(scene).read_text(encoding="utf-8"))["camera"]["fov"])


# ----------------------------------------------------------------------------- builds

class BuildError(RuntimeError):
    """A stage that does not build (missing, or it needs a CPU feature this one lacks)."""


@dataclass(frozen=True)
class Build:
    """One build of one stage: its make variables and where its binary lands."""

    stage: int
    root: Path  # the BUILD root
    extra_cflags: str = ""
    count: bool = False
    precision: str | None = None  # None (float) or "double"
    cc: str | None = None
    opt: str | None = None

    @property
    def binary(self) -> Path:
        variant = ("-count" if self.count else "") + (
            "-double" if self.precision == "double" else "")
        return self.root / f"solution{self.stage}{variant}" / "render"

    def make_args(self) -> list[str]:
        args = [f"solution{self.stage}", f"BUILD={self.root}"]
        if self.extra_cflags:
            args.append(f"EXTRA_CFLAGS={self.extra_cflags}")
        if self.count:
            args.append("COUNT=1")
        if self.precision:
            args.append(f"PRECISION={self.precision}")
        if self.cc:
            args.append(f"CC={self.cc}")
        if self.opt:
            args.append(f"OPT={self.opt}")
        return args


_locks_lock = threading.Lock()
_build_locks: dict[Path, threading.Lock] = {}


def _build_lock(b: Build) -> threading.Lock:
    """One lock per build folder: builds into different folders may run at once (each make
    writes only under its own BUILD root), two of the same folder never do."""
    with _locks_lock:
        return _build_locks.setdefault(b.binary.parent, threading.Lock())


def source_fingerprint(b: Build) -> str:
    """A hash of every file a build reads and of its make variables.

    make compares file times only, so a header that moved or vanished leaves an old binary
    in place; the fingerprint catches that, and build() then rebuilds from scratch.
    """
    import hashlib
    digest = hashlib.sha256(" ".join(b.make_args()).encode())
    for path in [ROOT / "Makefile", *stage_sources(b.stage)]:
        digest.update(str(path.relative_to(ROOT)).encode() + b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()


def build(b: Build, quiet: bool = True) -> Path:
    """Run make for one build (up to date builds cost nothing); return the binary."""
    cmd = ["make", "--no-print-directory", "-C", str(ROOT), *b.make_args()]
    env = dict(os.environ)
    env.pop("MAKEFLAGS", None)  # a make -j above us must not leak its jobserver here
    env.pop("MFLAGS", None)
    stamp = b.binary.parent / "bench-fingerprint.txt"
    with _build_lock(b):
        fingerprint = source_fingerprint(b)
        if b.binary.exists() and (not stamp.exists() or
                                  stamp.read_text(encoding="ascii") != fingerprint):
            b.binary.unlink()  # sources changed in a way make may not see
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
        if proc.returncode == 0 and b.binary.exists():
            stamp.write_text(fingerprint, encoding="ascii")
    if proc.returncode != 0 or not b.binary.exists():
        tail = (proc.stdout + proc.stderr).strip().splitlines()[-5:]
        raise BuildError(f"stage {b.stage} does not build ({' '.join(b.make_args())}): "
                         + " | ".join(tail))
    if not quiet:
        print(f"built {b.binary.relative_to(ROOT)}")
    return b.binary


def stage_build_root(name: str = "stages") -> Path:
    return BENCH_BUILD / name


def reference_build(kind: str = "model", root: Path | None = None) -> Build:
    """The high-accuracy reference builds (double precision, generous step cap).

    model: stage 1 with the rendering model's own HIT_EPS, without float rounding or the
        step cap; what a stage's picture should be. converged: HIT_EPS 1e-6 and
        NORMAL_DELTA 1e-6 as well, the limit the hit threshold tends to; the error study
        measures against it. analytic: stage 2 like model, so with analytic normals
        instead of central differences; the stress suite measures against it.
    """
    base = root or BENCH_BUILD / "ref"
    if kind == "model":
        return Build(1, base / "model", extra_cflags="-DMAX_STEPS=100000", precision="double")
    if kind == "converged":
        return Build(1, base / "converged", precision="double",
                     extra_cflags="-DHIT_EPS=1e-6 -DMAX_STEPS=100000 -DNORMAL_DELTA=1e-6")
    if kind == "analytic":
        return Build(2, base / "analytic", extra_cflags="-DMAX_STEPS=100000",
                     precision="double")
    raise ValueError(kind)


def with_cflags(b: Build, extra: str, tag: str) -> Build:
    """The same build with more compiler flags, in a build root of its own (root/tag)."""
    if not extra:
        return b
    return replace(b, root=b.root / tag, extra_cflags=f"{b.extra_cflags} {extra}".strip())


def nan_check_command(cc: str, opt: str, stage: int, exe: Path) -> list[str]:
    """The compile line of bench/c/nan_check.c for one compiler, level and stage."""
    folder = ROOT / "solutions" / f"lab{stage}"
    sources = [ROOT / "bench" / "c" / "nan_check.c", ROOT / "common" / "image.c"]
    sources += sorted(folder.glob("vec*.c"))
    flags = stage_cflags(stage)
    return [cc, "-std=c11", "-D_POSIX_C_SOURCE=200809L", *opt.split(), *flags,
            f"-I{ROOT / 'common'}", f"-I{folder}", "-o", str(exe), *map(str, sources), "-lm"]


# ----------------------------------------------------------------------------- renders

class RenderError(RuntimeError):
    pass


def bench_cpu() -> str | None:
    """The core timed runs are pinned to (BENCH_CPU, default 0; 'none' to not pin)."""
    cpu = os.environ.get("BENCH_CPU", "0")
    return None if cpu.lower() in ("", "none") else cpu


def render(binary: Path, scene: Path, width: int, height: int, out: Path | None = None,
           aov: str | None = None, pin: bool = False, timeout: float | None = None
           ) -> dict[str, Any]:
    """Run the renderer once; return its JSON line plus `wall` (seconds, whole process)."""
    cmd = [str(binary), str(scene), "-W", str(width), "-H", str(height)]
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        cmd += ["-o", str(out)]
    if aov:
        cmd += ["--aov", aov]
    cpu = bench_cpu() if pin else None
    if cpu is not None:
        cmd = ["taskset", "-c", cpu, *cmd]
    import resource
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise RenderError(f"timed out after {timeout} s: {shlex.join(cmd)}") from None
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RenderError(f"exit {proc.returncode}: {shlex.join(cmd)}: {stderr.strip()}")
    lines = [ln for ln in stdout.splitlines() if ln.startswith("{")]
    if len(lines) != 1:
        raise RenderError(f"expected one JSON line from {shlex.join(cmd)}, got {stdout!r}")
    result = json.loads(lines[0])
    result["wall"] = wall
    # user + system CPU seconds of the whole process (scene loading included). On a busy
    # machine the render's wall time includes the time other processes had the core, its
    # CPU time does not. Exact only when no other child ends meanwhile: timed runs are
    # serial, so theirs is.
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    result["cpu_seconds"] = (after.ru_utime - before.ru_utime) + (after.ru_stime -
                                                                   before.ru_stime)
    return result


def parallel_map(fn: Callable[[Any], Any], items: Sequence[Any], jobs: int) -> list[Any]:
    """Map over items with `jobs` threads (for untimed work only: references, counts)."""
    if jobs <= 1 or len(items) <= 1:
        return [fn(item) for item in items]
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(fn, items))


def default_jobs() -> int:
    return max(1, min(os.cpu_count() or 1, int(os.environ.get("BENCH_JOBS", "2"))))


def progress(**kwargs):
    """A rich progress display: description, bar, done of total, time elapsed."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn
    from rich.progress import TimeElapsedColumn
    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TimeElapsedColumn(), **kwargs)


@dataclass
class Timing:
    """Repeated timed runs of one render: the minimum and the spread."""

    seconds: list[float] = field(default_factory=list)
    cycles: list[int] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    last: dict[str, Any] = field(default_factory=dict)

    def add(self, result: dict[str, Any]) -> None:
        """One more run: the JSON line of render()."""
        self.seconds.append(result["seconds"])
        self.cycles.append(result["cycles"])
        self.cpu.append(result["cpu_seconds"])

    @property
    def best_cpu(self) -> float:
        return min(self.cpu) if self.cpu else float("nan")

    @property
    def contention(self) -> float:
        """Wall time over CPU time of the fastest runs: about 1 on an idle core."""
        return self.best / self.best_cpu if self.cpu and self.best_cpu > 0 else 1.0

    @property
    def best(self) -> float:
        return min(self.seconds)

    @property
    def best_cycles(self) -> int:
        return self.cycles[self.seconds.index(self.best)]

    @property
    def spread_pct(self) -> float:
        """(max - min) / min in percent: how noisy the repeats were."""
        return 100.0 * (max(self.seconds) - self.best) / self.best if self.best > 0 else 0.0


def repeats_for(first_seconds: float, quick: bool) -> int:
    """How many runs a measurement gets, given how long the first one took."""
    if quick:
        return 2 if first_seconds < 10 else 1
    if first_seconds < 2:
        return 5
    if first_seconds < 15:
        return 3
    return 2


def timed(binary: Path, scene: Path, width: int, height: int, quick: bool,
          out: Path | None = None, repeats: int | None = None,
          timeout: float | None = None) -> Timing:
    """Time a render pinned to one core; the first run also writes `out`."""
    first = render(binary, scene, width, height, out=out, pin=True, timeout=timeout)
    timing = Timing(last=first)
    timing.add(first)
    n = repeats if repeats is not None else repeats_for(first["seconds"], quick)
    for _ in range(n - 1):
        timing.add(render(binary, scene, width, height, pin=True, timeout=timeout))
    return timing


BUSY = 1.15  # wall / CPU time above which a set of runs counts as taken on a busy machine


def time_basis(rows: list[dict[str, Any]]) -> str:
    """'seconds' (the render's wall time) or 'cpu_seconds' when the machine was busy.

    On an idle core the two agree. When other processes share the core, the wall time
    counts their time too; the median of wall / CPU over the rows decides.
    """
    ratios = sorted(r["contention"] for r in rows if r.get("contention"))
    if ratios and ratios[len(ratios) // 2] > BUSY:
        return "cpu_seconds"
    return "seconds"


def apply_time_basis(rows: list[dict[str, Any]]) -> str:
    """Set each row's `time_s` to its wall or CPU seconds (see time_basis); returns which."""
    basis = time_basis(rows)
    for r in rows:
        r["time_s"] = r[basis] if r.get(basis) else r["seconds"]
    return basis


def time_basis_as_seconds(rows: list[dict[str, Any]]) -> str:
    """apply_time_basis, then `seconds` is the chosen time and `wall_seconds` the wall time."""
    basis = apply_time_basis(rows)
    for r in rows:
        r["wall_seconds"], r["seconds"] = r["seconds"], r["time_s"]
    return basis


# ----------------------------------------------------------------------------- flops

def flop_total(counts: dict[str, Any]) -> int:
    """The paper's weighted total of one phase's (or all phases') counts."""
    return int(sum(FLOP_WEIGHT.get(k, 1) * int(counts.get(k, 0)) for k in FLOP_KINDS))


def flops_by_category(flops: dict[str, Any]) -> dict[str, int]:
    """Weighted flops of each kind over all phases (FMA counted twice, as in Figure 4)."""
    return {k: FLOP_WEIGHT.get(k, 1) * int(flops.get(k, 0)) for k in FLOP_KINDS}


# ----------------------------------------------------------------------------- scenes

def ensure_sweep_scenes(names: Iterable[str]) -> dict[str, Path]:
    """Paths of sweep scenes by stem; generates build/scenes/ when one is missing there."""
    names = list(names)
    paths = {n: GENERATED_SCENES / f"{n}.json" for n in names}
    if any(not p.exists() for p in paths.values()):
        subprocess.run([sys.executable, str(SCENES_DIR / "generate.py"), "sweep", "--out-dir",
                        str(GENERATED_SCENES)], check=True, capture_output=True)
    missing = [str(p) for p in paths.values() if not p.exists()]
    if missing:
        raise FileNotFoundError(f"sweep scenes not generated: {missing}")
    return paths


# ----------------------------------------------------------------------------- images

def image_metrics(ref_path: Path, img_path: Path, with_flip: bool = True) -> dict[str, Any]:
    """Pixel rule (percent over tolerance), PSNR and FLIP mean of img against ref."""
    from grader import compare, imageio
    ref = imageio.read_image(ref_path)
    img = imageio.read_image(img_path)
    c = compare.compare(ref, img, with_flip=with_flip)
    return {
        "pixels_over_tol_pct": None if c["bad_fraction"] is None else 100 * c["bad_fraction"],
        "psnr_db": c["psnr"], "flip_mean": c["flip"], "passed": c["passed"],
        "nonfinite_img": c["nonfinite"],
    }


def sig3(x: float) -> str:
    """x to three significant digits, trailing zeros kept (0.519, 2.00, 14.0, 352, 1950): how
    the measured table and the slides print a figure."""
    if x == 0:
        return "0"
    if abs(x) >= 1000:
        return f"{x:.0f}"
    return f"{x:#.3g}".rstrip(".")


def fmt(value: Any, digits: int = 3) -> str:
    """A number for a table: '-' for None, 'inf' for infinity, else `digits` significant."""
    if value is None:
        return "-"
    if isinstance(value, float):
        if math.isinf(value):
            return "inf"
        if math.isnan(value):
            return "nan"
        return f"{value:.{digits}g}"
    return str(value)


def write_csv(path: Path, rows: list[dict[str, Any]], columns: Sequence[str]) -> Path:
    """Rows as CSV with the given columns first and any other keys after them."""
    import csv
    import io
    extra = sorted({k for r in rows for k in r} - set(columns))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=[*columns, *extra], extrasaction="ignore",
                            lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
    path.parent.mkdir(parents=True, exist_ok=True)
    from grader import imageio
    imageio.atomic_write_bytes(path, buf.getvalue().encode("utf-8"))
    return path


def write_json(path: Path, data: Any) -> Path:
    from grader import imageio
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(data, indent=2, default=_json_default, allow_nan=True) + "\n"
    imageio.atomic_write_bytes(path, text.encode("utf-8"))
    return path


def read_json(path: Path) -> Any:
    return json.loads(Path(path).read_text(encoding="utf-8"))


def _json_default(obj: Any) -> Any:
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "item"):
        return obj.item()
    raise TypeError(type(obj).__name__)


def rel(path: Path) -> str:
    """A path relative to the repository root when it is inside it."""
    try:
        return str(Path(path).resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def run_or_replot(parser: Any, argv: list[str] | None, saved: Path, redraws: str,
                  run: Callable[[Any], Any],
                  finish: Callable[[list[dict[str, Any]], dict[str, Any], Any], Any]) -> int:
    """A benchmark's main: run(args), or with --replot only finish(rows, meta, console)
    from `saved`, the JSON ({"rows", "meta"}) the last run wrote."""
    parser.add_argument("--replot", action="store_true",
                        help=f"{redraws} from {rel(saved)}, without running anything")
    args = parser.parse_args(argv)
    if args.replot:
        data = read_json(saved)
        finish(data["rows"], data["meta"], console())
    else:
        run(args)
    return 0


def console():
    """A rich console (colour when on a terminal, plain text in logs)."""
    import shutil

    from rich.console import Console
    width = None if sys.stdout.isatty() else max(shutil.get_terminal_size((160, 40)).columns,
                                                 160)
    return Console(highlight=False, width=width)
