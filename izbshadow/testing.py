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

References are EXRs (linear colour, lit fraction, the exact uint32 visibility mask, and the
settings they were rendered with) in a ``golden/`` folder beside the calling test file. A
render that cannot be compared with its reference sample by sample (another sample count,
image size or sample pattern) fails saying so. On a mismatch the actual render and a diff
image (expected, actual and difference side by side, shadow edges marked; see
:func:`diff_image`) are written to pytest's temporary folder, never beside the reference,
and the assertion says where. The guide is docs/golden.md.
"""

from __future__ import annotations

import fnmatch
import inspect
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import Any

import numpy as np

from izbshadow.errors import IzbValueError

_UPDATE = {"golden": False}
#: pytest's ``python_files`` patterns (set from the running config by the plugin).
DEFAULT_PYTHON_FILES: tuple[str, ...] = ("test_*.py", "*_test.py")
_STATE: dict[str, Any] = {"python_files": DEFAULT_PYTHON_FILES, "item_path": None, "tmp_path_factory": None}
_SAVED: list[tuple[bool, dict[str, Any]]] = []
_THIS_FILE = Path(__file__).resolve()
#: What a failure writes, after the reference's name: the render, and the diff image.
ARTIFACT_SUFFIXES = (".actual.exr", ".diff.png")


class GoldenMismatch(AssertionError):
    """A render differs from its reference by more than the test's tolerance, or cannot be
    compared with it (another sample count, size or sample pattern)."""


class GoldenNameError(IzbValueError):
    """A golden name that would put its reference outside its golden folder."""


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


def golden_path(folder: str | os.PathLike[str], name: str) -> Path:
    """Where the reference ``name`` lives in ``folder``: ``<folder>/<name>.exr``.

    A name is a file name, or a path below the folder with ``/`` (``"city/noon"``); one that
    would leave the folder (``..``, an absolute path, a drive, a link inside the folder that
    points out of it) raises :class:`GoldenNameError`, so ``--update-golden`` never writes
    outside it.
    """
    __tracebackhide__ = True
    if not isinstance(name, str) or not name.strip():
        raise GoldenNameError(f"a golden name must be a non-empty string, got {name!r}")
    posix, windows = PurePosixPath(name), PureWindowsPath(name)
    problem = None
    if "\x00" in name:
        problem = "holds a NUL character"
    elif posix.is_absolute() or windows.anchor:
        problem = "is an absolute path (or names a drive)"
    elif "\\" in name:
        problem = "holds a backslash (use '/' for a subfolder)"
    elif any(part in ("..", ".") for part in name.split("/")) or "" in name.split("/"):
        problem = "has an empty, '.' or '..' part"
    base = Path(folder)
    if problem is None:
        target = base.resolve() / f"{name}.exr"
        if not target.resolve().is_relative_to(base.resolve()):
            problem = "leads through a link to outside the folder"
    if problem is not None:
        raise GoldenNameError(
            f"golden name {name!r} {problem}: references stay inside their folder {base}. Use a file "
            "name, or a path below the folder with '/' (e.g. 'city/noon'); to keep references "
            "elsewhere, pass golden_dir=..."
        )
    return base / f"{name}.exr"


# -- comparing --------------------------------------------------------------------------------
# Settings that never change a pixel (how the work is timed, counted or checked).
_IGNORED_SETTINGS = ("clock", "counters", "statistics", "strict", "outputs", "pipelining")


def _plain_settings(settings: Any) -> dict[str, Any]:
    """Settings as the EXR header stores them (JSON values: tuples become lists)."""
    values = settings.as_dict() if hasattr(settings, "as_dict") else dict(settings)
    text = json.dumps(values, default=lambda v: v.tolist() if hasattr(v, "tolist") else str(v))
    return dict(json.loads(text))


def _reference_settings(reference: dict[str, Any]) -> dict[str, Any] | None:
    settings = reference.get("metadata", {}).get("settings")
    return settings if isinstance(settings, dict) else None


def check_comparable(result: Any, reference: dict[str, Any], name: str = "the render") -> None:
    """Raise :class:`GoldenMismatch` naming what differs when ``result`` and ``reference``
    cannot be compared sample by sample: a render of several lights, another image size, sample
    count (bit i is another sample) or sample pattern. Any other setting may differ: that is
    what the comparison measures."""
    __tracebackhide__ = True
    vis = np.asarray(result.visibility)
    if vis.ndim == 3:
        raise GoldenMismatch(
            f"{name}: the render holds {vis.shape[0]} lights' masks and a reference one light's: "
            "compare each of result.lights[k] with a reference of its own"
        )
    ref_vis = np.asarray(reference["visibility"])
    if ref_vis.shape != vis.shape:
        raise GoldenMismatch(
            f"{name}: the reference is {ref_vis.shape[1]}x{ref_vis.shape[0]} pixels and the render "
            f"{vis.shape[1]}x{vis.shape[0]}: render at the reference's size, or rewrite the "
            "reference with pytest --update-golden"
        )
    ref_settings = _reference_settings(reference)
    if ref_settings is None:  # a reference without a header: nothing more to check
        return
    ours = _plain_settings(result.settings)
    if "spp" in ref_settings and ref_settings["spp"] != ours["spp"]:
        raise GoldenMismatch(
            f"{name}: the reference was rendered at {ref_settings['spp']} spp and the render at "
            f"{ours['spp']} spp, so their masks cannot be compared sample by sample: render with "
            f"Settings(spp={ref_settings['spp']}), or rewrite the reference with pytest --update-golden"
        )
    pattern = ours["sample_pattern"]
    if ours["spp"] > 1 and ref_settings.get("sample_pattern", pattern) != pattern:
        raise GoldenMismatch(
            f"{name}: the reference and the render use different sample patterns "
            "(Settings.sample_pattern), so bit i is another sample in each: render with the "
            "reference's pattern, or rewrite the reference with pytest --update-golden"
        )


def settings_differences(result: Any, reference: dict[str, Any]) -> list[str]:
    """The settings of ``result`` that differ from those the reference was rendered with, as
    ``"name: render value (reference value)"`` (timing and checking switches left out, and
    settings the reference left automatic or predates: those have no value to differ from)."""
    ref_settings = _reference_settings(reference)
    if ref_settings is None:
        return []
    ours = _plain_settings(result.settings)
    return [
        f"{key}: {ours.get(key)!r} (reference {ref_settings[key]!r})"
        for key in sorted(set(ours) & set(ref_settings))
        if key not in _IGNORED_SETTINGS and ref_settings[key] is not None and ours[key] != ref_settings[key]
    ]


def compare(result: Any, reference: dict[str, Any]) -> dict[str, float]:
    """Differences between a render and a reference read by :func:`izbshadow.image_io.read_exr`:
    ``mask_mismatch`` (the fraction, 0 to 1, of (pixel, sample) pairs whose bits differ) and
    ``color_error`` (mean absolute linear RGB difference).

    Raises :class:`GoldenMismatch` when the two cannot be compared (see
    :func:`check_comparable`).
    """
    __tracebackhide__ = True
    check_comparable(result, reference)
    spp = result.settings.spp
    ref_vis = np.asarray(reference["visibility"], np.uint32)
    diff = _popcount(ref_vis ^ np.asarray(result.visibility, np.uint32))
    ref_rgb = np.stack([reference["R"], reference["G"], reference["B"]], axis=-1)
    return {
        "mask_mismatch": float(diff.sum()) / (diff.size * spp),
        "color_error": float(np.abs(ref_rgb - result.color).mean()),
    }


# -- the diff image ---------------------------------------------------------------------------
#: Linear RGB of the diff image's marks (see :func:`diff_image`).
EXPECTED_EDGE = (0.0, 1.0, 1.0)  # cyan: the reference's shadow edges
ACTUAL_EDGE = (1.0, 1.0, 0.0)  # yellow: the render's shadow edges
BOTH_EDGES = (1.0, 1.0, 1.0)  # white: an edge both have (the difference panel)
NEWLY_SHADOWED = (1.0, 0.0, 0.0)  # red: samples the render shadows and the reference lights
NEWLY_LIT = (0.0, 1.0, 0.0)  # green: samples the render lights and the reference shadows
BACKGROUND = (0.02, 0.02, 0.02)
LABEL = (0.9, 0.9, 0.9)
#: Pixels between panels, and the height of the label strip above them.
DIFF_GAP = 4
DIFF_HEADER = 20
#: Panels are enlarged (nearest neighbour, by a whole factor up to 8) to at least this width.
DIFF_MIN_PANEL_WIDTH = 160
PANEL_LABELS = ("EXPECTED", "ACTUAL", "DIFFERENCE")

# A 5x7 bitmap font for the labels: rows top to bottom, '#' = ink.
_GLYPHS = {
    "A": (".###.", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"),
    "C": (".###.", "#...#", "#....", "#....", "#....", "#...#", ".###."),
    "D": ("####.", "#...#", "#...#", "#...#", "#...#", "#...#", "####."),
    "E": ("#####", "#....", "#....", "####.", "#....", "#....", "#####"),
    "F": ("#####", "#....", "#....", "####.", "#....", "#....", "#...."),
    "I": (".###.", "..#..", "..#..", "..#..", "..#..", "..#..", ".###."),
    "L": ("#....", "#....", "#....", "#....", "#....", "#....", "#####"),
    "N": ("#...#", "##..#", "#.#.#", "#..##", "#...#", "#...#", "#...#"),
    "P": ("####.", "#...#", "#...#", "####.", "#....", "#....", "#...."),
    "R": ("####.", "#...#", "#...#", "####.", "#.#..", "#..#.", "#...#"),
    "T": ("#####", "..#..", "..#..", "..#..", "..#..", "..#..", "..#.."),
    "U": ("#...#", "#...#", "#...#", "#...#", "#...#", "#...#", ".###."),
    "X": ("#...#", "#...#", ".#.#.", "..#..", ".#.#.", "#...#", "#...#"),
    " ": (".....",) * 7,
}


def _text_mask(text: str, scale: int) -> np.ndarray:
    """(7 scale, 6 scale len - scale) bool ink of ``text`` in the label font."""
    columns = []
    for char in text:
        glyph = np.array([[c == "#" for c in row] for row in _GLYPHS[char]], bool)
        columns += [glyph, np.zeros((7, 1), bool)]
    ink = np.concatenate(columns[:-1], axis=1) if columns else np.zeros((7, 0), bool)
    return np.kron(ink, np.ones((scale, scale), bool)).astype(bool)


def _shadow_edges(lit: np.ndarray, scale: int) -> np.ndarray:
    """(H scale, W scale) bool: the borders between pixels with a shadowed sample (lit < 1) and
    fully lit ones, one pixel wide on the enlarged grid (the inner side of the left and upper
    pixel of each pair)."""
    shadow = np.nan_to_num(np.asarray(lit, np.float64), nan=1.0) < 1.0
    height, width = shadow.shape
    edges = np.zeros((height * scale, width * scale), bool)
    across = shadow[:, 1:] != shadow[:, :-1]  # between (y, x) and (y, x + 1)
    down = shadow[1:, :] != shadow[:-1, :]  # between (y, x) and (y + 1, x)
    columns = (np.arange(width - 1) + 1) * scale - 1
    rows = (np.arange(height - 1) + 1) * scale - 1
    edges[:, columns] |= np.repeat(across, scale, axis=0)
    edges[rows, :] |= np.repeat(down, scale, axis=1)
    return edges


def _enlarge(image: np.ndarray, scale: int) -> np.ndarray:
    return np.repeat(np.repeat(image, scale, axis=0), scale, axis=1)


def _panel_scale(width: int) -> int:
    return max(1, min(8, math.ceil(DIFF_MIN_PANEL_WIDTH / max(width, 1))))


def diff_image(result: Any, reference: dict[str, Any]) -> np.ndarray:
    """Expected, actual and difference side by side, as one linear-RGB float32 image.

    Three panels of the render's size (enlarged by a whole factor, nearest neighbour, to at
    least :data:`DIFF_MIN_PANEL_WIDTH` pixels), :data:`DIFF_GAP` pixels apart under a
    :data:`DIFF_HEADER`-pixel strip labelled EXPECTED, ACTUAL, DIFFERENCE:

    - expected: the reference's colour with its shadow edges in cyan (:data:`EXPECTED_EDGE`);
    - actual: the render's colour with its shadow edges in yellow (:data:`ACTUAL_EDGE`);
    - difference: red where the render shadows samples the reference lights, green where it
      lights samples the reference shadows (yellow: both; brighter: more of the pixel's
      samples), grey elsewhere the colour difference (x4), and both sets of edges (white where
      they coincide).

    A shadow edge is the border between a pixel with at least one shadowed sample
    (``lit < 1``) and a fully lit one.

    Returns
    -------
    (DIFF_HEADER + H s, 3 W s + 2 DIFF_GAP, 3) float32
        ``s`` the enlargement factor.
    """
    __tracebackhide__ = True
    check_comparable(result, reference)
    spp = result.settings.spp
    ref_vis = np.asarray(reference["visibility"], np.uint32)
    vis = np.asarray(result.visibility, np.uint32)
    # Only the pixel's first spp bits are samples.
    used = np.uint32(0xFFFFFFFF if spp >= 32 else (1 << spp) - 1)
    newly_shadowed = _popcount(ref_vis & ~vis & used) / spp
    newly_lit = _popcount(~ref_vis & vis & used) / spp
    ref_rgb = np.stack([reference["R"], reference["G"], reference["B"]], axis=-1).astype(np.float64)
    rgb = np.asarray(result.color, np.float64)
    height, width = vis.shape
    scale = _panel_scale(width)

    grey = np.clip(4 * np.abs(ref_rgb - rgb).mean(axis=-1), 0, 1) * 0.5
    difference = np.repeat(grey[..., None], 3, axis=-1)
    # A changed pixel is red and/or green, at least 30 % bright so one sample of 32 shows.
    changed = (newly_shadowed > 0) | (newly_lit > 0)
    strength = np.stack([newly_shadowed, newly_lit, np.zeros_like(newly_lit)], axis=-1)
    difference[changed] = np.where(strength[changed] > 0, 0.3 + 0.7 * strength[changed], 0.0)
    ref_lit = reference.get("lit", _popcount(ref_vis & used) / spp)
    lit = result.lit if hasattr(result, "lit") else _popcount(vis & used) / spp
    ref_edges, edges = _shadow_edges(ref_lit, scale), _shadow_edges(lit, scale)

    expected_panel = _enlarge(ref_rgb, scale)
    expected_panel[ref_edges] = EXPECTED_EDGE
    actual_panel = _enlarge(rgb, scale)
    actual_panel[edges] = ACTUAL_EDGE
    difference_panel = _enlarge(difference, scale)
    difference_panel[ref_edges] = EXPECTED_EDGE
    difference_panel[edges] = ACTUAL_EDGE
    difference_panel[ref_edges & edges] = BOTH_EDGES

    panel_w, panel_h = width * scale, height * scale
    out = np.empty((DIFF_HEADER + panel_h, 3 * panel_w + 2 * DIFF_GAP, 3), np.float64)
    out[:] = BACKGROUND
    for k, (panel, label) in enumerate(
        zip((expected_panel, actual_panel, difference_panel), PANEL_LABELS, strict=True)
    ):
        x0 = k * (panel_w + DIFF_GAP)
        out[DIFF_HEADER:, x0 : x0 + panel_w] = panel
        for text_scale in (2, 1):
            ink = _text_mask(label, text_scale)
            if ink.shape[1] <= panel_w - 2 or text_scale == 1:
                break
        ink = ink[: DIFF_HEADER - 2, : max(panel_w - 2, 0)]  # a panel narrower than its label cuts it
        top = (DIFF_HEADER - ink.shape[0]) // 2
        region = out[top : top + ink.shape[0], x0 + 2 : x0 + 2 + ink.shape[1]]
        region[ink] = LABEL
    image: np.ndarray = np.nan_to_num(out, nan=0.0).astype(np.float32)
    return image


# -- artefacts --------------------------------------------------------------------------------
def _artifact_dir(name: str) -> Path:
    """A fresh folder for one failure's files: under pytest's temporary folder for the session
    (``--basetemp``; pytest keeps the last three sessions'), else a new temporary folder."""
    stem = "golden-" + "-".join(PurePosixPath(name).parts)
    factory = _STATE["tmp_path_factory"]
    if factory is not None:
        folder: Path = factory.mktemp(stem, numbered=True)
        return folder
    return Path(tempfile.mkdtemp(prefix=f"izbshadow-{stem}-"))


def _remove_stale_artifacts(reference: Path) -> None:
    """Remove a failure's files that earlier izbshadow versions wrote beside the reference, so
    none lingers in the golden folder (to be committed by mistake) once the test passes."""
    stem = reference.with_suffix("")
    for suffix in ARTIFACT_SUFFIXES:
        stale = stem.with_name(stem.name + suffix)
        if stale.is_file():
            stale.unlink()


def assert_matches_golden(
    name: str,
    result: Any,
    *,
    mask_tolerance: float = 0.0,
    color_tolerance: float = 1e-3,
    golden_dir: str | Path | None = None,
    update: bool | None = None,
    request: Any = None,
    artifacts_dir: str | Path | None = None,
) -> dict[str, float]:
    """Check ``result`` against the reference ``<golden_dir>/<name>.exr``.

    Parameters
    ----------
    name
        The reference's name: a file name without ``.exr``, or a path below the golden folder
        with ``/``; one that would leave the folder raises :class:`GoldenNameError`.
    mask_tolerance
        Largest fraction (0 to 1) of (pixel, sample) pairs whose visibility bit may differ. A
        golden made on one device class and checked on another (llvmpipe CI, a GPU) should pin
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
    artifacts_dir
        Where a failure writes ``<name>.actual.exr`` and ``<name>.diff.png``; default a new
        folder under pytest's temporary folder (outside pytest, a new temporary folder).

    Returns
    -------
    dict
        The measured ``mask_mismatch`` and ``color_error`` (see :func:`compare`).

    Raises
    ------
    GoldenMismatch
        A missing reference (naming ``--update-golden``), one the render cannot be compared
        with (another sample count, size or sample pattern, naming which), or differences
        over a tolerance (naming the files written and the settings that differ).
    """
    __tracebackhide__ = True
    from izbshadow import image_io

    folder = Path(golden_dir) if golden_dir is not None else golden_dir_for(request)
    path = golden_path(folder, name)
    if update if update is not None else _UPDATE["golden"]:
        path.parent.mkdir(parents=True, exist_ok=True)
        image_io.write_exr(path, result)
        _remove_stale_artifacts(path)
        return {"mask_mismatch": 0.0, "color_error": 0.0}
    if not path.exists():
        raise GoldenMismatch(f"no reference {path}; create it with pytest --update-golden")
    reference = image_io.read_exr(path)
    check_comparable(result, reference, name)
    found = compare(result, reference)
    if found["mask_mismatch"] <= mask_tolerance and found["color_error"] <= color_tolerance:
        _remove_stale_artifacts(path)
        return found
    out = Path(artifacts_dir) if artifacts_dir is not None else _artifact_dir(name)
    leaf = PurePosixPath(name).name
    out.mkdir(parents=True, exist_ok=True)
    actual = image_io.write_exr(out / f"{leaf}{ARTIFACT_SUFFIXES[0]}", result)
    diff = image_io.write_png(out / f"{leaf}{ARTIFACT_SUFFIXES[1]}", diff_image(result, reference))
    changed = settings_differences(result, reference)
    note = f"; settings that differ from the reference's: {', '.join(changed)}" if changed else ""
    raise GoldenMismatch(
        f"{name}: mask mismatch {found['mask_mismatch']:.5f} of the samples (tolerance "
        f"{mask_tolerance}), colour error {found['color_error']:.5f} (tolerance {color_tolerance})"
        f"{note}. Wrote {actual} and {diff} (expected | actual | difference; red: shadowed only in "
        "the render, green: lit only in the render, cyan/yellow: the reference's/render's shadow "
        "edges). If the change is meant, rewrite the reference with pytest --update-golden"
    )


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
    _STATE["tmp_path_factory"] = None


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

    @pytest.fixture(scope="session", autouse=True)
    def _izb_golden_artifacts(tmp_path_factory: Any) -> None:
        """Give assert_matches_golden the session's temporary folder for a failure's files
        (the fixture is pytest's public way to it; it makes no folder until one is needed)."""
        _STATE["tmp_path_factory"] = tmp_path_factory

    @pytest.fixture(scope="session")
    def izb_renderer() -> Iterator[Any]:
        """One headless ShadowRenderer (256x256) for the whole session; skips when there is no GL.

        Tests share it: ``resize`` it to the size a test renders at (a golden's size is its
        reference's). Released when the session ends.
        """
        from izbshadow import ShadowRenderer
        from izbshadow.errors import IzbContextError

        try:
            renderer = ShadowRenderer(256, 256)
        except IzbContextError as exc:
            pytest.skip(f"no GL: {exc}")
        yield renderer
        renderer.release()
