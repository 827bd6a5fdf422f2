"""Embree reference: analytic shadows of a floating square over a ground quad (no GL).

Tests that cast Embree rays carry the ``reference`` marker: without embreex, conftest.py skips
them, naming it. Ray origins, shadow rays and the agreement measures need no embreex.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest

from izbshadow.camera import Camera
from izbshadow.errors import IzbValueError
from izbshadow.lights import DirectionalLight, PointLight, SpotLight
from izbshadow.reference import (
    EmbreeScene,
    agreement,
    mismatch_report,
    ray_origins,
    shadow_rays,
    visibility,
)
from izbshadow.result import RenderResult
from izbshadow.scene import Scene
from izbshadow.settings import Settings

OFFSET = np.array([100.0, 5.0, -50.0])  # world placement, so local != world coordinates
OCC_Y, OCC_HALF, GROUND_HALF = 1.0, 0.5, 3.0
MARGIN = 0.02  # world units kept clear of the analytic shadow boundary


def at(x: float, y: float, z: float) -> np.ndarray:
    """World point relative to the scene placement OFFSET."""
    return OFFSET + np.array([x, y, z])


def quad_scene() -> Scene:
    def quad(y: float, h: float) -> np.ndarray:
        return np.array([[-h, y, -h], [h, y, -h], [h, y, h], [-h, y, h]]) + OFFSET

    verts = np.vstack([quad(0.0, GROUND_HALF), quad(OCC_Y, OCC_HALF)])
    faces = np.array([[0, 2, 1], [0, 3, 2], [4, 6, 5], [4, 7, 6]])
    return Scene(verts, faces, name="quads")


def make_result(
    pos_world: np.ndarray,
    normal: np.ndarray,
    valid: np.ndarray,
    view: np.ndarray,
    proj: np.ndarray,
    origin: np.ndarray,
    settings: Settings | None = None,
) -> RenderResult:
    h, w = valid.shape
    local = (pos_world - origin).astype(np.float32)
    return RenderResult(
        visibility=np.zeros((h, w), np.uint32),
        lit=np.zeros((h, w), np.float32),
        valid=valid,
        position=pos_world.astype(np.float32),
        position_local=local,
        normal=normal.astype(np.float32),
        color=np.zeros((h, w, 3), np.float32),
        view=view,
        proj=proj,
        light_view=np.eye(4),
        light_proj=np.eye(4),
        origin=np.asarray(origin, np.float64),
        counters={},
        timings_ms={},
        clock="wall",
        settings=settings or Settings(),
    )


def render(scene: Scene, light, h: int = 96, w: int = 128):
    """Analytic primary hits of quad_scene() plus the expected shadow and boundary margin."""
    eye = at(0.3, 6.0, 4.5)
    cam = Camera.look_at(eye, OFFSET, fov_y=50.0)
    view, proj = cam.view, cam.projection(w / h, 0.1, 50.0)
    jj, ii = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    d_view = np.stack([(jj / w * 2 - 1) / proj[0, 0], (1 - ii / h * 2) / proj[1, 1], -np.ones_like(jj)], -1)
    d = d_view @ view[:3, :3]  # view -> world rotation (inverse = transpose)
    best = np.full((h, w), np.inf)
    for y, half in ((0.0, GROUND_HALF), (OCC_Y, OCC_HALF)):
        t = (OFFSET[1] + y - eye[1]) / d[..., 1]
        p = eye + t[..., None] * d - OFFSET
        inside = (t > 0) & (np.abs(p[..., 0]) <= half) & (np.abs(p[..., 2]) <= half)
        best = np.where(inside & (t < best), t, best)
    surface = np.isfinite(best)
    pos = np.where(surface[..., None], eye + best[..., None] * d, np.nan)
    rel = pos - OFFSET
    normal = np.where(surface[..., None], np.array([0.0, 1.0, 0.0]), np.nan)
    on_ground = surface & (np.abs(rel[..., 1]) < 1e-9)
    if isinstance(light, DirectionalLight):
        to_light = np.broadcast_to(-light.direction, rel.shape)
        reaches_occ = True
        s = OCC_Y / to_light[..., 1]
    else:
        lp = light.position - OFFSET
        to_light = lp - rel
        reaches_occ = lp[1] > OCC_Y
        s = OCC_Y / to_light[..., 1]
    valid = surface & ((normal * to_light).sum(-1) > 0)
    q = rel + s[..., None] * to_light
    dist = np.maximum(np.abs(q[..., 0]), np.abs(q[..., 2]))
    shadow = on_ground & (dist < OCC_HALF) & reaches_occ
    margin = np.where(on_ground & reaches_occ, np.abs(dist - OCC_HALF), np.inf)
    return make_result(pos, normal, valid, view, proj, scene.origin), shadow, margin


def _check_analytic(light, min_shadow: int) -> np.ndarray:
    scene = quad_scene()
    res, shadow, margin = render(scene, light)
    mask = visibility(scene, res, light)
    assert mask.dtype == np.uint32 and mask.shape == res.valid.shape
    assert set(np.unique(mask)) <= {0, 1}
    clear = res.valid & (margin > MARGIN)
    expected = np.where(shadow, 0, 1)
    np.testing.assert_array_equal(mask[clear], expected[clear])
    assert int((shadow & clear).sum()) >= min_shadow
    assert np.all(mask[~res.valid] == 1)  # invalid and background pixels are lit
    return mask


@pytest.mark.reference
@pytest.mark.parametrize("direction", [(0.3, -1.0, 0.2), (-0.5, -1.0, 0.0)])
def test_directional_matches_analytic(direction):
    _check_analytic(DirectionalLight(direction), min_shadow=100)


@pytest.mark.parametrize(
    "make", [lambda p: PointLight(p), lambda p: SpotLight(p, (0.0, -1.0, 0.0), angle=150.0)]
)
@pytest.mark.reference
def test_positional_matches_analytic(make):
    _check_analytic(make(at(0.4, 3.0, -0.2)), min_shadow=100)


@pytest.mark.reference
def test_occluder_beyond_point_light_does_not_shadow():
    light = PointLight(at(0.1, 0.8, 0.0))  # below the floating square
    scene = quad_scene()
    res, shadow, _ = render(scene, light)
    assert not shadow.any()
    mask = visibility(scene, res, light)
    assert np.all(mask == 1)
    assert res.valid.sum() > 1000  # the ground was really cast


@pytest.mark.reference
def test_invalid_and_background_pixels_lit():
    light = DirectionalLight((0.3, -1.0, 0.2))
    scene = quad_scene()
    res, shadow, margin = render(scene, light)
    background = np.isnan(res.position_local[..., 0])
    assert background.any() and shadow.any()
    emb = EmbreeScene(scene)
    assert np.all(visibility(scene, res, light, embree=emb)[shadow & (margin > MARGIN)] == 0)
    valid = res.valid & ~shadow  # mark every shadowed pixel invalid: now reported lit
    mask = visibility(scene, res.replace(valid=valid), light, embree=emb)
    assert np.all(mask[shadow] == 1) and np.all(mask[background] == 1)


@pytest.mark.reference
def test_chunking_is_invisible():
    scene = quad_scene()
    light = PointLight(at(0.4, 3.0, -0.2))
    res, _, _ = render(scene, light, h=40, w=50)
    big = visibility(scene, res, light, embree=EmbreeScene(scene))
    tiny = EmbreeScene(scene, chunk_size=7)
    assert tiny.build_seconds >= 0.0
    np.testing.assert_array_equal(visibility(scene, res, light, embree=tiny), big)


@pytest.mark.reference
def test_occluded_interval_and_bad_rays():
    scene = quad_scene()
    emb = EmbreeScene(scene, chunk_size=2)
    occ_y = OCC_Y + OFFSET[1] - scene.origin[1]  # occluder height in local coordinates
    y0 = occ_y - 0.25  # between the ground and the occluder
    org = np.array([[0, y0, 0], [0, y0, 0], [0, y0, 0], [5, y0, 0], [np.nan, y0, 0], [0, occ_y - 1.0, 0]]) + (
        OFFSET - scene.origin
    ) * (1, 0, 1)
    dirs = np.tile([0.0, 1.0, 0.0], (len(org), 1))
    # The occluder is at t = 0.25 on the first three rays. Embree's float32 hit distance is
    # within an ulp or two of it (Embree 4 gives 0.25 - 1 ulp, Embree 2 exactly 0.25), so the
    # upper end is probed 1e-6 either side: a triangle at or beyond tfar does not shadow.
    # Embree's tnear is 0 and a triangle through the origin itself (the ground, last ray)
    # counts as a hit.
    got = emb.occluded(org, dirs, np.array([0.5, 0.25 * (1 + 1e-6), 0.25 * (1 - 1e-6), 2.0, 2.0, 0.1]))
    np.testing.assert_array_equal(got, [True, True, False, False, False, True])
    assert emb.occluded(np.zeros((0, 3)), np.zeros((0, 3)), 1.0).shape == (0,)


def test_bad_spp_refused():
    scene = quad_scene()
    res, _, _ = render(scene, DirectionalLight((0, -1, 0)), h=4, w=4)
    with pytest.raises(ValueError, match="spp must be"):
        visibility(scene, res, DirectionalLight((0, -1, 0)), spp=3)


@pytest.mark.reference  # the BVH is built before the pattern is checked
def test_pattern_of_another_spp_refused():
    scene = quad_scene()
    res, _, _ = render(scene, DirectionalLight((0, -1, 0)), h=4, w=4)
    with pytest.raises(ValueError, match=r"pattern must be \(32, 2\)"):
        visibility(scene, res, DirectionalLight((0, -1, 0)), spp=32)  # res was rendered at 1 spp


def test_missing_embreex_says_how_to_install(monkeypatch):
    for name in ("embreex", "embreex.rtcore_scene", "embreex.mesh_construction"):
        monkeypatch.setitem(sys.modules, name, None)
    with pytest.raises(ImportError, match=r'pip install "izbshadow\[reference\]"'):
        EmbreeScene(quad_scene())


def _one_pixel_result() -> RenderResult:
    """A 4x4 result with one valid pixel, (1, 2), on the world origin facing +z; the eye is 10
    in front of it with fov 90, so its footprint is 5 (H = 4); the scene origin is (1, 2, 3)."""
    cam = Camera.look_at((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), fov_y=90.0)
    proj = cam.projection(1.0, 0.1, 100.0)
    origin = np.array([1.0, 2.0, 3.0])
    pos = np.full((4, 4, 3), np.nan)
    pos[1, 2] = (0.0, 0.0, 0.0)  # local (-1, -2, -3)
    normal = np.full((4, 4, 3), np.nan)
    normal[1, 2] = (0.0, 0.0, 1.0)
    valid = np.zeros((4, 4), bool)
    valid[1, 2] = True
    return make_result(pos, normal, valid, cam.view, proj, origin, Settings(ray_offset=0.1))


def test_the_hand_computed_case_has_a_unit_projection():
    # fov 90 -> proj[1,1] = 1; eye 10 in front of the point; H = 4 -> footprint = 5.
    assert _one_pixel_result().proj[1, 1] == pytest.approx(1.0)


def test_ray_origin_bias_hand_computed():
    o = ray_origins(_one_pixel_result())
    assert o.dtype == np.float64 and o.shape == (4, 4, 3)
    np.testing.assert_allclose(o[1, 2], (-1.0, -2.0, -3.0 + 0.1 * 5.0 + 3e-6), rtol=0, atol=1e-12)


def test_ray_origins_of_background_pixels_are_nan():
    assert np.isnan(ray_origins(_one_pixel_result())[0, 0]).all()


def test_ray_origin_without_the_offset_keeps_the_relative_bias():
    o0 = ray_origins(_one_pixel_result(), settings_ray_offset=0.0)
    np.testing.assert_allclose(o0[1, 2], (-1.0, -2.0, -3.0 + 3e-6), rtol=0, atol=1e-12)


def test_point_light_shadow_ray_hand_computed():
    res = _one_pixel_result()
    o0 = ray_origins(res, settings_ray_offset=0.0)
    dirs, tfar = shadow_rays(res, PointLight((1.0, 2.0, 8.0)), o0)  # local (0, 0, 5)
    expect = np.array([1.0, 2.0, 8.0 - 3e-6])  # L_local - O
    np.testing.assert_allclose(dirs[1, 2], expect / np.linalg.norm(expect), atol=1e-12)
    assert tfar[1, 2] == pytest.approx(np.linalg.norm(expect) * (1 - 1e-6), rel=1e-12)


def test_directional_shadow_ray_points_at_the_light_without_end():
    res = _one_pixel_result()
    dirs, tfar = shadow_rays(res, DirectionalLight((0.0, 0.0, -2.0)), ray_origins(res))
    np.testing.assert_array_equal(dirs[1, 2], (0.0, 0.0, 1.0))
    assert tfar[1, 2] == np.inf


# valid pairs: (1,1) (1,0)leak (0,0) (0,1)false (1,0)leak -> 3 of 5 differ
MASK_A = np.array([[1, 1, 0], [0, 1, 1]], np.uint32)
MASK_B = np.array([[1, 0, 0], [1, 1, 0]], np.uint32)
VALID = np.array([[True, True, True], [True, False, True]])
# With spp=4 every sample counts.
MASK_4 = np.array([[0b1111]], np.uint32)
HALF_4 = np.array([[0b0101]], np.uint32)


def test_agreement_is_the_fraction_of_valid_pixels_that_agree():
    assert agreement(MASK_A, MASK_B, VALID) == pytest.approx(2 / 5)


def test_mismatch_report_counts_leaks_and_false_shadows():
    rep = mismatch_report(MASK_A, MASK_B, VALID)
    assert rep["valid_pixels"] == 5 and rep["mismatched"] == 3
    assert rep["leaks"] == 2 and rep["false_shadows"] == 1
    assert rep["rate"] == pytest.approx(3 / 5)


def test_no_valid_pixel_is_full_agreement():
    assert agreement(MASK_A, MASK_B, np.zeros_like(VALID)) == 1.0
    assert mismatch_report(MASK_A, MASK_B, np.zeros_like(VALID))["rate"] == 0.0


def test_bits_above_spp_are_ignored():
    assert agreement(MASK_A | 0xF0, MASK_B, VALID) == pytest.approx(2 / 5)


def test_every_sample_counts_at_4_spp():
    rep4 = mismatch_report(MASK_4, HALF_4, np.ones((1, 1), bool), spp=4)
    assert rep4["mismatched"] == 2 and rep4["leaks"] == 2 and rep4["mismatched_pixels"] == 1
    assert agreement(MASK_4, HALF_4, np.ones((1, 1), bool), spp=4) == pytest.approx(0.5)


def test_agreement_of_masks_of_different_shapes_is_refused():
    with pytest.raises(ValueError):
        agreement(MASK_A, MASK_B[:1], VALID[:1])


@pytest.mark.reference
def test_throughput_print(capsys):
    rng = np.random.default_rng(1)
    n = 160  # heightfield of 2 * 159^2 ~ 50k triangles
    x, z = np.meshgrid(np.linspace(-5, 5, n), np.linspace(-5, 5, n))
    y = 0.5 * np.sin(1.7 * x) * np.cos(1.3 * z) + 0.1 * rng.standard_normal(x.shape)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    faces = np.concatenate([np.stack([a, c, b], -1), np.stack([b, c, d], -1)]).reshape(-1, 3)
    scene = Scene(np.stack([x, y, z], -1).reshape(-1, 3), faces, name="heightfield")
    emb = EmbreeScene(scene)
    k = 1_000_000
    org = rng.uniform([-4, -0.8, -4], [4, 0.8, 4], (k, 3))
    dirs = np.tile(-DirectionalLight((0.4, -1.0, 0.3)).direction, (k, 1))
    start = time.perf_counter()
    occ = emb.occluded(org, dirs, np.inf)
    dt = time.perf_counter() - start
    with capsys.disabled():
        print(
            f"\n[reference] {scene.triangle_count} tris, build {emb.build_seconds * 1e3:.1f} ms, "
            f"{k} shadow rays in {dt:.2f} s = {k / dt / 1e6:.2f} Mrays/s "
            f"({occ.mean():.0%} occluded)"
        )
    assert 0.0 < occ.mean() < 1.0


@pytest.mark.reference
def test_edge_on_faces_given_to_visibility_are_checked() -> None:
    scene = quad_scene()
    light = DirectionalLight(direction=(0.0, -1.0, 0.0))

    class Surface:  # what visibility reads before it casts
        valid = np.zeros((2, 2), bool)

    for wrong in (np.zeros(scene.triangle_count, np.int32), [False] * (scene.triangle_count + 1)):
        with pytest.raises(IzbValueError, match="edge_on must be"):
            visibility(scene, Surface(), light, spp=1, edge_on=wrong)


def test_intersect_gives_the_nearest_hit_its_triangle_and_normal() -> None:
    # Two squares facing +z at z = 0 and z = 1 (two triangles each), seen from z = 3.
    square = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float64)
    vertices = np.concatenate([square, square + np.array([0.0, 0.0, 1.0])])
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    bvh = EmbreeScene(Scene(vertices, faces))
    origins = np.array([[0.5, -0.5, 3.0], [-0.5, 0.5, 3.0], [5.0, 5.0, 3.0]]) - bvh.origin
    t, index, normal = bvh.intersect(origins, np.array([[0, 0, -1.0]] * 3))
    assert np.allclose(t[:2], 2.0) and t[2] == np.inf
    assert list(index) == [2, 3, -1]
    unit = normal[:2] / np.linalg.norm(normal[:2], axis=1, keepdims=True)
    assert np.allclose(np.abs(unit), [[0, 0, 1]] * 2)
