"""The speed-of-light comparison (paper Table 2, ``ShadowRenderer.speed_of_light``).

Its compute pass runs exactly the tests the list walk recorded, one per thread, with the same
mask update: so its masks must equal the walk's, and both sides must be timed on one clock.
"""

from __future__ import annotations

import pytest

import izbshadow as izb
from izbshadow import scenes

pytestmark = [pytest.mark.gl]


@pytest.mark.parametrize(
    "settings",
    [
        izb.Settings(spp=1, light_resolution=256),
        izb.Settings(spp=32, light_resolution=256),
        izb.Settings(spp=32, light_resolution=256, mask_test="exact", cascades=2),
    ],
    ids=["1spp", "32spp", "32spp-exact-2-cascades"],
)
def test_the_one_test_per_thread_pass_computes_the_walks_masks(renderer, settings) -> None:
    renderer.resize(96, 64)
    ps = scenes.get("wires")
    out = renderer.speed_of_light(ps.scene, ps.camera, ps.light, settings, repeats=1)
    assert out["tests"] > 0 and not out["truncated"]
    assert out["mask_mismatches"] == 0
    assert out["speed_of_light_ms"] > 0 and out["raster_ms"] > 0
    assert out["fraction"] == pytest.approx(out["raster_tests_per_ms"] / out["speed_of_light_tests_per_ms"])


def test_both_sides_are_timed_on_the_clock_asked_for(renderer) -> None:
    renderer.resize(64, 48)
    ps = scenes.get("wires")
    out = renderer.speed_of_light(ps.scene, ps.camera, ps.light, izb.Settings(clock="wall"), repeats=1)
    assert out["clock"] == "wall"
    auto = renderer.speed_of_light(ps.scene, ps.camera, ps.light, izb.Settings(), repeats=1)
    assert auto["clock"] in ("wall", "gpu")
    if "llvmpipe" in renderer.device_info["renderer"].lower():
        assert auto["clock"] == "wall"  # llvmpipe's timer queries mean nothing
