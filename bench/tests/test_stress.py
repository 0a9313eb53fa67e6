"""The numerical stress suite (scenes/stress/, cases in bench/stress_cases.py).

Every case is rendered by every stage that exists. Each render must finish (a wall-clock
limit, and at most pixels * MAX_STEPS primary steps), hold no NaN or Inf (the PFM and the
JSON's `nonfinite`), give the same bytes twice, and stay within the image tolerance of the
high-accuracy reference (stage 2, double precision, analytic normals, MAX_STEPS=100000),
unless the case says why it cannot. The scale and offset families (every committed and
paper scene scaled by 1e-3 ... 1e3 and moved by 1e3 and 1e4 along each axis) are held to
the tight tier, except where float is known not to be enough (PRECISION_LIMITS, each with
its reason and a bound). Known renderer bugs are listed in KNOWN_BUGS: the check they
break is reported as an expected failure, with the bug, until the renderer is fixed.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from bench import common
from bench import stress_cases as sc
from grader import compare, imageio

STAGES = common.parse_stages_arg(os.environ.get("BENCH_STAGES"))
MAX_STEPS = int(common.params_defaults().get("MAX_STEPS", 1024))
TIMEOUT = float(os.environ.get("STRESS_TIMEOUT", "120"))  # seconds, one render
HEAVY_TIMEOUT = 600.0
TIMING_KEYS = ("seconds", "cycles", "wall", "cpu_seconds")


def check(ok: bool, message: str, case: sc.Case, stage: int, what: str) -> None:
    """assert ok, unless a known bug of this stage explains the failure (then xfail)."""
    if ok:
        return
    bug = sc.known_bug(case.name, stage, what)
    if bug:
        pytest.xfail(f"{case.name}, stage {stage}: {bug}")
    raise AssertionError(f"{case.name}, stage {stage}: {message}")


# ----------------------------------------------------------------------------- fixtures

@pytest.fixture(scope="session")
def binaries(request):
    """Each stage's build for a case (sc.case_build): its default, or with the model's
    world-unit constants scaled for a scaled family member. The first call makes every
    build the session's cases need, two at a time."""
    cache: dict[tuple[int, float], Path] = {}
    wanted = set()
    for item in request.session.items:
        params = getattr(getattr(item, "callspec", None), "params", {})
        if isinstance(params.get("case"), sc.Case) and "stage" in params and not any(
                m.name == "skip" for m in item.iter_markers()):
            wanted.add((params["stage"], params["case"].units))
    builds = [sc.case_build(s, u) for s, u in sorted(wanted)]
    builds += [sc.reference_build(u) for u in sorted({u for _, u in wanted})]

    def make(b: common.Build) -> None:
        try:
            common.build(b)
        except common.BuildError:
            pass  # get() reports it, as a skip, where the build is needed

    common.parallel_map(make, builds, common.default_jobs())

    def get(stage: int, units: float = 1.0) -> Path:
        if (stage, units) not in cache:
            try:
                cache[(stage, units)] = common.build(sc.case_build(stage, units))
            except common.BuildError as error:
                pytest.skip(str(error))
        return cache[(stage, units)]
    return get


@pytest.fixture(scope="session")
def workdir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("stress")


def scene_of(case: sc.Case, workdir: Path) -> Path:
    """The case's scene file: committed, or derived into the session's folder."""
    return sc.case_scene_path(case, workdir / "scenes")


@pytest.fixture(scope="session")
def reference(workdir):
    """The high-accuracy reference's PFM of a case (rendered once per session)."""
    binaries: dict[float, Path] = {}
    cache: dict[str, Path] = {}

    def get(case: sc.Case) -> Path:
        if case.units not in binaries:
            binaries[case.units] = common.build(sc.reference_build(case.units))
        if case.name not in cache:
            out = workdir / "ref" / f"{case.name}.pfm"
            common.render(binaries[case.units], scene_of(case, workdir), *case.size,
                          out=out, timeout=HEAVY_TIMEOUT)
            cache[case.name] = out
        return cache[case.name]
    return get


def render_case(binary: Path, case: sc.Case, out: Path, scene: Path,
                aov: str | None = None) -> dict:
    timeout = HEAVY_TIMEOUT if case.heavy else TIMEOUT
    return common.render(binary, scene, *case.size, out=out, aov=aov, timeout=timeout)


def case_params():
    out = []
    for case in sc.CASES + sc.FAMILY_CASES:
        marks = [pytest.mark.heavy] if case.heavy else []
        for stage in STAGES:
            out.append(pytest.param(case, stage, id=f"{case.name}-stage{stage}", marks=marks))
    return out


def rule(ref: np.ndarray, img: np.ndarray) -> dict:
    return compare.compare(ref, img, with_flip=False)


# ----------------------------------------------------------------------------- tests

def test_committed_files_match_the_generator():
    """scenes/stress/ is exactly what bench/stress_cases.py writes (regenerate with
    `python -m bench.stress_cases`)."""
    files = sc.expected_files()
    for path, text in files.items():
        assert path.exists(), f"{path} is missing: run python -m bench.stress_cases"
        assert path.read_text(encoding="ascii") == text, (
            f"{path} differs from the generator: run python -m bench.stress_cases")
    names = {p.name for p in sc.STRESS_DIR.glob("*.json")}
    expected = {p.name for p in files if p.suffix == ".json"}
    assert names == expected, f"stray or missing scene files: {names ^ expected}"


@pytest.mark.parametrize("case,stage", case_params())
def test_case(case: sc.Case, stage: int, binaries, reference, workdir):
    binary = binaries(stage, case.units)
    folder = workdir / f"s{stage}"
    scene = scene_of(case, workdir)
    w, h = case.size
    first = render_case(binary, case, folder / f"{case.name}.pfm", scene)
    second = render_case(binary, case, folder / f"{case.name}.again.pfm", scene)

    # finishes within bounded steps (the wall-clock limit is render()'s timeout)
    assert first["primary_steps"] <= w * h * MAX_STEPS, (
        f"{case.name}, stage {stage}: {first['primary_steps']} primary steps for {w}x{h} "
        f"pixels exceeds pixels * MAX_STEPS = {w * h * MAX_STEPS}")
    # deterministic: the same bytes and the same JSON line (less the timings)
    assert (folder / f"{case.name}.pfm").read_bytes() == \
        (folder / f"{case.name}.again.pfm").read_bytes(), \
        f"{case.name}, stage {stage}: two renders differ"
    strip = lambda j: {k: v for k, v in j.items() if k not in TIMING_KEYS}  # noqa: E731
    assert strip(first) == strip(second), f"{case.name}, stage {stage}: JSON lines differ"

    img = imageio.read_pfm(folder / f"{case.name}.pfm")
    bad = compare.nonfinite_count(img)
    check(first["nonfinite"] == 0 and bad == 0,
          f"{first['nonfinite']} non-finite pixels (JSON), {bad} in the PFM", case, stage,
          "finite")

    if case.no_reference is None:
        ref = imageio.read_pfm(reference(case))
        result = rule(ref, img)
        limit, why = sc.reference_limit(case, stage)
        pct = 100 * result["bad_fraction"]
        check(pct <= limit, f"{pct:.3f}% of pixels over tolerance against the reference "
              f"(allowed {limit:g}%{'; ' + why if why else ''}); first at "
              f"{result['first_bad']}", case, stage, "reference")

    twin = case.extra.get("equivalent_to")
    if twin:
        other = next(c for c in sc.CASES if c.name == twin)
        render_case(binary, other, folder / f"{twin}.twin.pfm", scene_of(other, workdir))
        result = rule(imageio.read_pfm(folder / f"{twin}.twin.pfm"), img)
        check(result["passed"],
              f"differs from its twin {twin}: {result['reason']}", case, stage, "equivalent")


TIE_CASES = [c for c in sc.CASES if "tie_groups" in c.extra]


@pytest.mark.parametrize("case", TIE_CASES, ids=[c.name for c in TIE_CASES])
@pytest.mark.parametrize("stage", STAGES, ids=[f"stage{s}" for s in STAGES])
def test_ties_do_not_depend_on_object_order(case: sc.Case, stage: int, binaries, workdir):
    """The scene and its reverse: same picture, ids consistent with 'ties go to the lower
    index' (see scenes/stress/README.md for what consistent means)."""
    binary = binaries(stage)
    folder = workdir / f"s{stage}" / "ties"
    folder.mkdir(parents=True, exist_ok=True)
    scene = json.loads(sc.case_scene_path(case).read_text(encoding="ascii"))
    rev_path = folder / f"{case.name}.reversed.json"
    rev_path.write_text(sc.scene_text(sc.reversed_scene(scene)), encoding="ascii")
    n = len(scene["objects"])
    outs = {}
    for tag, path in (("fwd", sc.case_scene_path(case)), ("rev", rev_path)):
        render_case(binary, case, folder / f"{case.name}.{tag}.ppm", path)
        render_case(binary, case, folder / f"{case.name}.{tag}.id.pfm", path, aov="id")
        outs[tag] = (imageio.read_ppm(folder / f"{case.name}.{tag}.ppm"),
                     imageio.read_pfm(folder / f"{case.name}.{tag}.id.pfm")[:, :, 0])
    result = rule(outs["fwd"][0], outs["rev"][0])
    assert result["passed"], f"stage {stage}: the reversed scene looks different: " \
                             f"{result['reason']}"
    fwd = outs["fwd"][1].astype(np.int64)
    rev = np.where(outs["rev"][1] >= 0, n - 1 - outs["rev"][1], -1).astype(np.int64)
    groups = case.extra["tie_groups"]
    member = {i: tuple(g) for kind in groups.values() for g in kind for i in g}
    differ = fwd != rev
    explained = np.zeros(fwd.shape, dtype=bool)
    for g in {tuple(g) for kind in groups.values() for g in kind}:
        explained |= differ & (fwd == min(g)) & (rev == max(g))
    wrong = differ & ~explained
    in_group = np.isin(fwd, list(member)) | np.isin(rev, list(member))
    bad_in_group = np.count_nonzero(wrong & in_group)
    check(bad_in_group == 0,
          f"on {bad_in_group} pixels the two orders disagree on a tie in a way 'ties go to "
          f"the lower index' does not explain (e.g. forward "
          f"{fwd[wrong & in_group][:5].tolist()}, reversed {rev[wrong & in_group][:5].tolist()})",
          case, stage, "ties")
    for g in groups.get("duplicate", []):
        shown = set(np.unique(fwd).tolist()) & set(g[1:])
        check(not shown, f"duplicate {sorted(shown)} of {g[0]} wins a tie", case, stage, "ties")
    pct = 100 * np.count_nonzero(wrong & ~in_group) / fwd.size
    assert pct <= 1.0, (f"stage {stage}: the reversed scene names another object on "
                        f"{pct:.2f}% of the pixels outside the tie groups")


@pytest.mark.parametrize("stage", STAGES, ids=[f"stage{s}" for s in STAGES])
def test_stall_is_bounded_by_the_step_cap(stage: int, workdir):
    """An absolute threshold of 1e-9 is below a float's spacing at t ~ 10: t + d == t, the
    march stalls, and only MAX_STEPS ends it. The render must still finish, bounded."""
    try:
        binary = common.build(common.Build(stage, common.BENCH_BUILD / "stall",
                                           extra_cflags="-DHIT_ABSOLUTE -DHIT_EPS=1e-9"))
    except common.BuildError as error:
        pytest.skip(str(error))
    case = next(c for c in sc.CASES if c.name == "objects_1")
    w, h = 32, 18
    out = workdir / f"s{stage}" / "stall.steps.pfm"
    r = common.render(binary, sc.case_scene_path(case), w, h, out=out, aov="steps",
                      timeout=TIMEOUT)
    steps = imageio.read_pfm(out)[:, :, 0]
    assert r["primary_steps"] <= w * h * MAX_STEPS
    assert steps.max() <= MAX_STEPS
    assert steps.max() == MAX_STEPS, "no ray stalled: the case no longer probes the stall"
    assert r["nonfinite"] == 0


def _cc_available(cc: str) -> bool:
    return shutil.which(cc) is not None


@pytest.mark.parametrize("stage", STAGES, ids=[f"stage{s}" for s in STAGES])
def test_nan_checks_survive_fast_math(stage: int, tmp_path):
    """bench/c/nan_check.c, built with -Ofast against this stage's vec.h: NaN and Inf are
    still seen by real_is_finite, v3_is_finite, image_to_byte and the driver's count."""
    cc = os.environ.get("CC", "cc")
    if not _cc_available(cc):
        pytest.skip(f"no C compiler {cc}")
    exe = tmp_path / "nan_check"
    cmd = common.nan_check_command(cc, "-Ofast", stage, exe)
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    proc = subprocess.run([str(exe)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
