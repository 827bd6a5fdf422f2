"""The sloped z-cull depth (``Settings.sloped_zcull``, glsl/light_raster.geom).

At 1 spp under a directional light each light-space fragment carries its occluder's depth at
the texel, less the depth's change over half a texel. Early-z may then drop more fragments,
never one that could shadow its texel's sample: the mask must stay that of the nearest depth,
and Embree's, on a grazing occluder just above its shadow, and on the terrain.
"""

from __future__ import annotations

import numpy as np
import pytest
from geometry import SPOT, grid_quad, merge

import izbshadow as izb
from izbshadow import reference, scenes

pytestmark = [pytest.mark.gl]


@pytest.mark.reference
def test_a_grazing_slab_just_above_the_ground_keeps_its_exact_shadow(renderer, report_rate) -> None:
    """A large quad rising from 0.02 to 0.5 units over a ground grid, under a sun 5 degrees up
    along its slope: its depth changes by many samples' worth across each texel, and the
    samples under its low edge lie a hair behind it."""
    renderer.resize(160, 120)
    slab_v = np.array([[-2.0, 0.02, -2.0], [2.0, 0.02, -2.0], [2.0, 0.5, 2.0], [-2.0, 0.5, 2.0]])
    scene = merge(grid_quad(0.0, 6.0, 12), (slab_v, np.array([[0, 1, 2], [0, 2, 3]])))
    camera = izb.Camera.look_at(eye=(7.0, 6.0, -7.0), target=(0.0, 0.0, -1.0), fov_y=55.0)
    elevation = np.radians(5.0)
    light = izb.DirectionalLight(direction=(0.15, -np.sin(elevation), np.cos(elevation)))
    settings = izb.Settings(light_resolution=128, cascades=1)
    sloped = renderer.render(scene, camera, light, settings)
    flat = renderer.render(scene, camera, light, settings.replace(sloped_zcull=False))
    assert np.array_equal(sloped.visibility, flat.visibility)
    truth = reference.visibility(scene, sloped, light)
    assert np.array_equal(sloped.visibility, truth)
    shadowed = ((sloped.visibility & 1) == 0) & sloped.valid
    assert shadowed.sum() > 500
    assert sloped.counters["light_fragments"] < flat.counters["light_fragments"]
    report_rate(
        f"grazing slab: fragments {flat.counters['light_fragments']} -> "
        f"{sloped.counters['light_fragments']}, Embree 100 %"
    )


@pytest.mark.reference
def test_the_terrain_drops_fragments_and_keeps_its_mask(renderer, report_rate) -> None:
    renderer.resize(128, 96)
    ps = scenes.get("terrain", triangles=20_000)
    settings = izb.Settings(light_resolution=512)
    sloped = renderer.render(ps.scene, ps.camera, ps.light, settings)
    flat = renderer.render(ps.scene, ps.camera, ps.light, settings.replace(sloped_zcull=False))
    assert np.array_equal(sloped.visibility, flat.visibility)
    rate = reference.agreement(
        sloped.visibility, reference.visibility(ps.scene, sloped, ps.light), sloped.valid
    )
    report_rate(f"terrain: Embree {rate:.5f}, tests {flat.counters['visibility_tests']} -> "
                f"{sloped.counters['visibility_tests']}")  # fmt: skip
    assert rate == 1.0
    assert sloped.counters["light_fragments"] < flat.counters["light_fragments"]


@pytest.mark.parametrize(
    "light, spp",
    [(SPOT, 1), (None, 32)],
    ids=["spot light", "32 spp"],
)
def test_it_leaves_positional_lights_and_multisampling_alone(renderer, light, spp) -> None:
    """A positional light's linear depth is not affine over the grid, and a 32-spp node's
    samples reach past its texel: there the fragments keep their nearest depth."""
    renderer.resize(64, 48)
    ps = scenes.get("ground_sphere", triangles=2000)
    light = light or ps.light
    settings = izb.Settings(spp=spp, light_resolution=256)
    on = renderer.render(ps.scene, ps.camera, light, settings)
    off = renderer.render(ps.scene, ps.camera, light, settings.replace(sloped_zcull=False))
    assert np.array_equal(on.visibility, off.visibility)
    assert on.counters["light_fragments"] == off.counters["light_fragments"]
