"""Settings(method="rays"): Embree shadow rays from the G-buffer's sample points, the IZB's
ray-traced peer. Its masks equal izbshadow.reference.visibility's bit for bit; everything else
a render returns is the IZB's for the same view."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from functools import cache

import numpy as np
import pytest
from geometry import FLOATING_SQUARE_FACES, floating_square, floating_square_vertices, overview_camera, sun

import izbshadow as izb
from izbshadow import rays, reference, scenes
from izbshadow.errors import IzbError, IzbValueError, RendererReleasedError
from izbshadow.pipeline.plan import storage_blocks
from izbshadow.pipeline.rays import IZB_ONLY_COUNTERS, plan_rays, render_rays
from izbshadow.result import popcount32

pytestmark = [pytest.mark.gl]

SIZE = (96, 72)


@cache
def preset(name: str) -> scenes.ProceduralScene:
    return scenes.get(name)


@cache
def reference_bvh(name: str) -> reference.EmbreeScene:
    """The reference's own BVH of a built-in scene (not the rays method's)."""
    return reference.EmbreeScene(preset(name).scene)


def light_of(name: str, kind: str) -> izb.DirectionalLight | izb.PointLight | izb.SpotLight:
    """The scene's sun, or a point or spot light above the scene, off its centre."""
    ps = preset(name)
    if kind == "directional":
        return ps.light
    lo, hi = ps.scene.bounds
    centre = 0.5 * (lo + hi)
    size = float(np.max(hi - lo))
    position = centre + np.array([0.2 * size, hi[1] - centre[1] + 0.4 * size, 0.1 * size])
    if kind == "point":
        return izb.PointLight(position)
    return izb.SpotLight(position, centre - position, angle=60.0)


CASES = [
    ("ground_sphere", "directional"),
    ("ground_sphere", "point"),
    ("ground_sphere", "spot"),
    ("hairball", "directional"),
    ("hairball", "point"),
    ("sunset_city", "spot"),
    ("wires", "directional"),
]


@pytest.mark.reference
@pytest.mark.parametrize("spp", [1, 32])
@pytest.mark.parametrize("name, kind", CASES)
def test_masks_equal_the_reference_bit_for_bit(renderer, report_rate, name, kind, spp) -> None:
    ps, light = preset(name), light_of(name, kind)
    renderer.resize(*SIZE)
    res = renderer.render(ps.scene, ps.camera, light, izb.Settings(method="rays", spp=spp))
    truth = reference.visibility(ps.scene, res, light, embree=reference_bvh(name))
    izb_res = renderer.render(ps.scene, ps.camera, light, izb.Settings(spp=spp))
    both = res.valid & izb_res.valid
    rays_rate = reference.agreement(res.visibility, truth, res.valid, spp)
    izb_rate = reference.agreement(izb_res.visibility, res.visibility, both, spp)
    shadowed = 1.0 - float(res.lit[res.valid].mean()) if res.valid.any() else 0.0
    report_rate(
        f"rays = reference on {rays_rate * 100:.3f} % of valid samples, IZB = rays on "
        f"{izb_rate * 100:.3f} % ({int(res.valid.sum())} valid px, {shadowed * 100:.1f} % shadowed)"
    )
    assert res.valid.any()
    assert res.visibility.dtype == np.uint32
    assert np.array_equal(res.visibility, truth)
    assert np.array_equal(res.valid, izb_res.valid)
    assert izb_rate >= 0.99


@pytest.mark.reference
@pytest.mark.parametrize("spp", [1, 8, 32])
def test_outputs_are_the_izbs_for_the_same_view(renderer, spp) -> None:
    ps = preset("ground_sphere")
    renderer.resize(*SIZE)
    res = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(method="rays", spp=spp))
    izb_res = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(spp=spp))
    for name in ("visibility", "lit", "valid", "position", "position_local", "normal", "color"):
        ours, theirs = getattr(res, name), getattr(izb_res, name)
        assert (ours.shape, ours.dtype) == (theirs.shape, theirs.dtype), name
        assert not ours.flags.writeable, name
    for name in ("valid", "position", "position_local", "normal", "view", "proj", "origin"):
        assert np.array_equal(getattr(res, name), getattr(izb_res, name), equal_nan=True), name
    lit = popcount32(res.visibility).astype(np.float32) / spp
    assert np.array_equal(res.lit, lit)
    # The shade pass shades both alike: the colour is the IZB's wherever the masks agree.
    same = res.visibility == izb_res.visibility
    assert same.mean() > 0.99
    assert np.array_equal(res.color[same], izb_res.color[same])
    assert not np.array_equal(res.color, np.zeros_like(res.color))
    assert res.settings.method == "rays" and res.settings.spp == spp
    assert res.clock == izb_res.clock and res.frusta == ()
    assert np.allclose(renderer.sample_offsets, res.settings.pattern)


@pytest.mark.reference
@pytest.mark.parametrize("spp", [1, 32])
def test_counters_count_pixels_and_rays(renderer, spp) -> None:
    ps = preset("ground_sphere")
    renderer.resize(*SIZE)
    res = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(method="rays", spp=spp))
    izb_res = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(spp=spp))
    counters = res.counters
    assert counters["pixels"] == izb_res.counters["pixels"] == int(res.surface.sum())
    assert counters["valid_pixels"] == izb_res.counters["valid_pixels"] == int(res.valid.sum())
    # One ray per valid pixel's sample (a sample whose eye ray misses its plane casts none).
    valid = counters["valid_pixels"]
    assert 0.99 * valid * spp <= counters["visibility_tests"] <= valid * spp
    assert all(counters[name] == 0 for name in IZB_ONLY_COUNTERS)
    assert counters["triangles"] == ps.scene.triangle_count
    assert {"gbuffer", "rays", "shade", "total", "readback"} <= set(res.timings_ms)
    parts = res.timings_ms["gbuffer"] + res.timings_ms["rays"] + res.timings_ms["shade"]
    assert res.timings_ms["total"] == pytest.approx(parts)


@pytest.mark.reference
def test_one_bvh_per_scene_and_a_fresh_one_when_the_scene_changes(renderer) -> None:
    renderer.resize(*SIZE)
    camera, light, settings = overview_camera(), sun(), izb.Settings(method="rays")
    first = floating_square()
    res = renderer.render(first, camera, light, settings)
    caster = rays.caster_for(renderer)
    bvh, built = caster.bvh(first)
    assert not built and "bvh_build_ms" in res.extra
    again = renderer.render(first, camera, light, settings)
    assert caster.bvh(first) == (bvh, False)  # the static scene's BVH, kept
    assert "bvh_build_ms" not in again.extra
    assert np.array_equal(again.visibility, res.visibility)
    # The occluder moves: a new scene, a new BVH, the new shadow.
    vertices = floating_square_vertices()
    vertices[4:, 0] += 2.0
    moved = izb.Scene(vertices, FLOATING_SQUARE_FACES)
    res_moved = renderer.render(moved, camera, light, settings)
    assert "bvh_build_ms" in res_moved.extra and caster.bvh(moved)[0] is not bvh
    assert np.array_equal(res_moved.visibility, reference.visibility(moved, res_moved, light))
    assert not np.array_equal(res_moved.visibility, res.visibility)


def test_a_light_in_some_faces_planes_gets_its_own_kept_bvh(renderer) -> None:
    """An overhead sun lies in the plane of the city's walls: their BVH leaves the walls out
    (they cast no shadow, reference.edge_on_faces), is built once and kept, and a frame with
    the scene's own sun uses the BVH of every face."""
    renderer.resize(*SIZE)
    ps = preset("sunset_city")
    overhead = izb.DirectionalLight(direction=(0.0, -1.0, 0.0))
    edge_on = reference.edge_on_faces(ps.scene, overhead)
    assert edge_on.sum() > 1000 and not reference.edge_on_faces(ps.scene, ps.light).any()
    settings = izb.Settings(method="rays")
    res = renderer.render(ps.scene, ps.camera, overhead, settings)
    again = renderer.render(ps.scene, ps.camera, overhead, settings)
    assert "bvh_build_ms" in res.extra and "bvh_build_ms" not in again.extra
    caster = rays.caster_for(renderer)
    walls_out, built = caster.bvh(ps.scene, caster.edge_on(ps.scene, overhead))
    assert not built and reference.leaves_out_exactly(walls_out, edge_on)
    for frame in (res, again):
        assert np.array_equal(frame.visibility, reference.visibility(ps.scene, frame, overhead))
    own = renderer.render(ps.scene, ps.camera, ps.light, settings)
    every_face, _ = caster.bvh(ps.scene)
    assert every_face is not walls_out and every_face.excluded_faces is None
    assert np.array_equal(own.visibility, reference.visibility(ps.scene, own, ps.light))


@pytest.mark.reference
def test_bvhs_of_the_last_scenes_are_kept(renderer) -> None:
    renderer.resize(32, 24)
    camera, light, settings = overview_camera(), sun(), izb.Settings(method="rays")
    made = [floating_square(offset=(0.1 * i, 0, 0)) for i in range(rays.BVH_CACHE_SIZE + 1)]
    for scene in made:
        renderer.render(scene, camera, light, settings)
    caster = rays.caster_for(renderer)
    assert len(caster) == rays.BVH_CACHE_SIZE
    assert not caster.bvh(made[-1])[1]


@pytest.mark.reference
def test_threaded_queries_answer_as_one_thread_does() -> None:
    ps = preset("hairball")
    embree = rays.ThreadedEmbreeScene(ps.scene, rays.shared_pool(), 3)
    rng = np.random.default_rng(7)
    count = 4 * rays.MIN_RAYS_PER_THREAD + 5
    lo, hi = ps.scene.bounds - ps.scene.origin
    origins = rng.uniform(lo, hi, (count, 3))
    directions = rng.normal(size=(count, 3))
    tfar = rng.uniform(0.0, 10.0, count)
    single = reference.EmbreeScene.occluded(embree, origins, directions, tfar)
    assert np.array_equal(embree.occluded(origins, directions, tfar), single)
    assert embree.rays == count and 0 < single.sum() < count


@pytest.mark.reference
def test_an_image_in_bands_gives_the_unbanded_masks(renderer, monkeypatch) -> None:
    renderer.resize(*SIZE)
    ps = preset("ground_sphere")
    settings = izb.Settings(method="rays", spp=1, light_resolution=64)
    whole = renderer.render(ps.scene, ps.camera, ps.light, settings)
    per_pixel = max(size for _, size, _ in storage_blocks(*SIZE, settings, ps.light)[:2])
    limits = dataclasses.replace(renderer.pipeline.limits, max_block_bytes=per_pixel // 3 + 1)
    monkeypatch.setattr(renderer.pipeline, "limits", limits)
    banded = renderer.render(ps.scene, ps.camera, ps.light, settings)
    assert len(banded.extra["bands"]) == 3
    assert banded.visibility.shape == whole.visibility.shape
    assert np.array_equal(banded.valid, whole.valid)
    assert np.array_equal(banded.visibility, reference.visibility(ps.scene, banded, ps.light))
    assert (banded.visibility == whole.visibility).mean() > 0.999
    assert banded.counters["valid_pixels"] == whole.counters["valid_pixels"]
    assert banded.counters["visibility_tests"] == whole.counters["visibility_tests"]


def test_missing_embreex_is_a_typed_error_at_render_time(renderer, monkeypatch) -> None:
    monkeypatch.setattr(rays, "find_spec", lambda name: None)
    renderer.resize(32, 24)
    with pytest.raises(rays.RaysUnavailableError, match=r'pip install "izbshadow\[reference\]"') as info:
        renderer.render(floating_square(), overview_camera(), sun(), izb.Settings(method="rays"))
    assert isinstance(info.value, IzbError) and isinstance(info.value, ImportError)


def test_an_embreex_that_does_not_import_is_the_same_error(renderer, monkeypatch) -> None:
    monkeypatch.setattr(rays, "find_spec", lambda name: object())
    for name in ("embreex", "embreex.rtcore_scene", "embreex.mesh_construction"):
        monkeypatch.setitem(sys.modules, name, None)
    renderer.resize(32, 24)
    with pytest.raises(rays.RaysUnavailableError, match=r'pip install "izbshadow\[reference\]"'):
        renderer.render(floating_square(), overview_camera(), sun(), izb.Settings(method="rays"))


def test_importing_izbshadow_imports_no_embreex() -> None:
    code = "import sys, izbshadow; print('embreex' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.reference
def test_bad_input_is_refused_with_typed_errors(renderer) -> None:
    renderer.resize(32, 24)
    scene, camera, light = floating_square(), overview_camera(), sun()
    settings = izb.Settings(method="rays")
    with pytest.raises(IzbValueError, match=r"izbshadow\.Scene"):
        renderer.render("scene", camera, light, settings)  # type: ignore[arg-type]
    with pytest.raises(IzbValueError, match="light must be"):
        renderer.render(scene, camera, object(), settings)  # type: ignore[arg-type]
    with pytest.raises(IzbValueError, match="spp must be"):
        izb.Settings(method="rays", spp=4)
    with pytest.raises(IzbValueError, match="not rendered by this pipeline"):
        renderer.speed_of_light(scene, camera, light, settings)
    with renderer.ctx, pytest.raises(IzbError, match="masks must be"):
        plan = plan_rays(renderer.pipeline, 32, 24, settings, light)
        render_rays(renderer.pipeline, plan, scene, camera, lambda s: (np.zeros((2, 2), np.uint32), 0))


@pytest.mark.reference
def test_a_released_renderer_refuses_rays(gl_context) -> None:
    r = izb.ShadowRenderer(32, 24, ctx=gl_context.ctx)
    r.release()
    with pytest.raises(RendererReleasedError):
        r.render(floating_square(), overview_camera(), sun(), izb.Settings(method="rays"))


@pytest.mark.reference
def test_the_callers_viewport_is_kept(renderer) -> None:
    renderer.resize(32, 24)
    ctx = renderer.ctx
    with ctx:
        ctx.viewport = (1, 2, 3, 4)
        renderer.render(floating_square(), overview_camera(), sun(), izb.Settings(method="rays"))
        assert ctx.viewport == (1, 2, 3, 4)
