"""The per-frustum triangle cull (``Settings.frustum_culling``, glsl/triangle_cull.comp).

It may only leave out triangles that the raster's geometry stage would drop itself, and keeps
the others in the scene's order, so the mask and the work counts must not change, for every
light kind; the triangles it keeps are counted, and a scene drawn in several chunks (one
storage block each) keeps the same triangles and their scene indices.
"""

from __future__ import annotations

import numpy as np
import pytest
from geometry import SPOT

import izbshadow as izb
from izbshadow import scenes

pytestmark = [pytest.mark.gl]

LIGHTS = {
    "sun": None,
    "spot": SPOT,
    "point, six frusta": izb.PointLight(position=(0.5, 1.2, 0.3)),
}


@pytest.mark.parametrize("spp", [1, 32])
@pytest.mark.parametrize("light_name", list(LIGHTS))
def test_culling_changes_what_is_drawn_not_the_mask(renderer, light_name, spp) -> None:
    renderer.resize(96, 72)
    ps = scenes.get("ground_sphere", triangles=4000)
    light = LIGHTS[light_name] or ps.light
    # Without the plane cull, which drops every triangle under the point light (nothing there
    # can shadow a sample) and has its own tests (tests/test_plane_culling.py).
    settings = izb.Settings(
        light_walk="raster", cascades=4, spp=spp, light_resolution=256, plane_culling=False
    )
    culled = renderer.render(ps.scene, ps.camera, light, settings)
    whole = renderer.render(ps.scene, ps.camera, light, settings.replace(frustum_culling=False))
    assert np.array_equal(culled.visibility, whole.visibility)
    assert culled.extra["frustum_culling"] == "on" and whole.extra["frustum_culling"] == "off"
    drawn, frusta = whole.counters["light_triangles"], sum(f is not None for f in whole.frusta)
    assert drawn == frusta * ps.scene.triangle_count
    assert 0 < culled.counters["light_triangles"] < drawn
    # The kept triangles keep the scene's order, so the fragments are the whole draw's and, at
    # 1 spp (a pixel in one list), node removal unlinks the same nodes at the same point: the
    # same tests. (At 32 spp a pixel's nodes sit in several texels, which a multi-threaded
    # rasteriser may walk in any order, so its test counts vary from frame to frame anyway.)
    names = ["light_fragments"] + (["visibility_tests", "nodes_removed", "mask_updates"] if spp == 1 else [])
    for name in names:
        assert culled.counters[name] == whole.counters[name], name


def test_a_scene_culled_in_chunks_keeps_the_same_triangles(renderer, monkeypatch) -> None:
    """Chunks of 1024 triangles: the same triangles are kept, the same mask comes out, and the
    speed-of-light recording (which names each tested triangle by its scene index, through the
    kept-triangle list) reproduces the walk's masks."""
    renderer.resize(96, 64)
    ps = scenes.get("wires", triangles=5000)
    settings = izb.Settings(light_walk="raster", cascades=4, light_resolution=256)
    whole = renderer.render(ps.scene, ps.camera, ps.light, settings)
    monkeypatch.setattr(renderer.pipeline.light_raster.cull, "chunk_triangles", 1024)
    assert ps.scene.triangle_count > 3 * 1024
    chunked = renderer.render(ps.scene, ps.camera, ps.light, settings)
    assert np.array_equal(chunked.visibility, whole.visibility)
    assert chunked.counters["light_triangles"] == whole.counters["light_triangles"]
    out = renderer.speed_of_light(ps.scene, ps.camera, ps.light, settings, repeats=1)
    assert out["tests"] > 0 and out["mask_mismatches"] == 0


def test_counters_off_counts_no_triangles(renderer) -> None:
    renderer.resize(64, 48)
    ps = scenes.get("wires", triangles=2000)
    res = renderer.render(
        ps.scene,
        ps.camera,
        ps.light,
        izb.Settings(light_walk="raster", cascades=4, counters=False, light_resolution=128),
    )
    assert res.counters["light_triangles"] == 0


@pytest.mark.parametrize(
    "limits, reason",
    [
        ((1 << 27, 16, 16), "storage-block bindings"),
        ((1 << 27, 80, 0), "storage-block bindings"),
        ((1024, 80, 16), "positions exceed one storage block"),
    ],
)
def test_a_gl_or_scene_the_cull_cannot_take_draws_the_whole_scene(
    renderer, monkeypatch, limits, reason
) -> None:
    """Too few storage-block bindings (or none in the geometry stage), or positions past one
    block: the whole scene is drawn, with the same mask, and the frame says why."""
    import dataclasses

    renderer.resize(64, 48)
    ps = scenes.get("wires", triangles=2000)
    settings = izb.Settings(light_walk="raster", cascades=4, light_resolution=128)
    culled = renderer.render(ps.scene, ps.camera, ps.light, settings)
    block, bindings, geometry = limits
    cull = renderer.pipeline.light_raster.cull
    changed = dataclasses.replace(
        cull.limits, max_block_bytes=block, storage_bindings=bindings, geometry_storage_blocks=geometry
    )
    monkeypatch.setattr(cull, "limits", changed)
    whole = renderer.render(ps.scene, ps.camera, ps.light, settings)
    assert reason in whole.extra["frustum_culling"]
    assert np.array_equal(whole.visibility, culled.visibility)
    frusta = sum(f is not None for f in whole.frusta)
    assert whole.counters["light_triangles"] == frusta * ps.scene.triangle_count


def test_the_kept_lists_are_counted_in_memory(renderer) -> None:
    renderer.resize(64, 48)
    ps = scenes.get("wires", triangles=2000)
    renderer.render(
        ps.scene, ps.camera, ps.light, izb.Settings(light_walk="raster", cascades=4, light_resolution=128)
    )
    memory = renderer.memory_bytes()
    assert memory["triangle_cull"] >= 16 * ps.scene.triangle_count
    assert memory["total"] == sum(v for k, v in memory.items() if k != "total")


def test_edge_mask_tables_are_capped_and_counted(renderer) -> None:
    """A sweep over sample patterns keeps the last two tables, not one per pattern."""
    renderer.resize(32, 24)
    ps = scenes.get("wires", triangles=500)
    rng = np.random.default_rng(3)
    for _ in range(4):
        pattern = tuple(map(tuple, rng.uniform(-0.45, 0.45, (8, 2)).tolist()))
        settings = izb.Settings(spp=8, sample_pattern=pattern, light_resolution=64, lut_resolution=(64, 64))
        renderer.render(ps.scene, ps.camera, ps.light, settings)
    tables = renderer.pipeline.edge_masks._tables
    assert len(tables) == renderer.pipeline.edge_masks.KEPT
    memory = renderer.memory_bytes()
    assert memory["edge_masks"] == sum(t.size for t in tables.values()) > 0
    assert memory["total"] == sum(v for k, v in memory.items() if k != "total")
