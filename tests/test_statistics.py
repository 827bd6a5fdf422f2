"""List-length statistics (Settings(statistics=True)) against the host's own bucketing."""

from __future__ import annotations

import numpy as np
import pytest

import izbshadow as izb
from izbshadow import reference, scenes
from izbshadow.errors import IzbValueError

pytestmark = pytest.mark.gl

SIZE = (128, 96)
RES = 128


def _host_lengths(res: izb.RenderResult, resolution: int) -> np.ndarray:
    """(R, R) list lengths from projecting each valid pixel's ray origin into the light grid."""
    origins = reference.ray_origins(res)[res.valid]
    clip = np.concatenate([origins, np.ones((len(origins), 1))], 1) @ res.frusta[0].matrix.T
    texel = np.floor((clip[:, :2] / clip[:, 3:4] * 0.5 + 0.5) * resolution).astype(int)
    lengths = np.zeros((resolution, resolution), np.int64)
    np.add.at(lengths, (texel[:, 1], texel[:, 0]), 1)
    return lengths


# 123: the grids are stored in 8 x 8 tiles (pipeline/layout.py), and this one ends mid-tile.
@pytest.mark.parametrize("grid", [RES, 123])
def test_list_lengths_match_host_bucketing_at_1spp(renderer, report_rate, grid: int) -> None:
    ps = scenes.get("wires")
    renderer.resize(*SIZE)
    settings = izb.Settings(cascades=1, light_resolution=grid, statistics=True)
    res = renderer.render(ps.scene, ps.camera, ps.light, settings)
    lengths = res.extra["list_lengths"]
    assert lengths.shape == (1, grid, grid) and lengths.dtype == np.uint32
    host = _host_lengths(res, grid)
    moved = int(np.abs(host - lengths[0]).sum()) // 2  # a node in a neighbouring texel counts twice
    report_rate(
        f"wires 1 spp, {grid}^2 grid: {moved} of {int(res.valid.sum())} pixels listed in a neighbouring texel"
    )
    assert lengths.sum() == res.counters["izb_nodes"] == res.valid.sum()
    assert moved <= 0.001 * res.valid.sum()  # float32 ties on texel borders only
    stats = res.statistics["frusta"][0]
    used = lengths[0][lengths[0] > 0]
    assert stats["texels_used"] == used.size == sum(stats["histogram"]["counts"])
    assert stats["max"] == used.max() == res.counters["max_list_length"]
    assert stats["mean"] == pytest.approx(used.mean())
    assert res.statistics["nodes_per_pixel"] == pytest.approx(1.0)


@pytest.mark.parametrize("spp", [1, 32])
def test_every_node_is_in_exactly_one_listed_length(renderer, spp: int) -> None:
    ps = scenes.get("hairball")
    renderer.resize(*SIZE)
    settings = izb.Settings(spp=spp, cascades=4, light_resolution=RES, statistics=True)
    res = renderer.render(ps.scene, ps.camera, ps.light, settings)
    lengths = res.extra["list_lengths"]
    assert lengths.shape[0] == 4 and len(res.statistics["frusta"]) == 4
    assert lengths.sum() == res.counters["izb_nodes"]
    assert lengths.max() == res.counters["max_list_length"]
    per_pixel = res.statistics["nodes_per_pixel"]
    assert per_pixel == pytest.approx(res.counters["izb_nodes"] / res.counters["valid_pixels"])
    assert (per_pixel == pytest.approx(1.0)) if spp == 1 else (1.0 <= per_pixel <= 8.0)


def test_statistics_are_off_by_default(renderer) -> None:
    ps = scenes.get("wires")
    renderer.resize(*SIZE)
    res = renderer.render(ps.scene, ps.camera, ps.light, izb.Settings(cascades=1, light_resolution=RES))
    assert res.statistics == {} and "list_lengths" not in res.extra


def test_statistics_need_counters() -> None:
    with pytest.raises(IzbValueError, match="counters=True"):
        izb.Settings(statistics=True, counters=False)


def test_light_raster_profiling_stages_skip_the_walk_and_reset(renderer) -> None:
    """bench/table2.py's stages: no list walked means no tests and nothing shadowed."""
    ps = scenes.get("ground_sphere")
    renderer.resize(*SIZE)
    settings = izb.Settings(light_resolution=RES, light_walk="raster")
    full = renderer.render(ps.scene, ps.camera, ps.light, settings)
    assert full.counters["visibility_tests"] > 0 and (full.visibility[full.valid] == 0).any()
    try:
        for stage, fragments in (("no_walk", True), ("no_fragments", False)):
            renderer.pipeline.light_raster.profile_stage = stage
            res = renderer.render(ps.scene, ps.camera, ps.light, settings)
            assert res.counters["visibility_tests"] == 0 and (res.visibility[res.valid] == 1).all()
            assert (res.counters["light_fragments"] > 0) == fragments
    finally:
        renderer.pipeline.light_raster.profile_stage = "full"
    again = renderer.render(ps.scene, ps.camera, ps.light, settings)
    assert np.array_equal(again.visibility, full.visibility)


def test_turned_cascades_list_each_pixel_where_its_grid_says(renderer, report_rate) -> None:
    """At 1 spp every cascade's grid is turned to its samples' smallest bounding rectangle; the
    GPU's lists must match the host projecting each pixel through its cascade's turned matrix."""
    ps = scenes.get("sunset_city", triangles=10_000)
    renderer.resize(256, 144)
    settings = izb.Settings(cascades=4, light_resolution=256, statistics=True)
    res = renderer.render(ps.scene, ps.camera, ps.light, settings)
    turns = res.extra["frustum_turns_deg"]
    assert len(turns) == 4 and any(t != 0.0 for t in turns)
    origins = reference.ray_origins(res)[res.valid]
    eye = np.asarray(ps.camera.eye) - res.origin
    forward = np.asarray(ps.camera.target) - np.asarray(ps.camera.eye)
    depth = (origins - eye) @ (forward / np.linalg.norm(forward))
    cascade = np.searchsorted(res.extra["plan"].splits[1:-1], depth, side="right")
    lengths = res.extra["list_lengths"]
    moved = 0
    for f, fitted in enumerate(res.frusta):
        mine = origins[cascade == f]
        clip = np.c_[mine, np.ones(len(mine))] @ fitted.matrix.T
        texel = np.floor((clip[:, :2] / clip[:, 3:4] * 0.5 + 0.5) * 256).astype(int)
        host = np.zeros((256, 256), np.int64)
        np.add.at(host, (texel[:, 1], texel[:, 0]), 1)
        moved += int(np.abs(host - lengths[f]).sum()) // 2
    report_rate(f"sunset turned cascades {turns}: {moved} of {len(origins)} pixels in a neighbouring texel")
    assert lengths.sum() == res.counters["izb_nodes"] == len(origins)
    assert moved <= 0.002 * len(origins)
