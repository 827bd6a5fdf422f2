"""The public contract of ShadowRenderer and RenderResult (docs/api.md)."""

from __future__ import annotations

import warnings

import moderngl
import numpy as np
import pytest
from geometry import OVERVIEW_EYE, empty_scene, floating_square, overview_camera, sun

import izbshadow as izb
from izbshadow import scenes
from izbshadow.errors import EmptySceneWarning, RendererReleasedError
from izbshadow.gl.dispatch import dispatch_2d

pytestmark = pytest.mark.gl


def _quad_scene() -> izb.Scene:
    """The floating square over its ground, the ground grey and the square red."""
    return floating_square(colors=[[0.8, 0.8, 0.8]] * 2 + [[0.9, 0.2, 0.1]] * 2)


H, W = 64, 96


def _quad_frame(renderer) -> izb.RenderResult:
    """The floating square from the overview camera at 96x64 under the sun."""
    renderer.resize(W, H)
    return renderer.render(_quad_scene(), overview_camera(), sun(), izb.Settings(light_resolution=256))


def test_result_shapes_and_dtypes(renderer) -> None:
    res = _quad_frame(renderer)
    h, w = H, W
    assert res.visibility.shape == (h, w) and res.visibility.dtype == np.uint32
    assert res.lit.shape == (h, w) and res.lit.dtype == np.float32
    assert res.valid.shape == (h, w) and res.valid.dtype == np.bool_
    for arr in (res.position, res.position_local, res.normal, res.color):
        assert arr.shape == (h, w, 3) and arr.dtype == np.float32
    assert res.view.shape == res.proj.shape == (4, 4) and res.view.dtype == np.float64
    assert renderer.sample_offsets.shape == (1, 2)


def test_row_zero_is_the_top_of_the_image(renderer) -> None:
    # Row 0 is the top: the camera looks down at the ground, so the top rows see the far ground
    # or the sky, and positions in the bottom row are nearer the camera than the top row's.
    res = _quad_frame(renderer)
    surface = res.surface
    assert surface[-1].all()
    rows = np.where(surface.any(axis=1))[0]
    top, bottom = res.position[rows[0]], res.position[-1]
    eye = np.array(OVERVIEW_EYE)
    assert np.nanmean(np.linalg.norm(top - eye, axis=1)) > np.nanmean(np.linalg.norm(bottom - eye, axis=1))


def test_background_is_nan_and_normals_face_the_camera(renderer) -> None:
    # NaN on background, unit normals facing the camera elsewhere.
    res = _quad_frame(renderer)
    surface = res.surface
    assert np.isnan(res.position[~surface]).all() and np.isnan(res.normal[~surface]).all()
    n = res.normal[surface]
    assert np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-5)
    to_eye = np.array(OVERVIEW_EYE) - res.position[surface]
    assert (np.einsum("ij,ij->i", n, to_eye) > 0).all()


def test_position_is_where_the_pixel_centres_ray_meets_the_surface(renderer) -> None:
    # position is where the pixel centre's ray meets the surface: clip = proj @ view @ p.
    res = _quad_frame(renderer)
    h, w = H, W
    ys, xs = np.nonzero(res.surface)
    p = np.c_[res.position[ys, xs], np.ones(len(xs))]
    clip = (res.proj @ res.view @ p.T).T
    ndc = clip[:, :2] / clip[:, 3:4]
    u = (ndc[:, 0] + 1) * w / 2
    v = (1 - ndc[:, 1]) * h / 2
    assert np.allclose(u, xs + 0.5, atol=1e-3) and np.allclose(v, ys + 0.5, atol=1e-3)


def test_visibility_lit_and_valid_agree(renderer) -> None:
    # visibility / lit / valid consistency; invalid pixels fully lit.
    res = _quad_frame(renderer)
    assert np.array_equal(res.lit, (res.visibility & 1).astype(np.float32))
    assert (res.visibility[~res.valid] == 1).all()
    assert ((res.visibility == 0) & res.valid).sum() > 50  # the box casts a shadow


def test_timings_name_every_pass_and_sum_to_the_total(renderer) -> None:
    renderer.resize(W, H)
    raster = izb.Settings(light_resolution=256, light_walk="raster")
    res = renderer.render(_quad_scene(), overview_camera(), sun(), raster)
    assert res.clock in ("wall", "gpu")
    assert set(res.timings_ms) >= {
        "gbuffer",
        "bounds",
        "build_izb",
        "zcull",
        "light_raster",
        "shade",
        "total",
    }
    assert res.timings_ms["total"] == pytest.approx(
        sum(v for k, v in res.timings_ms.items() if k not in ("total", "readback"))
    )


def test_shadowed_ground_is_darker_than_lit_ground(renderer) -> None:
    res = _quad_frame(renderer)
    ground = res.surface & (res.position[..., 1] < 0.01)
    lit_ground = res.color[ground & (res.visibility == 1) & res.valid].mean()
    dark_ground = res.color[ground & (res.visibility == 0) & res.valid].mean()
    assert dark_ground < 0.5 * lit_ground


def test_a_sky_frame_after_the_ground_reports_no_stale_surface(renderer) -> None:
    # The G-buffer itself holds the NaN (readback copies it as it is): a frame that sees only
    # sky after one that saw the ground reports no stale surface.
    _quad_frame(renderer)
    sky = renderer.render(
        _quad_scene(),
        izb.Camera.look_at(OVERVIEW_EYE, (0, 20, -8)),
        sun(),
        izb.Settings(light_resolution=256),
    )
    assert not sky.surface.any() and np.isnan(sky.position_local).all() and np.isnan(sky.normal).all()


def test_far_from_origin_scene_keeps_precision(renderer) -> None:
    """A scene 1e6 units from the origin renders like the same scene at the origin."""
    renderer.resize(64, 64)
    base = _quad_scene()
    offset = np.array([1e6, -2e5, 3e6])
    moved = izb.Scene(base.vertices + offset, base.faces)
    light = sun()
    a = renderer.render(base, overview_camera(), light, izb.Settings(light_resolution=256))
    b = renderer.render(
        moved,
        izb.Camera.look_at(offset + np.array(OVERVIEW_EYE), offset),
        light,
        izb.Settings(light_resolution=256),
    )
    assert (a.visibility != b.visibility).sum() <= 2
    assert np.allclose(b.origin, base.origin + offset)


def test_empty_scene_renders_fully_lit(renderer) -> None:
    renderer.resize(32, 32)
    with pytest.warns(EmptySceneWarning):
        empty = empty_scene()
    res = renderer.render(empty, izb.Camera.look_at((0, 0, 5), (0, 0, 0)), izb.DirectionalLight((0, -1, 0)))
    assert (res.visibility == 1).all() and not res.valid.any()
    assert res.counters["pixels"] == 0


def test_degenerate_triangles_are_dropped_and_counted(renderer) -> None:
    renderer.resize(32, 32)
    scene = _quad_scene()
    verts = np.vstack([scene.vertices, [[0, 2, 0], [0, 2, 0], [1, 2, 0]]])
    faces = np.vstack([scene.faces, [[8, 9, 10], [8, 8, 10]]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dirty = izb.Scene(verts, faces)
    assert dirty.dropped_degenerate == 2 and dirty.triangle_count == 4
    res = renderer.render(dirty, overview_camera(), izb.DirectionalLight((0, -1, 0)))
    assert res.counters["dropped_degenerate"] == 2


@pytest.mark.parametrize("pcf", [1, 3, 5])
def test_shadow_map_baseline_returns_same_result_type(renderer, pcf) -> None:
    renderer.resize(64, 64)
    ps = scenes.get("ground_sphere", triangles=4000)
    res = renderer.render(
        ps.scene,
        ps.camera,
        ps.light,
        izb.Settings(method="shadow_map", pcf=pcf, shadow_map_resolution=1024),
    )
    assert isinstance(res, izb.RenderResult)
    assert res.lit.dtype == np.float32 and res.lit.min() >= 0 and res.lit.max() <= 1
    assert np.array_equal(res.visibility & 1, (res.lit >= 0.5).astype(np.uint32) | ~res.valid)
    assert "shadow_map" in res.timings_ms and "light_raster" not in res.timings_ms
    if pcf > 1:  # filtered edges take fractional values
        assert ((res.lit > 0) & (res.lit < 1)).any()


def test_alternating_methods_keeps_the_light_grids(renderer) -> None:
    """The shadow-map baseline reads no light grid: a frame alternating methods keeps the
    IZB's grids (remaking them cost 256 MiB of allocation a frame) and its own result."""
    renderer.resize(64, 48)
    ps = scenes.get("ground_sphere", triangles=4000)
    maps = izb.Settings(method="shadow_map", light_resolution=256)
    first = renderer.render(ps.scene, ps.camera, ps.light, maps)
    four = izb.Settings(light_resolution=256, cascades=4)
    izb_frame = renderer.render(ps.scene, ps.camera, ps.light, four)
    grids = renderer.pipeline.targets.grids
    again = renderer.render(ps.scene, ps.camera, ps.light, maps)
    assert renderer.pipeline.targets.grids is grids and grids.frusta == 4
    assert np.array_equal(first.lit, again.lit)
    assert np.array_equal(
        izb_frame.visibility,
        renderer.render(ps.scene, ps.camera, ps.light, four).visibility,
    )


def test_alternating_sample_counts_keeps_the_screen_targets(renderer) -> None:
    """Multi-sample screen targets hold all a 1-spp frame needs: frames alternating 1 and 32
    spp keep them (remaking ~200 MB cost up to 280 ms a frame at 1080p), with the same masks."""
    renderer.resize(67, 45)  # a size no other test uses: fresh, single-sample targets
    ps = scenes.get("ground_sphere", triangles=4000)
    one, many = izb.Settings(spp=1), izb.Settings(spp=32)
    single = renderer.render(ps.scene, ps.camera, ps.light, one)
    assert not renderer.pipeline.targets.screen.multisample
    multi = renderer.render(ps.scene, ps.camera, ps.light, many)
    held = renderer.pipeline.targets.screen
    assert held.multisample
    reused = renderer.render(ps.scene, ps.camera, ps.light, one)
    again = renderer.render(ps.scene, ps.camera, ps.light, many)
    assert renderer.pipeline.targets.screen is held
    assert np.array_equal(reused.visibility, single.visibility)
    assert np.array_equal(again.visibility, multi.visibility)


def test_the_default_light_grid_keeps_1080ps_texels_per_pixel() -> None:
    """``light_resolution=None`` keeps 1080p's texels per pixel (2048² there) on smaller
    images, with 16² at least and 2048² at most."""
    from izbshadow.settings import auto_light_resolution

    assert [auto_light_resolution(w, h) for w, h in ((64, 48), (320, 240), (1280, 720))] == [80, 400, 1376]
    assert auto_light_resolution(1, 1) == 16
    assert auto_light_resolution(1920, 1080) == auto_light_resolution(3840, 2160) == 2048


def test_the_default_light_grid_scales_with_the_image(renderer) -> None:
    """The default grid changes speed only, so the mask is the 2048² grid's."""
    renderer.resize(320, 240)
    ps = scenes.get("ground_sphere", triangles=4000)
    auto = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings())
    assert auto.settings.light_resolution == auto.counters["light_resolution"] == 400
    full = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(light_resolution=2048))
    assert full.counters["light_resolution"] == 2048
    assert np.array_equal(auto.visibility, full.visibility)


def test_the_default_light_grid_leaves_the_shadow_map_baseline_at_2048(renderer) -> None:
    """The automatic grid changes the IZB's speed only; a depth map's size changes its shadows,
    so the baseline keeps 2048² unless asked."""
    renderer.resize(320, 240)
    ps = scenes.get("wires", triangles=2000)
    auto = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(method="shadow_map"))
    assert auto.settings.shadow_map_resolution == 2048
    pinned = izb.Settings(method="shadow_map", light_resolution=2048)
    full = renderer.render(ps.scene, ps.camera, ps.light, pinned)
    assert np.array_equal(auto.visibility, full.visibility)


def test_a_chosen_light_grid_sizes_the_shadow_map_too() -> None:
    assert izb.Settings(light_resolution=512).effective_shadow_map_resolution == 512


def test_released_renderer_raises_typed_error(gl_context) -> None:
    r = izb.ShadowRenderer(16, 16, ctx=gl_context.ctx)
    r.release()
    r.release()  # twice is harmless
    ps = scenes.get("ground_sphere", triangles=2000)
    with pytest.raises(RendererReleasedError, match="released"):
        r.render(ps.scene, ps.camera, ps.light)
    with pytest.raises(RendererReleasedError):
        _ = r.device_info
    # The caller's context is untouched and usable.
    with gl_context.ctx:
        assert gl_context.ctx.error == "GL_NO_ERROR"


def test_context_manager_and_own_context() -> None:
    try:
        r = izb.ShadowRenderer(16, 16)
    except izb.IzbContextError as exc:
        pytest.skip(f"no GL: {exc}")
    with r:
        info = r.device_info
        assert info["version_code"] >= 430 and "renderer" in info
    assert r.released


@pytest.mark.parametrize("bad", [0, -4, 2.5, True])
def test_bad_sizes_raise(bad, gl_context) -> None:
    with pytest.raises(ValueError, match="positive integer"):
        izb.ShadowRenderer(bad, 16, ctx=gl_context.ctx)


@pytest.mark.parametrize(
    ("bad", "value", "match"),
    [("scene", "not a scene", "Scene"), ("camera", None, "Camera"), ("light", object(), "light")],
)
def test_bad_render_arguments_raise(renderer, bad, value, match) -> None:
    ps = scenes.get("ground_sphere", triangles=2000)
    args = {"scene": ps.scene, "camera": ps.camera, "light": ps.light, bad: value}
    with pytest.raises(ValueError, match=match):
        renderer.render(args["scene"], args["camera"], args["light"])


def test_dispatch_splits_past_65535_groups(gl_context) -> None:
    """llvmpipe ignores dispatches over 65,535 groups in a dimension; dispatch_2d splits them."""
    ctx = gl_context.ctx
    with ctx:
        shader = ctx.compute_shader(
            """#version 430
            layout(local_size_x = 1) in;
            layout(std430, binding = 0) buffer Out { uint marks[]; };
            uniform ivec2 u_group_offset;
            uniform int u_groups_x;
            void main() {
                uvec2 g = gl_WorkGroupID.xy + uvec2(u_group_offset);
                marks[g.y * uint(u_groups_x) + g.x] = 1u;
            }"""
        )
        groups_x, groups_y = 70_001, 2
        shader["u_groups_x"].value = groups_x
        out = ctx.buffer(reserve=groups_x * groups_y * 4)
        out.clear()
        out.bind_to_storage_buffer(0)
        runs = dispatch_2d(shader, groups_x, groups_y)
        ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)
        marks = np.frombuffer(out.read(), np.uint32)
        assert runs == 2 and marks.all()
        out.release()
        shader.release()
        assert ctx.error == "GL_NO_ERROR"


def test_limits_are_checked_before_allocating(renderer) -> None:
    """llvmpipe's storage blocks hold 128 MiB: a grid or node pool past that is refused with
    the setting to lower, before anything is allocated."""
    limit = renderer.device_info["limits"]["max_ssbo_block_size"]
    ps = scenes.get("ground_sphere", triangles=2000)
    side = int((limit / 16) ** 0.5) + 64  # 4 cascades of side^2 texels * 4 bytes > limit
    if side > renderer.device_info["limits"]["max_texture_size"]:
        pytest.skip("this GL's storage blocks are larger than any light grid it can texture")
    with pytest.raises(izb.IzbLimitError, match="lower light_resolution or cascades"):
        renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(light_resolution=side, cascades=4))
    renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(light_resolution=256))  # still fine


def test_the_gbuffer_face_gives_each_pixel_its_normal_and_colour(renderer) -> None:
    """Pass 1 stores only position and the face seen (w holds the bits FACE_BITS_BIAS + face,
    0 where no surface is); the later passes fetch that face's normal and colour. The scene has
    more faces than one row of the per-face textures, so rows past the first are read too, and
    is drawn in one call: gl_PrimitiveID is the scene's face."""
    from izbshadow.pipeline.layout import FACE_BITS_BIAS, FACE_TEXTURE_WIDTH
    from izbshadow.pipeline.scene_buffers import face_normals, pack_rgba8

    renderer.resize(W, H)
    ps = scenes.get("hairball", triangles=40000)
    scene = ps.scene
    assert scene.triangle_count > 2 * FACE_TEXTURE_WIDTH
    # Ambient 1: the final colour is the base colour itself.
    res = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(light_resolution=256, ambient=1.0))
    with renderer.ctx:
        raw = np.frombuffer(renderer.pipeline.targets.screen.position.read(), np.float32)
    w_bits = raw.reshape(H, W, 4)[::-1, :, 3].view(np.uint32)
    surface = res.surface
    assert (w_bits[~surface] == 0).all() and (w_bits[surface] >= FACE_BITS_BIAS).all()
    face = (w_bits[surface] - FACE_BITS_BIAS).astype(np.int64)
    assert face.max() < scene.triangle_count and (face >= FACE_TEXTURE_WIDTH).sum() > 100

    # The face seen holds the pixel's position: inside its triangle, on its plane.
    tri = scene.triangles_local().astype(np.float64)[face]
    p = res.position_local[surface].astype(np.float64)
    e1, e2, d = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], p - tri[:, 0]
    g = np.stack([np.einsum("ij,ij->i", a, b) for a, b in ((e1, e1), (e1, e2), (e2, e2))], axis=1)
    de1, de2 = np.einsum("ij,ij->i", d, e1), np.einsum("ij,ij->i", d, e2)
    det = g[:, 0] * g[:, 2] - g[:, 1] ** 2
    u, v = (g[:, 2] * de1 - g[:, 1] * de2) / det, (g[:, 0] * de2 - g[:, 1] * de1) / det
    inside = (u >= -1e-2) & (v >= -1e-2) & (u + v <= 1 + 1e-2)
    assert inside.mean() > 0.999, inside.mean()

    # The normal is the face's, exactly, turned to the camera.
    n = face_normals(scene)[face]
    normal = res.normal[surface]
    same, flipped = (normal == n).all(axis=1), (normal == -n).all(axis=1)
    assert (same | flipped).all()
    facing = np.einsum("ij,ij->i", n.astype(np.float64), ps.camera.eye - scene.origin - p)
    clear = np.abs(facing) > 1e-4
    assert np.array_equal(flipped[clear], facing[clear] < 0)
    assert np.isnan(res.normal[~surface]).all()

    # The colour is the face's base colour (RGBA8: as bytes, exactly).
    rgba = pack_rgba8(scene.face_colors)[face].view(np.uint8).reshape(-1, 4)[:, :3]
    assert np.array_equal(np.round(res.color[surface] * 255.0), rgba.astype(np.float32))


def test_speed_of_light_refuses_a_scene_its_plane_block_cannot_hold() -> None:
    from izbshadow.pipeline.layout import OCCLUDER_PLANE_BYTES as PLANE_BYTES
    from izbshadow.pipeline.passes.speed_of_light import check_scene_fits

    scene = scenes.get("ground_sphere", triangles=2000).scene
    check_scene_fits(scene, PLANE_BYTES * scene.triangle_count)
    with pytest.raises(izb.IzbLimitError, match="smaller scene"):
        check_scene_fits(scene, PLANE_BYTES * scene.triangle_count - 1)


@pytest.mark.parametrize(
    "settings",
    [
        izb.Settings(spp=1, light_resolution=128),
        izb.Settings(spp=32, insertion="exact", light_resolution=24),
        # Approximate insertion is compared through Embree.
        pytest.param(izb.Settings(spp=32, light_resolution=128), marks=pytest.mark.reference),
    ],
    ids=["1spp", "32spp-exact", "32spp-approximate"],
)
def test_hardware_conservative_raster_matches_the_geometry_shader(renderer, settings) -> None:
    """GL_NV_conservative_raster (NVIDIA only; skipped elsewhere, run by bench/gpu_check.sh)
    must cover what the geometry shader's dilation covers: every test is exact, so extra
    fragments cannot change a mask, and at 32 spp approximate insertion only leaks less."""
    if not renderer.device_info["extensions"].get("GL_NV_conservative_raster"):
        pytest.skip("this GL has no GL_NV_conservative_raster (NVIDIA only)")
    from izbshadow import reference

    renderer.resize(192, 144)
    ps = scenes.get("wires")
    geometry = renderer.render(ps.scene, ps.camera, ps.light, settings.replace(conservative="geometry"))
    nv = renderer.render(ps.scene, ps.camera, ps.light, settings.replace(conservative="nv"))
    if settings.insertion == "exact" or settings.spp == 1:
        assert np.array_equal(nv.visibility, geometry.visibility)
    else:
        truth = reference.visibility(ps.scene, nv, ps.light)
        assert (
            reference.agreement(nv.visibility, truth, nv.valid, spp=32)
            >= reference.agreement(geometry.visibility, truth, geometry.valid, spp=32) - 1e-5
        )
