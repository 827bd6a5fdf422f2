"""No-GL tier: input validation, settings, camera maths and the light-frustum fit."""

from __future__ import annotations

import numpy as np
import pytest

import izbshadow as izb
from izbshadow.pipeline.light_fit import (
    FIT_ANGLES,
    cascade_splits,
    fit_light_frustum,
    light_axis,
    light_view,
    plan_frusta,
    rotated_extents,
    turned_view,
)
from izbshadow.pipeline.passes.bounds import ordered_to_float


def test_scene_rejects_nan_and_inf_with_count() -> None:
    verts = np.zeros((4, 3))
    verts[1, 0] = np.nan
    verts[3, 2] = np.inf
    with pytest.raises(ValueError, match="2 of 4 vertices"):
        izb.Scene(verts, [[0, 1, 2]])


def test_scene_rejects_out_of_range_faces_with_count() -> None:
    verts = np.eye(3)
    with pytest.raises(ValueError, match="2 faces index vertices outside"):
        izb.Scene(verts, [[0, 1, 2], [0, 1, 3], [-1, 0, 1]])


@pytest.mark.parametrize(
    ("vertices", "faces", "colors", "match"),
    [
        (np.zeros((4, 2)), [[0, 1, 2]], None, r"\(N, 3\)"),
        (np.eye(3), [[0, 1]], None, r"\(M, 3\)"),
        (np.eye(3), [[0, 1, 2]], np.ones((5, 3)), "colors"),
    ],
    ids=["vertices not (N, 3)", "faces not (M, 3)", "colours neither per face nor per vertex"],
)
def test_scene_rejects_bad_shapes(vertices, faces, colors, match) -> None:
    with pytest.raises(ValueError, match=match):
        izb.Scene(vertices, faces, colors=colors)


def test_scene_per_vertex_colours_average_over_each_face() -> None:
    per_vertex = izb.Scene(np.eye(3), [[0, 1, 2]], colors=np.eye(3))
    assert np.allclose(per_vertex.face_colors, [[1 / 3] * 3])


def test_scene_local_vertices_are_relative_to_its_origin() -> None:
    scene = izb.Scene(np.eye(3) + 100.0, [[0, 1, 2]])
    assert np.allclose(scene.origin + scene.vertices_local, scene.vertices, atol=1e-5)


def test_scene_vertices_are_read_only() -> None:
    scene = izb.Scene(np.eye(3) + 100.0, [[0, 1, 2]])
    assert not scene.vertices.flags.writeable


def test_scene_drops_degenerates() -> None:
    verts = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]]
    scene = izb.Scene(verts, [[0, 1, 2], [0, 1, 3], [1, 1, 2]])
    assert scene.triangle_count == 1 and scene.dropped_degenerate == 2


@pytest.mark.parametrize(
    ("eye", "target", "keywords", "match"),
    [
        ((0, 0, 1), (0, 0, 0), {"fov_y": 180}, "fov_y"),
        ((0, 0, 1), (0, 0, 0), {"fov_y": 0}, "fov_y"),
        ((1, 2, 3), (1, 2, 3), {}, "same point"),
        ((0, 5, 0), (0, 0, 0), {"up": (0, 1, 0)}, "parallel"),
        ((0, np.nan, 1), (0, 0, 0), {}, "finite"),
    ],
    ids=["fov 180", "fov 0", "eye at the target", "up along the view", "NaN eye"],
)
def test_camera_validation(eye, target, keywords, match) -> None:
    with pytest.raises(ValueError, match=match):
        izb.Camera.look_at(eye, target, **keywords)


def test_camera_matrices_follow_opengl_convention() -> None:
    cam = izb.Camera.look_at((0, 0, 5), (0, 0, 0), fov_y=90)
    view = cam.view
    assert np.allclose(view @ [0, 0, 0, 1], [0, 0, -5, 1])
    near, far = cam.fitted_range(np.array([-1.0, -1, -1]), np.array([1.0, 1, 1]))
    assert 0 < near <= 4 and far >= 6
    proj = cam.projection(2.0, near, far)
    clip = proj @ view @ [1, 1, 0, 1]
    assert np.allclose(clip[:2] / clip[3], [1 / (2 * 5) * 1, 1 / 5])


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: izb.DirectionalLight((0, 0, 0)), "zero length"),
        (lambda: izb.SpotLight((0, 1, 0), (0, -1, 0), angle=180), "angle"),
        (lambda: izb.PointLight((0, 1, 0), color=(-1, 0, 0)), "color"),
    ],
    ids=["zero direction", "spot angle 180", "negative colour"],
)
def test_light_validation(make, match) -> None:
    with pytest.raises(ValueError, match=match):
        make()


def test_directional_light_direction_is_normalised() -> None:
    light = izb.DirectionalLight((0, -2, 0))
    assert np.allclose(light.direction, [0, -1, 0])


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("spp", 3),
        ("method", "raytrace"),
        ("light_resolution", 8),
        ("pcf", 2),
        ("dilation", 0.25),
        ("ray_offset", -1),
    ],
)
def test_settings_validation(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        izb.Settings(**{field: value})


@pytest.mark.parametrize(
    "splits",
    [
        (0.5,),
        (0.5, 0.25, 0.75),
        (0.0, 0.5, 0.9),
        (0.2, 0.5, 1.0),
        (0.2, float("nan"), 0.8),
        "abc",
    ],
    ids=["too few", "not increasing", "starts at 0", "ends at 1", "NaN", "a string"],
)
def test_settings_refuse_bad_cascade_splits(splits) -> None:
    with pytest.raises(ValueError, match="cascade_splits"):
        izb.Settings(cascades=4, cascade_splits=splits)


def test_cascade_splits_without_a_count_set_the_count() -> None:
    """Left to the device, the count is what the splits say, on every device."""
    two = izb.Settings(cascade_splits=(0.5,))
    assert two.cascades is None
    assert two.for_image(320, 240, "cpu").cascades == 2 == two.for_image(320, 240, "gpu").cascades
    with pytest.raises(ValueError, match="1 to 3"):
        izb.Settings(cascade_splits=(0.1, 0.2, 0.3, 0.4))


def test_settings_store_cascade_splits_as_a_tuple() -> None:
    assert izb.Settings(cascades=2, cascade_splits=[0.4]).cascade_splits == (0.4,)


def test_settings_replace_changes_the_field_and_its_dict() -> None:
    s = izb.Settings().replace(zcull=False)
    assert s.zcull is False and s.as_dict()["zcull"] is False


def test_ordered_float_round_trip() -> None:
    values = np.array([-1e30, -2.5, -0.0, 0.0, 1e-20, 3.0, 7e12], np.float32)
    bits = values.view(np.uint32)
    keys = np.where(bits & 0x80000000, ~bits, bits | 0x80000000).astype(np.uint32)
    assert np.all(np.diff(keys.astype(np.int64)) >= 0)  # order preserved
    assert np.array_equal(ordered_to_float(keys), values.astype(np.float64))


def _project(frustum, points):
    clip = (frustum.matrix @ np.c_[points, np.ones(len(points))].T).T
    return clip[:, :2] / clip[:, 3:4], clip[:, 2]


def test_directional_fit_contains_samples_and_occluders() -> None:
    rng = np.random.default_rng(1)
    samples = rng.uniform(-5, 5, (500, 3)) * [1, 0.1, 1]
    bounds = np.array([[-6.0, -1, -6], [6, 4, 6]])
    light = izb.DirectionalLight((0.3, -1, 0.4))
    axis = light_axis(light, np.zeros(3), None)
    view = light_view(light, np.zeros(3), axis)
    lv = (view @ np.c_[samples, np.ones(500)].T).T
    ext = np.c_[lv[:, 0], lv[:, 1], -lv[:, 2]]
    f = fit_light_frustum(light, view, ext.min(0), ext.max(0), 0, bounds, 1024)
    ndc, depth = _project(f, samples)
    assert np.abs(ndc).max() < 1.0 and depth.min() > 0 and depth.max() < 1.0
    corners = np.array(np.meshgrid(*bounds.T)).reshape(3, -1).T
    _, corner_depth = _project(f, corners)
    assert corner_depth.min() >= 0.0 - 1e-9  # every occluder is at depth >= 0


def test_turned_fit_holds_a_diagonal_band_in_a_smaller_grid() -> None:
    """A cascade whose samples lie along a diagonal in the light's image plane gets its grid
    turned by 45 degrees; the turned frustum still holds every sample, in a quarter the area."""
    rng = np.random.default_rng(3)
    t = rng.uniform(-10, 10, 2000)
    light = izb.DirectionalLight((0.2, -1, 0.1))
    view = light_view(light, np.zeros(3), light_axis(light, np.zeros(3), None))
    # Points on a band along (1, 1) in light-view x, y, at assorted depths.
    local = np.c_[t + rng.uniform(-0.5, 0.5, t.size), t, -rng.uniform(2, 8, t.size)]
    samples = (np.linalg.inv(view) @ np.c_[local, np.ones(t.size)].T).T[:, :3]
    lv = (view @ np.c_[samples, np.ones(t.size)].T).T
    directions = np.c_[np.cos(FIT_ANGLES), np.sin(FIT_ANGLES)]
    along = lv[:, :2] @ directions.T
    angle, rect_lo, rect_hi = rotated_extents(along.min(0), along.max(0))
    assert np.isclose(np.degrees(angle), 45.0)
    turned = turned_view(view, angle)
    assert np.allclose(turned[:3, :3] @ turned[:3, :3].T, np.eye(3))  # still a rotation
    tv = (turned @ np.c_[samples, np.ones(t.size)].T).T
    assert np.allclose(tv[:, :2].min(0), rect_lo) and np.allclose(tv[:, :2].max(0), rect_hi)
    area_aligned = np.prod(lv[:, :2].max(0) - lv[:, :2].min(0))
    assert np.prod(rect_hi - rect_lo) < 0.25 * area_aligned
    bounds = np.array([[-20.0, -20, -20], [20, 20, 20]])
    f = fit_light_frustum(light, turned, np.append(rect_lo, 2.0), np.append(rect_hi, 8.0), 0, bounds, 512)
    ndc, depth = _project(f, samples)
    assert np.abs(ndc).max() < 1.0 and depth.min() > 0 and depth.max() < 1.0


def test_turned_fit_keeps_the_light_axes_when_turning_saves_little() -> None:
    # The square [-1, 1]^2 reaches |cos a| + |sin a| along the direction at angle a: its own
    # axes give the smallest rectangle, so the grid is not turned.
    reach = np.abs(np.cos(FIT_ANGLES)) + np.abs(np.sin(FIT_ANGLES))
    angle, lo, hi = rotated_extents(-reach, reach)
    assert angle == 0.0 and np.allclose(lo, [-1, -1]) and np.allclose(hi, [1, 1])


POINT_FIT_BOUNDS = np.array([[-5.0, 0, -5], [5, 1, 5]])


def _point_light_fit_inputs():
    """A point light over 300 ground samples: the light, its view, the samples and their
    extents (tangents and depth) in that view."""
    light = izb.PointLight((0, 10, 0))
    rng = np.random.default_rng(2)
    samples = np.c_[rng.uniform(-4, 4, 300), np.zeros(300), rng.uniform(-4, 4, 300)]
    axis = light_axis(light, np.zeros(3), samples.mean(0))
    view = light_view(light, np.zeros(3), axis)
    lv = (view @ np.c_[samples, np.ones(300)].T).T
    depth = -lv[:, 2]
    ext = np.c_[lv[:, 0] / depth, lv[:, 1] / depth, depth]
    return light, view, samples, ext


def test_point_light_fit_contains_the_samples() -> None:
    light, view, samples, ext = _point_light_fit_inputs()
    f = fit_light_frustum(light, view, ext.min(0), ext.max(0), 0, POINT_FIT_BOUNDS, 512)
    ndc, d = _project(f, samples)
    assert np.abs(ndc).max() < 1.0 and (d > 0).all() and d.max() < 1.0


def test_point_light_fit_wider_than_170_degrees_is_refused() -> None:
    light, view, _, _ = _point_light_fit_inputs()
    with pytest.raises(ValueError, match="170 degrees"):
        fit_light_frustum(
            light, view, np.array([-20.0, -1, 1]), np.array([1.0, 1, 2]), 0, POINT_FIT_BOUNDS, 512
        )


def test_point_light_fit_of_a_frustum_past_the_plan_is_refused() -> None:
    light, view, _, ext = _point_light_fit_inputs()
    with pytest.raises(ValueError, match="frustum"):
        fit_light_frustum(light, view, ext.min(0), ext.max(0), 3, POINT_FIT_BOUNDS, 512)


def test_cascade_splits_are_logarithmic_and_cover_everything() -> None:
    s = cascade_splits(1.0, 1000.0, 4)
    assert s[0] == -np.inf and s[-1] == np.inf
    assert np.allclose(s[1:-1], [10**0.75, 10**1.5, 10**2.25])


def test_one_cascade_covers_everything() -> None:
    assert np.array_equal(cascade_splits(2.0, 2.0, 1), [-np.inf, np.inf])


def test_chosen_cascade_splits_sit_on_the_same_logarithmic_scale() -> None:
    # Chosen fractions sit on the same logarithmic scale; the even ones are the default.
    assert np.allclose(cascade_splits(1.0, 1000.0, 3, (0.1, 0.9))[1:-1], [10**0.3, 10**2.7])
    assert np.allclose(cascade_splits(1.0, 1000.0, 4, (0.25, 0.5, 0.75)), cascade_splits(1.0, 1000.0, 4))


def test_point_lights_plan_six_cube_faces() -> None:
    light = izb.PointLight((1.0, 2.0, 3.0))
    plan = plan_frusta(light, np.zeros(3), 4, (1.0, 10.0), None, cube=True)
    assert plan.count == 6
    # Each face looks down its axis from the light.
    axes = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    for view, axis in zip(plan.views, axes, strict=True):
        assert np.allclose(view @ np.r_[light.position + axis, 1.0], [0, 0, -1, 1], atol=1e-9)


def test_directional_lights_plan_one_view_per_cascade() -> None:
    directional = plan_frusta(izb.DirectionalLight((0, -1, 0)), np.zeros(3), 3, (1.0, 8.0), None, cube=False)
    assert directional.count == 3 and np.allclose(directional.views[0], directional.views[2])


def test_frusta_stretched_by_edge_on_footprints_are_clamped_to_the_scene() -> None:
    """An edge-on 32-spp footprint can stretch a cascade far past the scene's outline in the
    light's image plane (terrain animation: 1,546 x 1,256 where the scene spans about 60 x 50);
    no shadow ray there has an occluder, so the fit is cut to the outline. Ordinary stretches
    (under MAX_STRETCH in area) are left as they are."""
    from izbshadow.pipeline.light_fit import MAX_STRETCH, clamp_to_scene, light_view

    sun = izb.DirectionalLight([0.0, -1.0, 0.0])  # straight down: light x, y span the ground
    view = light_view(sun, np.zeros(3), np.asarray(sun.direction, float))
    scene_bounds = np.array([[-30.0, 0.0, -25.0], [30.0, 5.0, 25.0]])
    wide = (np.array([-1546.0, -1256.0, 1.0]), np.array([1546.0, 1256.0, 9.0]))
    lo, hi = clamp_to_scene(sun, view, *wide, scene_bounds)
    # Cut to the ground's outline (the light's x and y are the world's x and z, in some order).
    assert np.allclose(np.sort(hi[:2] - lo[:2]), [50.0, 60.0])
    assert lo[2] == 1.0 and hi[2] == 9.0  # depths untouched
    modest = (np.array([-40.0, -30.0, 1.0]), np.array([40.0, 30.0, 9.0]))  # 1.6x the outline
    assert MAX_STRETCH > 1.6
    lo, hi = clamp_to_scene(sun, view, *modest, scene_bounds)
    assert np.array_equal(lo, modest[0]) and np.array_equal(hi, modest[1])


SPARSE_LO, SPARSE_HI = np.array([-1.0, 2.0, 5.0]), np.array([3.0, 4.0, 9.0])


def test_widen_sparse_extents_keeps_the_centre_and_depth_and_caps_texels_per_sample() -> None:
    from izbshadow.pipeline.light_fit import widen_sparse_extents

    lo, hi = SPARSE_LO, SPARSE_HI
    # 1024² texels over 1000 samples at most 4 each: widened by 1024 / sqrt(4000).
    wlo, whi = widen_sparse_extents(lo, hi, 1000, 1024, 4.0, positional=False)
    factor = 1024 / np.sqrt(4000)
    assert np.allclose((whi - wlo)[:2], (hi - lo)[:2] * factor)
    assert np.allclose((whi + wlo)[:2], (hi + lo)[:2]) and np.array_equal(wlo[2:], lo[2:])


@pytest.mark.parametrize("samples", [1024 * 1024, 0], ids=["dense enough already", "nothing listed"])
def test_widen_sparse_extents_leaves_dense_or_empty_extents_alone(samples: int) -> None:
    from izbshadow.pipeline.light_fit import widen_sparse_extents

    lo, hi = SPARSE_LO, SPARSE_HI
    same = widen_sparse_extents(lo, hi, samples, 1024, 4.0, positional=False)
    assert np.array_equal(same[0], lo) and np.array_equal(same[1], hi)


def test_widen_sparse_extents_keeps_positional_tangents_within_the_widest() -> None:
    from izbshadow.pipeline.light_fit import WIDEST_TANGENT, widen_sparse_extents

    lo, hi = SPARSE_LO, SPARSE_HI
    # A positional light's tangents stay within WIDEST_TANGENT (never less than the samples).
    plo, phi = widen_sparse_extents(lo, hi, 1, 4096, 1.0, positional=True)
    assert np.abs(np.concatenate([plo[:2], phi[:2]])).max() <= WIDEST_TANGENT + 1e-9
    assert (plo[:2] <= lo[:2]).all() and (phi[:2] >= hi[:2]).all()


def test_an_empty_scene_warns_at_the_callers_line() -> None:
    import trimesh

    from izbshadow.errors import EmptySceneWarning

    with pytest.warns(EmptySceneWarning) as caught:
        izb.Scene.from_trimesh(trimesh.Trimesh(np.zeros((3, 3)), np.array([[0, 1, 2]])))
    assert [w.filename for w in caught] == [__file__]


def test_a_scenes_repr_is_one_short_line() -> None:
    points = np.random.default_rng(0).random((3000, 3))
    scene = izb.Scene(points, np.arange(3000).reshape(-1, 3), name="cloud")
    text = repr(scene)
    assert text.startswith("Scene('cloud', 1,000 triangles, 3,000 vertices") and "\n" not in text
    assert len(text) < 200
