"""bench.measured, run quick: it makes every figure the pages and the slides quote.

A quick table (tiny pictures, one round) measures nothing worth quoting, and the quote
check refuses one; what it shows is that the tool still produces every key that a README
(bench.quotes), a deck ({{q KEY}}) or the slides' numbers (slides/measure.py) read, so that
the next `make measured` cannot leave a page without its figure.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from bench import common, quotes

ROOT = common.ROOT


def test_a_quick_table_has_every_figure_the_pages_and_slides_quote(tmp_path: Path) -> None:
    run = subprocess.run([sys.executable, "-m", "bench.measured", "--quick", "--out",
                          str(tmp_path)], cwd=ROOT, capture_output=True, text=True,
                         timeout=900)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    made = list(tmp_path.glob("*-quick.json"))
    assert len(made) == 1 and made[0].with_suffix(".md").is_file()
    data = json.loads(made[0].read_text())
    assert data["quick"] and data["command"] == "make measured QUICK=1"
    figures = data["figures"]
    wanted = {q.key for page in quotes.pages(ROOT) for q in quotes.quotes(page)}
    for deck in (ROOT / "slides" / "decks").glob("*.md"):
        wanted |= set(re.findall(r"\{\{\s*q\s+([\w.\-]+)\s*\}\}", deck.read_text()))
    for n in common.existing_stages():
        wanted |= {f"cpu.mixed_50.{n}", f"fpc.{n}"} | {
            f"c.{n}.{k}" for k in ("flops", "march_flops", "sqrt", "exact_evals",
                                   "bound_evals", "mvm", "steps")}
    missing = sorted(wanted - set(figures))
    assert not missing, f"quoted but no longer made: {missing}"
    with pytest.raises(ValueError, match="quick"):
        quotes.load(made[0])


def test_a_threaded_stage_gets_no_target_from_cpu_time() -> None:
    """One pinned core shows nothing of threads: lab 8's target comes from the grader's
    timing (tolerances.toml), never from the table's CPU-time ratio (once 1.00x)."""
    from bench import measured
    t = measured.Table()
    measured.put_target(t, 7, 6, 2.0)
    measured.put_target(t, 8, 7, 1.0)
    assert t.value("target.7") == pytest.approx(1 + measured.FRACTION)
    assert "target.8" not in t.figures and "threaded" in t.figures["xg.8"]["what"]
    table = json.loads(quotes.quoted_table(ROOT).read_text(encoding="utf-8"))["figures"]
    assert not [k for k in table if k.startswith("target.") and
                common.threaded_stage(int(k.split(".")[1]))]
