"""Tests for izbshadow.gl.shaders: the #include/#define preprocessor and the program cache."""

from __future__ import annotations

import re

import moderngl
import numpy as np
import pytest

from izbshadow.errors import ShaderCompileError
from izbshadow.gl.shaders import PreprocessedSource, ShaderLibrary, glsl_root, preprocess

_LINE_RE = re.compile(r"^#line (\d+) (\d+)$")


def dict_loader(files: dict[str, str]):
    return files.__getitem__


def logical_origins(pre: PreprocessedSource) -> list[tuple[str, int] | None]:
    """Replay the driver's #line bookkeeping: (file, line) of every output line."""
    result: list[tuple[str, int] | None] = []
    string, line = 0, 1
    for text in pre.text.split("\n")[:-1]:
        match = _LINE_RE.match(text)
        if match:
            result.append(None)
            line, string = int(match.group(1)), int(match.group(2))
            continue
        result.append(pre.locate(string, line))
        line += 1
    return result


# --------------------------------------------------------------------------- no-GL tier


def test_defines_follow_version_sorted_and_formatted() -> None:
    files = {"a.frag": "// header comment\n\n#version 430\nvoid main() {}\n"}
    pre = preprocess(
        "a.frag",
        {
            "Z_FLOAT": 2.0,
            "A_BOOL": True,
            "B_OFF": False,
            "C_INT": 7,
            "D_STR": "vec3(1)",
            "E_SMALL": 1e-20,
            "F_NEG": -3,
        },
        loader=dict_loader(files),
    )
    lines = pre.text.split("\n")
    assert lines[0] == "#version 430"
    assert lines[1:8] == [
        "#define A_BOOL 1",
        "#define B_OFF 0",
        "#define C_INT 7",
        "#define D_STR vec3(1)",
        "#define E_SMALL 1e-20",
        "#define F_NEG -3",
        "#define Z_FLOAT 2.0",
    ]
    assert lines[8] == "#line 4 0"
    assert lines[9] == "void main() {}"
    assert pre.files == ("a.frag",)
    assert pre.origin(10) == ("a.frag", 4)


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (1.0, "1.0"),
        (0.5, "0.5"),
        (1e30, "1e+30"),
        (3, "3"),
        (True, "1"),
        (np.float32(2.0), "2.0"),
        (np.int64(5), "5"),
        (np.bool_(False), "0"),
        ("", ""),
    ],
)
def test_define_number_formatting(value: object, text: str) -> None:
    pre = preprocess("x.comp", {"V": value}, loader=dict_loader({"x.comp": "#version 430\n"}))
    assert f"#define V {text}".rstrip() in pre.text.split("\n")


@pytest.mark.parametrize(
    ("defines", "error"),
    [({"1BAD": 1}, ValueError), ({"INF": float("inf")}, ValueError), ({"LIST": [1]}, TypeError)],
    ids=["bad name", "infinite value", "list value"],
)
def test_bad_define_values(defines, error) -> None:
    load = dict_loader({"x.comp": "#version 430\n"})
    with pytest.raises(error):
        preprocess("x.comp", defines, loader=load)


NESTED = {
    "main.frag": "#version 430\n"
    '#include "common/a.glsl"\n'
    "out vec4 color;\n"
    '#include "common/b.glsl"\n'
    '#include "common/a.glsl"\n'
    "void main() { color = vec4(fa() + fb()); }\n",
    "common/a.glsl": "// a\nfloat fa() { return 1.0; }\n",
    "common/b.glsl": '#include "common/a.glsl"\n#include "common/c.glsl"\nfloat fb() { return fc(); }\n',
    "common/c.glsl": '#include "common/b.glsl"\nfloat fc() { return 2.0; }\n',
}


def test_nested_includes_once_rule_and_line_markers() -> None:
    pre = preprocess("main.frag", loader=dict_loader(NESTED))
    assert pre.files == ("main.frag", "common/a.glsl", "common/b.glsl", "common/c.glsl")
    assert pre.text.count("float fa()") == 1
    assert pre.text.count("float fb()") == 1
    assert pre.text.count("float fc()") == 1  # c includes b again: a cycle, cut by once rule
    assert "#include" not in pre.text
    lines = pre.text.split("\n")
    assert lines[1] == "#line 2 0"
    assert lines[2] == "#line 1 1"
    assert lines[5] == "#line 3 0"
    # The driver's view (#line replay) and the physical-line table agree everywhere,
    # and each copied line equals its original line.
    for index, where in enumerate(logical_origins(pre)):
        if where is None:
            continue
        assert pre.origin(index + 1) == where, (index, lines[index])
        file, line = where
        assert NESTED[file].split("\n")[line - 1] == lines[index] or lines[index] == ""
    main_line = lines.index("void main() { color = vec4(fa() + fb()); }") + 1
    assert pre.origin(main_line) == ("main.frag", 6)
    fc_line = lines.index("float fc() { return 2.0; }") + 1
    assert logical_origins(pre)[fc_line - 1] == ("common/c.glsl", 2)


def test_include_in_conditional_resynchronises_lines() -> None:
    files = {
        "m.vert": '#version 430\n#ifdef NOPE\n#include "common/x.glsl"\n#endif\nvoid main() {}\n',
        "common/x.glsl": "float x1;\nfloat x2;\nfloat x3;\n",
    }
    pre = preprocess("m.vert", loader=dict_loader(files))
    lines = pre.text.split("\n")
    endif = lines.index("#endif")
    assert lines[endif + 1] == "#line 5 0"
    assert pre.origin(endif + 3) == ("m.vert", 5)


def test_missing_include_names_file_and_line() -> None:
    files = {"m.frag": '#version 430\n\n#include "common/nope.glsl"\n'}
    with pytest.raises(ShaderCompileError) as info:
        preprocess("m.frag", loader=dict_loader(files))
    assert info.value.file == "m.frag"
    assert info.value.line == 3
    assert "common/nope.glsl" in str(info.value)
    assert "m.frag:3" in str(info.value)


NO_VERSION = {"m.frag": "/* a\n b */\nvoid main() {}\n", "empty.frag": "// nothing\n"}


def test_missing_version_is_an_error() -> None:
    with pytest.raises(ShaderCompileError) as info:
        preprocess("m.frag", loader=dict_loader(NO_VERSION))
    assert (info.value.file, info.value.line) == ("m.frag", 3)


def test_a_file_of_comments_only_needs_a_version() -> None:
    with pytest.raises(ShaderCompileError, match="#version"):
        preprocess("empty.frag", loader=dict_loader(NO_VERSION))


def test_version_in_include_is_an_error() -> None:
    files = {"m.frag": '#version 430\n#include "i.glsl"\n', "i.glsl": "\n#version 430\n"}
    with pytest.raises(ShaderCompileError) as info:
        preprocess("m.frag", loader=dict_loader(files))
    assert (info.value.file, info.value.line) == ("i.glsl", 2)


def test_commented_include_is_left_alone() -> None:
    files = {"m.frag": '#version 430\n// #include "nope.glsl"\n/*\n#include "nope.glsl"\n*/\n'}
    pre = preprocess("m.frag", loader=dict_loader(files))
    assert pre.files == ("m.frag",)


def test_glsl_root_is_the_shader_folder() -> None:
    root = glsl_root()
    assert root.name == "glsl"
    assert root.is_dir()


def test_default_loader_names_a_missing_shader() -> None:
    with pytest.raises(ShaderCompileError) as info:
        preprocess("no/such/shader.frag")
    assert info.value.file == "no/such/shader.frag"


def test_default_loader_refuses_paths_outside_the_shader_folder() -> None:
    with pytest.raises(ValueError):
        preprocess("../outside.frag")


# ------------------------------------------------------------------------------ GL tier


@pytest.fixture(scope="module")
def ctx():
    try:
        context = moderngl.create_context(standalone=True, backend="egl", require=430)
    except Exception as exc:  # no EGL / no GL 4.3 on this machine
        pytest.skip(f"no OpenGL 4.3 EGL context: {exc}")
    yield context
    context.release()


@pytest.fixture
def gl(ctx):
    yield ctx
    assert ctx.error == "GL_NO_ERROR"


VERT = "#version 430\nin vec2 pos;\nvoid main() { gl_Position = vec4(pos, 0.0, 1.0); }\n"
GL_FILES = {
    "quad.vert": VERT,
    "ok.frag": '#version 430\n#include "common/color.glsl"\nout vec4 c;\n'
    "void main() { c = COLOR * SCALE; }\n",
    "common/color.glsl": "#define COLOR vec4(1.0, 0.5, 0.25, 1.0)\n",
    "bad_inc.frag": '#version 430\n#include "common/broken.glsl"\nout vec4 c;\n'
    "void main() { c = vec4(broken()); }\n",
    "common/broken.glsl": "// line 1\nfloat broken() {\n    float x = 1.0 +;\n    return x;\n}\n",
    "bad_main.frag": '#version 430\n#include "common/color.glsl"\n// 3\n// 4\nout vec4 c;\n'
    "void main() {\n    c = COLOR\n}\n",
    "undeclared.frag": '#version 430\n#include "common/color.glsl"\nout vec4 c;\nvoid main() { c = nope; }\n',
    "undeclared_inc.frag": '#version 430\nout vec4 c;\n#include "common/undeclared.glsl"\n'
    "void main() { c = vec4(f()); }\n",
    "common/undeclared.glsl": "float f() {\n    return undefined_thing;\n}\n",
    "bad.comp": '#version 430\nlayout(local_size_x = 1) in;\n#include "common/broken.glsl"\n'
    "void main() { broken(); }\n",
    "ok.comp": "#version 430\nlayout(local_size_x = 8) in;\n"
    "layout(std430, binding = 0) buffer B { float v[]; };\n"
    "void main() { v[gl_GlobalInvocationID.x] = SCALE; }\n",
}


def test_program_compiles_and_is_cached(gl) -> None:
    lib = ShaderLibrary(gl, loader=dict_loader(GL_FILES))
    prog = lib.program("quad.vert", "ok.frag", defines={"SCALE": 0.5}, label="ok")
    assert isinstance(prog, moderngl.Program)
    assert lib.program("quad.vert", "ok.frag", defines={"SCALE": 0.5}) is prog
    assert lib.cache_size == 1
    other = lib.program("quad.vert", "ok.frag", defines={"SCALE": 2.0})
    assert other is not prog
    comp = lib.compute("ok.comp", {"SCALE": 1})
    assert lib.compute("ok.comp", {"SCALE": 1}) is comp
    assert lib.cache_size == 3
    lib.release()


def test_error_in_included_file(gl) -> None:
    lib = ShaderLibrary(gl, loader=dict_loader(GL_FILES))
    with pytest.raises(ShaderCompileError) as info:
        lib.program("quad.vert", "bad_inc.frag")
    err = info.value
    assert (err.file, err.line) == ("common/broken.glsl", 3)
    assert err.source_line == "    float x = 1.0 +;"
    assert "float x = 1.0 +;" in str(err)
    assert str(err).startswith("common/broken.glsl:3: ")
    assert err.log
    assert lib.cache_size == 0
    lib.release()


def test_error_in_included_file_compute(gl) -> None:
    lib = ShaderLibrary(gl, loader=dict_loader(GL_FILES))
    with pytest.raises(ShaderCompileError) as info:
        lib.compute("bad.comp", {"UNUSED": True})
    assert (info.value.file, info.value.line) == ("common/broken.glsl", 3)
    assert "float x = 1.0 +;" in str(info.value)
    lib.release()


def test_error_in_main_file_after_include(gl) -> None:
    lib = ShaderLibrary(gl, loader=dict_loader(GL_FILES))
    with pytest.raises(ShaderCompileError) as info:
        lib.program("quad.vert", "bad_main.frag", defines={"A": 1, "B": 2.5})
    # The syntax error is reported where the parser notices it: the closing brace.
    assert info.value.file == "bad_main.frag"
    assert info.value.line in (7, 8)
    assert info.value.source_line == GL_FILES["bad_main.frag"].split("\n")[info.value.line - 1]
    lib.release()


# Mesa reports source string 0 for semantic errors whatever #line said; the
# library must still find the right file and line.
def test_semantic_error_line_is_mapped(gl) -> None:
    lib = ShaderLibrary(gl, loader=dict_loader(GL_FILES))
    with pytest.raises(ShaderCompileError) as info:
        lib.program("quad.vert", "undeclared.frag")
    assert (info.value.file, info.value.line) == ("undeclared.frag", 4)
    assert "nope" in str(info.value)
    lib.release()


def test_semantic_error_line_in_an_included_file_is_mapped(gl) -> None:
    lib = ShaderLibrary(gl, loader=dict_loader(GL_FILES))
    with pytest.raises(ShaderCompileError) as info:
        lib.program("quad.vert", "undeclared_inc.frag")
    assert (info.value.file, info.value.line) == ("common/undeclared.glsl", 2)
    assert info.value.source_line == "    return undefined_thing;"
    lib.release()


def test_link_error_names_files(gl) -> None:
    files = {
        "v.vert": "#version 430\nout vec3 v;\nvoid main() { gl_Position = vec4(0.0); v = vec3(0.0); }\n",
        "f.frag": "#version 430\nin vec4 v;\nout vec4 c;\nvoid main() { c = v; }\n",
    }
    lib = ShaderLibrary(gl, loader=dict_loader(files))
    with pytest.raises(ShaderCompileError) as info:
        lib.program("v.vert", "f.frag")
    assert "v.vert" in str(info.value) and "f.frag" in str(info.value)
    assert info.value.log
    lib.release()


def test_release_is_idempotent(gl) -> None:
    lib = ShaderLibrary(gl, loader=dict_loader(GL_FILES))
    lib.program("quad.vert", "ok.frag", defines={"SCALE": 1.0})
    lib.compute("ok.comp", {"SCALE": 1.0})
    assert lib.cache_size == 2
    lib.release()
    assert lib.cache_size == 0
    lib.release()
    assert lib.cache_size == 0


def test_a_missing_define_points_at_the_guard_in_its_include(gl) -> None:
    """A pass that forgets a define its include needs fails at that include's #error line
    (Mesa words it 'preprocessor error'), not somewhere in the entry shader."""
    from izbshadow.pipeline.layout import glsl_defines

    lib = ShaderLibrary(gl, defines=glsl_defines())
    defines = {"FRUSTUM_LAYOUT": 0, "LIGHT_POSITIONAL": 0, "LIGHT_SPOT": 0, "SPP": 1}
    with pytest.raises(ShaderCompileError) as info:
        lib.compute("light_walk.comp", {**defines, "STAGE": 1, "ZCULL": 1, "INLINE_WALKS": 1, "HYBRID": 0})
    err = info.value
    assert err.file is not None and err.file.startswith("common/") and err.line is not None
    lines = (glsl_root() / err.file).read_text().splitlines()
    assert lines[err.line - 1].startswith("#error") and "must be defined" in str(err)
    lib.release()
