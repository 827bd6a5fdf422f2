"""Screen bands: an image whose per-pixel buffers pass the GL's storage-block limit is rendered
as full-width bands of rows, one after another, and stitched back together.

Every band is a complete frame of the pipeline (G-buffer, bounds, IZB, light raster, shading)
through an off-centre projection of its rows (:func:`izbshadow.frame.band_projection`): the
same eye rays through the same pixels, so at 1 spp the mask is the one an unbanded render
gives (away from float32 ties), and at 8-32 spp the samples are the same points. Each band
fits its own light frusta to its own samples, so lists and timings differ from an unbanded
frame; the shadow-map baseline, whose texels follow the fit, may differ slightly.

Bands are all the same height, so the screen targets are allocated once per frame size; the
last band may reach past the image's bottom: those rows lie outside its G-buffer viewport, so
they stay background (no samples, nothing counted), and are cropped.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .errors import IzbLimitError
from .lights import Light
from .result import RenderResult
from .settings import Settings
from .validation import check_limits

Band = tuple[int, int]  # (first row, rows) of the image

# Counters that are a property of the frame, not a sum over its bands.
_MAX_COUNTERS = ("max_list_length", "light_resolution")
_SAME_COUNTERS = ("triangles", "dropped_degenerate")


def check_image_size(limits: dict[str, Any], width: int, height: int) -> None:
    """Raise :class:`IzbLimitError` when the image passes the GL's texture or viewport size.

    Bands cannot help there: every band draws its G-buffer through a viewport of the whole
    image's height (an off-centre window of it), which a driver would clamp, silently.
    """
    max_tex = int(limits["max_texture_size"])
    view_w, view_h = limits.get("max_viewport_dims", (max_tex, max_tex))
    largest = (min(max_tex, int(view_w)), min(max_tex, int(view_h)))
    if width > largest[0] or height > largest[1]:
        raise IzbLimitError(
            f"image {width}x{height} exceeds this GL's largest image {largest[0]}x{largest[1]} "
            "(GL_MAX_TEXTURE_SIZE, GL_MAX_VIEWPORT_DIMS); lower width/height"
        )


def band_rows(limits: dict[str, Any], width: int, height: int, settings: Settings, light: Light) -> int:
    """Rows per band: ``height`` when the whole image fits the GL's limits, else the most rows
    whose buffers fit.

    Raises
    ------
    IzbLimitError
        Something bands cannot help passes a limit (the image's size, the light grids): the
        message names the setting to lower.
    """
    check_image_size(limits, width, height)
    try:
        check_limits(limits, width, height, settings, light)
        return height
    except IzbLimitError:
        # What even a one-row band passes is what to report: bands cannot fix it.
        check_limits(limits, width, 1, settings, light)
    # Per-pixel buffers grow linearly with the rows: bisect the largest band that fits.
    fits, too_many = 1, height
    while too_many - fits > 1:
        mid = (fits + too_many) // 2
        try:
            check_limits(limits, width, mid, settings, light)
            fits = mid
        except IzbLimitError:
            too_many = mid
    return fits


def band_windows(height: int, rows: int) -> list[Band]:
    """(first row, rows) of each band, equal-height bands covering ``height`` rows."""
    count = math.ceil(height / rows)
    rows = math.ceil(height / count)  # as even as possible: the last band wastes least
    return [(i * rows, rows) for i in range(count)]


def stitch(bands: list[RenderResult], height: int) -> RenderResult:
    """One :class:`RenderResult` of ``height`` rows from the results of its bands, top first.

    Images are stacked and cropped; counters are summed (``max_list_length`` is the maximum,
    scene properties are kept); timings are summed per pass; ``frusta`` and the statistics'
    per-frustum entries are every band's, in band order; ``extra["bands"]`` holds the windows.
    """
    first = bands[0]

    def stack(name: str) -> np.ndarray:
        out = np.concatenate([getattr(b, name) for b in bands], axis=0)[:height]
        out.setflags(write=False)
        return out

    images = ("visibility", "lit", "valid", "position", "position_local", "normal", "color")
    counters: dict[str, int] = {}
    for name in first.counters:
        values = [b.counters[name] for b in bands]
        if name in _MAX_COUNTERS:
            counters[name] = max(values)
        elif name in _SAME_COUNTERS:
            counters[name] = values[0]
        else:
            counters[name] = sum(values)
    timings: dict[str, float] = {}
    for b in bands:
        for name, ms in b.timings_ms.items():
            timings[name] = timings.get(name, 0.0) + ms
    extra = dict(first.extra)
    extra["band_extras"] = [b.extra for b in bands]
    if all("list_lengths" in b.extra for b in bands):
        extra["list_lengths"] = np.concatenate([b.extra["list_lengths"] for b in bands], axis=0)
    statistics: dict[str, Any] = {}
    if all(b.statistics for b in bands):
        statistics = {
            "frusta": [f for b in bands for f in b.statistics["frusta"]],
            "nodes_per_pixel": counters.get("izb_nodes", 0) / max(counters.get("valid_pixels", 0), 1),
        }
    return dataclasses.replace(
        first,
        **{name: stack(name) for name in images},
        counters=counters,
        timings_ms=timings,
        frusta=tuple(f for b in bands for f in b.frusta),
        statistics=statistics,
        extra=extra,
    )
