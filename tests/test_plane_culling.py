"""The plane cull (``Settings.plane_culling``, common/light_footprint.glsl's samples_in_front).

An occluder whose plane has every point a light frustum tests on the light's side shadows
nothing there, so dropping it may change the work, never the mask: checked against the switch
turned off and against Embree, for a sun, a spot and a point light, at 1 and 32 spp; a plane
with samples behind it must keep its triangles; and the bounds pass's box must hold the very
points the frustum tests.
"""

from __future__ import annotations

import numpy as np
import pytest
from geometry import SPOT, grid_quad, merge, sun

import izbshadow as izb
from izbshadow import reference, scenes

pytestmark = [pytest.mark.gl]

LIGHTS = {
    "sun": None,
    "spot": SPOT,
    "point, six frusta": izb.PointLight(position=(0.5, 7.5, 0.3)),
}


@pytest.mark.reference
@pytest.mark.parametrize("spp", [1, 32])
@pytest.mark.parametrize("light_name", list(LIGHTS))
def test_a_ground_plane_is_dropped_and_the_mask_kept(renderer, report_rate, light_name, spp) -> None:
    renderer.resize(96, 72)
    ps = scenes.get("ground_sphere", triangles=4000)
    light = LIGHTS[light_name] or ps.light
    # Grids as given (texels_per_pixel would widen the 32-spp cube faces over 96x72 pixels,
    # and the ground then covers less of them: 0.84 of the fragments kept, not < 0.8).
    settings = izb.Settings(
        light_walk="raster", cascades=4, spp=spp, light_resolution=256, texels_per_pixel=None
    )
    culled = renderer.render(ps.scene, ps.camera, light, settings)
    kept = renderer.render(ps.scene, ps.camera, light, settings.replace(plane_culling=False))
    assert np.array_equal(culled.visibility, kept.visibility)
    # The geometry stage makes the same test when the triangle cull is off: the same work.
    drawn_whole = renderer.render(ps.scene, ps.camera, light, settings.replace(frustum_culling=False))
    assert np.array_equal(drawn_whole.visibility, culled.visibility)
    assert drawn_whole.counters["light_fragments"] == culled.counters["light_fragments"]
    # The ground covers the light's grid and its grazing depth passes the z-cull: most of the
    # fragments were its own, testing the ground's samples against it.
    assert culled.counters["light_triangles"] < kept.counters["light_triangles"]
    assert culled.counters["light_fragments"] < 0.8 * kept.counters["light_fragments"]
    truth = reference.visibility(ps.scene, culled, light)
    rate = reference.agreement(culled.visibility, truth, culled.valid, spp)
    fragments = culled.counters["light_fragments"] / kept.counters["light_fragments"]
    report_rate(f"{light_name}, {spp} spp: Embree {rate:.5f}, fragments x{fragments:.2f} with the plane cull")
    assert rate >= (1.0 if spp == 1 else 0.998)


@pytest.mark.reference
def test_a_plane_with_samples_behind_it_keeps_its_triangles(renderer) -> None:
    """A raised plate over the ground: the ground's samples lie below the plate's plane, so the
    plate must still cast its shadow; the ground has every sample above it and is dropped."""
    renderer.resize(128, 96)
    ground, plate = grid_quad(0.0, 8.0, 6), grid_quad(2.0, 2.0, 2)
    scene = merge(ground, plate)
    camera = izb.Camera.look_at(eye=(0.0, 9.0, 11.0), target=(0.0, 0.0, 0.0), fov_y=50.0)
    light = sun()
    settings = izb.Settings(light_walk="raster", light_resolution=256, cascades=1)
    culled = renderer.render(scene, camera, light, settings)
    kept = renderer.render(scene, camera, light, settings.replace(plane_culling=False))
    assert np.array_equal(culled.visibility, kept.visibility)
    assert np.array_equal(culled.visibility, reference.visibility(scene, culled, light))
    shadowed = ((culled.visibility & 1) == 0) & culled.valid & (culled.position[..., 1] < 1.0)
    assert shadowed.sum() > 200  # the plate's shadow on the ground
    # The plate's triangles are drawn; none of the ground's.
    assert culled.counters["light_triangles"] == len(plate[1]) < kept.counters["light_triangles"]


@pytest.mark.reference
def test_a_point_light_inside_a_room_drops_the_room(renderer, report_rate) -> None:
    """Every sample in a closed room lies on the light's side of each wall, floor and ceiling:
    the six frusta draw only the block inside, whose shadow stays exact."""
    renderer.resize(128, 96)
    room = grid_quad(0.0, 5.0, 4)
    walls = [room]
    for axis, sign in ((0, 1), (0, -1), (2, 1), (2, -1)):
        v, f = grid_quad(0.0, 5.0, 4)
        v = v[:, [0, 2, 1]] if axis == 2 else v[:, [1, 0, 2]]  # stand the square up
        v[:, 1] += 5.0
        v[:, axis] = sign * 5.0
        walls.append((v, f))
    ceiling = grid_quad(10.0, 5.0, 4)
    cube_v = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (0.0, 2.5) for z in (-1.0, 1.0)])
    cube_f = np.array(
        [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
         [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    )  # fmt: skip
    scene = merge(*walls, ceiling, (cube_v, cube_f))
    camera = izb.Camera.look_at(eye=(3.5, 6.0, 4.5), target=(-1.0, 0.0, -2.0), fov_y=70.0)
    light = izb.PointLight(position=(3.0, 4.5, 2.5))
    settings = izb.Settings(light_walk="raster", cascades=4, light_resolution=256)
    culled = renderer.render(scene, camera, light, settings)
    kept = renderer.render(scene, camera, light, settings.replace(plane_culling=False))
    assert np.array_equal(culled.visibility, kept.visibility)
    assert np.array_equal(culled.visibility, reference.visibility(scene, culled, light))
    assert ((culled.visibility & 1) == 0)[culled.valid].sum() > 100  # the block's shadow
    frusta = sum(f is not None for f in culled.frusta)
    assert frusta >= 4  # the faces that see a sample
    # Only the block's triangles remain to draw, at most all 12 in every frustum.
    assert culled.counters["light_triangles"] <= 12 * frusta < kept.counters["light_triangles"]
    report_rate(
        f"room: {kept.counters['light_triangles']} -> {culled.counters['light_triangles']} triangles drawn"
    )


@pytest.mark.parametrize("spp", [1, 32])
def test_the_sample_box_holds_the_points_the_frustum_tests(renderer, spp) -> None:
    renderer.resize(80, 60)
    ps = scenes.get("ground_sphere", triangles=2000)
    settings = izb.Settings(light_walk="raster", spp=spp, light_resolution=256, cascades=1)
    res = renderer.render(ps.scene, ps.camera, ps.light, settings)
    (frustum,) = res.frusta
    box = frustum.sample_box
    toward_light = -ps.light.direction
    facing = res.valid & (np.einsum("hwc,c->hw", res.normal, toward_light) > 0)
    if spp == 1:
        points = reference.ray_origins(res)[facing]
    else:
        points = reference.sample_origins(res, res.settings.pattern)[facing].reshape(-1, 3)
    points = points[np.isfinite(points).all(-1)]
    tol = 1e-4 * np.abs(box).max()
    assert (points >= box[0] - tol).all() and (points <= box[1] + tol).all()
    if spp == 1:  # the box is the points' own: tight
        assert np.allclose(box, [points.min(0), points.max(0)], atol=tol)
