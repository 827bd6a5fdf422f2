"""Golden-image testing for izbshadow users, and the pytest plugin that carries it.

Installed with izbshadow, the plugin (entry point ``pytest11``) gives every pytest run:

- ``--update-golden``: rewrite the references instead of comparing against them;
- the ``izb_renderer`` fixture: one headless :class:`~izbshadow.ShadowRenderer` per session
  (256x256; ``resize`` it), skipped with the reason when no OpenGL 4.3 context can be made;
- :func:`assert_matches_golden` for use in tests::

      from izbshadow.testing import assert_matches_golden

      def test_my_scene(izb_renderer):
          res = izb_renderer.render(scene, camera, light)
          assert_matches_golden("my_scene", res, mask_tolerance=1e-3)

References are EXRs (linear colour, lit fraction, the exact uint32 visibility mask) in a
``golden/`` folder beside the calling test file. On a mismatch the actual render and a diff
image (red: samples shadowed only in the render, green: lit only in the render, grey: colour
difference) are written next to the reference, and the assertion says where.
"""

from __future__ import annotations

import fnmatch
import inspect
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

_UPDATE = {"golden": False}
#: pytest's ``python_files`` patterns (set from the running config by the plugin).
DEFAULT_PYTHON_FILES: tuple[str, ...] = ("test_*.py", "*_test.py")
_STATE: dict[str, Any] = {"python_files": DEFAULT_PYTHON_FILES, "item_path": None}
_SAVED: list[tuple[bool, dict[str, Any]]] = []
_THIS_FILE = Path(__file__).resolve()


class GoldenMismatch(AssertionError):
    """A render differs from its reference by more than the test's tolerance."""


def _popcount(masks: np.ndarray) -> np.ndarray:
    from izbshadow.result import popcount32

    return popcount32(masks)


def _node_path(request: Any) -> Path | None:
    """The file of a pytest request, node or item (``.node.path``, ``.path`` or ``.fspath``), or of
    a plain path."""
    if isinstance(request, (str, os.PathLike)):
        return Path(request)
    for obj in (getattr(request, "node", None), request):
        if obj is None:
            continue
        for attr in ("path", "fspath"):
            try:
                value = getattr(obj, attr)
            except (AttributeError, ValueError):  # e.g. FixtureRequest.path outside a module scope
                continue
            if value is not None:
                return Path(str(value))
    return None


def is_test_file(path: str | os.PathLike[str], patterns: Any = None) -> bool:
    """Whether pytest would collect ``path`` as a test module (``python_files``: by default
    ``test_*.py`` and ``*_test.py``; the running session's setting under the plugin) or it is
    a ``conftest.py``."""
    name = Path(path).name
    if name == "conftest.py":
        return True
    if patterns is None:
        patterns = _STATE["python_files"]
    return any(fnmatch.fnmatch(name, pat) for pat in patterns) or (
        name.startswith("test") and name.endswith(".py")  # what earlier versions accepted
    )


def golden_dir_for(request: Any = None) -> Path:
    """The ``golden/`` folder beside the test file that asks.

    ``request`` may be a pytest ``FixtureRequest``, an item/node, or a test file's path; it
    then decides. Without it: the nearest calling frame whose file is a pytest test module
    (see :func:`is_test_file`), else the file of the test pytest is running, else
    ``./golden``.
    """
    if request is not None:
        path = _node_path(request)
        if path is not None:
            # A package- or session-scoped request names a directory: its own golden/.
            resolved = path.resolve()
            return (resolved if resolved.is_dir() else resolved.parent) / "golden"
    frame = inspect.currentframe()
    try:
        while frame is not None:
            path = Path(frame.f_code.co_filename)
            if frame.f_code.co_filename[:1] != "<" and is_test_file(path):
                resolved = path.resolve()
                if resolved != _THIS_FILE:
                    return resolved.parent / "golden"
            frame = frame.f_back
    finally:
        del frame
    item_path = _STATE["item_path"]
    if item_path is not None:
        return Path(item_path).resolve().parent / "golden"
    return Path.cwd() / "golden"


def _caller_golden_dir() -> Path:
    return golden_dir_for()


def compare(result: Any, reference: dict[str, Any]) -> dict[str, float]:
    """Differences between a render and a reference read by :func:`izbshadow.image_io.read_exr`:
    ``mask_mismatch`` (fraction of (pixel, sample) pairs whose bits differ) and
    ``color_error`` (mean absolute linear RGB difference)."""
    spp = result.settings.spp
    ref_vis = np.asarray(reference["visibility"], np.uint32)
    if ref_vis.shape != result.visibility.shape:
        raise GoldenMismatch(
            f"the reference is {ref_vis.shape[::-1]} pixels, the render "
            f"{result.visibility.shape[::-1]}: rerun with --update-golden"
        )
    diff = _popcount(ref_vis ^ result.visibility)
    ref_rgb = np.stack([reference["R"], reference["G"], reference["B"]], axis=-1)
    return {
        "mask_mismatch": float(diff.sum()) / (diff.size * spp),
        "color_error": float(np.abs(ref_rgb - result.color).mean()),
    }


def diff_image(result: Any, reference: dict[str, Any]) -> np.ndarray:
    """(H, W, 3) linear RGB: red where the render shadows samples the reference lights, green
    where it lights samples the reference shadows, grey the colour difference (x4)."""
    ref_vis = np.asarray(reference["visibility"], np.uint32)
    spp = result.settings.spp
    newly_shadowed = _popcount(ref_vis & ~result.visibility) / spp
    newly_lit = _popcount(~ref_vis & result.visibility) / spp
    ref_rgb = np.stack([reference["R"], reference["G"], reference["B"]], axis=-1)
    grey = np.clip(4 * np.abs(ref_rgb - result.color).mean(axis=-1), 0, 1)
    out = np.repeat(grey[..., None], 3, axis=-1) * 0.5
    out[..., 0] = np.maximum(out[..., 0], newly_shadowed)
    out[..., 1] = np.maximum(out[..., 1], newly_lit)
    image: np.ndarray = out.astype(np.float32)
    return image


def assert_matches_golden(
    name: str,
    result: Any,
    *,
    mask_tolerance: float = 0.0,
    color_tolerance: float = 1e-3,
    golden_dir: str | Path | None = None,
    update: bool | None = None,
    request: Any = None,
) -> dict[str, float]:
    """Check ``result`` against the reference ``<golden_dir>/<name>.exr``.

    Parameters
    ----------
    mask_tolerance
        Largest fraction of (pixel, sample) pairs whose visibility bit may differ. A golden
        made on one device class and checked on another (llvmpipe CI, a GPU) should pin
        ``Settings(cascades=..., light_walk=...)``: left to the device they differ, and at
        8-32 spp approximate insertion then moves a few samples (the mask at 1 spp does not).
    color_tolerance
        Largest mean absolute difference of the linear colour.
    golden_dir
        Where references live; default ``golden/`` beside the calling test file (see
        :func:`golden_dir_for`).
    update
        Write the reference instead of comparing; default: pytest's ``--update-golden``.
    request
        A pytest ``request`` (or item, or test file path) that names the test file whose
        ``golden/`` folder to use, when ``golden_dir`` is not given.

    Returns the measured differences. A missing reference fails, naming ``--update-golden``.
    """
    from izbshadow import image_io

    folder = Path(golden_dir) if golden_dir is not None else golden_dir_for(request)
    path = folder / f"{name}.exr"
    if update if update is not None else _UPDATE["golden"]:
        image_io.write_exr(path, result)
        return {"mask_mismatch": 0.0, "color_error": 0.0}
    if not path.exists():
        raise GoldenMismatch(f"no reference {path}; create it with pytest --update-golden")
    reference = image_io.read_exr(path)
    found = compare(result, reference)
    if found["mask_mismatch"] > mask_tolerance or found["color_error"] > color_tolerance:
        actual = image_io.write_exr(folder / f"{name}.actual.exr", result)
        diff = image_io.write_png(folder / f"{name}.diff.png", diff_image(result, reference))
        raise GoldenMismatch(
            f"{name}: mask mismatch {found['mask_mismatch']:.5f} (tolerance {mask_tolerance}), "
            f"colour error {found['color_error']:.5f} (tolerance {color_tolerance}); "
            f"wrote {actual} and {diff}"
        )
    return found


# -- the pytest plugin -------------------------------------------------------------------------
def pytest_addoption(parser: Any) -> None:
    group = parser.getgroup("izbshadow")
    group.addoption(
        "--update-golden",
        action="store_true",
        default=False,
        help="rewrite izbshadow golden references instead of comparing against them",
    )


def pytest_configure(config: Any) -> None:
    _SAVED.append((_UPDATE["golden"], dict(_STATE)))  # restored on unconfigure (nested runs)
    _UPDATE["golden"] = bool(config.getoption("--update-golden", default=False))
    try:
        patterns = tuple(config.getini("python_files")) or DEFAULT_PYTHON_FILES
    except (ValueError, KeyError):
        patterns = DEFAULT_PYTHON_FILES
    _STATE["python_files"] = patterns
    _STATE["item_path"] = None


def pytest_unconfigure(config: Any) -> None:
    if _SAVED:
        _UPDATE["golden"], state = _SAVED.pop()
        _STATE.update(state)


try:
    import pytest
except ImportError:  # pragma: no cover - the plugin only loads under pytest
    pytest = None  # type: ignore[assignment]

if pytest is not None:

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(item: Any, nextitem: Any) -> Iterator[None]:
        previous = _STATE["item_path"]
        _STATE["item_path"] = _node_path(item)
        try:
            yield
        finally:
            _STATE["item_path"] = previous

    @pytest.fixture(scope="session")
    def izb_renderer() -> Iterator[Any]:
        """A headless ShadowRenderer (256x256) for the session; skips when there is no GL."""
        from izbshadow import ShadowRenderer
        from izbshadow.errors import IzbContextError

        try:
            renderer = ShadowRenderer(256, 256)
        except IzbContextError as exc:
            pytest.skip(f"no GL: {exc}")
        yield renderer
        renderer.release()
