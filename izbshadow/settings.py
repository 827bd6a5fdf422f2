"""Render settings: one frozen dataclass, validated on construction.

Every optimisation of the paper is a switch here so its gain can be measured;
turning one off changes speed only, never the visibility mask.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from functools import partial
from typing import Any, Literal

import numpy as np

from izbshadow import checks as check
from izbshadow.errors import IzbValueError
from izbshadow.sampling import DEFAULT_LUT_RESOLUTION, SUPPORTED_SPP, default_pattern, validate_pattern

# Sides, in texels, of the light grids and depth maps Settings holds.
GRID_SIDE_RANGE = (16, 16384)

Method = Literal["izb", "shadow_map", "pyrender", "rays"]
Conservative = Literal["auto", "geometry", "nv"]
Clock = Literal["auto", "wall", "gpu"]

Insertion = Literal["approximate", "exact"]
ExactTexels = Literal["footprint", "samples"]
MaskTest = Literal["table", "exact"]
LightWalk = Literal["raster", "compute", "hybrid"]
# What a renderer's GL runs on: Mesa's CPU rasterisers ("cpu") or a graphics chip ("gpu").
DeviceClass = Literal["cpu", "gpu"]


@dataclass(frozen=True)
class Settings:
    """How to render shadows.

    Integer fields take Python or NumPy integers (a float such as ``8.0`` or a bool is refused);
    number fields take ints or floats (stored as floats, never strings); pair and triple fields
    take any sequence or 1-d array, stored as tuples. A bad value raises
    :class:`~izbshadow.errors.IzbValueError` naming the field and the fix.

    Parameters
    ----------
    spp
        Visibility samples per pixel: 1 = exact ray-triangle tests at the pixel centre; 8, 16
        or 32 = frustum-triangle tests giving a per-sample mask (paper section 4).
    sample_pattern
        ``spp`` sub-pixel offsets (x right, y down, in [-0.5, 0.5] pixels) as a sequence of
        pairs; ``None`` = the stratified default (:func:`izbshadow.sampling.default_pattern`).
    insertion
        Multi-sample IZB nodes (paper 6.1): ``"approximate"`` inserts 1 to 8 nodes per pixel
        along the pixel footprint's long axis (with a 1-texel raster dilation), on a lattice
        of rows where the footprint is wider than 2 texels; ``"exact"`` inserts the pixel into
        every texel its footprint touches (the quality reference).
    exact_texels
        Which texels exact insertion lists a pixel in: ``"footprint"`` (every texel its
        footprint quad touches, the paper's rule) or ``"samples"`` (only those that hold one
        of its samples: about ``spp`` per light frustum, four for a sample on a texel corner).
        A triangle that shadows a sample covers that sample's texel, so a node there is all
        the sample needs. ``"samples"`` leaves out the texels a quad only grazes between
        samples (fewer nodes and tests, shorter lists, most so on grids finer than the
        footprints) and also lists the far samples of footprints seen nearly edge-on, whose
        clamped quad misses them; with ``mask_test="exact"`` it shadows every sample
        ``"footprint"`` does, and those far samples' shadows besides. With the lookup table a
        rare bit may differ either way (its errors at a line are caught by whichever
        neighbouring triangle is tested). Needs ``insertion="exact"``.
    lut_resolution
        ``(angles, distances)`` bins of the edge-mask lookup table.
    mask_test
        How a multi-sample frustum test turns its four lines into a mask: ``"table"`` (the
        paper's edge-mask lookup table) or ``"exact"`` (every sample against every line; the
        table's quality reference).
    method
        ``"izb"`` (irregular z-buffer, exact; the default), and for comparisons:
        ``"shadow_map"`` (the classic baseline over one light frustum, fitted like the IZB's
        at ``cascades=1``), ``"pyrender"`` (the same view through pyrender's own shadow
        mapping; needs ``pip install "izbshadow[pyrender]"``), or ``"rays"`` (Embree shadow
        rays from the G-buffer's sample points, the ray-traced peer at any ``spp``; needs
        ``pip install "izbshadow[reference]"``). Never chosen for you.
    cascades
        Light frusta that split the visible eye depths logarithmically (paper 6.4), 1 to 4, each
        with its own IZB; point lights use the six faces of a cube instead. Changes speed, never
        the mask. The shadow-map baseline always uses one frustum. ``None`` (the default) picks
        for the device (:func:`device_defaults`): the paper's 4 on a GPU, 1 on a CPU
        rasteriser, where cascades cost more than their shorter lists save;
        ``len(cascade_splits) + 1`` where splits are given. ``RenderResult.settings`` has the
        count used.
    cascade_splits
        Where the cascades split the visible eye depths, as ``cascades - 1`` increasing
        fractions in (0, 1) of the way from the nearest to the furthest visible sample on a
        logarithmic scale (a split at fraction t lies at eye depth near * (far / near) ** t);
        ``None`` = evenly spaced, ``(0.25, 0.5, 0.75)`` for four (the paper's logarithmic
        splits). Changes speed, never the mask; point lights' cube faces ignore it.
    rotate_cascades
        At 1 spp with two or more cascades, turn each cascade's light grid about the light's
        axis (in 22.5-degree steps) to its samples' smallest bounding rectangle, so its texels
        are smaller: shorter lists (``RenderResult.extra["frustum_turns_deg"]``). Changes
        speed, never the mask.
    light_resolution
        Side of each light-space grid of IZB list heads, in texels: a finer grid shortens the
        lists but costs more clears and fragments (paper 6.3 finds the balance at 1080p; this
        renderer's figures: docs/benchmarks.md, light-grid sweep). ``None`` (the default) scales
        it with the image (:func:`izbshadow.settings.auto_light_resolution`): 2048 at 1920x1080
        and above, the same texels per pixel below (320x240: 400), at least 16;
        ``RenderResult.settings`` and ``counters["light_resolution"]`` give the side used. At
        1 spp and with exact insertion it changes speed, never the mask; approximate 8-32-spp
        insertion needs footprints about a texel wide, so a grid much finer than the image
        moves its few leaking samples (docs/quality.md).
    texels_per_pixel
        At 8-32 spp, the most light texels a frustum's grid may spend per pixel it lists: a
        frustum fitted to fewer pixels (a small subject, a grid much finer than the image, a
        cascade holding a thin slice of the view) is widened about them until it has this
        many, so footprints stay a few texels wide, as approximate insertion needs (without
        the cap, small views disagree with Embree on far more samples). At 1080p the default
        widens only the thinnest cascades; a lower cap widens most of them, which saves texels
        but lengthens the lists that cascades exist to keep short (figures: docs/benchmarks.md,
        texels_per_pixel). ``None``: grids always fit their samples. 1 spp ignores it.
    shadow_map_resolution
        Side of the baseline's depth map, 16 to 16384 and at most the GL's texture limit;
        ``None`` uses ``light_resolution`` where that is given, else 2048 at every image size
        (the automatic light grid changes the IZB's speed only, but a depth map's size changes
        its shadows).
    shadow_map_bias
        ``(constant, slope)`` depth bias of the baseline, in light texels.
    pcf
        Percentage-closer filter taps per side for the baseline: 1, 3 or 5.
    ray_offset
        How far each shadow ray's origin is moved off the surface along its normal, in
        units of the pixel's footprint on the surface (eye depth x pixel angle), and at most
        half-way to the camera's side of the surface (so the plane 8-32 samples lie on stays in
        front of the camera). The Embree reference uses the same origins. 0 is allowed, but at
        8-32 spp a surface's own triangle then shadows some of its samples (float ties on the
        plane); keep >= 0.01.
    nl_culling
        Skip pixels facing away from the light when building the IZB (paper 6.5).
    zcull
        Light-space z-cull prepass so early-z drops fragments over empty or nearer texels
        (paper 5.4).
    sloped_zcull
        With the z-cull, at 1 spp under a directional light: each texel is z-culled against the
        occluder's own depth there, less the depth's change over half a texel, instead of the
        occluder's nearest depth, so early-z (or the compute walk's test) also drops a grazing
        triangle's texels where it lies behind their samples. Elsewhere the nearest depth stays.
    conservative_prepass
        Before the IZB is built, rasterise the scene into a conservative light-space depth map
        per frustum (Tokuyoshi and Mizokuchi 2018): per texel the nearest depth of any
        triangle touching it, and the nearest furthest depth of an opaque triangle covering it
        whole. A sample in front of the first is lit, one behind the second shadowed, and
        neither gets a node (counters ``prepass_lit``, ``prepass_shadowed``). Changes speed,
        never the mask: at 8-32 spp it needs ``mask_test="exact"`` (the edge-mask table's
        rounding could call a proven sample otherwise, so with the table it is not run), and
        ``occluders=True`` turns it off (a culled sample has no blocker to name).
    hot_spots
        After the build, give the light-grid regions with the frame's longest lists (tiles
        within a quarter of the longest) up to two frusta of their own, whose whole grids cover
        only them, and list their samples again there (NVIDIA's "dynamic reprojection"), with
        cascades or without; not with a point light's cube faces. Counted in
        ``counters["hot_spot_frusta"]`` and ``counters["hot_spot_samples"]``. Changes speed,
        never the mask at 1 spp and with exact insertion (approximate 8-32-spp insertion's few
        leaks move with the grid, as with ``cascades``).
    node_removal
        Unlink fully shadowed pixels from their lists (paper 6.6).
    skip_unchanged_masks
        Only write a pixel's mask when a test adds occluded samples (paper 6.7).
    pipelining
        Load the next list node before testing the current one (paper 6.8). ``None`` (the
        default): per device (:func:`device_defaults`): on a GPU, where it hides memory
        latency; off on a CPU rasteriser, whose SIMD lanes run the extra loads for every
        lane and walk 10-20 % faster without them (docs/benchmarks.md). The masks are the
        same either way.
    frustum_culling
        Before each light frustum's raster, a compute pass keeps only the triangles whose
        conservative footprint's box reaches its grid (the first part of the geometry stage's
        own test) and draws them indirectly, so cascades do not each run the vertex and
        geometry stages over the whole scene (the improvement paper 6.4 names).
        ``counters["light_triangles"]`` counts the triangles drawn, over all frusta. Raster
        walk only; the whole scene is drawn when its positions pass one storage block or the
        GL has too few storage-block bindings. ``RenderResult.extra["frustum_culling"]`` says
        what a frame did: ``"on"``, ``"off"``, or why not.
    plane_culling
        Skip occluder triangles that have every point the light frustum tests on the light's
        side of their plane (bounded by the frustum's box of sample points, from the bounds
        pass): a shadow ray from there never crosses the plane, so they shadow nothing. A
        ground plane under the scene is the common case: it covers the light's whole grid, its
        grazing depth passes the z-cull, and its tests all miss. Exact: a sample within a few
        millionths of the scene's size of a plane keeps that plane's triangles.
    light_walk
        How the light-space pass (5) visits each triangle's conservative footprint:
        ``"raster"`` (the paper: a conservative rasterisation whose fragments walk the lists)
        or ``"compute"`` (a compute thread per triangle walks the same texels without the
        raster pipeline; large footprints are shared out in 16 x 16-texel tiles), or
        ``"hybrid"`` (a compute thread per triangle walks footprints of up to 256 texels, and
        the raster draws the triangles with larger ones: the single-threaded geometry stage of
        a CPU rasteriser then runs only on those, and no footprint is shared out in tiles; it
        needs the per-frustum cull's storage blocks, and ignores ``frustum_culling``, whose
        test it makes itself). For GPUs
        whose graphics pipeline is a small part of the chip; on llvmpipe it is slower
        (docs/benchmarks.md, ablation). Changes speed, never the mask, but for rare samples of
        approximate 32-spp insertion, whose coverage depends on which texels a footprint's
        edge reaches. ``None`` (the default) picks for the device (:func:`device_defaults`):
        the raster on a GPU; on a CPU rasteriser the hybrid walk over light grids of up to
        1024 texels a side (images up to about 960x540), whose triangles mostly cover few
        texels each, and the raster over larger ones. ``RenderResult.settings`` has the walk
        used.
    conservative
        Conservative raster: ``"geometry"`` (geometry-shader dilation, Hasselgren et al.),
        ``"nv"`` (``GL_NV_conservative_raster``; an error where the context lacks it) or ``"auto"``
        (the geometry shader: the path verified against Embree).
    dilation
        Conservative-raster dilation in light texels; ``None`` = 0.5 (exact coverage), or 1.0
        for approximate multi-sample insertion (paper 6.1).
    ambient
        Ambient fraction of the final shading.
    background
        Linear RGB of pixels with no surface.
    clock
        ``"wall"`` = wall clock after ``ctx.finish()`` per pass; ``"gpu"`` = GL timer
        queries; ``"auto"`` = GPU timers except on drivers whose timers are meaningless
        (llvmpipe).
    counters
        Count work on the GPU (fragments, tests, removals...). Off saves a few atomics.
    strict
        Raise :class:`~izbshadow.errors.IzbOverflowError` when IZB nodes overflow (exact
        multi-sample insertion), instead of warning.
    outputs
        The images a render reads back into its :class:`~izbshadow.result.RenderResult`, as
        names of its fields: any of ``"lit"``, ``"position"`` (with ``position_local``),
        ``"normal"``, ``"color"``, ``"object_id"`` and ``"shadow_free"``; ``visibility`` and
        ``valid`` are always read. ``None``
        (the default) reads them all. A field left out is not read (and ``"color"`` left out
        skips the shade pass), and reading it from the result raises
        :class:`~izbshadow.errors.OutputNotReadError` naming the field to add.
    statistics
        Also read back every list's length and report per-frustum list statistics in
        ``RenderResult.statistics`` (needs ``counters``; costs a readback of the light grids).
    occluders
        Also name who casts each shadow: ``RenderResult.occluder`` (per sample, the object of
        the blocker nearest the receiver along its shadow ray; per pixel, the object blocking
        most samples, ties to the nearest), ``occluder_distance`` and ``occluder_samples``
        (:mod:`izbshadow.attribution`). The list walk then runs twice with node removal off
        (the masks are unchanged; the cost is in docs/benchmarks.md). ``method="izb"``.
    """

    spp: int = 1
    sample_pattern: tuple[tuple[float, float], ...] | None = None
    insertion: Insertion = "approximate"
    exact_texels: ExactTexels = "footprint"
    lut_resolution: tuple[int, int] = DEFAULT_LUT_RESOLUTION
    mask_test: MaskTest = "table"
    method: Method = "izb"
    cascades: int | None = None
    cascade_splits: tuple[float, ...] | None = None
    rotate_cascades: bool = True
    light_resolution: int | None = None
    texels_per_pixel: float | None = 16.0
    shadow_map_resolution: int | None = None
    shadow_map_bias: tuple[float, float] = (1.0, 2.0)
    pcf: int = 1
    ray_offset: float = 0.1
    nl_culling: bool = True
    zcull: bool = True
    sloped_zcull: bool = True
    conservative_prepass: bool = False
    hot_spots: bool = False
    node_removal: bool = True
    skip_unchanged_masks: bool = True
    pipelining: bool | None = None
    frustum_culling: bool = True
    plane_culling: bool = True
    light_walk: LightWalk | None = None
    conservative: Conservative = "auto"
    dilation: float | None = None
    ambient: float = 0.08
    background: tuple[float, float, float] = (0.0, 0.0, 0.0)
    clock: Clock = "auto"
    counters: bool = True
    statistics: bool = False
    strict: bool = False
    outputs: tuple[str, ...] | None = None
    occluders: bool = False

    def __post_init__(self) -> None:
        # Normalise types first (numpy integers to int, ints to float where a float is meant,
        # sequences to tuples), so the checks below compare like with like and every field is
        # hashable: a frame's shader and table caches are keyed on these values.
        set_field = partial(object.__setattr__, self)
        set_field("spp", check.integer("spp", self.spp, hint="one of (1, 8, 16, 32)"))
        if self.spp not in SUPPORTED_SPP:
            raise IzbValueError(f"spp must be one of {SUPPORTED_SPP}, got {self.spp!r}")
        if self.sample_pattern is not None:
            pattern = validate_pattern(check.numeric_array("sample_pattern", self.sample_pattern), self.spp)
            set_field("sample_pattern", tuple(map(tuple, pattern.tolist())))
        check.choice("insertion", self.insertion, ("approximate", "exact"))
        check.choice("exact_texels", self.exact_texels, ("footprint", "samples"))
        if self.exact_texels == "samples" and self.insertion != "exact":
            raise IzbValueError(
                'exact_texels="samples" chooses the texels of exact insertion; add insertion="exact" '
                "(approximate insertion places its own 1 to 8 nodes)"
            )
        check.choice("mask_test", self.mask_test, ("table", "exact"))
        lut = check.number_tuple(
            "lut_resolution",
            self.lut_resolution,
            2,
            "(angles, distances), two integers in [16, 4096]",
            check.integer,
        )
        if not all(16 <= v <= 4096 for v in lut):
            raise IzbValueError(
                f"lut_resolution must be (angles, distances), integers in [16, 4096], "
                f"got {self.lut_resolution!r}"
            )
        set_field("lut_resolution", lut)
        check.choice("method", self.method, ("izb", "shadow_map", "pyrender", "rays"))
        if self.method in ("shadow_map", "pyrender") and self.spp != 1:
            raise IzbValueError(
                f"method={self.method!r} samples pixel centres only; use spp=1 with it "
                "(its filtering gives the lit fraction)"
            )
        check.choice("conservative", self.conservative, ("auto", "geometry", "nv"))
        if self.light_walk is not None:
            check.choice("light_walk", self.light_walk, ("raster", "compute", "hybrid"))
        if self.light_walk in ("compute", "hybrid") and self.conservative == "nv":
            raise IzbValueError(
                "conservative='nv' is a raster mode; use light_walk='raster' with it, "
                f"not {self.light_walk!r}"
            )
        check.choice("clock", self.clock, ("auto", "wall", "gpu"))
        for name in _BOOL_FIELDS:
            set_field(name, check.boolean(name, getattr(self, name)))
        if self.light_resolution is not None:
            side = check.int_range("light_resolution", self.light_resolution, *GRID_SIDE_RANGE)
            set_field("light_resolution", side)
        if self.cascades is not None:
            set_field("cascades", check.int_range("cascades", self.cascades, 1, 4))
        if self.pipelining is not None:
            if not isinstance(self.pipelining, (bool, np.bool_)):
                raise IzbValueError(
                    f"pipelining must be True, False or None (the device's choice), "
                    f"got {self.pipelining!r} ({type(self.pipelining).__name__})"
                )
            set_field("pipelining", bool(self.pipelining))
        if self.cascade_splits is not None:
            set_field("cascade_splits", check.split_fractions(self.cascade_splits, self.cascades))
        if self.texels_per_pixel is not None:
            set_field("texels_per_pixel", check.real("texels_per_pixel", self.texels_per_pixel))
            if not check.finite(self.texels_per_pixel) or not 1 <= self.texels_per_pixel <= 1e6:
                raise IzbValueError(
                    f"texels_per_pixel must be in [1, 1e6] or None, got {self.texels_per_pixel}"
                )
        if self.shadow_map_resolution is not None:
            set_field(
                "shadow_map_resolution",
                check.int_range("shadow_map_resolution", self.shadow_map_resolution, *GRID_SIDE_RANGE),
            )
        set_field("pcf", check.integer("pcf", self.pcf, hint="1, 3 or 5 taps per side"))
        if self.pcf not in (1, 3, 5):
            raise IzbValueError(f"pcf must be 1, 3 or 5 taps per side, got {self.pcf}")
        bias = check.number_tuple(
            "shadow_map_bias", self.shadow_map_bias, 2, "(constant, slope), two numbers >= 0"
        )
        if any(not check.finite(b) or b < 0 for b in bias):
            raise IzbValueError(
                f"shadow_map_bias must be (constant, slope), both >= 0, got {self.shadow_map_bias}"
            )
        set_field("shadow_map_bias", bias)
        set_field("ray_offset", check.real("ray_offset", self.ray_offset))
        if not check.finite(self.ray_offset) or self.ray_offset < 0:
            raise IzbValueError(f"ray_offset must be a finite value >= 0, got {self.ray_offset}")
        if self.dilation is not None:
            set_field("dilation", check.real("dilation", self.dilation))
            if not check.finite(self.dilation) or not 0.5 <= self.dilation <= 4:
                raise IzbValueError(
                    f"dilation must be in [0.5, 4] texels (0.5 is exact coverage), got {self.dilation}"
                )
        if self.occluders and self.method != "izb":
            raise IzbValueError(
                f"occluders=True names the blockers the IZB's visibility tests find; use method='izb' "
                f"with it (got method={self.method!r})"
            )
        if self.statistics and not self.counters:
            raise IzbValueError("statistics=True needs counters=True (list lengths are counted on the GPU)")
        set_field("ambient", check.real("ambient", self.ambient))
        if not check.finite(self.ambient) or not 0 <= self.ambient <= 1:
            raise IzbValueError(f"ambient must be in [0, 1], got {self.ambient}")
        background = check.number_tuple("background", self.background, 3, "3 finite numbers (linear RGB)")
        if any(not check.finite(c) for c in background):
            raise IzbValueError(f"background must be 3 finite numbers, got {self.background}")
        set_field("background", background)
        if self.outputs is not None:
            set_field("outputs", check_outputs(self.outputs))

    @property
    def effective_dilation(self) -> float:
        """Dilation in texels actually used by the light-space raster."""
        if self.dilation is not None:
            return float(self.dilation)
        return 1.0 if self.spp > 1 and self.insertion == "approximate" else 0.5

    @property
    def pattern(self) -> np.ndarray:
        """(spp, 2) float32 sample offsets in pixels (x right, y down)."""
        if self.sample_pattern is None:
            return default_pattern(self.spp)
        return np.asarray(self.sample_pattern, np.float32)

    @property
    def effective_shadow_map_resolution(self) -> int:
        if self.shadow_map_resolution is not None:
            return self.shadow_map_resolution
        return self.light_resolution if self.light_resolution is not None else AUTO_LIGHT_RESOLUTION[1]

    def for_image(self, width: int, height: int, device: DeviceClass) -> Settings:
        """These settings with every automatic field resolved for a ``width`` x ``height``
        image on a ``device``: ``light_resolution`` (:func:`auto_light_resolution`), and with
        it the baseline's ``shadow_map_resolution`` (2048 unless given), then ``cascades``,
        ``light_walk`` and ``pipelining`` (:func:`device_defaults`)."""
        resolved = self
        if resolved.light_resolution is None:
            resolved = resolved.replace(
                light_resolution=auto_light_resolution(width, height),
                shadow_map_resolution=self.effective_shadow_map_resolution,
            )
        if resolved.cascades is None or resolved.light_walk is None or resolved.pipelining is None:
            assert resolved.light_resolution is not None
            chosen = device_defaults(device, resolved.light_resolution)
            changes: dict[str, Any] = {}
            if resolved.cascades is None:
                splits = resolved.cascade_splits
                changes["cascades"] = chosen.cascades if splits is None else len(splits) + 1
            if resolved.light_walk is None:
                # The compute walk has no NV conservative raster to use.
                changes["light_walk"] = "raster" if self.conservative == "nv" else chosen.light_walk
            if resolved.pipelining is None:
                changes["pipelining"] = chosen.pipelining
            resolved = resolved.replace(**changes)
        return resolved

    @property
    def resolved_cascades(self) -> int:
        """``cascades``, which :meth:`for_image` resolves first."""
        if self.cascades is None:
            raise IzbValueError("Settings.cascades is resolved by Settings.for_image first")
        return self.cascades

    def replace(self, **changes: Any) -> Settings:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        """Plain dict of every field, for JSON and file headers."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class DeviceDefaults:
    """What ``Settings`` fields left ``None`` resolve to on a device class."""

    cascades: int
    light_walk: LightWalk
    pipelining: bool


# On a CPU rasteriser the hybrid walk beats the raster up to this light grid side, past which
# most footprints are large and its compute stage is cost without gain (bench/device_defaults.py).
CPU_HYBRID_WALK_MAX_GRID = 1024


def device_defaults(device: DeviceClass, light_resolution: int) -> DeviceDefaults:
    """The cascades, light walk and pipelining ``Settings`` leaves to the device, for a light
    grid of ``light_resolution`` texels a side: on a GPU the paper's (4 cascades, the raster,
    software pipelining); on a CPU rasteriser one frustum, the hybrid walk over grids up to
    :data:`CPU_HYBRID_WALK_MAX_GRID` texels a side, and no pipelining. Measured by
    bench/device_defaults.py (docs/benchmarks.md, device defaults)."""
    if device == "gpu":
        return DeviceDefaults(cascades=4, light_walk="raster", pipelining=True)
    walk: LightWalk = "hybrid" if light_resolution <= CPU_HYBRID_WALK_MAX_GRID else "raster"
    return DeviceDefaults(cascades=1, light_walk=walk, pipelining=False)


# (pixels, grid side): the light grid of a 1920x1080 image, which smaller images scale down.
AUTO_LIGHT_RESOLUTION = (1920 * 1080, 2048)


def auto_light_resolution(width: int, height: int) -> int:
    """The light grid side for a ``width`` x ``height`` image: 2048 at 1920x1080 and above
    (paper 6.3's sweet spot at 1080p; finer grids cost more clears and fragments than their
    shorter lists save), below that the same texels per pixel, rounded up to a multiple of 16
    and at least 16. Smaller images then keep the lists, z-cull and clears that 1080p has per
    pixel (a fixed 2048² grid would spend much of a small frame clearing and z-culling texels
    that few pixels use), and at 8-32 spp footprints about as many texels wide as at 1080p,
    which approximate insertion needs (over a grid much finer than the image, small views
    disagree with Embree on far more samples). Figures: docs/benchmarks.md, the default light
    grid below 1080p."""
    check.image_size(width, height)
    pixels, side = AUTO_LIGHT_RESOLUTION
    scaled = side * math.sqrt(width * height / pixels)
    return int(min(side, max(16, 16 * math.ceil(scaled / 16))))


# The RenderResult images Settings.outputs may name (visibility and valid are always read).
OPTIONAL_OUTPUTS = ("lit", "position", "normal", "color", "object_id", "shadow_free")


def check_outputs(outputs: object) -> tuple[str, ...]:
    """``Settings.outputs`` as a tuple of known names in :data:`OPTIONAL_OUTPUTS` order."""
    hint = f"a sequence of names among {('visibility', 'valid', *OPTIONAL_OUTPUTS)}, or None for all"
    if isinstance(outputs, str) or not isinstance(outputs, (list, tuple, set, frozenset)):
        raise IzbValueError(f"outputs must be {hint}, got {outputs!r}")
    names: set[str] = set()
    for name in outputs:
        if name == "position_local":
            name = "position"
        if not isinstance(name, str) or name not in (*OPTIONAL_OUTPUTS, "visibility", "valid"):
            raise IzbValueError(f"outputs: unknown field {name!r}; outputs must be {hint}")
        names.add(name)
    return tuple(name for name in OPTIONAL_OUTPUTS if name in names)


_BOOL_FIELDS = tuple(f.name for f in fields(Settings) if f.type == "bool")
