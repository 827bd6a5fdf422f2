"""Dataset specs: what to render, read from TOML (or a dict) and validated up front.

Example::

    seed = 7
    frames = 12

    [output]
    dir = "out/dataset"          # relative to the spec file, or an fsspec URL: "s3://bucket/run1"
    # storage_options = { endpoint_url = "http://minio:9000" }   # fsspec options, URLs only
    png = true
    exr = true
    annotations = false          # true: shadow masks, mattes, ids, coco.json (docs/datasets.md)

    [render]
    size = [256, 192]
    spp = 1                      # 32 for antialiased masks (then methods = ["izb"] only)
    methods = ["izb", "shadow_map"]
    settings = { light_resolution = 1024 }    # any izbshadow.Settings field but method

    [[scenes]]
    procedural = "wires"
    params = { triangles = 5000 }

    [[scenes]]
    mesh = "meshes/bunny.ply"    # relative to the spec file; put on a ground plane
    scale = 10.0

    [[scenes]]                   # objects from a folder of meshes scattered on a ground:
    compose = { folder = "meshes/", count = [4, 8], scale = [0.5, 1.5] }   # one layout per frame

    [camera]                     # seeded jitter around each scene's default camera
    azimuth = [-30, 30]          # degrees, added to the default view's azimuth
    elevation = [-10, 10]        # degrees, added to its elevation
    distance = [0.8, 1.2]        # times the default distance

    [light]                      # directional suns, seeded per frame
    azimuth = [0, 360]
    elevation = [15, 60]
    count = [1, 3]               # suns per frame (default 1); more than 1: an EXR per sun

A ``keyframes`` list (``{time, eye, target, sun = [azimuth, elevation]}`` tables) under
``[camera]`` replaces the random sampling: frames are then spread evenly over the keys.

Every key is checked, at every depth: one the spec does not take (a typo, ``[light]
elevaton``) is refused with its dotted path and the closest key it could have meant, and so
is one that would have no effect (camera jitter or ``[light]`` beside keyframes).

Paths stay under the spec's folder: every local path a spec names (``output.dir``, a scene's
``mesh``, a composition's ``folder``, its ``meshes`` and the files in the folder, and the
buffers and images a ``.gltf`` among them names) must resolve, links followed, inside the
folder the spec file is in (for a dict, ``base_dir``, default the working directory), or
:func:`load_spec` raises :class:`SpecPathError` before anything is read or made. The caller,
not the spec, may lift the rule: ``load_spec(..., allow_outside_paths=True)`` (the CLI's
``--allow-outside-paths``). ``--out`` and :meth:`DatasetSpec.with_output` are the caller's own
choice and are not checked.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import inspect
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from izbshadow.dataset.composed import ComposeEntry

if TYPE_CHECKING:  # one binding per Python version for mypy
    if sys.version_info >= (3, 11):
        import tomllib
    else:
        import tomli as tomllib
else:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10: the same parser, as the tomli package
        import tomli as tomllib

from izbshadow.dataset.spec_paths import PathRule as PathRule
from izbshadow.dataset.spec_paths import SpecPathError as SpecPathError
from izbshadow.dataset.spec_values import SpecError as SpecError
from izbshadow.dataset.spec_values import file_digest, is_int, is_number
from izbshadow.dataset.storage import Storage, is_url, storage_for
from izbshadow.errors import IzbValueError
from izbshadow.settings import Settings

METHODS = ("izb", "shadow_map")


# The most frames a spec may hold: TOML's largest integer, and what len() of a range counts.
# Frames are planned lazily (the runner never lists them), so any count up to it costs nothing
# until rendered.
MAX_FRAMES = 2**63 - 1


# Settings added after datasets were first keyed, with the value that renders as before they
# existed (left out of the frame digests at that value).
_SETTINGS_AS_BEFORE: dict[str, object] = {"exact_texels": "footprint"}


class SpecChangedError(SpecError):
    """The output holds frames of another spec, and rendering this one there would mix them.

    ``changed``: the parts of the spec that differ (:data:`SPEC_PARTS` names; empty where the
    old records do not say), ``records``: how many index records are another spec's.
    """

    def __init__(self, message: str, *, location: str, changed: tuple[str, ...], records: int) -> None:
        super().__init__(message)
        self.location, self.changed, self.records = location, changed, records


# The parts of a spec that decide its frames, as index records digest them one by one, so a
# refused re-run can say which changed. "render.settings" covers render.spp too.
SPEC_PARTS = (
    "seed",
    "frames",
    "render.size",
    "render.settings",
    "scenes",
    "camera",
    "light",
    "output.annotations",
)


@dataclass(frozen=True)
class SceneEntry:
    procedural: str | None = None
    params: dict[str, Any] = field(default_factory=dict)
    mesh: Path | None = None
    scale: float = 1.0
    # compose = {...}: objects from mesh files scattered on a ground (dataset.composed).
    compose: ComposeEntry | None = None

    @property
    def label(self) -> str:
        if self.compose is not None:
            return self.compose.label
        return self.procedural if self.procedural else self.mesh.name if self.mesh else "?"


@dataclass(frozen=True)
class DatasetSpec:
    """A validated dataset spec (see the module docstring for the TOML layout).

    The output is either a local folder, ``out_dir``, or an fsspec URL, ``out_url`` (then
    ``out_dir`` is None); :attr:`location` is whichever is set.
    """

    frames: int
    seed: int
    out_dir: Path | None
    png: bool
    exr: bool
    size: tuple[int, int]
    methods: tuple[str, ...]
    settings: Settings
    scenes: tuple[SceneEntry, ...]
    camera: dict[str, Any]
    light: dict[str, Any]
    source: dict[str, Any]
    out_url: str | None = None
    storage_options: dict[str, Any] = field(default_factory=dict)
    # output.annotations: per-frame masks, mattes and ids, and coco.json (dataset.annotations).
    annotations: bool = False

    def __post_init__(self) -> None:
        if (self.out_dir is None) == (self.out_url is None):
            raise SpecError("a spec needs exactly one of out_dir (a folder) and out_url (an fsspec URL)")

    @property
    def location(self) -> str:
        """The output: the fsspec URL, or the local folder as a string."""
        return self.out_url if self.out_url is not None else str(self.out_dir)

    def storage(self) -> Storage:
        """The output's storage (each process opens its own)."""
        return storage_for(self.location, self.storage_options)

    def with_output(self, location: str | Path, base: Path | None = None) -> DatasetSpec:
        """This spec writing to ``location``: a URL, or a path (relative to ``base``, default the
        working directory)."""
        out_dir, out_url = resolve_output(location, base or Path.cwd())
        options = self.storage_options if out_url is not None else {}
        return dataclasses.replace(self, out_dir=out_dir, out_url=out_url, storage_options=options)

    def settings_for(self, method: str) -> Settings:
        """The settings frames of ``method`` render with: without EXRs, and unless the spec
        names its own ``outputs``, only the colour a PNG needs is read back (and what the
        annotations need); with ``output.annotations``, ``occluders=True`` too."""
        settings = self._method_settings(method)
        if self.annotations:
            settings = settings.replace(occluders=True)
        if settings.outputs is None and not self.exr:
            plain = ("color", *ANNOTATION_OUTPUTS) if self.annotations else ("color",)
            settings = settings.replace(outputs=plain)
        return settings

    def _method_settings(self, method: str) -> Settings:
        return self.settings.replace(method=method) if method != self.settings.method else self.settings

    def _digested_settings(self, method: str) -> dict[str, Any]:
        """The settings as the frame digests take them, so outputs written before a setting
        existed still match: ``pipelining`` left to the device (None) as the True it was
        before the device chose it (it never changes a pixel), and a later setting at the
        value that behaves as before left out."""
        settings = self._method_settings(method).as_dict()
        if settings["pipelining"] is None:
            settings["pipelining"] = True
        for name, before in _SETTINGS_AS_BEFORE.items():
            if settings.get(name) == before:
                del settings[name]
        return settings

    def frame_key(self, method: str) -> str:
        """A short digest of everything in the spec that decides a frame of ``method``: seed,
        size, settings, scenes (a mesh by its path and contents, a composition by its keys and
        its files' contents), camera and light; ``frames`` too with keyframes, where it spaces
        the views. Index records carry it, so a run of a
        changed spec into the same output is refused rather than mixing frames; the output
        location, ``png`` and ``exr`` (missing files are rendered anyway) and, without
        keyframes, the frame count (frame i is seeded by (seed, i) alone: more frames extend
        the dataset) are not in it."""
        return _digest([self._frame_inputs, method, self._digested_settings(method)])

    def frame_parts(self, method: str) -> dict[str, str]:
        """:meth:`frame_key`'s inputs digested one :data:`SPEC_PARTS` entry at a time: index
        records carry them too, so a refused re-run names what changed."""
        inputs = self._frame_inputs
        values = {
            "seed": inputs["seed"],
            "frames": inputs["frames"],
            "render.size": inputs["size"],
            "render.settings": [method, self._digested_settings(method)],
            "scenes": inputs["scenes"],
            "camera": inputs["camera"],
            "light": inputs["light"],
            "output.annotations": self.annotations,
        }
        return {part: _digest(values[part])[:12] for part in SPEC_PARTS}

    @cached_property
    def _frame_inputs(self) -> dict[str, Any]:
        scenes: list[dict[str, Any]] = []
        for entry in self.scenes:
            if entry.mesh is not None:
                digest = file_digest(entry.mesh)
                scenes.append({"mesh": str(entry.mesh), "sha256": digest, "scale": entry.scale})
            elif entry.compose is not None:  # its files by contents, a folder's every file
                scenes.append(entry.compose.digest_inputs())
            else:
                scenes.append({"procedural": entry.procedural, "params": entry.params})
        keyframed = "keyframes" in self.camera
        inputs = {
            "version": 1,
            "seed": self.seed,
            "frames": self.frames if keyframed else None,
            "size": list(self.size),
            "scenes": scenes,
            "camera": self.camera,
            "light": self.light,
        }
        if self.annotations:  # only when on: a plain spec keeps the key it had before the switch
            inputs["annotations"] = True
        return inputs


# The Settings outputs the annotation files read (PNG colour aside): lit for the mask and
# matte, object_id for the object instances, shadow_free for its PNG.
ANNOTATION_OUTPUTS = ("lit", "object_id", "shadow_free")


def _json_default(value: Any) -> Any:
    return value.tolist() if hasattr(value, "tolist") else str(value)


def _digest(value: Any) -> str:
    """sha256 (16 hex digits) of a value's canonical JSON (sorted keys, numpy as lists)."""
    text = json.dumps(value, sort_keys=True, default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# A part's digest in records written before the part existed: what the spec then meant.
PART_DEFAULTS = {"output.annotations": _digest(False)[:12]}


def resolve_output(location: str | Path, base: Path) -> tuple[Path | None, str | None]:
    """(out_dir, out_url) for an output location: URLs are kept as they are, relative paths
    are taken relative to ``base``."""
    if isinstance(location, str) and is_url(location):
        return None, location
    path = Path(location)
    return (path if path.is_absolute() else base / path), None


def _local_output(location: str) -> str | None:
    """The local path of an output location that is one (a plain path, ``file://``/``local://``
    URLs, also chained), else None (an object store: not a file of this machine)."""
    if not is_url(location):
        return location
    last = location.split("::")[-1]
    for protocol in ("file://", "local://"):
        if last.startswith(protocol):
            return last[len(protocol) :]
    return None


MAX_LIGHTS = 16


def _light_count(table: dict[str, Any]) -> tuple[int, int]:
    """[light] count as a [low, high] range of suns per frame (an integer is both ends)."""
    value = table.get("count", 1)
    pair = [value, value] if is_int(value) else value
    if (
        not isinstance(pair, list)
        or len(pair) != 2
        or not all(is_int(v) for v in pair)
        or not 1 <= pair[0] <= pair[1] <= MAX_LIGHTS
    ):
        raise SpecError(
            f"light.count must be an integer or [low, high] integers in [1, {MAX_LIGHTS}] (suns per "
            f"frame), got {value!r}"
        )
    return int(pair[0]), int(pair[1])


def _table(data: dict[str, Any], key: str) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise SpecError(f"[{key}] must be a table, got {type(value).__name__}")
    return value


def _range(
    table: dict[str, Any], section: str, key: str, default: tuple[float, float]
) -> tuple[float, float]:
    value = table.get(key, list(default))
    if (
        not isinstance(value, (list, tuple))
        or len(value) != 2
        or not all(is_number(v) for v in value)
        or value[0] > value[1]
    ):
        raise SpecError(f"{section}.{key} must be [low, high] numbers with low <= high, got {value!r}")
    return float(value[0]), float(value[1])


# -- which keys each table takes ----------------------------------------------------------------
# A spec's shape, for the unknown-key check: a dict holds a table's keys (None: a value, or a
# table that is not ours to check, such as fsspec's storage_options); a one-element list holds
# the keys of each table of a list of tables, or a function of the table where its keys depend
# on its kind (a scene entry). Order is the order messages list the keys in.
Keys = dict[str, Any]
_KEYFRAME_KEYS: Keys = dict.fromkeys(("time", "eye", "target", "sun"))


def _scene_params(name: object) -> Keys | None:
    """A procedural scene's parameters (its builder's signature); None when the name is not
    a scene's (its own error comes later) or the builder takes any keyword."""
    from izbshadow import scenes

    builder = getattr(scenes, name, None) if isinstance(name, str) and name in scenes.ALL_NAMES else None
    if not callable(builder):
        return None
    parameters = inspect.signature(builder).parameters.values()
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters):
        return None
    return dict.fromkeys(p.name for p in parameters)


# The kinds of [[scenes]] entry, by the key that names each.
SCENE_KINDS = ("procedural", "mesh", "compose")
_COMPOSE_KEYS: Keys = dict.fromkeys(
    ("folder", "meshes", "count", "scale", "size", "rotation", "gap", "radius", "seed")
)


def _scene_keys(entry: dict[str, Any]) -> Keys:
    """A scene entry's keys: a procedural scene's, a mesh's or a composition's (all, while it
    names none or several: the entry's own error says so)."""
    kinds: dict[str, Keys] = {
        "procedural": {"procedural": None, "params": _scene_params(entry.get("procedural"))},
        "mesh": {"mesh": None, "scale": None},
        "compose": {"compose": _COMPOSE_KEYS},
    }
    named = [kind for kind in SCENE_KINDS if kind in entry]
    if len(named) != 1:
        return {key: sub for keys in kinds.values() for key, sub in keys.items()}
    return kinds[named[0]]


_SPEC_KEYS: Keys = {
    "seed": None,
    "frames": None,
    "output": dict.fromkeys(("dir", "png", "exr", "annotations", "storage_options")),
    "render": {
        "size": None,
        "spp": None,
        "methods": None,
        "settings": dict.fromkeys(f.name for f in fields(Settings) if f.name != "method"),
    },
    "scenes": [_scene_keys],
    "camera": {"azimuth": None, "elevation": None, "distance": None, "keyframes": [_KEYFRAME_KEYS]},
    "light": dict.fromkeys(("azimuth", "elevation", "count")),
}
# Keys that belong elsewhere, beyond the typos and misplaced keys found from _SPEC_KEYS.
_HINTS = {"render.settings.method": "render.methods picks the methods"}
_SCENE_HINTS = {
    "scale": "scale applies to mesh entries",
    "params": "params apply to procedural entries",
    "mesh": "an entry names one of a procedural scene, a mesh or a composition",
    "procedural": "an entry names one of a procedural scene, a mesh or a composition",
    "compose": "an entry names one of a procedural scene, a mesh or a composition",
}


def _homes(keys: Keys, path: str = "") -> dict[str, str]:
    """Each key of the fixed tables (not lists of tables) -> the dotted path it belongs at."""
    found: dict[str, str] = {}
    for key, sub in keys.items():
        where = f"{path}.{key}" if path else key
        found.setdefault(key, where)
        if isinstance(sub, dict):
            for inner, home in _homes(sub, where).items():
                found.setdefault(inner, home)
    return found


_HOMES = _homes(_SPEC_KEYS)


def _table_name(path: str) -> str:
    return "the top level" if not path else f"[{path}]" if path in _SPEC_KEYS else path


def _unknown_key(where: str, key: str, keys: Keys, path: str) -> str:
    """The message for one unknown key: the closest key of its table, else where a key of
    that name belongs, else every key the table takes."""
    what = "unknown key" if path else "unknown top-level key"
    if where in _HINTS:
        return f"{where}: {what}; {_HINTS[where]}"
    if path.startswith("scenes[") and "." not in path and "compose" in keys and key in _COMPOSE_KEYS:
        return f"{where}: {what}; {key} goes inside compose = {{ {key} = ... }}"
    close = difflib.get_close_matches(key, list(keys), n=1)
    if close:
        return f"{where}: {what}; did you mean {close[0]!r}?"
    home = _HOMES.get(key)
    if home is not None and home != where:
        return f"{where}: {what}; did you mean {home!r}?"
    if path.startswith("scenes[") and "." not in path and key in _SCENE_HINTS:
        return f"{where}: {what}; {_SCENE_HINTS[key]}"
    return f"{where}: {what}; {_table_name(path)} takes {', '.join(keys)}"


def _unknown_keys(table: dict[Any, Any], keys: Keys, path: str = "") -> list[str]:
    """A message for every key of ``table`` (and the tables inside it) that ``keys`` does not
    hold, named by its dotted path (``camera.keyframes[2].eyee``)."""
    problems = []
    for key, value in table.items():
        where = f"{path}.{key}" if path else str(key)
        if key not in keys:
            problems.append(_unknown_key(where, str(key), keys, path))
            continue
        sub = keys[key]
        if isinstance(sub, dict) and isinstance(value, dict):
            problems += _unknown_keys(value, sub, where)
        elif isinstance(sub, list) and isinstance(value, list):
            of_item: Keys | Callable[[dict[str, Any]], Keys] = sub[0]
            for i, item in enumerate(value):
                if isinstance(item, dict):
                    problems += _unknown_keys(
                        item, of_item(item) if callable(of_item) else of_item, f"{where}[{i}]"
                    )
    return problems


def check_keys(data: dict[str, Any]) -> None:
    """Refuse every key of a parsed spec that it does not take, at any depth (SpecError naming
    each by its dotted path, with the key it most likely meant)."""
    problems = _unknown_keys(data, _SPEC_KEYS)
    if len(problems) == 1:
        raise SpecError(problems[0])
    if problems:
        raise SpecError(f"{len(problems)} unknown keys in the spec:\n  " + "\n  ".join(problems))


def load_spec(
    source: str | Path | dict[str, Any],
    base_dir: Path | None = None,
    *,
    allow_outside_paths: bool = False,
) -> DatasetSpec:
    """Read and validate a spec from a TOML file path or an already-parsed dict.

    Parameters
    ----------
    source
        A TOML file, or a parsed spec.
    base_dir
        What relative paths are relative to; default the spec file's folder (for a dict, the
        working directory).
    allow_outside_paths
        Let the spec's paths lead outside that folder (see the module docstring). Leave it
        False for specs you did not write.

    Raises
    ------
    SpecError
        Naming the key, for any mistake; :class:`SpecPathError` for a path outside the folder.
    """
    if isinstance(source, dict):
        data, base = source, base_dir or Path.cwd()
    else:
        path = Path(source)
        try:
            data = tomllib.loads(path.read_text())
        except FileNotFoundError as exc:
            raise SpecError(f"spec file {path} does not exist") from exc
        except tomllib.TOMLDecodeError as exc:
            raise SpecError(f"spec file {path} is not valid TOML: {exc}") from exc
        base = base_dir or path.resolve().parent
    # Every key first, so a typo is named as one rather than as a missing key's default.
    check_keys(data)
    paths = PathRule(base.resolve(), allow_outside_paths)
    frames = data.get("frames", 1)
    if not is_int(frames) or frames < 1:
        raise SpecError(f"frames must be a positive integer, got {frames!r}")
    if frames > MAX_FRAMES:
        raise SpecError(f"frames = {frames} is over the most a spec may hold, {MAX_FRAMES:,} (2**63 - 1)")
    seed = data.get("seed", 0)
    if not is_int(seed) or seed < 0:
        raise SpecError(f"seed must be a non-negative integer, got {seed!r}")

    output = _table(data, "output")
    location = output.get("dir", "dataset")
    if not isinstance(location, str) or not location:
        raise SpecError(f"output.dir must be a folder path or an fsspec URL string, got {location!r}")
    local = _local_output(location)
    if local is not None:
        paths.resolve(local, "output.dir")
    out_dir, out_url = resolve_output(location, base)
    storage_options = output.get("storage_options", {})
    if not isinstance(storage_options, dict):
        raise SpecError("output.storage_options must be a table of fsspec filesystem options")
    if storage_options and out_url is None:
        raise SpecError("output.storage_options are for fsspec URLs; output.dir is a local path")
    png, exr = bool(output.get("png", True)), bool(output.get("exr", True))
    if not (png or exr):
        raise SpecError("output.png and output.exr are both false: nothing would be written")
    annotations = output.get("annotations", False)
    if not isinstance(annotations, bool):
        raise SpecError(f"output.annotations must be true or false, got {annotations!r}")

    render = _table(data, "render")
    size = render.get("size", [256, 256])
    if not isinstance(size, (list, tuple)) or len(size) != 2 or not all(is_int(v) and v > 0 for v in size):
        raise SpecError(f"render.size must be [width, height] positive integers, got {size!r}")
    methods = render.get("methods", ["izb"])
    if not isinstance(methods, list) or not methods or any(m not in METHODS for m in methods):
        raise SpecError(f"render.methods must be a non-empty list drawn from {METHODS}, got {methods!r}")
    overrides = render.get("settings", {})
    if not isinstance(overrides, dict):
        raise SpecError(f"render.settings must be a table of Settings fields, got {overrides!r}")
    overrides = dict(overrides)
    if "spp" in render and "spp" in overrides:
        raise SpecError("render.spp and render.settings.spp are both given: keep one")
    if "spp" in render:
        overrides["spp"] = render["spp"]
    for key in ("lut_resolution", "shadow_map_bias", "background"):
        if isinstance(overrides.get(key), list):
            overrides[key] = tuple(overrides[key])
    try:
        settings = Settings(**overrides)
    except (TypeError, ValueError) as exc:
        raise SpecError(f"render.settings: {exc}") from exc
    needed = {"color"} if png else set()
    if exr:
        needed |= {"lit", "position", "normal", "color"}  # the EXR's channels
    unread = sorted(needed - set(settings.outputs if settings.outputs is not None else needed))
    if unread:
        raise SpecError(
            f"render.settings.outputs = {list(settings.outputs or ())} leaves out {unread}, which "
            "the PNG (color) and EXR (lit, position, normal, color) files need: add them, or leave "
            "outputs out (the spec then reads back what its files need)"
        )
    if "shadow_map" in methods and settings.spp != 1:
        raise SpecError("render.methods includes shadow_map, which needs spp = 1; drop it or set spp = 1")
    if annotations:
        _check_annotations(methods, settings)

    entries = data.get("scenes")
    if not isinstance(entries, list) or not entries:
        raise SpecError("scenes must be a non-empty list of [[scenes]] tables")
    scenes = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict) or sum(kind in entry for kind in SCENE_KINDS) != 1:
            raise SpecError(
                f"scenes[{i}] needs exactly one of 'procedural' (a name), 'mesh' (a file) or 'compose' "
                "(a table: objects from mesh files scattered on a ground)"
            )
        if "compose" in entry:
            from izbshadow.dataset import composed

            try:
                compose = composed.parse(entry["compose"], f"scenes[{i}].compose", base, paths)
            except SpecError:
                raise
            except IzbValueError as exc:  # its messages name the key already
                raise SpecError(str(exc)) from exc
            scenes.append(SceneEntry(compose=compose))
        elif "procedural" in entry:
            from izbshadow.scenes import ALL_NAMES

            name = entry["procedural"]
            if not isinstance(name, str) or name not in ALL_NAMES:
                close = difflib.get_close_matches(name, ALL_NAMES, n=1) if isinstance(name, str) else []
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise SpecError(
                    f"scenes[{i}].procedural = {name!r} is not a scene; {hint}"
                    f"choose one of {', '.join(ALL_NAMES)}"
                )
            params = entry.get("params", {})
            if not isinstance(params, dict):
                raise SpecError(
                    f"scenes[{i}].params must be a table of the scene's parameters, got {params!r}"
                )
            scenes.append(SceneEntry(procedural=name, params=dict(params)))
        else:
            from izbshadow.scenes.composition import load_prototype
            from izbshadow.scenes.meshes import gltf_resources

            value = entry["mesh"]
            if not isinstance(value, str) or not value:
                raise SpecError(f"scenes[{i}].mesh must be a mesh file path, got {value!r}")
            mesh = paths.resolve(value, f"scenes[{i}].mesh")
            if not mesh.is_file():
                raise SpecError(f"scenes[{i}].mesh = {value!r}: no such file {mesh}")
            for resource in gltf_resources(mesh):
                paths.check(
                    resource, f"scenes[{i}].mesh = {value!r}: {mesh.name} names {resource.name!r}, which"
                )
            scale = entry.get("scale", 1.0)
            if not is_number(scale) or scale <= 0:
                raise SpecError(f"scenes[{i}].scale must be a positive number, got {scale!r}")
            try:  # read once per process now, so a broken file stops the spec here
                load_prototype(mesh)
            except IzbValueError as exc:
                raise SpecError(f"scenes[{i}].mesh: {exc}") from exc
            scenes.append(SceneEntry(mesh=mesh, scale=float(scale)))

    camera = _table(data, "camera")
    light_table = _table(data, "light")
    if "keyframes" in camera:
        # The keyframes set every view and sun: jitter ranges beside them would be ignored.
        ignored = [f"camera.{k}" for k in camera if k != "keyframes"] + [f"light.{k}" for k in light_table]
        if ignored:
            raise SpecError(
                f"{', '.join(ignored)}: no effect with camera.keyframes (each keyframe sets the view "
                f"and its sun); drop {'it' if len(ignored) == 1 else 'them'}, or the keyframes for "
                "random views"
            )
        keys = camera["keyframes"]
        if not isinstance(keys, list) or not keys:
            raise SpecError("camera.keyframes must be a non-empty list of tables")
        for k, key in enumerate(keys):
            if not isinstance(key, dict):
                raise SpecError(f"camera.keyframes[{k}] must be a table {{time, eye, target, sun}}")
            missing = {"time", "eye", "target", "sun"} - set(key)
            if missing:
                raise SpecError(f"camera.keyframes[{k}] is missing {sorted(missing)}")
            if not is_number(key["time"]):
                raise SpecError(f"camera.keyframes[{k}].time must be a number, got {key['time']!r}")
            for name, length, what in (
                ("eye", 3, "[x, y, z]"),
                ("target", 3, "[x, y, z]"),
                ("sun", 2, "[azimuth, elevation] in degrees"),
            ):
                value = key[name]
                if (
                    not isinstance(value, (list, tuple))
                    or len(value) != length
                    or not all(is_number(v) for v in value)
                ):
                    raise SpecError(f"camera.keyframes[{k}].{name} must be {what} numbers, got {value!r}")
    else:
        camera = {
            "azimuth": _range(camera, "camera", "azimuth", (0.0, 0.0)),
            "elevation": _range(camera, "camera", "elevation", (0.0, 0.0)),
            "distance": _range(camera, "camera", "distance", (1.0, 1.0)),
        }
    light = {
        "azimuth": _range(light_table, "light", "azimuth", (0.0, 360.0)),
        "elevation": _range(light_table, "light", "elevation", (20.0, 60.0)),
    }
    light_count = _light_count(light_table)
    if light_count[1] > 1:  # only then: a one-sun spec keeps the digest it had before counts
        light["count"] = light_count
        if output.get("annotations") is True:
            raise SpecError(
                f"light.count = {light_table['count']!r} gives frames several suns, and "
                "output.annotations annotates one sun's shadows: set light.count = 1, or "
                "output.annotations = false (each sun's masks are in its EXR)"
            )
    return DatasetSpec(
        frames=frames,
        seed=seed,
        out_dir=out_dir,
        out_url=out_url,
        storage_options=dict(storage_options),
        png=png,
        exr=exr,
        size=(int(size[0]), int(size[1])),
        methods=tuple(methods),
        settings=settings,
        scenes=tuple(scenes),
        camera=camera,
        light=light,
        source=data,
        annotations=annotations,
    )


def _check_annotations(methods: list[str], settings: Settings) -> None:
    """Refuse what output.annotations cannot annotate: who casts each shadow (a shadow
    instance is the set of pixels it names) comes from the IZB's visibility tests alone."""
    if methods != ["izb"]:
        raise SpecError(
            f"output.annotations annotates the IZB's exact shadows, and render.methods = {methods!r} "
            'would add frames without them: set render.methods = ["izb"] (render the shadow_map '
            "baseline from a second spec), or output.annotations = false"
        )
    unread = sorted(set(ANNOTATION_OUTPUTS) - set(settings.outputs or ANNOTATION_OUTPUTS))
    if unread:
        raise SpecError(
            f"render.settings.outputs = {list(settings.outputs or ())} leaves out {unread}, which "
            "output.annotations needs (lit: the shadow mask and matte, object_id: the object "
            "instances, shadow_free: its PNG): add them, or leave outputs out"
        )
    try:
        import pycocotools.mask  # noqa: F401  (RLE-encodes the instance masks)
    except ImportError as exc:
        raise SpecError(
            'output.annotations writes COCO RLE masks with pycocotools: pip install "izbshadow[annotations]"'
            " (or pycocotools), or set output.annotations = false"
        ) from exc
