"""GLSL ``#include``/``#define`` preprocessing with a map back to the original files.

:func:`preprocess` inlines ``#include "path"`` (relative to :func:`glsl_root`, each
file once per program), injects defines after ``#version`` and writes ``#line``
markers; :class:`PreprocessedSource` maps driver line numbers back to file and line.

Includes are resolved textually, before the driver evaluates ``#if`` blocks: an
include inside a skipped ``#ifdef`` still uses up that file's single inclusion.
"""

from __future__ import annotations

import math
import numbers
import posixpath
import re
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from izbshadow.errors import IzbValueError, ShaderCompileError

if TYPE_CHECKING:
    if sys.version_info >= (3, 11):
        from importlib.resources.abc import Traversable
    else:
        from importlib.abc import Traversable

__all__ = ["Loader", "PreprocessedSource", "glsl_root", "preprocess"]

Loader = Callable[[str], str]

_INCLUDE_RE = re.compile(r'^\s*#\s*include\s+"([^"]*)"\s*$')
_VERSION_RE = re.compile(r"^\s*#\s*version\b")
_BRANCH_RE = re.compile(r"^\s*#\s*(?:else|elif|endif)\b")
_BLOCK_RE = re.compile(r"/\*.*?\*/")
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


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
    return Path(__file__).resolve().parents[2] / "glsl"


def normalize_path(name: str) -> str:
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


def define_lines(defines: Mapping[str, object] | None) -> tuple[str, ...]:
    """The ``#define`` lines of ``defines``, sorted by name (a program cache key)."""
    given = defines or {}
    return tuple(_format_define(k, given[k]) for k in sorted(given))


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


def located_error(
    file: str, line: int, source_line: str | None, what: str, log: str = ""
) -> ShaderCompileError:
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
                    child = normalize_path(match.group(1))
                except IzbValueError as exc:
                    raise located_error(name, lineno, raw, str(exc)) from None
                if child in self.files:  # included before (or a cycle): once rule
                    self.emit("", (fid, lineno))
                    continue
                try:
                    text = self.loader(child)
                except (OSError, LookupError) as exc:
                    raise located_error(name, lineno, raw, f"cannot include {child!r}: not found") from exc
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
                raise located_error(name, lineno, raw, "included files must not contain #version")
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
    main = normalize_path(name)
    header = define_lines(defines)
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
            raise located_error(main, index + 1, raw, "the main shader file must start with #version")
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
