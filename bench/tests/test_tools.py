"""Unit tests of the benchmark tools: no renderer runs, so they take a few seconds."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bench import common, error_study, figures, run_bench, stress_cases
from grader import imageio


def test_makefile_stages_and_existing_stages(tmp_path):
    mk = tmp_path / "Makefile"
    mk.write_text("CC ?= cc\nSTAGES := 1 2 3 4 5 6\nSTAGE_CFLAGS_6 := -mavx2 -mfma\n")
    assert common.makefile_stages(mk) == [1, 2, 3, 4, 5, 6]
    assert common.stage_cflags(6, mk) == ["-mavx2", "-mfma"]
    assert common.stage_cflags(2, mk) == []
    present = common.existing_stages()
    assert present and all((common.ROOT / "solutions" / f"lab{n}").is_dir() for n in present)
    assert common.existing_stages([1, 99]) == [1]
    assert common.parse_stages_arg("1, 99") == [1]
    assert common.parse_stages_arg("") == present


def test_threaded_stages_and_lesson_names(tmp_path):
    mk = tmp_path / "Makefile"
    mk.write_text("STAGE_CFLAGS_6 := -mavx2 -mfma\nSTAGE_CFLAGS_8 := -mavx2 -mfma -fopenmp\n")
    assert common.threaded_stage(8, mk) and not common.threaded_stage(6, mk)
    assert not common.threaded_stage(3, mk)
    rules = tmp_path / "tolerances.toml"
    rules.write_text('[labs.1]\nlesson = "baseline"\n[labs.2]\ntier = "tight"\n')
    assert common.lesson_names(rules) == {1: "baseline"}
    # every stage of this repository is named in the figures and the demo by its lesson
    for n in common.existing_stages():
        assert figures.stage_label(n) == f"{n} {common.lesson_names()[n]}"
    assert all(common.threaded_stage(n) for n, lesson in common.lesson_names().items()
               if lesson == "threads" and n in common.existing_stages())


def test_demo_titles_say_where_a_threaded_stage_ran():
    from bench import demo
    one = [{"stage": 1, "threads": 1}, {"stage": 7, "threads": 1}]
    assert demo.cores(one) == "one core"
    assert demo.cores(one + [{"stage": 8, "threads": 2}]) == "one core (stage 8 on 2 threads)"


def test_params_defaults_reads_the_knobs():
    d = common.params_defaults()
    for knob in ("HIT_EPS", "MAX_STEPS", "NORMAL_DELTA", "SHADOW_K", "MAX_DISTANCE"):
        assert knob in d, knob
    assert d["MAX_STEPS"] >= 1 and 0 < d["HIT_EPS"] < 1


def test_footprint_eps():
    # fov 30, 270 rows: one pixel at distance t spans 2 t tan(15 deg) / 270
    assert common.footprint_eps(1, 30, 270) == pytest.approx(2 * math.tan(math.pi / 12) / 270)
    assert common.footprint_eps(2, 30, 540) == pytest.approx(common.footprint_eps(1, 30, 270))


def test_flop_total_weights_as_the_paper():
    counts = {"add": 1, "mul": 2, "fma": 3, "pow": 1, "tan": 1, "exp": 1}
    assert common.flop_total(counts) == 1 + 2 + 6 + 90
    assert common.flops_by_category(counts)["fma"] == 6


def test_repeats_and_timing_summary():
    assert common.repeats_for(0.1, quick=False) == 5
    assert common.repeats_for(30, quick=False) == 2
    assert common.repeats_for(0.1, quick=True) == 2
    t = common.Timing(seconds=[1.2, 1.0, 1.1], cycles=[12, 10, 11])
    assert t.best == 1.0 and t.best_cycles == 10
    assert t.spread_pct == pytest.approx(20.0)


def test_pareto_front_keeps_the_non_dominated_points():
    pts = [{"e": 1.0, "seconds": 5.0, "n": "a"}, {"e": 2.0, "seconds": 3.0, "n": "b"},
           {"e": 2.5, "seconds": 4.0, "n": "dominated"}, {"e": 5.0, "seconds": 1.0, "n": "c"},
           {"e": 0.5, "seconds": 9.0, "n": "d"}, {"e": None, "seconds": 0.1, "n": "none"}]
    front = error_study.pareto_front(pts, "e")
    assert [p["n"] for p in front] == ["d", "a", "b", "c"]


def _row(**kw):
    base = {"is_default": False, "seconds": 1.0, "pixels_over_tol_pct": 10.0,
            "flip_mean": 0.05, "passes_vs_default": True, "vs_default_pixels_over_tol_pct": 0.5,
            "psnr_db": 30.0}
    return {**base, **kw}


def test_classify_names_what_a_setting_does():
    default = _row(is_default=True)
    assert error_study.classify(default, default) == "the default"
    assert error_study.classify(_row(seconds=0.8), default) == "free speed"
    assert error_study.classify(_row(seconds=0.97), default) == "no effect"
    assert error_study.classify(_row(seconds=0.8, passes_vs_default=False),
                                default) == "speed for visible error"
    assert error_study.classify(_row(seconds=1.5, pixels_over_tol_pct=5.0),
                                default) == "accuracy for time"
    assert error_study.classify(_row(seconds=1.5), default) == "slower, no gain"
    assert error_study.classify(_row(vs_default_pixels_over_tol_pct=0), default) == \
        "no effect (same picture)"


def test_knob_points_cover_every_knob_of_the_issue():
    pts = error_study.knob_points(False, 30, 270)
    families = {k.knob for k in pts}
    assert families >= {"default", "HIT_EPS rel", "HIT_EPS abs", "HIT_EPS pixel", "MAX_STEPS",
                        "normals", "SHADOW_K"}
    assert len({k.label for k in pts}) == len(pts), "labels must be unique (folder names)"
    quick = error_study.knob_points(True, 30, 135)
    assert len(quick) < len(pts)
    # stage 1 has no NORMALS_NUMERIC knob: only the difference-step points apply
    numeric = next(k for k in pts if k.label == "numeric")
    assert error_study.applies(1, numeric) is common.stage_uses_macro(1, "NORMALS_NUMERIC")


def test_aov_errors_on_synthetic_images(tmp_path):
    h, w = 4, 5
    ids = np.full((h, w, 3), 1.0, dtype=np.float32)
    ids[0, 0] = -1
    depth = np.full((h, w, 3), 10.0, dtype=np.float32)
    normal = np.zeros((h, w, 3), dtype=np.float32)
    normal[..., 2] = 1
    ref = {}
    for name, arr in (("id", ids), ("depth", depth), ("normal", normal)):
        ref[name] = imageio.write_pfm(tmp_path / f"ref_{name}.pfm", arr)
    ids2 = ids.copy()
    ids2[0, 1] = -1  # one more miss
    depth2 = depth * 1.01
    normal2 = normal.copy()
    normal2[..., 0] = 1  # 45 degrees off
    got = {}
    for name, arr in (("id", ids2), ("depth", depth2), ("normal", normal2)):
        got[name] = imageio.write_pfm(tmp_path / f"got_{name}.pfm", arr)
    e = error_study.aov_errors(ref, got)
    assert e["hit_mismatch_pct"] == pytest.approx(100 / 20)
    assert e["depth_rel_err_median"] == pytest.approx(0.01, rel=1e-3)
    assert e["normal_err_deg_mean"] == pytest.approx(45, rel=1e-3)


def _fake_rows():
    rows = []
    for stage, speed in ((1, 1.0), (2, 2.0), (3, 3.0)):
        for n in (11, 51, 371):
            rows.append({"stage": stage, "scene": f"mixed_{n - 1}", "objects": n,
                         "width": 96, "height": 54, "seconds": n / 100 / speed,
                         "gflops": n / 10 / speed, "flops_per_cycle": speed,
                         **{f"flops_{k}": n * 1e6 for k in common.FLOP_KINDS}})
        rows.append({"stage": stage, "scene": "spheres_50", "objects": 51, "width": 96,
                     "height": 54, "seconds": 0.5 / speed})
    return rows


def test_figures_are_written(tmp_path):
    rows = _fake_rows()
    run_bench.add_speedups(rows)
    assert rows[-1]["speedup_vs_stage1"] == pytest.approx(3.0)
    for fn in (figures.figure_runtime, figures.figure_flops, figures.figure_flop_categories,
               figures.figure_performance, figures.figure_single_kind):
        out = fn(rows, tmp_path / f"{fn.__name__}.png")
        assert out.stat().st_size > 10_000
        assert imageio.read_png(out).shape[1] >= 1200  # slide-sized
    pts = [{"stage": 1, "knob": "default", "label": "default", "seconds": 1.0,
            "pixels_over_tol_pct": 1.0, "flip_mean": 0.01, "is_default": True},
           {"stage": 1, "knob": "MAX_STEPS", "label": "steps 64", "seconds": 0.5,
            "pixels_over_tol_pct": 4.0, "flip_mean": 0.04, "is_default": False}]
    fronts = {k: error_study.pareto_front(pts, k) for k in ("pixels_over_tol_pct",
                                                             "flip_mean")}
    assert figures.figure_pareto(pts, fronts, tmp_path / "p.png").stat().st_size > 10_000


def test_quick_plan_is_small_and_full_plan_is_the_sweep():
    quick = run_bench.plan(True, None, None)
    full = run_bench.plan(False, None, None)
    assert len(quick) < len(full)
    assert {n for n, _, _ in full} >= {f"mixed_{n}" for n in range(10, 371, 40)}
    assert all((w, h) == run_bench.FULL_SIZE for _, w, h in full)


def test_stress_cases_are_well_formed():
    names = [c.name for c in stress_cases.CASES]
    assert len(names) == len(set(names))
    for c in stress_cases.CASES:
        assert c.size[0] >= 1 and c.size[1] >= 1
        assert stress_cases.case_scene_path(c).parent == stress_cases.STRESS_DIR
        for twin in [c.extra.get("equivalent_to")] if c.extra.get("equivalent_to") else []:
            assert twin in names
    counts = {len(stress_cases.s_count(n)["objects"]) for n in (0, 1, 7, 9, 371)}
    assert counts == {0, 1, 7, 9, 371}
    rev = stress_cases.reversed_scene(stress_cases.s_coincident())
    assert rev["objects"][0] == stress_cases.s_coincident()["objects"][-1]


def test_near_miss_spheres_pass_at_the_planned_distance():
    sc = stress_cases.s_near_miss()
    w, h = 97, 55
    d = np.array(stress_cases.pixel_dir(8, (h - 1) // 2, w, h, 30))
    s = sc["objects"][1]
    c = np.array([s["position"][k] for k in "xyz"])
    miss = np.linalg.norm(c - (c @ d) * d) - s["params"]["radius"]
    assert miss == pytest.approx(0.25 * stress_cases.HIT_EPS * 14.0, rel=0.02)


def test_scene_paths_are_inside_the_repository():
    assert common.rel(common.ROOT / "bench") == "bench"
    assert Path(common.rel(Path("/nonexistent/x"))) == Path("/nonexistent/x")


def test_time_basis_switches_to_cpu_time_on_a_busy_machine():
    idle = [{"seconds": 1.0, "cpu_seconds": 0.99, "contention": 1.01} for _ in range(3)]
    assert common.apply_time_basis(idle) == "seconds"
    assert idle[0]["time_s"] == 1.0
    busy = [{"seconds": 2.0, "cpu_seconds": 1.0, "contention": 2.0} for _ in range(3)]
    assert common.apply_time_basis(busy) == "cpu_seconds"
    assert busy[0]["time_s"] == 1.0
    t = common.Timing(seconds=[2.0, 3.0], cycles=[1, 2], cpu=[1.0, 1.1])
    assert t.contention == pytest.approx(2.0)


def test_matrix_reports_a_missing_baseline_instead_of_crashing(tmp_path, monkeypatch):
    """When gcc -O3 does not build, no other build can be compared: each says so."""
    from bench import matrix

    def build(spec):
        if (spec.cc, spec.opt) == matrix.BASELINE:
            raise common.BuildError("gcc -O3: simulated failure")
        raise AssertionError(f"built {spec.cc} {spec.opt} with no baseline to compare to")

    monkeypatch.setattr(matrix, "OUT", tmp_path)
    monkeypatch.setattr(matrix.shutil, "which", lambda cc: f"/usr/bin/{cc}")
    monkeypatch.setattr(common, "build", build)
    args = matrix.argparse.Namespace(stages="1", compilers="gcc clang")
    assert matrix.run(args) == 1
    rows = (tmp_path / "matrix.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * len(matrix.LEVELS)  # header, then every combination
    assert sum("not compared: gcc -O3 does not build" in r for r in rows) == 2 * len(
        matrix.LEVELS) - 1


def test_run_or_replot_redraws_from_the_saved_run_without_running(tmp_path):
    import argparse

    saved = tmp_path / "results.json"
    saved.write_text('{"rows": [{"stage": 1}], "meta": {"size": "1x1"}}')
    calls = []

    def parser():
        p = argparse.ArgumentParser()
        p.add_argument("--quick", action="store_true")
        return p

    def run(args):
        calls.append(("run", args.quick))

    def finish(rows, meta, con):
        calls.append(("finish", rows, meta))

    assert common.run_or_replot(parser(), ["--replot"], saved, "redraw", run, finish) == 0
    assert calls == [("finish", [{"stage": 1}], {"size": "1x1"})]
    calls.clear()
    assert common.run_or_replot(parser(), ["--quick"], saved, "redraw", run, finish) == 0
    assert calls == [("run", True)]


def test_ladder_times_a_published_build_from_its_own_report(tmp_path, monkeypatch):
    """A published build prints its render time as `Microseconds: N` on stderr."""
    from bench import ladder

    fake = tmp_path / "main"
    fake.write_text("#!/bin/sh\necho \"Width: $3\" >&2\necho 'Microseconds: 1234567' >&2\n")
    fake.chmod(0o755)
    monkeypatch.setenv("BENCH_CPU", "none")
    got = ladder.published_render(fake, "vec4", tmp_path / "scene.json", 8, 4)
    assert got["seconds"] == pytest.approx(1.234567)
    broken = tmp_path / "broken"
    broken.write_text("#!/bin/sh\necho 'no time here' >&2\n")
    broken.chmod(0o755)
    with pytest.raises(common.RenderError, match="Microseconds"):
        ladder.published_render(broken, "vec4", tmp_path / "scene.json", 8, 4)


def test_ladder_rounds_alternate_the_builds(monkeypatch):
    """Each round runs every build that still needs runs once, in turn."""
    from bench import ladder

    calls = []

    def runner(name, seconds):
        def run():
            calls.append(name)
            return {"seconds": seconds, "cycles": 0, "cpu_seconds": seconds}
        return run

    builds = [ladder.Timed("fast", runner("fast", 0.1)), ladder.Timed("slow", runner("slow", 20)),
              ladder.Timed("mid", runner("mid", 3))]
    ladder.time_in_rounds(builds, None, common.console())
    assert calls[:3] == ["fast", "slow", "mid"]  # the first round
    assert calls.count("fast") == 5 and calls.count("mid") == 3 and calls.count("slow") == 2
    assert calls[3:6] == ["fast", "slow", "mid"]  # the second round: all three again


def test_demo_counts_the_fastest_of_a_few_runs(monkeypatch, tmp_path):
    from bench import demo
    calls, times = [], iter([0.9, 0.5, 0.7, 0.6, 0.8, 0.4])

    def render(binary, scene, w, h, out=None, pin=False):
        calls.append((out, pin))
        t = next(times)
        return {"seconds": t, "cpu_seconds": t, "threads": 1, "nonfinite": 0}

    monkeypatch.setattr(common, "render", render)
    img = tmp_path / "s.ppm"
    row = demo.time_stage(Path("r"), Path("s.json"), 8, 8, img, 7)
    # 0.9 + 0.5 = 1.4 s is under the budget, 2.1 s is not: three runs, the fastest counts
    assert row["runs"] == 3 and row["seconds"] == 0.5 and not row["busy"]
    assert calls == [(img, True), (None, True), (None, True)]  # one picture, pinned
    calls.clear()
    row = demo.time_stage(Path("r"), Path("s.json"), 8, 8, img, 8)  # threads: not pinned
    assert row["runs"] == 3 and row["seconds"] == 0.4 and calls[0] == (img, False)


def test_demo_counts_cpu_time_where_the_core_was_busy(monkeypatch, tmp_path):
    from bench import demo
    monkeypatch.setattr(common, "render", lambda *a, **k: {
        "seconds": 3.0, "cpu_seconds": 1.0, "threads": 1, "nonfinite": 0})
    row = demo.time_stage(Path("r"), Path("s.json"), 8, 8, tmp_path / "s.ppm", 3)
    assert row["busy"] and row["seconds"] == 1.0 and row["wall_seconds"] == 3.0
