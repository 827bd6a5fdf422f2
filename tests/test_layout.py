"""GL tier: the one GPU layout (izbshadow/pipeline/layout.py) is what the compiled programs
use: every storage block at its binding, every sampler at its unit, the structs the host
sizes as wide as the GPU lays them out."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import moderngl
import numpy as np
import pytest
from geometry import cards_scene

import izbshadow as izb
from izbshadow import scenes
from izbshadow.errors import IzbOverflowWarning
from izbshadow.gl.preprocess import define_lines
from izbshadow.pipeline import layout
from izbshadow.result import COUNTER_NAMES

pytestmark = [pytest.mark.gl]

GLSL = Path(__file__).resolve().parents[1] / "glsl"

# Frames that between them compile every program of the pipeline.
FRAMES = [
    ("sun", {"light_walk": "raster"}),
    ("sun", {"spp": 32, "light_walk": "raster"}),
    ("sun", {"spp": 8, "insertion": "exact", "light_walk": "compute"}),
    ("sun", {"light_walk": "compute"}),
    ("sun", {"light_walk": "hybrid"}),
    ("sun", {"spp": 32, "light_walk": "hybrid"}),
    ("sun", {"method": "shadow_map", "pcf": 3}),
    ("point", {"light_walk": "raster"}),
    # The conservative z-prepass and the builds that read it, both insertions.
    ("sun", {"conservative_prepass": True}),
    ("sun", {"spp": 32, "insertion": "exact", "mask_test": "exact", "conservative_prepass": True}),
    ("point", {"spp": 8, "mask_test": "exact", "conservative_prepass": True}),
    ("sun", {"cascades": 1, "hot_spots": True}),
]


@pytest.fixture(scope="module")
def compiled(session_renderer, gl_context) -> list[tuple[str, dict[str, object]]]:
    """Every program the pipeline compiled for FRAMES and speed-of-light measurements, with
    its blocks' bindings and its samplers' units, read while the context is current."""
    renderer = session_renderer
    renderer.resize(64, 48)
    ps = scenes.get("wires", triangles=300)
    lights = {"sun": ps.light, "point": izb.PointLight((0.0, 6.0, 0.0))}
    for light, changes in FRAMES:
        settings = izb.Settings(light_resolution=64, **changes)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IzbOverflowWarning)
            renderer.render(ps.scene, ps.camera, lights[light], settings)
    renderer.speed_of_light(ps.scene, ps.camera, ps.light, izb.Settings(light_resolution=64), repeats=1)
    for spp in (1, 32):
        renderer.speed_of_light(
            ps.scene, ps.camera, ps.light, izb.Settings(spp=spp, light_resolution=64), repeats=1
        )
    # Attribution (Settings.occluders): the blockers block, in every walk.
    for walk in ("raster", "compute", "hybrid"):
        settings = izb.Settings(light_resolution=64, light_walk=walk, cascades=1, occluders=True)
        renderer.render(ps.scene, ps.camera, ps.light, settings)
    # A textured scene: the G-buffer's shading attributes and the shade pass's texture fetch.
    textured = scenes.get("ground_sphere_textured", triangles=500)
    renderer.render(textured.scene, textured.camera, textured.light, izb.Settings(light_resolution=64))
    # An alpha-tested scene: the surface records and textures, in every walk and the speed of light.
    cards = cards_scene(cards=2)
    for spp in (1, 32):
        for walk in ("raster", "compute", "hybrid"):
            settings = izb.Settings(spp=spp, light_resolution=64, light_walk=walk, cascades=1)
            renderer.render(cards, ps.camera, ps.light, settings)
        renderer.speed_of_light(
            cards, ps.camera, ps.light, izb.Settings(spp=spp, light_resolution=64), repeats=1
        )
    out = []
    with gl_context.ctx:
        for files, program in renderer.pipeline.shaders.compiled():
            found: dict[str, object] = {}
            for name in program:
                member = program[name]
                if isinstance(member, moderngl.StorageBlock):
                    found[name] = ("block", member.binding)
                elif isinstance(member, moderngl.Uniform) and name in layout.SAMPLERS:
                    found[name] = ("sampler", member.value)
            out.append((files, found))
    return out


def test_every_storage_block_is_at_its_layout_binding(compiled) -> None:
    seen: set[str] = set()
    wrong = []
    for files, found in compiled:
        for name, (kind, binding) in found.items():
            if kind != "block":
                continue
            seen.add(name)
            expected = layout.STORAGE_BLOCKS.get(name)
            if expected is None or binding != expected:
                wrong.append(f"{files}: block {name} at binding {binding}, layout says {expected}")
    print(f"{len(compiled)} programs, {len(seen)} storage blocks checked")
    assert not wrong, "\n".join(wrong)
    assert seen == set(layout.STORAGE_BLOCKS), f"never compiled: {set(layout.STORAGE_BLOCKS) - seen}"


def test_every_sampler_is_at_its_layout_unit(compiled) -> None:
    seen: set[str] = set()
    for files, found in compiled:
        for name, (kind, unit) in found.items():
            if kind == "sampler":
                seen.add(name)
                assert unit == layout.SAMPLERS[name], f"{files}: {name} at unit {unit}"
    assert seen == set(layout.SAMPLERS)


def _struct(file: str, name: str) -> str:
    match = re.search(rf"struct {name} \{{[^}}]*\}};", (GLSL / file).read_text())
    assert match, f"struct {name} not found in glsl/{file}"
    return match.group(0)


@pytest.mark.parametrize(
    "file, name, nbytes",
    [
        ("bounds.comp", "Slot", layout.SLOT_UINTS * 4),
        ("light_walk.comp", "LargeFootprint", layout.LARGE_FOOTPRINT_BYTES),
        ("triangle_cull.comp", "CullGroup", layout.CULL_GROUP_BYTES),
    ],
)
def test_struct_strides_on_the_gpu_are_the_layouts(gl_context, file, name, nbytes) -> None:
    """Copy element 0 of an array of the shader's own struct over element 1 of a buffer
    numbered word by word: element 1 starts where the copied numbering starts again."""
    source = "\n".join(
        [
            "#version 430",
            *define_lines(layout.glsl_defines()),
            "layout(local_size_x = 1) in;",
            _struct(file, name),
            f"layout(std430, binding = 0) buffer Probe {{ {name} items[]; }};",
            "void main() { items[1] = items[0]; }",
        ]
    )
    ctx = gl_context.ctx
    with ctx:
        words = 4 * nbytes // 4
        buffer = ctx.buffer(np.arange(words, dtype=np.uint32).tobytes())
        shader = ctx.compute_shader(source)
        try:
            buffer.bind_to_storage_buffer(0)
            shader.run(1)
            ctx.finish()
            data = np.frombuffer(buffer.read(), np.uint32)
        finally:
            shader.release()
            buffer.release()
    stride_words = int(np.flatnonzero(data[1:] == 0)[0]) + 1
    assert stride_words * 4 == nbytes, f"struct {name}: GPU stride {stride_words * 4} bytes"


@pytest.mark.parametrize("resolution", [16, 123])
def test_grid_texels_on_the_gpu_are_the_hosts(gl_context, resolution) -> None:
    """glsl/common/light_space.glsl's tiled grid_texel and the host's grid_images agree: each
    texel (x, y) of two grids stores its row-major number there, and the host reads it back
    at row y, column x; the tiles' padding stays untouched."""
    source = "\n".join(
        [
            "#version 430",
            *define_lines(layout.glsl_defines()),
            "layout(local_size_x = 1) in;",
            (GLSL / "common" / "light_space.glsl").read_text(),
            "layout(std430, binding = 0) buffer Probe { uint values[]; };",
            "void main() {",
            "    ivec2 t = ivec2(gl_WorkGroupID.xy);",
            "    uint grid = gl_WorkGroupID.z * grid_texels();",
            "    int number = (int(gl_WorkGroupID.z) * u_light_res + t.y) * u_light_res + t.x;",
            "    values[grid_texel(grid, t)] = uint(number) + 1u;",
            "}",
        ]
    )
    texels = layout.grid_texels(resolution)
    assert texels % 64 == 0 and texels >= resolution**2
    ctx = gl_context.ctx
    with ctx:
        buffer = ctx.buffer(reserve=2 * texels * 4)
        buffer.clear()
        shader = ctx.compute_shader(source)
        try:
            shader["u_light_res"] = resolution
            buffer.bind_to_storage_buffer(0)
            shader.run(resolution, resolution, 2)
            ctx.finish()
            stored = np.frombuffer(buffer.read(), np.uint32)
        finally:
            shader.release()
            buffer.release()
    images = layout.grid_images(stored, resolution)
    expected = np.arange(1, 2 * resolution**2 + 1, dtype=np.uint32).reshape(2, resolution, resolution)
    np.testing.assert_array_equal(images, expected)
    assert np.count_nonzero(stored) == 2 * resolution**2


def test_no_shader_restates_a_binding_or_unit() -> None:
    literal = re.compile(r"binding\s*=\s*\d")
    found = [
        f"{path.relative_to(GLSL)}:{number}: {line.strip()}"
        for path in sorted(GLSL.rglob("*"))
        if path.is_file()
        for number, line in enumerate(path.read_text().splitlines(), 1)
        if literal.search(line)
    ]
    assert not found, "literal bindings (use the layout's BINDING_* / UNIT_*):\n" + "\n".join(found)


def test_every_public_counter_has_a_slot() -> None:
    assert set(COUNTER_NAMES) <= set(layout.COUNTER_SLOTS)
    assert len(layout.COUNTER_SLOTS) <= layout.COUNTER_CAPACITY
    defines = layout.glsl_defines()
    assert [defines[f"CTR_{name.upper()}"] for name in layout.COUNTER_SLOTS] == list(
        range(len(layout.COUNTER_SLOTS))
    )


def test_set_uniforms_tells_a_vec4_array_of_four_from_a_mat4(gl_context) -> None:
    """A (4, 4) numpy value is a mat4 (uploaded transposed, column-major) or a vec4[4] (row by
    row), as the shader declares it: the hot-spot rectangles are a vec4[MAX_HOT_SPOTS]."""
    from izbshadow.gl.dispatch import set_uniforms

    source = "\n".join(
        [
            "#version 430",
            "layout(local_size_x = 1) in;",
            "uniform vec4 u_rects[4];",
            "uniform mat4 u_matrix;",
            "layout(std430, binding = 0) buffer Probe { vec4 values[]; };",
            "void main() {",
            "    for (int i = 0; i < 4; ++i) values[i] = u_rects[i];",
            "    for (int i = 0; i < 4; ++i) values[4 + i] = u_matrix[i];",
            "}",
        ]
    )
    values = np.arange(16, dtype=np.float64).reshape(4, 4)
    ctx = gl_context.ctx
    with ctx:
        buffer = ctx.buffer(reserve=8 * 16)
        shader = ctx.compute_shader(source)
        try:
            set_uniforms(shader, {"u_rects": values, "u_matrix": values})
            buffer.bind_to_storage_buffer(0)
            shader.run(1)
            ctx.finish()
            data = np.frombuffer(buffer.read(), np.float32).reshape(8, 4)
        finally:
            shader.release()
            buffer.release()
    assert np.array_equal(data[:4], values)  # vec4[i] = row i
    assert np.array_equal(data[4:], values.T)  # mat4 column i = the matrix's column i
