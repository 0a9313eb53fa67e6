"""Fixtures of the renderer tests; the shared code is in renderkit.py, beside this file."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import renderkit  # noqa: E402  (needs the path above)


@pytest.fixture(params=renderkit.RENDERER_NAMES)
def renderer(request: pytest.FixtureRequest) -> renderkit.Renderer:
    """Each renderer in turn: build/solutionN/render, then build/labN/render (N >= 2)."""
    return renderkit.renderer_for(request.param)
