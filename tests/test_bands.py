"""Screen bands: an image too large for one storage block renders in bands of rows."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from geometry import sun
from gl_limits import limits_with

import izbshadow as izb
from izbshadow import reference, scenes
from izbshadow.errors import IzbLimitError
from izbshadow.pipeline.plan import band_rows, band_windows, storage_blocks

pytestmark = [pytest.mark.gl]

SIZE = (256, 192)
GRID = 128  # small light grids, so the per-pixel buffers are what passes the limit


@pytest.fixture
def banded(renderer, monkeypatch):
    """The session renderer with a storage-block limit that holds a third of the image."""
    renderer.resize(*SIZE)

    def limit_to(settings: izb.Settings, light) -> None:
        per_pixel = max(size for _, size, _ in storage_blocks(*SIZE, settings, light)[:2])
        pipeline = renderer.pipeline
        limits = dataclasses.replace(pipeline.limits, max_block_bytes=per_pixel // 3 + 1)
        monkeypatch.setattr(pipeline, "limits", limits)

    return renderer, limit_to


def test_band_windows_cover_the_image_in_equal_bands() -> None:
    assert band_windows(192, 64) == [(0, 64), (64, 64), (128, 64)]


def test_band_windows_share_the_rows_out_evenly() -> None:
    windows = band_windows(100, 30)  # 4 bands of 25 rows, not 30+30+30+10
    assert windows == [(0, 25), (25, 25), (50, 25), (75, 25)]


BAND_SETTINGS = izb.Settings(spp=32, light_resolution=GRID, cascades=4)
BAND_LIMITS = limits_with(
    max_block_bytes=1024 * 8 * 4 * 100
)  # node buffer of 100 rows of 1024 pixels at 8 nodes each


def test_band_rows_fit_the_limit() -> None:
    rows = band_rows(BAND_LIMITS, 1024, 1000, BAND_SETTINGS, sun())
    assert rows == 100


def test_an_image_shorter_than_a_band_is_one_band() -> None:
    assert band_rows(BAND_LIMITS, 1024, 50, BAND_SETTINGS, sun()) == 50


def test_band_rows_name_a_light_grid_that_bands_cannot_fix() -> None:
    with pytest.raises(IzbLimitError, match="lower light_resolution"):
        band_rows(BAND_LIMITS, 1024, 1000, BAND_SETTINGS.replace(light_resolution=4096), sun())


def test_band_rows_name_a_smaller_image_when_not_even_one_row_fits() -> None:
    with pytest.raises(IzbLimitError, match="lower width/height"):  # not even one row fits
        band_rows(limits_with(max_block_bytes=1000), 1024, 1000, BAND_SETTINGS, sun())


# Bands cannot make a tall image fit the viewport: refused with its real size, not drawn
# through a clamped viewport.
@pytest.mark.parametrize(("width", "height"), [(4, 20000), (40000, 8)])
def test_band_rows_refuse_an_image_past_the_viewport(width: int, height: int) -> None:
    with pytest.raises(IzbLimitError, match=f"image {width}x{height} exceeds"):
        band_rows(BAND_LIMITS, width, height, BAND_SETTINGS, sun())


def test_band_rows_name_the_drivers_largest_image() -> None:
    with pytest.raises(IzbLimitError, match=r"image 64x9000 exceeds .* largest image 16384x8192"):
        band_rows(limits_with(max_viewport_dims=(16384, 8192)), 64, 9000, BAND_SETTINGS, sun())


@pytest.mark.reference
@pytest.mark.parametrize("name", ["ground_sphere", "hairball"])
def test_banded_1spp_is_exact_and_matches_the_whole_frame(banded, name, report_rate) -> None:
    renderer, limit_to = banded
    ps = scenes.get(name)
    settings = izb.Settings(light_resolution=GRID, cascades=4)
    whole = renderer.render(ps.scene, ps.camera, ps.light, settings)
    limit_to(settings, ps.light)
    res = renderer.render(ps.scene, ps.camera, ps.light, settings)
    assert res.extra["bands"] == [(0, 64), (64, 64), (128, 64)]
    assert res.visibility.shape == (SIZE[1], SIZE[0]) and res.counters["pixels"] == whole.counters["pixels"]
    ref = reference.visibility(ps.scene, res, ps.light)
    agree = reference.agreement(res.visibility, ref, res.valid)
    # The same G-buffer but where GL's float viewport transform rounds a sub-pixel edge the
    # other way (the hairball's strands): then each frame is exact for its own samples.
    same_surface = np.abs(res.position_local - whole.position_local).max(-1) < 1e-4
    same = float(np.mean((res.visibility == whole.visibility)[same_surface & res.valid]))
    report_rate(
        f"{name} in 3 bands: Embree agreement {agree * 100:.3f} %, same surface point on "
        f"{np.mean(same_surface[res.surface]) * 100:.2f} % of pixels, "
        f"same mask on {same * 100:.3f} % of those"
    )
    assert agree >= 0.999
    assert same >= 0.9999
    assert np.mean(same_surface[res.surface]) >= (0.999 if name == "ground_sphere" else 0.95)
    assert len(res.frusta) == 3 * len(whole.frusta)


@pytest.mark.reference
# A 128-texel grid is coarse for exact insertion: some pixels need more than their 8 nodes,
# which is counted and warned about; agreement is still measured over every sample.
@pytest.mark.filterwarnings("ignore::izbshadow.errors.IzbOverflowWarning")
def test_banded_32spp_matches_embree(banded, report_rate) -> None:
    renderer, limit_to = banded
    ps = scenes.get("wires")
    settings = izb.Settings(spp=32, insertion="exact", light_resolution=GRID, statistics=True, cascades=4)
    limit_to(settings, ps.light)
    res = renderer.render(ps.scene, ps.camera, ps.light, settings)
    assert len(res.extra["bands"]) >= 3
    ref = reference.visibility(ps.scene, res, ps.light)
    agree = reference.agreement(res.visibility, ref, res.valid, spp=32)
    bands = len(res.extra["bands"])
    report_rate(f"wires 32 spp exact in {bands} bands: agree {agree * 100:.3f} % of samples")
    assert agree >= 0.995
    lengths = res.extra["list_lengths"]
    assert lengths.shape[0] == len(res.statistics["frusta"]) and lengths.sum() == res.counters["izb_nodes"]
    assert res.counters["max_list_length"] == lengths.max()


def test_speed_of_light_refuses_a_frame_that_needs_bands(banded) -> None:
    renderer, limit_to = banded
    ps = scenes.get("wires")
    settings = izb.Settings(light_resolution=GRID, cascades=4)
    limit_to(settings, ps.light)
    with pytest.raises(IzbLimitError, match="lower width/height"):
        renderer.speed_of_light(ps.scene, ps.camera, ps.light, settings, repeats=1)


def test_a_last_band_past_the_bottom_counts_only_image_rows(renderer, monkeypatch) -> None:
    renderer.resize(256, 190)  # three bands of 64 rows: the last reaches 2 rows past the image
    ps = scenes.get("ground_sphere")
    settings = izb.Settings(light_resolution=GRID, cascades=4)
    whole = renderer.render(ps.scene, ps.camera, ps.light, settings)
    per_pixel = max(size for _, size, _ in storage_blocks(256, 190, settings, ps.light)[:2])
    limits = dataclasses.replace(renderer.pipeline.limits, max_block_bytes=per_pixel * 70 // 190)  # 70 rows
    monkeypatch.setattr(renderer.pipeline, "limits", limits)
    res = renderer.render(ps.scene, ps.camera, ps.light, settings)
    assert res.extra["bands"] == [(0, 64), (64, 64), (128, 64)]
    assert res.visibility.shape == (190, 256)
    for name in ("pixels", "valid_pixels", "izb_nodes"):
        assert res.counters[name] == whole.counters[name], name
    assert np.array_equal(res.visibility, whole.visibility)
