"""The compute walk (Settings.light_walk="compute") against the raster walk and Embree.

Both visit every triangle's conservative light-space footprint (glsl/common/light_footprint.glsl)
and walk the same lists, so at 1 spp and with exact 32-spp insertion the masks must be equal
bit for bit; approximate 32-spp insertion must still agree with Embree.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from geometry import centre_point_light, empty_scene

import izbshadow as izb
from izbshadow import reference, scenes
from izbshadow.errors import EmptySceneWarning, IzbLimitError, IzbValueError
from izbshadow.pipeline.passes import light_walk
from izbshadow.pipeline.scene_buffers import CHUNK_ALIGN

pytestmark = [pytest.mark.gl]

# The paper's choices (what a GPU picks); Settings() would pick for this device.
RASTER = izb.Settings(light_resolution=512, cascades=4, light_walk="raster")
COMPUTE = RASTER.replace(light_walk="compute")


def _walks(renderer, ps, settings: izb.Settings):
    """The raster, compute and hybrid walks' frames of ``settings``."""
    return tuple(
        renderer.render(ps.scene, ps.camera, ps.light, settings.replace(light_walk=walk))
        for walk in ("raster", "compute", "hybrid")
    )


@pytest.mark.parametrize("name", scenes.NAMES)
def test_compute_walk_equals_the_raster_walk(renderer, name, report_rate) -> None:
    renderer.resize(128, 96)
    ps = scenes.get(name)
    raster, compute, hybrid = _walks(renderer, ps, RASTER)
    assert np.array_equal(compute.visibility, raster.visibility)
    assert np.array_equal(hybrid.visibility, raster.visibility)
    report_rate(
        f"{name}: the hybrid walk drew {hybrid.counters['light_triangles']:,} of the raster's "
        f"{raster.counters['light_triangles']:,} triangles"
    )
    assert hybrid.counters["light_triangles"] <= raster.counters["light_triangles"]
    # The same texels pass z-cull, and a few more: the compute walk grows each footprint by
    # the 1/256 texel a rasteriser may snap its edges outwards.
    frags = raster.counters["light_fragments"], compute.counters["light_fragments"]
    report_rate(f"{name}: light-space fragments raster {frags[0]:,}, compute {frags[1]:,}")
    assert frags[0] - 8 <= frags[1] <= 1.01 * frags[0] + 8
    assert "zcull" not in compute.timings_ms and "light_raster" in compute.timings_ms


@pytest.mark.parametrize("light", ["spot", "inner point"], ids=lambda x: x.replace(" ", "_"))
def test_compute_walk_equals_the_raster_walk_for_positional_lights(renderer, light) -> None:
    renderer.resize(96, 96)
    base = scenes.get("hairball", triangles=20_000)
    if light == "spot":
        centre = 0.5 * (base.scene.bounds[0] + base.scene.bounds[1])
        eye = centre + np.array([0.3, 6.0, 0.4])
        lamp = izb.SpotLight(position=eye, direction=centre - eye, angle=60)
    else:
        lamp = centre_point_light(base.scene)  # six cube faces; triangles cross the faces' near planes
    ps = scenes.ProceduralScene(base.scene, base.camera, lamp, f"hairball {light}", {})
    raster, compute, hybrid = _walks(renderer, ps, RASTER)
    assert ((raster.visibility & 1) == 0)[raster.valid].sum() > 50
    assert np.array_equal(compute.visibility, raster.visibility)
    assert np.array_equal(hybrid.visibility, raster.visibility)


def test_exact_multisample_insertion_is_equal_too(renderer) -> None:
    renderer.resize(96, 96)
    ps = scenes.get("wires")
    settings = izb.Settings(spp=32, insertion="exact", cascades=1, light_resolution=48)
    raster, compute, hybrid = _walks(renderer, ps, settings)
    assert np.array_equal(compute.visibility, raster.visibility)
    assert np.array_equal(hybrid.visibility, raster.visibility)


@pytest.mark.reference
@pytest.mark.parametrize("name", ["sunset_city", "hairball"])
def test_compute_walk_at_32_spp_matches_embree(renderer, name, report_rate) -> None:
    renderer.resize(128, 96)
    ps = scenes.get(name)
    settings = izb.Settings(spp=32, light_resolution=128)
    raster, res, hybrid = _walks(renderer, ps, settings)
    ref = reference.visibility(ps.scene, res, ps.light)
    raster_rep = reference.mismatch_report(raster.visibility, ref, raster.valid, spp=32)
    for walk, frame in (("compute", res), ("hybrid", hybrid)):
        rep = reference.mismatch_report(frame.visibility, ref, frame.valid, spp=32)
        samples = max(rep["valid_pixels"] * 32, 1)
        report_rate(
            f"{name} 32 spp: {walk} walk agrees on {100 - rep['rate'] * 100:.3f} % of samples, "
            f"the raster walk on {100 - raster_rep['rate'] * 100:.3f} %"
        )
        assert 1 - rep["rate"] >= 0.995 and rep["leaks"] / samples <= 0.01
        assert rep["rate"] <= raster_rep["rate"] + 1e-4


@pytest.mark.slow  # seven sunset_city frames: 11-18 s
def test_switches_change_the_compute_walk_speed_not_mask(renderer) -> None:
    renderer.resize(96, 72)
    ps = scenes.get("sunset_city", triangles=10_000)
    base = renderer.render(ps.scene, ps.camera, ps.light, COMPUTE)
    for change in (
        {"zcull": False},
        {"node_removal": False},
        {"skip_unchanged_masks": False},
        {"pipelining": False},
        {"pipelining": True},
        {"counters": False},
        {"cascades": 1},
    ):
        res = renderer.render(ps.scene, ps.camera, ps.light, COMPUTE.replace(**change))
        assert np.array_equal(res.visibility, base.visibility), change


@pytest.fixture
def chunked_walk(renderer, monkeypatch):
    """The ground_sphere's raster-walk frame at 96x96, and the compute walk set to start from
    a fresh tile list of 4 tiles over chunks of CHUNK_ALIGN triangles (released afterwards).
    The ground's footprints are the large ones that need tiles: it is kept (no plane cull)."""
    renderer.resize(96, 96)
    ps = scenes.get("ground_sphere")
    raster, compute = RASTER.replace(plane_culling=False), COMPUTE.replace(plane_culling=False)
    base = renderer.render(ps.scene, ps.camera, ps.light, raster)
    walk = renderer.pipeline.light_walk
    walk.release()  # the next frame starts from a fresh, tiny tile list
    monkeypatch.setattr(light_walk, "FIRST_TILE_CAPACITY", 4)
    monkeypatch.setattr(walk, "chunk_triangles", CHUNK_ALIGN)
    assert ps.scene.triangle_count > 3 * CHUNK_ALIGN
    yield ps, compute, base, walk
    walk.release()


def test_chunks_of_triangles_and_a_short_tile_list_give_the_same_mask(renderer, chunked_walk) -> None:
    """Scenes past one storage block of indices walk in chunks; a tile list too short grows
    and lists the tiles again (the small footprints are not walked twice)."""
    ps, compute, base, walk = chunked_walk
    before = walk.tile_overflows
    res = renderer.render(ps.scene, ps.camera, ps.light, compute)
    assert walk.tile_overflows > before and res.extra["light_walk_tiles"] > 4
    assert np.array_equal(res.visibility, base.visibility)
    # Node removal makes the test count depend on the order texels are walked in, which the
    # tiles change (1,376 against 1,348 here).
    assert res.counters["visibility_tests"] <= 1.05 * base.counters["visibility_tests"] + 8


def test_a_tile_list_past_one_storage_block_is_listed_in_parts(renderer, chunked_walk, monkeypatch) -> None:
    """A tile list that one storage block cannot hold: the chunk is listed in parts."""
    ps, compute, base, walk = chunked_walk
    monkeypatch.setattr(walk, "max_tiles", 16)
    res = renderer.render(ps.scene, ps.camera, ps.light, compute)
    assert res.extra["light_walk_tiles"] > 16 and walk.tile_capacity <= 16
    assert np.array_equal(res.visibility, base.visibility)


def test_a_footprint_list_past_one_storage_block_is_stored_in_parts(
    renderer, chunked_walk, monkeypatch
) -> None:
    """A footprint list that one storage block cannot hold: the triangles are stored in parts."""
    ps, compute, base, walk = chunked_walk
    monkeypatch.setattr(walk, "max_large", 3)
    res = renderer.render(ps.scene, ps.camera, ps.light, compute)
    assert walk.large_capacity <= 3
    assert np.array_equal(res.visibility, base.visibility)


@pytest.mark.reference
def test_a_footprint_over_the_whole_grid_is_listed_whole(renderer, report_rate) -> None:
    """A triangle whose footprint covers a 4096² grid touches 65,536 tiles: more loop
    iterations than llvmpipe lets one invocation run, so its tiles are shared out among a
    group (stage 3). Listed by one thread, most of them were lost and their shadows leaked."""
    renderer.resize(128, 96)
    ground = [[-6.0, -1.0, -6.0], [6.0, -1.0, -6.0], [6.0, -1.0, 6.0]]
    occluder = [[-0.49, 1.05, 2.40], [2.39, 1.05, -0.51], [-2.27, 1.05, -2.08]]
    scene = izb.Scene(np.array(ground + occluder), np.array([[0, 2, 1], [3, 4, 5]]))
    camera = izb.Camera.look_at([8.31, 7.10, -2.32], [-0.27, -0.14, -0.47], fov_y=27.4)
    light = izb.DirectionalLight([1.0, -1.0, 0.0])
    settings = izb.Settings(cascades=1, light_resolution=4096)
    raster = renderer.render(scene, camera, light, settings)
    compute = renderer.render(scene, camera, light, settings.replace(light_walk="compute"))
    truth = reference.visibility(scene, compute, light)
    rate = reference.agreement(compute.visibility, truth, compute.valid)
    report_rate(f"compute walk over a 4096² grid agrees on {100 * rate:.3f} % of valid pixels")
    assert np.array_equal(compute.visibility, raster.visibility)
    shadowed = compute.valid & (compute.visibility == 0)
    assert rate == 1.0 and shadowed.sum() > 100


def test_an_empty_scene_has_no_valid_pixel(renderer) -> None:
    renderer.resize(32, 32)
    ps = scenes.get("ground_sphere")
    with pytest.warns(EmptySceneWarning):
        empty = empty_scene()
    res = renderer.render(empty, ps.camera, ps.light, COMPUTE)
    assert not res.valid.any()


def test_a_scene_lit_from_below_walks_like_the_raster(renderer) -> None:
    renderer.resize(32, 32)
    ps = scenes.get("ground_sphere")
    below = izb.DirectionalLight((0.0, 1.0, 0.0))  # light from under the ground
    res = renderer.render(ps.scene, ps.camera, below, COMPUTE)
    raster = renderer.render(ps.scene, ps.camera, below, RASTER)
    assert np.array_equal(res.visibility, raster.visibility)
    assert res.counters["valid_pixels"] < 0.2 * res.counters["pixels"]


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"light_walk": "auto"}, "light_walk"),
        ({"light_walk": "compute", "conservative": "nv"}, "conservative='nv'"),
    ],
    ids=["unknown walk", "compute walk with NV conservative raster"],
)
def test_compute_walk_settings_are_checked(changes, match) -> None:
    with pytest.raises(IzbValueError, match=match):
        izb.Settings(**changes)


def test_speed_of_light_measures_the_compute_walk(renderer) -> None:
    renderer.resize(64, 48)
    ps = scenes.get("wires")
    sol = renderer.speed_of_light(ps.scene, ps.camera, ps.light, COMPUTE, repeats=1)
    raster = renderer.speed_of_light(ps.scene, ps.camera, ps.light, RASTER, repeats=1)
    # Which nodes are already unlinked when a triangle comes depends on the walk's order,
    # which threads decide: the recorded frame and the timed ones differ a little. The compute
    # walk tests about 140 more here (1,460 against 1,320 with the plane cull, which leaves out
    # the ground's 2,000 tests that missed; 3,445 against 3,286 without it).
    assert sol["tests"] > 0 and not sol["truncated"]
    assert sol["mask_mismatches"] == 0  # the recorded tests give the compute walk's masks
    assert abs(sol["recorded_tests"] - sol["tests"]) <= 0.1 * sol["tests"]
    assert abs(sol["tests"] - raster["tests"]) <= 0.15 * raster["tests"]


def test_a_gl_with_too_few_storage_bindings_is_refused_clearly(renderer, monkeypatch) -> None:
    renderer.resize(32, 32)
    ps = scenes.get("wires")
    monkeypatch.setattr(renderer.pipeline.light_walk, "max_bindings", 8)  # the GL 4.3 minimum
    with pytest.raises(IzbLimitError, match="light_walk='raster'"):
        renderer.render(ps.scene, ps.camera, ps.light, COMPUTE)
    res = renderer.render(ps.scene, ps.camera, ps.light, RASTER)  # the renderer goes on
    assert res.valid.any()


def test_the_device_default_is_the_raster_where_the_compute_walk_cannot_run(renderer, monkeypatch) -> None:
    """Left to the device, a GL the compute walk cannot bind its blocks on gets the raster,
    with the same mask; the compute walk where it can (a small grid on a CPU rasteriser)."""
    renderer.resize(32, 32)
    ps = scenes.get("wires")
    pipeline = renderer.pipeline
    chosen = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings()).settings
    expected = "hybrid" if pipeline.device_class == "cpu" else "raster"
    assert chosen.light_walk == expected and chosen.cascades == (1 if expected == "hybrid" else 4)
    base = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings())
    monkeypatch.setattr(pipeline, "limits", dataclasses.replace(pipeline.limits, storage_bindings=8))
    res = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings())
    assert res.settings.light_walk == "raster"
    assert np.array_equal(res.visibility, base.visibility)
