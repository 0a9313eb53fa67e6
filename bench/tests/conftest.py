"""pytest settings of the bench tests: the `heavy` marker and the stages under test.

Heavy cases (large images, the 371-object lattice at 480x270) run only when STRESS_HEAVY=1,
which `make stress` sets; `make test` runs the rest in a few minutes.
"""

from __future__ import annotations

import os

import pytest


def pytest_configure(config):
    config.addinivalue_line("markers", "heavy: slow stress case, run by `make stress` "
                                       "(STRESS_HEAVY=1)")


def pytest_collection_modifyitems(config, items):
    """Without STRESS_HEAVY=1 the heavy cases are deselected, not skipped: pytest's summary
    counts them as "deselected", apart from the skips that mean a missing tool or build."""
    if os.environ.get("STRESS_HEAVY") == "1":
        return
    heavy = [item for item in items if "heavy" in item.keywords]
    if heavy:
        config.hook.pytest_deselected(items=heavy)
        items[:] = [item for item in items if "heavy" not in item.keywords]
