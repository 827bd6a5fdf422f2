"""A ctypes OSMesa backend for moderngl (glcontext has none).

:func:`create_osmesa_loader` makes an off-screen Mesa context current on a small
owned RGBA buffer and returns an :class:`OSMesaLoader`, which moderngl accepts as
``moderngl.create_context(standalone=True, context=loader)``: moderngl resolves
GL entry points through ``load_opengl_function``, calls ``__enter__``/``__exit__``
for ``with ctx:`` and ``release`` from ``ctx.release()``.

The context is current on the calling thread only (OSMesa contexts are
thread-local, like every GL context).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

# Values from Mesa's GL/osmesa.h (checked against libosmesa6-dev 22.3).
OSMESA_FORMAT = 0x22
OSMESA_RGBA = 0x1908  # GL_RGBA
OSMESA_DEPTH_BITS = 0x30
OSMESA_STENCIL_BITS = 0x31
OSMESA_ACCUM_BITS = 0x32
OSMESA_PROFILE = 0x33
OSMESA_CORE_PROFILE = 0x34
OSMESA_CONTEXT_MAJOR_VERSION = 0x36
OSMESA_CONTEXT_MINOR_VERSION = 0x37
GL_UNSIGNED_BYTE = 0x1401

ENV_LIBRARY = "IZBSHADOW_OSMESA_LIBRARY"
DEFAULT_LIBRARIES = ("libOSMesa.so.8", "libOSMesa.so.6")
BUFFER_SIZE = 16  # the owned colour buffer is BUFFER_SIZE x BUFFER_SIZE RGBA8

# OSMesaContext handle -> live loader, so __exit__ can restore an outer context.
_LIVE: dict[int, OSMesaLoader] = {}


class OSMesaUnavailable(RuntimeError):
    """libOSMesa could not be loaded or refused to create a context."""


def _load_library() -> ctypes.CDLL:
    path = os.environ.get(ENV_LIBRARY, "").strip()
    if path:
        candidates: tuple[str, ...] = (path,)
    else:
        found = ctypes.util.find_library("OSMesa")
        candidates = DEFAULT_LIBRARIES + ((found,) if found else ())
    errors = []
    for name in candidates:
        try:
            lib = ctypes.CDLL(name)
        except OSError as exc:
            errors.append(f"{name}: {exc}")
            continue
        missing = [
            sym
            for sym in (
                "OSMesaCreateContextAttribs",
                "OSMesaMakeCurrent",
                "OSMesaGetProcAddress",
                "OSMesaDestroyContext",
                "OSMesaGetCurrentContext",
            )
            if not hasattr(lib, sym)
        ]
        if missing:
            errors.append(f"{name}: lacks {', '.join(missing)} (OSMesa older than Mesa 12?)")
            continue
        _declare(lib)
        return lib
    raise OSMesaUnavailable("cannot load libOSMesa (" + "; ".join(errors) + ")")


def _declare(lib: ctypes.CDLL) -> None:
    vp = ctypes.c_void_p
    lib.OSMesaCreateContextAttribs.argtypes = [ctypes.POINTER(ctypes.c_int), vp]
    lib.OSMesaCreateContextAttribs.restype = vp
    lib.OSMesaMakeCurrent.argtypes = [vp, vp, ctypes.c_uint, ctypes.c_int, ctypes.c_int]
    lib.OSMesaMakeCurrent.restype = ctypes.c_ubyte
    lib.OSMesaGetProcAddress.argtypes = [ctypes.c_char_p]
    lib.OSMesaGetProcAddress.restype = vp
    lib.OSMesaDestroyContext.argtypes = [vp]
    lib.OSMesaDestroyContext.restype = None
    lib.OSMesaGetCurrentContext.argtypes = []
    lib.OSMesaGetCurrentContext.restype = vp


def _candidate_versions(require: int) -> list[tuple[int, int]]:
    """Core-profile versions to ask for, newest first: 4.5, then 4.3 (or what ``require`` needs)."""
    wanted = {(4, 5), (4, 3), (require // 100, (require % 100) // 10)}
    return sorted((v for v in wanted if v[0] * 100 + v[1] * 10 >= require), reverse=True)


class OSMesaLoader:
    """Owns one OSMesa context and its colour buffer; the loader moderngl talks to."""

    def __init__(self, lib: ctypes.CDLL, handle: int, version: tuple[int, int]) -> None:
        self._lib = lib
        self._handle: int | None = handle
        self.version = version  # the core-profile version that was requested and granted
        self._buffer = (ctypes.c_ubyte * (BUFFER_SIZE * BUFFER_SIZE * 4))()
        self._outer: list[int | None] = []
        self.destroy_count = 0
        _LIVE[handle] = self

    @property
    def released(self) -> bool:
        return self._handle is None

    def make_current(self) -> None:
        if self._handle is None:
            raise OSMesaUnavailable("the OSMesa context was destroyed")
        ok = self._lib.OSMesaMakeCurrent(
            self._handle, self._buffer, GL_UNSIGNED_BYTE, BUFFER_SIZE, BUFFER_SIZE
        )
        if not ok:
            raise OSMesaUnavailable("OSMesaMakeCurrent failed")

    # --- what moderngl calls -------------------------------------------------
    def load_opengl_function(self, name: str) -> int:
        return self._lib.OSMesaGetProcAddress(name.encode("ascii")) or 0

    def __enter__(self) -> OSMesaLoader:
        self._outer.append(self._lib.OSMesaGetCurrentContext())
        self.make_current()
        return self

    def __exit__(self, *exc: object) -> None:
        outer = self._outer.pop() if self._outer else None
        if outer and outer != self._handle and outer in _LIVE:
            _LIVE[outer].make_current()

    def release(self) -> None:
        """Destroy the OSMesa context; later calls do nothing."""
        handle, self._handle = self._handle, None
        if handle is None:
            return
        _LIVE.pop(handle, None)
        if self._lib.OSMesaGetCurrentContext() == handle:
            self._lib.OSMesaMakeCurrent(None, None, 0, 0, 0)
        self._lib.OSMesaDestroyContext(handle)
        self.destroy_count += 1


def create_osmesa_loader(require: int = 430) -> OSMesaLoader:
    """Create a core-profile OSMesa context (4.5, else 4.3) and make it current.

    Raises :class:`OSMesaUnavailable` with the reason when that is impossible.
    """
    lib = _load_library()
    tried = []
    for major, minor in _candidate_versions(require):
        attrs = [
            OSMESA_FORMAT, OSMESA_RGBA,
            OSMESA_DEPTH_BITS, 24,
            OSMESA_STENCIL_BITS, 8,
            OSMESA_ACCUM_BITS, 0,
            OSMESA_PROFILE, OSMESA_CORE_PROFILE,
            OSMESA_CONTEXT_MAJOR_VERSION, major,
            OSMESA_CONTEXT_MINOR_VERSION, minor,
            0,
        ]  # fmt: skip
        handle = lib.OSMesaCreateContextAttribs((ctypes.c_int * len(attrs))(*attrs), None)
        if not handle:
            tried.append(f"{major}.{minor}")
            continue
        loader = OSMesaLoader(lib, handle, (major, minor))
        try:
            loader.make_current()
        except Exception:
            loader.release()
            raise
        return loader
    raise OSMesaUnavailable(
        "OSMesaCreateContextAttribs refused a core-profile context "
        f"(asked for {', '.join(tried) or 'nothing'}; need GL {require})"
    )
