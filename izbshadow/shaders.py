"""GLSL loading, ``#include``/``#define`` preprocessing and a compiled-program cache.

:func:`preprocess` inlines ``#include "path"`` (relative to :func:`glsl_root`, each
file once per program), injects defines after ``#version`` and writes ``#line``
markers; :class:`ShaderLibrary` compiles, caches and maps driver errors back to the
original file and line.

Includes are resolved textually, before the driver evaluates ``#if`` blocks: an
include inside a skipped ``#ifdef`` still uses up that file's single inclusion.
"""

from __future__ import annotations

import contextlib
import math
import numbers
import posixpath
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import moderngl
import numpy as np

from izbshadow.errors import IzbValueError, ShaderCompileError

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable

__all__ = ["PreprocessedSource", "ShaderLibrary", "glsl_root", "preprocess"]

Loader = Callable[[str], str]

_INCLUDE_RE = re.compile(r'^\s*#\s*include\s+"([^"]*)"\s*$')
_VERSION_RE = re.compile(r"^\s*#\s*version\b")
_BRANCH_RE = re.compile(r"^\s*#\s*(?:else|elif|endif)\b")
_BLOCK_RE = re.compile(r"/\*.*?\*/")
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_STAGE_RE = re.compile(r"^(\w+)\n=+\n", re.M)
# First-error patterns: Mesa, NVIDIA, AMD / Intel (Windows) / Apple.
_ERROR_RES = (
    re.compile(r"^\s*(\d+):(\d+)\(\d+\):\s*error:\s*(.*)$", re.M),
    re.compile(r"^\s*(\d+)\((\d+)\)\s*:\s*error\b[^:]*:\s*(.*)$", re.M | re.I),
    re.compile(r"^\s*ERROR:\s*(\d+):(\d+):\s*(.*)$", re.M),
)


def glsl_root() -> Path | Traversable:
    """Return the folder shader files are read from.

    Returns
    -------
    pathlib.Path or importlib.resources.abc.Traversable
        ``izbshadow/glsl`` package data when installed from a wheel, otherwise the
        ``glsl/`` folder at the root of the source checkout.
    """
    try:
        packaged = resources.files("izbshadow") / "glsl"
        if packaged.is_dir():
            return packaged
    except (ModuleNotFoundError, TypeError, OSError):
        pass
    return Path(__file__).resolve().parent.parent / "glsl"


def _normalize(name: str) -> str:
    """Return ``name`` as a clean relative POSIX path or raise ``IzbValueError``."""
    norm = posixpath.normpath(name.replace("\\", "/"))
    if not name or norm.startswith(("/", "../")) or norm in (".", ".."):
        raise IzbValueError(f"shader path {name!r} must be relative to the GLSL root")
    return norm


def _default_loader(name: str) -> str:
    node = glsl_root()
    for part in name.split("/"):
        node = node / part
    return node.read_text(encoding="utf-8")


def _format_define(name: str, value: object) -> str:
    """Return one ``#define`` line; floats always get a ``.`` or exponent."""
    if not _NAME_RE.match(name):
        raise IzbValueError(f"define name {name!r} is not a GLSL identifier")
    if isinstance(value, (bool, np.bool_)):
        text = "1" if value else "0"
    elif isinstance(value, numbers.Integral):
        text = str(int(value))
    elif isinstance(value, numbers.Real):
        number = float(value)
        if not math.isfinite(number):
            raise IzbValueError(f"define {name} = {value!r} is not a finite number")
        text = repr(number)
        if not any(c in text for c in ".eE"):
            text += ".0"
    elif isinstance(value, str):
        if "\n" in value or "\r" in value:
            raise IzbValueError(f"define {name} must be a single line, got {value!r}")
        text = value
    else:
        raise TypeError(f"define {name}: expected bool, int, float or str, got {type(value)}")
    return f"#define {name} {text}".rstrip()


def _define_lines(defines: Mapping[str, object] | None) -> tuple[str, ...]:
    return tuple(_format_define(k, defines[k]) for k in sorted(defines or {}))


def _strip_comments(line: str, in_block: bool) -> tuple[str, bool]:
    """Return the code part of ``line`` and whether a ``/*`` comment is still open."""
    if in_block:
        end = line.find("*/")
        if end < 0:
            return "", True
        line = " " + line[end + 2 :]
    line = _BLOCK_RE.sub(" ", line)
    cut = min((i for i in (line.find("//"), line.find("/*")) if i >= 0), default=-1)
    if cut < 0:
        return line, False
    return line[:cut], line.startswith("/*", cut)


def _located(file: str, line: int, source_line: str | None, what: str, log: str = "") -> ShaderCompileError:
    shown = f"{file}:{line}: {what}" + (f"\n    {source_line}" if source_line is not None else "")
    return ShaderCompileError(shown, file=file, line=line, source_line=source_line, log=log)


def _split_lines(text: str) -> list[str]:
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return lines


@dataclass(frozen=True)
class PreprocessedSource:
    """GLSL text after preprocessing, with the table that maps it back to files.

    Attributes
    ----------
    text : str
        The GLSL given to the driver.
    files : tuple of str
        ``files[i]`` is the file whose ``#line`` source-string number is ``i``;
        ``files[0]`` is the main file.
    sources : tuple of str
        Original text of each file in ``files``.
    origins : tuple
        For each line of ``text``, ``(file index, line)`` or ``None`` for lines the
        preprocessor generated (``#define`` and ``#line``).
    """

    text: str
    files: tuple[str, ...]
    sources: tuple[str, ...] = field(default=(), repr=False, compare=False)
    origins: tuple[tuple[int, int] | None, ...] = field(default=(), repr=False, compare=False)

    def locate(self, string_number: int, line: int) -> tuple[str, int]:
        """Map a driver-reported ``(source string number, line)`` to ``(file, line)``.

        Unknown string numbers map to the main file.
        """
        if 0 <= string_number < len(self.files):
            return self.files[string_number], line
        return self.files[0], line

    def origin(self, output_line: int) -> tuple[str, int] | None:
        """Return ``(file, line)`` for 1-based physical line ``output_line`` of ``text``."""
        if 1 <= output_line <= len(self.origins):
            entry = self.origins[output_line - 1]
            if entry is not None:
                return self.files[entry[0]], entry[1]
        return None

    def source_line(self, file: str, line: int) -> str | None:
        """Return the original text of ``line`` (1-based) in ``file``, if it exists."""
        if file not in self.files or not self.sources:
            return None
        lines = _split_lines(self.sources[self.files.index(file)])
        return lines[line - 1] if 1 <= line <= len(lines) else None

    @property
    def flat_text(self) -> str:
        """``text`` with the ``#line`` markers blanked: drivers then report physical lines."""
        lines = self.text.split("\n")
        for i, entry in enumerate(self.origins):
            if entry is None and lines[i].startswith("#line "):
                lines[i] = ""
        return "\n".join(lines)


class _Builder:
    def __init__(self, loader: Loader) -> None:
        self.loader = loader
        self.files: list[str] = []
        self.sources: list[str] = []
        self.out: list[str] = []
        self.origins: list[tuple[int, int] | None] = []

    def emit(self, text: str, origin: tuple[int, int] | None = None) -> None:
        self.out.append(text)
        self.origins.append(origin)

    def add(self, name: str, text: str) -> tuple[int, list[str]]:
        self.files.append(name)
        self.sources.append(text)
        return len(self.files) - 1, _split_lines(text)

    def expand(self, fid: int, lines: list[str], start: int, in_block: bool) -> bool:
        """Emit ``lines[start:]`` of file ``fid``, inlining includes; return comment state."""
        name, dirty = self.files[fid], False
        for index in range(start, len(lines)):
            raw, lineno = lines[index], index + 1
            code, in_block_after = _strip_comments(raw, in_block)
            match, in_block = _INCLUDE_RE.match(code), in_block_after
            if match is not None:
                try:
                    child = _normalize(match.group(1))
                except IzbValueError as exc:
                    raise _located(name, lineno, raw, str(exc)) from None
                if child in self.files:  # included before (or a cycle): once rule
                    self.emit("", (fid, lineno))
                    continue
                try:
                    text = self.loader(child)
                except (OSError, LookupError) as exc:
                    raise _located(name, lineno, raw, f"cannot include {child!r}: not found") from exc
                cid, child_lines = self.add(child, text)
                self.emit(f"#line 1 {cid}")
                if self.expand(cid, child_lines, 0, False):
                    raise ShaderCompileError(
                        f"{child}: unterminated /* comment", file=child, line=len(child_lines)
                    )
                self.emit(f"#line {lineno + 1} {fid}")
                dirty = True
                continue
            if fid != 0 and _VERSION_RE.match(code):
                raise _located(name, lineno, raw, "included files must not contain #version")
            self.emit(raw, (fid, lineno))
            if dirty and _BRANCH_RE.match(code):
                # Lines of a skipped #if block still count; resynchronise after it.
                self.emit(f"#line {lineno + 1} {fid}")
        return in_block


def preprocess(
    name: str,
    defines: Mapping[str, object] | None = None,
    *,
    loader: Loader | None = None,
) -> PreprocessedSource:
    """Resolve includes and inject defines into the shader file ``name``.

    Parameters
    ----------
    name : str
        Main file, relative to :func:`glsl_root` (e.g. ``"gbuffer.vert"``).
    defines : mapping, optional
        ``NAME -> value``; written sorted by name right after ``#version``. ``bool``
        becomes ``1``/``0``, floats always carry a ``.`` or exponent, strings are verbatim.
    loader : callable, optional
        ``loader(path) -> text``; defaults to reading from :func:`glsl_root`. It may
        raise ``OSError`` or ``LookupError`` (e.g. ``KeyError``) for missing files.

    Returns
    -------
    PreprocessedSource

    Raises
    ------
    ShaderCompileError
        The main file is missing or lacks ``#version``, an include is missing or
        contains ``#version``.
    """
    load = loader or _default_loader
    main = _normalize(name)
    header = _define_lines(defines)
    try:
        text = load(main)
    except (OSError, LookupError) as exc:
        raise ShaderCompileError(f"{main}: cannot read shader ({exc})", file=main) from exc
    builder = _Builder(load)
    fid, lines = builder.add(main, text)
    in_block = False
    for index, raw in enumerate(lines):
        code, in_block = _strip_comments(raw, in_block)
        if not code.strip():
            continue
        if not _VERSION_RE.match(code):
            raise _located(main, index + 1, raw, "the main shader file must start with #version")
        builder.emit(raw, (fid, index + 1))
        for define in header:
            builder.emit(define)
        builder.emit(f"#line {index + 2} {fid}")
        builder.expand(fid, lines, index + 1, in_block)
        break
    else:
        raise ShaderCompileError(f"{main}: the main shader file has no #version line", file=main)
    return PreprocessedSource(
        "\n".join(builder.out) + "\n",
        tuple(builder.files),
        tuple(builder.sources),
        tuple(builder.origins),
    )


def _parse_log(message: str) -> tuple[str | None, str, tuple[int, int, str] | None]:
    """Split a moderngl error into stage header, driver log and its first error.

    moderngl formats failures as ``"GLSL Compiler failed\n\n<stage>\n====\n<log>"``
    (``<stage>`` is e.g. ``fragment_shader``) or ``"GLSL Linker failed\n\nProgram\n..."``.
    The first error is ``(source string, line, message)`` or ``None``.
    """
    match = _STAGE_RE.search(message)
    stage = match.group(1) if match else None
    log = (message[match.end() :] if match else message).strip()
    found = [m for regex in _ERROR_RES if (m := regex.search(log)) is not None]
    if not found:
        return stage, log, None
    first = min(found, key=lambda m: m.start())
    return stage, log, (int(first.group(1)), int(first.group(2)), first.group(3).strip())


def _compile_error(
    message: str, pre: dict[str, PreprocessedSource], make: Callable[[dict[str, str]], Any]
) -> ShaderCompileError:
    """Turn a moderngl error into a :class:`ShaderCompileError` on the original source."""
    stage, log, parsed = _parse_log(message)
    if stage is None and len(pre) == 1:
        stage = next(iter(pre))
    if stage not in pre:
        files = ", ".join(p.files[0] for p in pre.values())
        return ShaderCompileError(f"linking {files} failed:\n{log}", log=log)
    source = pre[stage]
    if parsed is None:
        return ShaderCompileError(f"{source.files[0]}: {log}", file=source.files[0], log=log)
    # Mesa reports string 0 for semantic errors whatever #line said, so recompile
    # without the markers and map the physical line through the origin table.
    where = None
    try:
        make({k: (p.flat_text if k == stage else p.text) for k, p in pre.items()}).release()
    except moderngl.Error as exc:
        again, _, flat = _parse_log(str(exc))
        if again in (stage, None) and flat is not None:
            where = source.origin(flat[1])
    file, line = where or source.locate(parsed[0], parsed[1])
    return _located(file, line, source.source_line(file, line), parsed[2], log)


class ShaderLibrary:
    """Compiles and caches GL programs; owns them and releases them.

    Parameters
    ----------
    ctx : moderngl.Context
        Context the programs are created in.
    loader : callable, optional
        ``loader(path) -> text`` passed to :func:`preprocess`.

    Notes
    -----
    Programs are keyed by their stage file names and defines; ``label`` is not part
    of the key and is applied only when a program is first built. Nothing is released
    from ``__del__``: call :meth:`release`. The library stays usable afterwards.
    """

    def __init__(self, ctx: moderngl.Context, loader: Loader | None = None) -> None:
        self.ctx = ctx
        self._loader = loader
        self._cache: dict[tuple, moderngl.Program | moderngl.ComputeShader] = {}

    @property
    def cache_size(self) -> int:
        """Number of compiled programs held."""
        return len(self._cache)

    def program(
        self,
        vertex: str,
        fragment: str | None = None,
        geometry: str | None = None,
        defines: Mapping[str, object] | None = None,
        label: str | None = None,
    ) -> moderngl.Program:
        """Return the program built from the given stage files, compiling it once.

        Raises
        ------
        ShaderCompileError
            Compilation or linking failed; ``file``/``line`` point at the original source.
        """
        names = {"vertex_shader": vertex, "fragment_shader": fragment, "geometry_shader": geometry}
        stages = {k: v for k, v in names.items() if v is not None}
        return self._get("program", stages, defines, label, lambda src: self.ctx.program(**src))

    def compute(
        self,
        name: str,
        defines: Mapping[str, object] | None = None,
        label: str | None = None,
    ) -> moderngl.ComputeShader:
        """Return the compute shader built from ``name``, compiling it once.

        Raises
        ------
        ShaderCompileError
            Compilation failed; ``file``/``line`` point at the original source.
        """
        return self._get(
            "compute",
            {"compute_shader": name},
            defines,
            label,
            lambda src: self.ctx.compute_shader(src["compute_shader"]),
        )

    def release(self) -> None:
        """Release every cached program. Safe to call more than once."""
        cache, self._cache = self._cache, {}
        for obj in cache.values():
            obj.release()

    def _get(
        self,
        kind: str,
        stages: dict[str, str],
        defines: Mapping[str, object] | None,
        label: str | None,
        make: Callable[[dict[str, str]], Any],
    ) -> Any:
        define_key = _define_lines(defines)
        key = (kind, tuple((k, _normalize(v)) for k, v in stages.items()), define_key)
        cached = self._cache.get(key)
        if cached is not None:
            return cached
        pre = {k: preprocess(v, defines, loader=self._loader) for k, v in stages.items()}
        try:
            obj = make({k: p.text for k, p in pre.items()})
        except moderngl.Error as exc:
            raise _compile_error(str(exc), pre, make) from exc
        if label is not None and getattr(self.ctx, "supports_labels", False):
            with contextlib.suppress(Exception):  # labels are a debugging aid only
                obj.label = label
        self._cache[key] = obj
        return obj
