"""Tests for izbshadow.gl.context: EGL/OSMesa creation, fallback, adoption, errors.

OSMesa and the broken-library cases run in subprocesses, so that one process
never mixes an EGL and an OSMesa context and a crash would show as a failed
exit status rather than kill pytest.
"""

from __future__ import annotations

import ctypes.util
import json
import os
import struct
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import moderngl
import pytest

from izbshadow.errors import IzbContextError, IzbValueError
from izbshadow.gl import context as ctxmod
from izbshadow.gl.context import (
    PIPELINE_EXTENSIONS,
    GLContext,
    adopt_context,
    create_context,
    timers_meaningful,
)

REPO = Path(__file__).resolve().parents[1]
ENV_VARS = ("IZBSHADOW_BACKEND", "IZBSHADOW_EGL_LIBRARY", "IZBSHADOW_OSMESA_LIBRARY")

COMPUTE_SRC = """
#version 430
layout(local_size_x = 4) in;
layout(std430, binding = 0) buffer Out { uint values[]; };
void main() {
    uint i = gl_GlobalInvocationID.x;
    values[i] = i * 3u + 1u;
}
"""


def _egl_or_skip() -> GLContext:
    try:
        return create_context("egl")
    except IzbContextError as exc:
        pytest.skip(f"no EGL OpenGL 4.3 context on this machine: {exc.attempts}")


def _osmesa_available() -> bool:
    for name in ("libOSMesa.so.8", "libOSMesa.so.6"):
        try:
            ctypes.CDLL(name)
            return True
        except OSError:
            pass
    return ctypes.util.find_library("OSMesa") is not None


needs_osmesa = pytest.mark.skipif(
    not _osmesa_available(),
    reason="libOSMesa is not installed (apt-get install libosmesa6)",
)


def _run_compute(ctx: moderngl.Context) -> tuple[int, ...]:
    program = ctx.compute_shader(COMPUTE_SRC)
    buf = ctx.buffer(reserve=8 * 4)
    buf.bind_to_storage_buffer(0)
    program.run(group_x=2)
    values = struct.unpack("8I", buf.read())
    buf.release()
    program.release()
    return values


EXPECTED = tuple(i * 3 + 1 for i in range(8))


@pytest.fixture
def clean_env(monkeypatch: pytest.MonkeyPatch) -> None:
    for var in ENV_VARS:
        monkeypatch.delenv(var, raising=False)


def _subprocess(code: str, **env: str) -> dict:
    """Run ``code`` in a fresh interpreter; it must print one JSON line last."""
    full_env = {k: v for k, v in os.environ.items() if k not in ENV_VARS}
    full_env.update(env)
    full_env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH", "")) if p)
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        env=full_env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, (
        f"subprocess exited {proc.returncode}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


OSMESA_CHILD = f"""
    import json, struct
    from izbshadow.gl.context import create_context
    glc = create_context()
    ctx = glc.ctx
    prog = ctx.compute_shader({COMPUTE_SRC!r})
    buf = ctx.buffer(reserve=32)
    buf.bind_to_storage_buffer(0)
    prog.run(group_x=2)
    values = list(struct.unpack("8I", buf.read()))
    error = ctx.error
    info = glc.device_info()
    loader = ctx.mglo._context
    glc.release()
    glc.release()
    print(json.dumps({{
        "backend": glc.backend, "values": values, "error": error,
        "version_code": info["version_code"], "gl_version": info["gl_version"],
        "requested": list(loader.version), "destroy_count": loader.destroy_count,
        "released": glc.released,
    }}))
"""


# --- EGL ------------------------------------------------------------------------


@pytest.fixture
def egl(clean_env: None) -> Iterator[GLContext]:
    """A fresh EGL context, released (and checked released) afterwards."""
    glc = _egl_or_skip()
    try:
        yield glc
    finally:
        glc.release()
    assert glc.released


@pytest.mark.gl
def test_egl_context_is_owned_and_at_least_430(egl: GLContext) -> None:
    assert egl.backend == "egl"
    assert egl.owned is True
    assert not egl.released
    assert egl.ctx.version_code >= 430


@pytest.mark.gl
def test_egl_device_info_keys_and_types(egl: GLContext) -> None:
    info = egl.device_info()
    expected_keys = {
        "backend", "gl_version", "renderer", "vendor", "glsl_version", "version_code",
        "extensions", "limits", "timers_meaningful", "software",
    }  # fmt: skip
    assert set(info) == expected_keys
    assert info["backend"] == "egl"
    assert info["version_code"] == egl.ctx.version_code
    assert isinstance(info["gl_version"], str) and info["gl_version"]
    assert isinstance(info["renderer"], str) and info["renderer"]
    assert isinstance(info["vendor"], str)
    assert str(info["glsl_version"])[:1].isdigit()
    assert set(info["extensions"]) == set(PIPELINE_EXTENSIONS)
    assert all(isinstance(v, bool) for v in info["extensions"].values())


@pytest.mark.gl
def test_egl_device_info_limits_meet_gl_43(egl: GLContext) -> None:
    limits = egl.device_info()["limits"]
    assert limits["max_texture_size"] >= 1024
    assert limits["max_ssbo_block_size"] >= 1 << 24  # GL 4.3 minimum is 2**27
    count = limits["max_compute_work_group_count"]
    assert isinstance(count, tuple) and len(count) == 3 and min(count) >= 65535
    assert limits["max_compute_work_group_invocations"] >= 1024


@pytest.mark.gl
def test_software_renderers_have_no_meaningful_timers(egl: GLContext) -> None:
    info = egl.device_info()
    renderer = info["renderer"].lower()
    software = any(s in renderer for s in ("llvmpipe", "softpipe", "swrast"))
    assert info["software"] is software
    assert info["timers_meaningful"] is (not software)
    assert timers_meaningful(egl.ctx) is (not software)
    assert timers_meaningful(egl) is (not software)


@pytest.mark.gl
def test_egl_context_runs_compute(egl: GLContext) -> None:
    assert _run_compute(egl.ctx) == EXPECTED
    assert egl.ctx.error == "GL_NO_ERROR"


@pytest.mark.gl
def test_release_twice_is_harmless(clean_env: None) -> None:
    glc = _egl_or_skip()
    assert glc.ctx.error == "GL_NO_ERROR"
    glc.release()
    glc.release()
    assert glc.released
    with pytest.raises(IzbContextError, match="released"):
        glc.device_info()


# --- backend selection and errors ----------------------------------------------------


def test_bogus_backend_env_lists_allowed_values(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IZBSHADOW_BACKEND", "bogus")
    with pytest.raises(IzbContextError) as info:
        create_context()
    message = str(info.value)
    assert "bogus" in message
    for value in ("egl", "osmesa", "auto"):
        assert value in message


def test_bogus_backend_argument_is_value_error(clean_env: None) -> None:
    with pytest.raises(IzbValueError, match="allowed values"):
        create_context("vulkan")


def test_backend_order_by_default_is_egl_then_osmesa(clean_env: None) -> None:
    assert ctxmod._backend_order(None) == ("egl", "osmesa")


@pytest.mark.parametrize(
    ("argument", "order"), [(None, ("osmesa",)), ("egl", ("egl",)), ("auto", ("egl", "osmesa"))]
)
def test_backend_order_under_izbshadow_backend(
    monkeypatch: pytest.MonkeyPatch, clean_env: None, argument, order
) -> None:
    """The environment (case-insensitive) chooses when the argument does not."""
    monkeypatch.setenv("IZBSHADOW_BACKEND", "OSMesa")
    assert ctxmod._backend_order(argument) == order


def test_both_backends_unavailable_subprocess() -> None:
    result = _subprocess(
        """
        import json
        from izbshadow.gl.context import create_context
        from izbshadow.errors import IzbContextError
        try:
            create_context()
        except IzbContextError as exc:
            print(json.dumps({"message": str(exc), "attempts": exc.attempts}))
        else:
            print(json.dumps({"message": None, "attempts": []}))
        """,
        IZBSHADOW_EGL_LIBRARY="/nonexistent/libEGL.so.1",
        IZBSHADOW_OSMESA_LIBRARY="/nonexistent/libOSMesa.so.8",
    )
    assert result["message"] is not None, "a context was created from nonexistent libraries"
    assert [a[0] for a in result["attempts"]] == ["egl", "osmesa"]
    assert all(reason for _, reason in result["attempts"])
    message = result["message"]
    assert "/nonexistent/libEGL.so.1" in message
    assert "/nonexistent/libOSMesa.so.8" in message
    for package in ("libegl1", "libegl-mesa0", "libgl1-mesa-dri", "libEGL_nvidia", "libosmesa6"):
        assert package in message


def test_broken_egl_library_forced_egl_subprocess() -> None:
    # An existing file that is not libEGL: glcontext must fail cleanly, not crash.
    result = _subprocess(
        """
        import json
        from izbshadow.gl.context import create_context
        from izbshadow.errors import IzbContextError
        try:
            create_context()
        except IzbContextError as exc:
            print(json.dumps({"attempts": exc.attempts}))
        else:
            print(json.dumps({"attempts": None}))
        """,
        IZBSHADOW_BACKEND="egl",
        IZBSHADOW_EGL_LIBRARY=str(Path(__file__).resolve()),
    )
    assert result["attempts"] is not None
    assert [a[0] for a in result["attempts"]] == ["egl"]


# --- OSMesa ------------------------------------------------------------------------


@pytest.mark.gl
@needs_osmesa
def test_forced_osmesa_runs_compute_subprocess() -> None:
    result = _subprocess(OSMESA_CHILD, IZBSHADOW_BACKEND="osmesa")
    assert result["backend"] == "osmesa"
    assert result["version_code"] >= 430
    assert "Core Profile" in result["gl_version"]
    assert result["values"] == list(EXPECTED)
    assert result["error"] == "GL_NO_ERROR"
    assert result["destroy_count"] == 1  # destroyed exactly once despite two release() calls
    assert result["released"] is True


@pytest.mark.gl
@needs_osmesa
def test_auto_falls_back_to_osmesa_when_egl_broken_subprocess() -> None:
    result = _subprocess(OSMESA_CHILD, IZBSHADOW_EGL_LIBRARY="/nonexistent/libEGL.so.1")
    assert result["backend"] == "osmesa"
    assert result["values"] == list(EXPECTED)
    assert result["error"] == "GL_NO_ERROR"


@pytest.mark.gl
@needs_osmesa
def test_osmesa_too_high_requirement_subprocess() -> None:
    result = _subprocess(
        """
        import json
        from izbshadow.gl.context import create_context
        from izbshadow.errors import IzbContextError
        try:
            create_context("osmesa", require=990)
        except IzbContextError as exc:
            print(json.dumps({"attempts": exc.attempts}))
        else:
            print(json.dumps({"attempts": None}))
        """
    )
    assert result["attempts"] is not None
    assert [a[0] for a in result["attempts"]] == ["osmesa"]
    assert "990" in result["attempts"][0][1]


# --- adopt_context -------------------------------------------------------------------


@pytest.mark.gl
def test_adopt_context_leaves_caller_context_alive(clean_env: None) -> None:
    try:
        caller = moderngl.create_context(standalone=True, backend="egl", require=430)
    except Exception as exc:
        pytest.skip(f"no EGL OpenGL 4.3 context on this machine: {exc}")
    try:
        glc = adopt_context(caller)
        assert glc.backend == "caller"
        assert glc.owned is False
        assert glc.ctx is caller
        assert glc.device_info()["backend"] == "caller"
        glc.release()
        glc.release()
        assert glc.released
        # The caller's context still works after our release().
        assert _run_compute(caller) == EXPECTED
        assert caller.error == "GL_NO_ERROR"
    finally:
        caller.release()


@pytest.mark.gl
def test_adopt_context_rejects_low_version(clean_env: None) -> None:
    try:
        caller = moderngl.create_context(standalone=True, backend="egl", require=430)
    except Exception as exc:
        pytest.skip(f"no EGL OpenGL 4.3 context on this machine: {exc}")
    try:
        with pytest.raises(IzbContextError) as info:
            adopt_context(caller, require=999)
        message = str(info.value)
        assert str(caller.version_code) in message
        assert "999" in message
        assert caller.error == "GL_NO_ERROR"
    finally:
        caller.release()


def test_adopt_context_rejects_non_context() -> None:
    with pytest.raises(IzbValueError):
        adopt_context(object())  # type: ignore[arg-type]
