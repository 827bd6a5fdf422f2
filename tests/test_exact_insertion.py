"""Exact 8-32-spp insertion: every texel a pixel footprint touches lists it, from a node pool
counted before it is filled, so no pixel has a budget to overflow (counters["overflow"] is 0)
at any grid and cascade count, and the mask agrees with 32 Embree rays per pixel.

The agreement tests test each sample exactly (``mask_test="exact"``): the default edge-mask
table quantises each edge's line (paper 5.4) and on its own misses a few tenths of a percent of
the grass blades' samples, which would hide what insertion gets right or wrong."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import shared_mesh_params

import izbshadow as izb
from izbshadow import reference, scenes
from izbshadow.errors import IzbLimitError
from izbshadow.pipeline.passes.build_izb import NodePoolTooLarge
from izbshadow.pipeline.pipeline import pool_bands
from izbshadow.pipeline.plan import FramePlan

pytestmark = [pytest.mark.gl]

SIZE = 128
EXACT = izb.Settings(spp=32, insertion="exact", mask_test="exact")
THRESHOLD = 0.9995  # of samples, against Embree from the very same sample points


def _exact_agreement(renderer, ps, settings, report_rate, label):
    res = renderer.render(ps.scene, ps.camera, ps.light, settings)
    truth = reference.visibility(ps.scene, res, ps.light)
    rate = reference.agreement(res.visibility, truth, res.valid, spp=settings.spp)
    per_pixel = res.counters["izb_nodes"] / max(res.counters["valid_pixels"], 1)
    report_rate(
        f"{label}: exact 32 spp agree {rate * 100:.4f} % of samples, {res.counters['izb_nodes']:,} "
        f"nodes ({per_pixel:.1f} a valid pixel), longest list {res.counters['max_list_length']}, "
        f"overflow {res.counters['overflow']}"
    )
    return res, rate


@pytest.mark.reference
@pytest.mark.parametrize("name", scenes.ALL_NAMES)
def test_exact_insertion_never_overflows_on_built_in_scenes(renderer, name, report_rate) -> None:
    renderer.resize(SIZE, SIZE)
    ps = scenes.get(name)
    res, rate = _exact_agreement(renderer, ps, EXACT, report_rate, name)
    assert res.counters["overflow"] == 0
    assert rate >= THRESHOLD


def _no_shadow_lost(by_samples, quad, truth, spp: int = 32) -> tuple[int, int]:
    """Every sample the quad's texels shadow, the samples' texels shadow too (bit set = lit),
    and each bit they add is Embree's: (bits added, of them wrong)."""
    assert not np.any(by_samples.visibility & ~quad.visibility), "a shadow the quad's texels found is lost"
    added = quad.visibility & ~by_samples.visibility & np.uint32((1 << spp) - 1 if spp < 32 else 0xFFFFFFFF)
    wrong = added & truth
    count = lambda m: int(np.unpackbits(m.view(np.uint8)).sum())  # noqa: E731
    return count(added), count(wrong)


@pytest.mark.reference
@pytest.mark.parametrize(
    ("name", "change"),
    [
        ("sunset_city", {}),
        ("sunset_city", {"cascades": 1, "hot_spots": True, "light_resolution": 1024}),
        ("hairball", {"cascades": 4}),
        ("foliage", {}),
        ("wires", {"light_resolution": 2048, "cascades": 1}),
    ],
)
def test_the_samples_texels_keep_the_quads_shadows_with_fewer_nodes(
    renderer, name, change, report_rate
) -> None:
    """exact_texels="samples" lists a pixel only where its samples lie: no more nodes than the
    quad's texels, every shadow they find (each sample tested exactly), nothing Embree lights."""
    renderer.resize(SIZE, SIZE)
    ps = scenes.get(name)
    settings = EXACT.replace(**change)
    quad = renderer.render(ps.scene, ps.camera, ps.light, settings)
    by_samples, rate = _exact_agreement(
        renderer, ps, settings.replace(exact_texels="samples"), report_rate, f"{name} {change}, sample texels"
    )
    report_rate(
        f"{name} {change}: nodes {quad.counters['izb_nodes']:,} -> {by_samples.counters['izb_nodes']:,}, "
        f"longest list {quad.counters['max_list_length']} -> {by_samples.counters['max_list_length']}"
    )
    assert by_samples.counters["overflow"] == 0
    assert by_samples.counters["izb_nodes"] <= quad.counters["izb_nodes"]
    truth = reference.visibility(ps.scene, by_samples, ps.light)
    added, wrong = _no_shadow_lost(by_samples, quad, truth)
    report_rate(f"{name} {change}: {added} shadowed samples the quad's texels missed, {wrong} of them wrong")
    assert wrong == 0
    assert rate >= THRESHOLD


def _point_light(ps):
    return izb.PointLight(position=(0.5, 3.0, 1.0), intensity=40.0)


def _spot_light(ps):
    return izb.SpotLight(position=(1.5, 4.0, 2.0), direction=(-0.3, -1.0, -0.4), angle=80.0)


@pytest.mark.reference
@pytest.mark.parametrize(
    ("name", "light", "change"),
    [
        ("hairball", _point_light, {}),
        ("hairball", _spot_light, {"conservative_prepass": True}),
        ("ground_sphere", None, {"spp": 8}),
        ("grass", None, {"spp": 16, "cascades": 2}),
        ("terrain", None, {"conservative_prepass": True, "cascades": 4}),
    ],
    ids=["point-cube", "spot-prepass", "8spp", "16spp", "prepass-cascades"],
)
def test_the_samples_texels_under_every_light_and_with_the_prepass(
    renderer, name, light, change, report_rate
) -> None:
    """Positional lights (a point light's six cube faces), 8 and 16 spp and the conservative
    prepass (whose proofs see every sample) with exact_texels="samples": the quad's shadows."""
    renderer.resize(SIZE, SIZE)
    ps = scenes.get(name)
    lamp = light(ps) if light is not None else ps.light
    settings = EXACT.replace(**change)
    quad = renderer.render(ps.scene, ps.camera, lamp, settings)
    by_samples = renderer.render(ps.scene, ps.camera, lamp, settings.replace(exact_texels="samples"))
    truth = reference.visibility(ps.scene, by_samples, lamp)
    rate = reference.agreement(by_samples.visibility, truth, by_samples.valid, spp=settings.spp)
    report_rate(
        f"{name} {type(lamp).__name__} {change}, sample texels: agree {rate:.4%}, nodes "
        f"{quad.counters['izb_nodes']:,} -> {by_samples.counters['izb_nodes']:,}"
    )
    assert by_samples.counters["overflow"] == 0
    added, wrong = _no_shadow_lost(by_samples, quad, truth, settings.spp)
    report_rate(f"{name} {change}: {added} shadowed samples the quad's texels missed, {wrong} of them wrong")
    assert wrong == 0
    assert rate >= THRESHOLD


@pytest.mark.reference
def test_the_samples_texels_list_far_samples_the_quad_misses(renderer, report_rate) -> None:
    """Pixels seen nearly edge-on: footprint_point clamps the quad's corners at 20x the centre
    ray's distance, so the quad's texels miss the far samples' occluders (33 samples on this
    view); the samples' texels list every sample where it lies, and agree with Embree."""
    renderer.resize(96, 96)
    ps = scenes.get("hairball")
    lamp = izb.PointLight(position=(4.0, 9.0, 4.0))
    quad = renderer.render(ps.scene, ps.camera, lamp, EXACT)
    by_samples = renderer.render(ps.scene, ps.camera, lamp, EXACT.replace(exact_texels="samples"))
    truth = reference.visibility(ps.scene, quad, lamp)
    wrong_quad = int(np.unpackbits((quad.visibility ^ truth)[quad.valid].view(np.uint8)).sum())
    wrong_samples = int(np.unpackbits((by_samples.visibility ^ truth)[by_samples.valid].view(np.uint8)).sum())
    report_rate(
        f"grazing hairball, point light: samples wrong, quad's texels {wrong_quad}, samples' {wrong_samples}"
    )
    assert wrong_samples < wrong_quad
    assert _no_shadow_lost(by_samples, quad, truth)[1] == 0


def test_the_samples_texels_in_bands(renderer, monkeypatch) -> None:
    """A pool over one storage block renders in bands with the samples' texels too."""
    renderer.resize(SIZE, SIZE)
    ps = scenes.get("hairball", triangles=20_000)
    settings = EXACT.replace(light_resolution=128, cascades=4, exact_texels="samples")
    whole = renderer.render(ps.scene, ps.camera, ps.light, settings)
    limit = SIZE * SIZE * 16 + 64
    assert whole.counters["izb_nodes"] * 4 > limit
    pipeline = renderer.pipeline
    monkeypatch.setattr(pipeline, "limits", dataclasses.replace(pipeline.limits, max_block_bytes=limit))
    banded = renderer.render(ps.scene, ps.camera, ps.light, settings)
    assert len(banded.extra["bands"]) >= 2 and banded.counters["overflow"] == 0
    truth = reference.visibility(ps.scene, banded, ps.light)
    assert reference.agreement(banded.visibility, truth, banded.valid, spp=32) >= THRESHOLD


@pytest.mark.reference
@pytest.mark.parametrize("path", shared_mesh_params(), ids=lambda p: getattr(p, "name", "none"))
def test_exact_insertion_never_overflows_on_shared_meshes(renderer, path, report_rate) -> None:
    """The meshes of the issue that found 46 k to 99 k nodes overflowing 8 slots a pixel."""
    renderer.resize(SIZE, SIZE)
    ps = scenes.from_mesh_file(path)
    res, rate = _exact_agreement(renderer, ps, EXACT, report_rate, path.name)
    assert res.counters["overflow"] == 0
    assert rate >= THRESHOLD


GRIDS = [
    {"cascades": 1, "light_resolution": 64},
    {"cascades": 2},
    {"cascades": 4},
    {"cascades": 4, "light_resolution": 2048, "texels_per_pixel": None},
]


@pytest.mark.parametrize("name", ["sunset_city", "hairball"])
def test_every_cascade_count_and_grid_gives_the_same_mask(renderer, name) -> None:
    """Where the cascades split and how fine the grids are change the lists, never the mask:
    a footprint is in every texel it touches in every frustum it reaches."""
    renderer.resize(SIZE, 96)
    ps = scenes.get(name)
    base = renderer.render(ps.scene, ps.camera, ps.light, EXACT.replace(cascades=1))
    assert base.counters["overflow"] == 0
    for change in GRIDS:
        res = renderer.render(ps.scene, ps.camera, ps.light, EXACT.replace(**change))
        assert res.counters["overflow"] == 0, change
        assert np.array_equal(res.visibility, base.visibility), change


def test_the_pool_holds_exactly_the_nodes_listed(renderer) -> None:
    """The count stage's pool is what the insert stage fills: the pool counter equals the
    nodes inserted, and list lengths add up to it."""
    renderer.resize(SIZE, 96)
    ps = scenes.get("wires")
    res = renderer.render(ps.scene, ps.camera, ps.light, EXACT.replace(statistics=True))
    assert res.counters["overflow"] == 0
    assert (
        int(res.extra["list_lengths"].sum()) == res.counters["izb_nodes"] > 2 * res.counters["valid_pixels"]
    )


@pytest.mark.reference
def test_a_pool_over_one_storage_block_renders_in_bands(renderer, monkeypatch, report_rate) -> None:
    """A pool that would pass GL_MAX_SHADER_STORAGE_BLOCK_SIZE is not cut short: the image
    renders again in bands of rows whose pools fit, to the same mask."""
    renderer.resize(SIZE, SIZE)
    ps = scenes.get("hairball", triangles=20_000)
    settings = EXACT.replace(light_resolution=128, cascades=4)
    whole = renderer.render(ps.scene, ps.camera, ps.light, settings)
    assert "bands" not in whole.extra
    pipeline = renderer.pipeline
    # Room for the per-pixel buffers (16 bytes a pixel) but not for 4 bytes a node.
    limit = SIZE * SIZE * 16 + 64
    assert whole.counters["izb_nodes"] * 4 > limit
    monkeypatch.setattr(pipeline, "limits", dataclasses.replace(pipeline.limits, max_block_bytes=limit))
    banded = renderer.render(ps.scene, ps.camera, ps.light, settings)
    bands = banded.extra["bands"]
    report_rate(
        f"pool of {whole.counters['izb_nodes']:,} nodes over a {limit:,}-byte block: {len(bands)} bands"
    )
    assert len(bands) >= 2 and banded.counters["overflow"] == 0
    truth = reference.visibility(ps.scene, banded, ps.light)
    rate = reference.agreement(banded.visibility, truth, banded.valid, spp=32)
    # Each band rebuilds its eye rays and footprints through an off-centre projection
    # (pipeline/bands.py): sample points equal up to float rounding, so samples on a shadow
    # edge may fall the other way; each frame is checked against Embree from its own samples.
    same = reference.agreement(banded.visibility, whole.visibility, banded.valid & whole.valid, spp=32)
    report_rate(f"{len(bands)} bands: agree {rate:.4%} with Embree; {same:.3%} of samples as unbanded")
    assert rate >= THRESHOLD


def test_pool_bands_shrink_until_one_row_then_refuse() -> None:
    plan = FramePlan(EXACT, izb.DirectionalLight((0, -1, 0)), 640, 480, None, None, 1000)
    banded = pool_bands(plan, NodePoolTooLarge(4000, 1000))
    assert banded.bands is not None and max(rows for _, rows in banded.bands) <= 96
    one_row = dataclasses.replace(plan, bands=((0, 1),))
    with pytest.raises(IzbLimitError, match=r"even for one row.*insertion='approximate'"):
        pool_bands(one_row, NodePoolTooLarge(4000, 1000))


@pytest.mark.reference
def test_footprints_of_thousands_of_texels_are_inserted_whole(renderer, report_rate) -> None:
    """About 16,000 texels a pixel (a 2048² grid over 16x16 pixels, unwidened): listed in
    every texel of its quad, a block of sixteen such pixels passes a software driver's loop
    budget, so the build runs again a pixel per invocation; no node is lost and the mask agrees
    with Embree. Listed in its samples' texels, a pixel needs about 32 nodes there (four a sample
    at most: one on a texel corner goes into all four)."""
    renderer.resize(16, 16)
    ps = scenes.get("wires")
    settings = EXACT.replace(light_resolution=2048, cascades=1, texels_per_pixel=None)
    res, rate = _exact_agreement(renderer, ps, settings, report_rate, "16x16 over 2048², quad texels")
    assert res.counters["overflow"] == 0
    assert res.counters["izb_nodes"] > 1000 * res.counters["valid_pixels"]
    assert rate >= THRESHOLD
    label = "16x16 over 2048², sample texels"
    by_samples, rate = _exact_agreement(
        renderer, ps, settings.replace(exact_texels="samples"), report_rate, label
    )
    assert by_samples.counters["overflow"] == 0
    assert by_samples.counters["izb_nodes"] <= 4 * 32 * by_samples.counters["valid_pixels"]
    assert rate >= THRESHOLD
    truth = reference.visibility(ps.scene, by_samples, ps.light)
    assert _no_shadow_lost(by_samples, res, truth)[1] == 0
