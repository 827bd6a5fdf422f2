"""Shared fixtures: one GL context per session, GL error checks, and the CI guard.

Markers (registered in pyproject.toml):

- ``gl``: needs an OpenGL 4.3 context. These tests skip with a reason that starts with
  ``no GL:`` when none can be made.
- ``reference``: needs embreex, the Embree ground truth (``izbshadow.reference.visibility``,
  ``EmbreeScene``). Without embreex these tests are skipped here, with a reason that names it
  (see ``pytest_collection_modifyitems``); a test that casts Embree rays must carry the marker.
- ``slow``: the long tests (the soak, the notebook's kernel, the largest images and scenes:
  about two minutes of the suite's five on two cores). ``python -m pytest`` runs them too, as
  CI does; ``python -m pytest -m "not slow"`` is the quick loop while developing.

With ``IZBSHADOW_REQUIRE_GL=1`` (set by ``.ci/run``) any skip for a missing GL context or a
missing embreex fails the session instead, whether a test or a whole module was skipped,
because CI has Mesa llvmpipe and installs embreex (``.[dev]``) and must run them all.

Shared test geometry (a ground quad, the floating square, the overview camera, ...) lives
in ``tests/geometry.py``; import it by name (``from geometry import ...``).
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from importlib.util import find_spec

import pytest

from izbshadow.errors import IzbContextError
from izbshadow.gl.context import GLContext, create_context

#: Skip reasons that CI (``IZBSHADOW_REQUIRE_GL=1``) turns into a failure: no GL context, or
#: no embreex for the ``reference`` tests.
GL_SKIP = re.compile(r"no GL:|OpenGL|EGL|GL context|embreex", re.IGNORECASE)
#: Why ``reference`` tests are skipped when embreex cannot be found (GL_SKIP matches it).
NO_EMBREEX = 'no embreex: the Embree ground truth needs it (pip install "izbshadow[reference]")'
_gl_skips: list[str] = []
_rates: list[str] = []


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Without embreex, skip every ``reference``-marked test with the reason :data:`NO_EMBREEX`."""
    if find_spec("embreex") is not None:
        return
    skip = pytest.mark.skip(reason=NO_EMBREEX)
    for item in items:
        if item.get_closest_marker("reference") is not None:
            item.add_marker(skip)


def _record_skip(report: pytest.TestReport | pytest.CollectReport) -> None:
    if report.skipped and isinstance(report.longrepr, tuple):
        reason = str(report.longrepr[2])
        if GL_SKIP.search(reason):
            _gl_skips.append(f"{report.nodeid}: {reason}")


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    _record_skip(report)


def pytest_collectreport(report: pytest.CollectReport) -> None:
    """A module skipped as it is collected (``pytest.importorskip`` at module level)."""
    _record_skip(report)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if os.environ.get("IZBSHADOW_REQUIRE_GL") == "1" and _gl_skips:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_terminal_summary(terminalreporter, exitstatus: int, config) -> None:  # type: ignore[no-untyped-def]
    if _rates:
        terminalreporter.section("agreement with ground truth (Embree)")
        for line in _rates:
            terminalreporter.write_line(line)
    if _gl_skips and os.environ.get("IZBSHADOW_REQUIRE_GL") == "1":
        terminalreporter.write_line(
            f"IZBSHADOW_REQUIRE_GL=1 but {len(_gl_skips)} GL-tier or Embree tests were skipped:", red=True
        )
        for line in _gl_skips[:20]:
            terminalreporter.write_line(f"  {line}", red=True)


@pytest.fixture
def report_rate(request: pytest.FixtureRequest):
    """Record a line for the end-of-session agreement table (and print it)."""

    def record(text: str) -> None:
        line = f"{request.node.name}: {text}"
        _rates.append(line)
        print(line)

    return record


@pytest.fixture(scope="session")
def gl_context() -> Iterator[GLContext]:
    """The session's headless OpenGL 4.3+ context (EGL, then OSMesa)."""
    try:
        glc = create_context()
    except IzbContextError as exc:
        pytest.skip(f"no GL: {exc}")
    yield glc
    glc.release()


@pytest.fixture(scope="session")
def session_renderer(gl_context: GLContext):
    """One ShadowRenderer on the session context; tests resize it as they need."""
    from izbshadow import ShadowRenderer

    renderer = ShadowRenderer(256, 256, ctx=gl_context.ctx)
    yield renderer
    renderer.release()


@pytest.fixture
def renderer(session_renderer, gl_context: GLContext):
    """The session renderer, with no GL error before or after the test."""
    ctx = gl_context.ctx
    with ctx:
        assert ctx.error == "GL_NO_ERROR", "a GL error was left behind before this test"
    session_renderer.resize(256, 256)
    yield session_renderer
    with ctx:
        assert ctx.error == "GL_NO_ERROR", "this test left a GL error behind"


def shared_mesh_params() -> list:
    """pytest params of the meshes in ../shared/scenes, or one skipped param when it is absent."""
    from izbshadow import scenes

    folder = scenes.shared_scenes_dir()
    if folder is None:
        return [pytest.param(None, marks=pytest.mark.skip(reason="../shared/scenes is absent"))]
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in {".ply", ".glb", ".obj", ".stl"})
