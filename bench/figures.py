"""Matplotlib figures of the benchmark, after the paper's Figures 2-5, sized for slides.

Each function takes the result rows of run_bench (dicts with stage, scene, objects, ...)
and writes one PNG. The figures use the Agg backend, so no display is needed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from bench.common import AVX2_PEAK, FLOP_KINDS, SCALAR_PEAK, lesson_names  # noqa: E402

SLIDE = (11, 6.2)  # inches: 16:9, readable when the PNG fills a slide
DPI = 150
STAGE_NAMES = {n: f"{n} {lesson}" for n, lesson in lesson_names().items()}  # "6 AVX2"
CATEGORY_LABELS = {"add": "add", "mul": "mul", "fma": "FMA (x2)", "div": "div",
                   "sqrt": "sqrt", "cmp": "cmp", "other": "other",
                   "pow": "pow (x30)", "tan": "tan (x30)", "exp": "exp (x30)"}

plt.rcParams.update({"font.size": 14, "axes.titlesize": 17, "axes.labelsize": 15,
                     "legend.fontsize": 12, "xtick.labelsize": 13, "ytick.labelsize": 13,
                     "axes.grid": True, "grid.alpha": 0.3})


def stage_label(stage: int) -> str:
    return STAGE_NAMES.get(stage, f"stage {stage}")


def _color(stage: int):
    return plt.get_cmap("tab10")((stage - 1) % 10)


def _mixed(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in rows if str(r["scene"]).startswith("mixed_")]


def _series(rows, key):
    """{stage: ([objects...], [value...])} of the mixed sweep, sorted by objects."""
    out: dict[int, tuple[list[int], list[float]]] = {}
    for stage in sorted({r["stage"] for r in rows}):
        pts = sorted((r["objects"], r[key]) for r in _mixed(rows)
                     if r["stage"] == stage and r.get(key) is not None)
        if pts:
            out[stage] = ([p[0] for p in pts], [float(p[1]) for p in pts])
    return out


def _per_stage_plot(series, log_y: bool):
    """A slide-sized figure with one line per stage against #objects."""
    fig, ax = plt.subplots(figsize=SLIDE)
    for stage, (xs, ys) in series.items():
        ax.plot(xs, ys, "o-", lw=2.5, ms=6, color=_color(stage), label=stage_label(stage))
    if log_y:
        ax.set_yscale("log")
        _plain_log_axis(ax)
    ax.set_xlabel("#objects (plane included)")
    return fig, ax


def _size_note(rows) -> str:
    sizes = sorted({(r["width"], r["height"]) for r in _mixed(rows)})
    return ", ".join(f"{w}x{h}" for w, h in sizes)


def _save(fig, path: Path, dpi: int = DPI, rect=None) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout(rect=rect)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def figure_runtime(rows, path: Path, cpu_note: str = "") -> Path:
    """Figure 2: run time against #objects per stage, the speedup of each step at the right."""
    key = "time_s" if all("time_s" in r for r in rows) else "seconds"
    series = _series(rows, key)
    fig, ax = _per_stage_plot(series, log_y=True)
    cpu = key == "time_s" and any(r.get("time_s") != r.get("seconds") for r in rows)
    ax.set_ylabel(("CPU" if cpu else "run") + " time [s], log scale")
    ax.set_title(f"Run time of each stage, mixed scenes, {_size_note(rows)}{cpu_note}"
                 + (" (CPU time: the machine was busy)" if cpu else ""))
    stages = list(series)
    if stages:
        xmax = max(max(xs) for xs, _ in series.values())
        ends = {s: series[s][1][-1] for s in stages if series[s][0][-1] == xmax}
        ordered = [s for s in stages if s in ends]
        span = max(xmax * 0.06, 1)
        label_y = _spread_labels([math.sqrt(ends[a] * ends[b])
                                  for a, b in zip(ordered, ordered[1:])], ratio=1.25)
        for (a, b), y in zip(zip(ordered, ordered[1:]), label_y):
            ya, yb = ends[a], ends[b]
            ax.annotate("", xy=(xmax + span, yb), xytext=(xmax + span, ya),
                        arrowprops=dict(arrowstyle="->", color="0.3", lw=1.5))
            ax.text(xmax + 1.3 * span, y, f"{ya / yb:.2f}x ({a}->{b})", va="center",
                    fontsize=12, color="0.15")
        if len(ordered) > 1:
            total = ends[ordered[0]] / ends[ordered[-1]]
            ax.set_title(f"{ax.get_title()}\nstage {ordered[0]} -> stage {ordered[-1]}: "
                         f"{total:.1f}x at {xmax} objects")
        ax.set_xlim(right=xmax + 4.5 * span)
    ax.legend(loc="upper left")
    return _save(fig, path)


def _spread_labels(ys: list[float], ratio: float) -> list[float]:
    """Label heights on a log axis, moved apart to at least `ratio` from each other."""
    out = list(ys)
    for i in range(1, len(out)):  # ys fall from one stage to the next
        out[i] = min(out[i], out[i - 1] / ratio)
    return out


def _plain_log_axis(ax, which: str = "y") -> None:
    """Ticks at 1, 2, 5 times powers of ten, written as plain numbers."""
    from matplotlib.ticker import FuncFormatter, LogLocator
    for axis in (ax.yaxis,) if which == "y" else (ax.xaxis, ax.yaxis):
        axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        axis.set_minor_formatter(FuncFormatter(lambda v, _: ""))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))


def figure_flops(rows, path: Path) -> Path:
    """Figure 3: flop count (GFlop, the paper's weighting) against #objects per stage."""
    series = _series(rows, "gflops")
    fig, ax = _per_stage_plot(series, log_y=True)
    ax.set_ylabel("operations [GFlop], log scale")
    ax.set_title(f"Flop count of each stage, mixed scenes, {_size_note(rows)}")
    ax.legend(loc="upper left")
    return _save(fig, path)


def figure_flop_categories(rows, path: Path) -> Path:
    """Figure 4: flops by category at the largest mixed scene, one group of bars per stage."""
    mixed = [r for r in _mixed(rows) if r.get("gflops") is not None]
    fig, ax = plt.subplots(figsize=SLIDE)
    if mixed:
        top = max(r["objects"] for r in mixed)
        chosen = sorted((r for r in mixed if r["objects"] == top), key=lambda r: r["stage"])
        kinds = [k for k in FLOP_KINDS if any(r.get(f"flops_{k}", 0) for r in chosen)]
        width = 0.8 / max(len(kinds), 1)
        cmap = plt.get_cmap("tab10")
        for j, kind in enumerate(kinds):
            xs = [i + (j - (len(kinds) - 1) / 2) * width for i in range(len(chosen))]
            ys = [r.get(f"flops_{kind}", 0) / 1e9 for r in chosen]
            ax.bar(xs, ys, width, label=CATEGORY_LABELS[kind], color=cmap(j % 10))
        ax.set_xticks(range(len(chosen)),
                      [stage_label(r["stage"]).replace(" ", "\n") for r in chosen])
        ax.set_title(f"Flops by category, mixed scene of {top} objects, "
                     f"{chosen[0]['width']}x{chosen[0]['height']}")
        ax.legend(ncol=2)
    ax.set_ylabel("operations [GFlop]")
    return _save(fig, path)


def figure_performance(rows, path: Path) -> Path:
    """Figure 5: flops per cycle against #objects, with the scalar and AVX2 peaks."""
    series = _series(rows, "flops_per_cycle")
    fig, ax = _per_stage_plot(series, log_y=False)
    ax.axhline(SCALAR_PEAK, ls="--", color="0.3", lw=1.5)
    ax.axhline(AVX2_PEAK, ls="--", color="0.3", lw=1.5)
    ax.text(0.01, SCALAR_PEAK * 1.08,
            f"scalar peak {SCALAR_PEAK:g} flops/cycle (2 ports, no FMA)",
            transform=ax.get_yaxis_transform(), fontsize=12)
    ax.text(0.01, AVX2_PEAK * 1.08, f"AVX2 peak {AVX2_PEAK:g} flops/cycle (2 FMA x 8)",
            transform=ax.get_yaxis_transform(), fontsize=12)
    ax.set_yscale("log")
    ax.set_ylim(top=AVX2_PEAK * 2)
    _plain_log_axis(ax)
    ax.set_ylabel("performance [flops/cycle], log scale")
    ax.set_title(f"Performance against peak, mixed scenes, {_size_note(rows)}")
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5))
    return _save(fig, path)


def figure_single_kind(rows, path: Path) -> Path:
    """Run time of each stage on the single-kind scenes (the paper's second benchmark)."""
    singles = [r for r in rows if not str(r["scene"]).startswith("mixed_")]
    fig, ax = plt.subplots(figsize=SLIDE)
    scenes = sorted({r["scene"] for r in singles})
    stages = sorted({r["stage"] for r in singles})
    width = 0.8 / max(len(stages), 1)
    for j, stage in enumerate(stages):
        vals = {r["scene"]: r.get("time_s", r["seconds"]) for r in singles
                if r["stage"] == stage}
        xs = [i + (j - (len(stages) - 1) / 2) * width for i in range(len(scenes))]
        ax.bar(xs, [vals.get(s, 0) for s in scenes], width, color=_color(stage),
               label=stage_label(stage))
    ax.set_xticks(range(len(scenes)), scenes)
    ax.set_yscale("log")
    _plain_log_axis(ax)
    ax.set_ylabel("run time [s], log scale")
    if singles:
        ax.set_title(f"Single-kind scenes, {singles[0]['width']}x{singles[0]['height']}")
    ax.legend()
    return _save(fig, path)


def figure_pareto(points, fronts, path: Path) -> Path:
    """Run time against error of the knob sweep, one panel per error measure.

    Colour is the stage, the marker the knob; the line is each stage's Pareto front, the
    red ring its default build.
    """
    panels = [("pixels_over_tol_pct", "pixels over tolerance [%] (published rule)"),
              ("flip_mean", "FLIP mean")]
    fig, axes = plt.subplots(1, 2, figsize=(SLIDE[0] * 1.45, SLIDE[1] * 1.1))
    knobs = sorted({p["knob"] for p in points})
    markers = dict(zip(knobs, "osD^v<>ph*"))
    stages = sorted({p["stage"] for p in points})
    for ax, (key, label) in zip(axes, panels):
        for p in points:
            ax.scatter(p[key], p["seconds"], s=80, marker=markers[p["knob"]],
                       color=_color(p["stage"]), edgecolor="black", linewidth=0.5, zorder=3)
        for stage in stages:
            fr = sorted((p for p in fronts[key] if p["stage"] == stage), key=lambda p: p[key])
            xs, ys = [], []
            for p in fr:
                if xs:
                    xs.append(p[key])
                    ys.append(ys[-1])
                xs.append(p[key])
                ys.append(p["seconds"])
            ax.plot(xs, ys, "-", color=_color(stage), lw=2, alpha=0.6, zorder=2)
            for p in fr:
                ax.annotate(p["label"], (p[key], p["seconds"]), textcoords="offset points",
                            xytext=(5, 4), fontsize=10)
        for p in points:
            if p.get("is_default"):
                ax.scatter(p[key], p["seconds"], s=300, facecolor="none", edgecolor="red",
                           linewidth=2, zorder=4)
        ax.set_xscale("log")
        ax.set_yscale("log")
        _plain_log_axis(ax, "xy")
        ax.set_xlabel(label + ", log scale")
        ax.set_ylabel("run time [s], log scale")
    from matplotlib.lines import Line2D
    handles = [Line2D([], [], marker=markers[k], ls="", color="0.5", markeredgecolor="black",
                      ms=9, label=k) for k in knobs]
    handles += [Line2D([], [], color=_color(s), lw=3, label=stage_label(s)) for s in stages]
    handles.append(Line2D([], [], marker="o", ls="", ms=14, markerfacecolor="none",
                          markeredgecolor="red", markeredgewidth=2, label="default build"))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 7), fontsize=11)
    fig.suptitle("Run time against error of the speed/accuracy knobs "
                 "(error against the converged reference; line: Pareto front)")
    return _save(fig, path, rect=(0, 0.09, 1, 1))
