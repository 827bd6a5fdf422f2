"""IZB 1-spp visibility against Embree shadow rays from the very same sample points.

The masks must agree on >= 99.9 % of valid pixels. Each test prints
its rate; the session summary collects them. The tests of switches, splits and counters
compare IZB frames with each other and need no Embree (no ``reference`` marker).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_mesh_params
from geometry import SPOT, centre_point_light

import izbshadow as izb
from izbshadow import reference, scenes

pytestmark = [pytest.mark.gl]

SIZE = 256
LIGHT_RES = 1024
THRESHOLD = 0.999


def _agreement(renderer, ps, settings, report_rate, label=""):
    res = renderer.render(ps.scene, ps.camera, ps.light, settings)
    ref = reference.visibility(ps.scene, res, ps.light)
    rep = reference.mismatch_report(res.visibility, ref, res.valid)
    report_rate(
        f"{label or ps.name}: {rep['valid_pixels']} valid px, mismatch {rep['rate'] * 100:.4f} % "
        f"(leaks {rep['leaks']}, false shadows {rep['false_shadows']})"
    )
    return res, ref, rep


@pytest.mark.reference
@pytest.mark.parametrize("name", scenes.NAMES)
def test_procedural_scene_matches_embree(renderer, name, report_rate) -> None:
    renderer.resize(SIZE, SIZE)
    ps = scenes.get(name)
    res, ref, rep = _agreement(renderer, ps, izb.Settings(light_resolution=LIGHT_RES), report_rate)
    assert rep["valid_pixels"] > 0.1 * SIZE * SIZE
    assert 1 - rep["rate"] >= THRESHOLD
    # The scene really has shadows to get right.
    shadowed = int(((ref & 1) == 0)[res.valid].sum())
    assert shadowed > 0.01 * rep["valid_pixels"]


@pytest.mark.reference
def test_cascades_cut_the_ground_views_lists_and_keep_the_mask(renderer, report_rate) -> None:
    """Seen from the city's edge (distances spread 8x), four cascades cut the longest list
    several times over against one frustum (bench/cascades.py measures 5-7.5x at 1080p), and
    both agree with Embree."""
    renderer.resize(256, 144)
    ps = scenes.sunset_city(view="ground")
    longest = {}
    for cascades in (1, 4):
        settings = izb.Settings(light_resolution=LIGHT_RES, cascades=cascades)
        res, _, rep = _agreement(
            renderer, ps, settings, report_rate, f"sunset ground view, {cascades} cascades"
        )
        assert 1 - rep["rate"] >= THRESHOLD
        longest[cascades] = res.counters["max_list_length"]
    report_rate(f"sunset ground view: longest list {longest[1]} -> {longest[4]} with 4 cascades")
    assert longest[4] * 2 <= longest[1]


@pytest.mark.reference
@pytest.mark.parametrize("name", ["wires", "grass", "sunset_city"])
def test_shadow_map_is_clearly_worse(renderer, name, report_rate) -> None:
    """Same light frustum and resolution: the shadow map aliases, the IZB does not."""
    renderer.resize(SIZE, SIZE)
    ps = scenes.get(name)
    _, ref, rep = _agreement(renderer, ps, izb.Settings(light_resolution=LIGHT_RES), report_rate)
    sm = renderer.render(
        ps.scene, ps.camera, ps.light, izb.Settings(method="shadow_map", light_resolution=LIGHT_RES)
    )
    sm_rep = reference.mismatch_report(sm.visibility, ref, sm.valid)
    report_rate(f"{name} shadow map {LIGHT_RES}^2: mismatch {sm_rep['rate'] * 100:.3f} %")
    assert sm_rep["rate"] > max(10 * rep["rate"], 0.001)


@pytest.mark.reference
@pytest.mark.parametrize("path", shared_mesh_params(), ids=lambda p: getattr(p, "name", "none"))
def test_shared_mesh_on_ground_matches_embree(renderer, path, report_rate) -> None:
    renderer.resize(SIZE, SIZE)
    ps = scenes.from_mesh_file(path)
    _, _, rep = _agreement(renderer, ps, izb.Settings(light_resolution=LIGHT_RES), report_rate)
    assert 1 - rep["rate"] >= THRESHOLD


@pytest.mark.reference
def test_spot_light_matches_embree(renderer, report_rate) -> None:
    renderer.resize(SIZE, SIZE)
    base = scenes.get("ground_sphere")
    ps = scenes.ProceduralScene(base.scene, base.camera, SPOT, "ground_sphere+spot", {})
    res, ref, rep = _agreement(renderer, ps, izb.Settings(light_resolution=LIGHT_RES), report_rate)
    assert 1 - rep["rate"] >= THRESHOLD
    # Outside the cone nothing is valid; inside, the sphere's shadow is there.
    assert 0 < res.valid.sum() < (~np.isnan(res.position[..., 0])).sum()
    assert ((ref & 1) == 0)[res.valid].sum() > 100


@pytest.mark.reference
def test_point_light_matches_embree(renderer, report_rate) -> None:
    renderer.resize(SIZE, SIZE)
    base = scenes.get("hairball", triangles=20_000)
    light = izb.PointLight(position=(4.0, 22.0, 3.0))
    ps = scenes.ProceduralScene(base.scene, base.camera, light, "hairball+point", {})
    res, ref, rep = _agreement(renderer, ps, izb.Settings(light_resolution=LIGHT_RES), report_rate)
    assert 1 - rep["rate"] >= THRESHOLD
    assert ((ref & 1) == 0)[res.valid].sum() > 100


@pytest.mark.reference
def test_point_light_in_all_directions_matches_embree(renderer, report_rate) -> None:
    """A point light just above the ground sees ~180 degrees: six cube frusta hold it."""
    renderer.resize(SIZE, SIZE)
    base = scenes.get("ground_sphere")
    light = izb.PointLight(position=(7.0, 3.0, -6.0))  # beside the sphere, at its height
    ps = scenes.ProceduralScene(base.scene, base.camera, light, "ground_sphere+low point", {})
    res, ref, rep = _agreement(renderer, ps, izb.Settings(light_resolution=LIGHT_RES), report_rate)
    assert 1 - rep["rate"] >= THRESHOLD
    assert len(res.frusta) == 6 and sum(f is not None for f in res.frusta) >= 4
    assert ((ref & 1) == 0)[res.valid].sum() > 100


@pytest.mark.reference
def test_point_light_inside_the_hairball_matches_embree(renderer, report_rate) -> None:
    renderer.resize(SIZE, SIZE)
    base = scenes.get("hairball", triangles=20_000)
    light = centre_point_light(base.scene)
    ps = scenes.ProceduralScene(base.scene, base.camera, light, "hairball+inner point", {})
    res, ref, rep = _agreement(renderer, ps, izb.Settings(light_resolution=LIGHT_RES), report_rate)
    assert 1 - rep["rate"] >= THRESHOLD
    assert ((ref & 1) == 0)[res.valid].sum() > 100


def test_shadow_map_point_light_too_wide_is_refused(renderer) -> None:
    renderer.resize(64, 64)
    ps = scenes.get("ground_sphere")
    light = izb.PointLight(position=(0.0, 0.05, 0.0))  # just above the ground: sees ~180 degrees
    with pytest.raises(ValueError, match="frustum"):
        renderer.render(ps.scene, ps.camera, light, izb.Settings(method="shadow_map", light_resolution=256))


SWITCHES = [
    {"cascades": 1},
    {"cascades": 2},
    {"rotate_cascades": False},
    {"cascade_splits": (0.05, 0.1, 0.9)},
    {"zcull": False},
    {"sloped_zcull": False},
    {"node_removal": False},
    {"skip_unchanged_masks": False},
    {"pipelining": False},  # left to the device (off on a CPU): both ways
    {"pipelining": True},
    {"frustum_culling": False},
    {"plane_culling": False},
    {"nl_culling": False},
    {"counters": False},
    {"light_resolution": 256},
    {"light_resolution": 2800},
    {"dilation": 1.5},
]


@pytest.mark.parametrize("name", ["hairball", "sunset_city"])
def test_switches_change_speed_not_mask(renderer, name) -> None:
    renderer.resize(160, 120)
    ps = scenes.get(name, triangles=20_000)
    base = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(light_resolution=LIGHT_RES))
    for change in SWITCHES:
        settings = izb.Settings(light_resolution=LIGHT_RES).replace(**change)
        res = renderer.render(ps.scene, ps.camera, ps.light, settings)
        assert np.array_equal(res.visibility, base.visibility), change
        assert np.array_equal(res.valid, base.valid), change


def test_chosen_cascade_splits_are_where_the_samples_split(renderer) -> None:
    renderer.resize(96, 64)
    ps = scenes.get("terrain")
    res = renderer.render(
        ps.scene, ps.camera, ps.light, izb.Settings(light_resolution=256, cascade_splits=(0.1, 0.2, 0.3))
    )
    base = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(light_resolution=256, cascades=4))
    inner, default = res.extra["plan"].splits[1:-1], base.extra["plan"].splits[1:-1]
    near = default[0] ** 2 / default[1]  # the even log splits give back the depth range
    far = default[2] ** 2 / default[1]
    assert np.allclose(inner, near * (far / near) ** np.array([0.1, 0.2, 0.3]), rtol=1e-6)
    assert np.array_equal(res.visibility, base.visibility)


def test_split_grid_that_misses_every_lit_pixel_falls_back(renderer, monkeypatch) -> None:
    """The cascade splits come from a sparse grid of pixels; when it sees no lit pixel the
    bounds pass must ask every pixel, not conclude that nothing is lit."""
    from izbshadow.pipeline.passes import bounds

    renderer.resize(64, 64)
    ps = scenes.get("terrain")
    settings = izb.Settings(light_resolution=256, cascades=4)
    base = renderer.render(ps.scene, ps.camera, ps.light, settings)
    assert not base.valid[-1, 0]  # GL pixel (0, 0), the only one a huge stride reads, is sky
    monkeypatch.setattr(bounds, "SPLIT_STRIDE", 1024)
    sparse = renderer.render(ps.scene, ps.camera, ps.light, settings)
    assert np.array_equal(sparse.visibility, base.visibility)
    assert ((sparse.visibility & 1) == 0)[sparse.valid].sum() > 0


def _counted_frame(renderer, **changes):
    renderer.resize(SIZE, SIZE)
    ps = scenes.get("sunset_city", triangles=10_000)
    return renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(light_resolution=512, **changes))


def test_counters_are_consistent(renderer) -> None:
    res = _counted_frame(renderer)
    c = res.counters
    assert c["pixels"] == int(res.surface.sum())
    assert c["valid_pixels"] == int(res.valid.sum())
    assert c["izb_nodes"] == c["valid_pixels"]  # N.L culling: one node per valid pixel
    assert c["overflow"] == 0
    assert c["light_fragments"] > 0 and c["visibility_tests"] > 0
    shadowed = int(((res.visibility & 1) == 0)[res.valid].sum())
    # Each pixel's bit is written once, but where two compute-walk threads test one pixel
    # before either unlinks it both write it (a 1-spp walk reads no mask first: 32,752 writes
    # for 32,736 pixels here).
    exact = res.settings.light_walk == "raster"
    raced = shadowed // 500
    assert c["mask_updates"] == shadowed if exact else shadowed <= c["mask_updates"] <= shadowed + raced
    assert c["nodes_removed"] >= shadowed
    assert c["max_list_length"] >= 1


def test_without_nl_culling_pixels_facing_away_are_listed_and_tested(renderer) -> None:
    c = _counted_frame(renderer).counters
    no_culling = _counted_frame(renderer, nl_culling=False)
    # Without N.L culling every pixel is listed, but those facing away that lie off the grid
    # (fitted to the lit samples): their masks are never read.
    assert c["valid_pixels"] < no_culling.counters["izb_nodes"] <= c["pixels"]
    assert no_culling.counters["visibility_tests"] > c["visibility_tests"]


def test_table1_is_derived_from_the_counters(renderer) -> None:
    res = _counted_frame(renderer)
    c = res.counters
    t1 = res.table1
    assert t1["tests_per_fragment"] == pytest.approx(c["visibility_tests"] / c["light_fragments"])
    assert t1["tests_per_pixel"] == pytest.approx(c["visibility_tests"] / c["pixels"])
