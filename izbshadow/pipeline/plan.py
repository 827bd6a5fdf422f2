"""A render call worked out once: the settings for this image, the light frusta, the bands
of rows the GL's storage-block limit allows, and a finer light grid when a walk is too long.
Every refusal names the setting to change."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import cached_property
from types import MappingProxyType

from izbshadow.errors import IzbLimitError, IzbValueError
from izbshadow.gl.limits import GLLimits
from izbshadow.lights import Light, PointLight, SpotLight, is_positional
from izbshadow.pipeline.layout import (
    LAYOUT_CASCADES,
    LAYOUT_CUBE,
    MAX_FRUSTA,
    MAX_HOT_SPOTS,
    NODES_PER_PIXEL,
    Binding,
    grid_texels,
)
from izbshadow.settings import GRID_SIDE_RANGE, DeviceClass, Settings

Band = tuple[int, int]  # (first row, rows) of the image

# Settings holds light grids up to this many texels a side.
FINEST_LIGHT_GRID = GRID_SIDE_RANGE[1]
# The methods the pipeline's passes render (others are comparisons, see izbshadow.renderer).
PIPELINE_METHODS = ("izb", "shadow_map")


@dataclass(frozen=True)
class FramePlan:
    """What one render call renders: the passes read it, nothing changes it.

    Attributes
    ----------
    settings : Settings
        The settings this frame renders with: the caller's, ``light_resolution`` resolved for
        the image (a retry over a finer grid renders :meth:`with_settings` of them).
    light : Light
    width, height : int
        The whole image.
    bands : tuple of (first row, rows), or None
        Equal bands of rows when the image's buffers pass one storage block; None renders the
        image at once.
    walk_limit : int or None
        The longest list one invocation may walk on this driver (software rasterisers cap
        loops); None where there is no cap.
    max_pool_nodes : int
        The most list nodes exact insertion's pool may hold: one storage block of uints.
    """

    settings: Settings
    light: Light
    width: int
    height: int
    bands: tuple[Band, ...] | None
    walk_limit: int | None
    max_pool_nodes: int = 2**31 // 4

    @property
    def frusta(self) -> int:
        """Light frusta per frame (grids the IZB builds)."""
        return frusta_for(self.light, self.settings)

    @property
    def grid_frusta(self) -> int:
        """Light grids a frame allocates (:func:`grid_frusta_for`)."""
        return grid_frusta_for(self.light, self.settings)

    @property
    def cube(self) -> bool:
        """True when the frusta are a point light's six cube faces."""
        return cube_faces(self.light, self.settings)

    @cached_property
    def light_defines(self) -> Mapping[str, int]:
        """Compile-time switches for the light's kind and frustum layout (read by every pass,
        so made once)."""
        return MappingProxyType(
            {
                "FRUSTUM_LAYOUT": LAYOUT_CUBE if self.cube else LAYOUT_CASCADES,
                "LIGHT_POSITIONAL": int(is_positional(self.light)),
                "LIGHT_SPOT": int(isinstance(self.light, SpotLight)),
            }
        )

    def with_settings(self, settings: Settings) -> FramePlan:
        """The same frame with other settings (a retry over another light grid)."""
        return replace(self, settings=settings)

    def with_bands(self, rows: int) -> FramePlan:
        """The same frame in bands of at most ``rows`` rows (exact insertion's pool passed a
        storage block)."""
        return replace(self, bands=tuple(band_windows(self.height, rows)))


def plan_frame(
    limits: GLLimits,
    width: int,
    height: int,
    settings: Settings,
    light: Light,
    walk_limit: int | None,
    device: DeviceClass,
    scene_vertex_bytes: int = 0,
) -> FramePlan:
    """The plan of a ``width`` x ``height`` render on a ``device``, with the fields
    ``settings`` leaves automatic resolved (``Settings.for_image``). A compute walk the
    device would pick but this GL or a scene of ``scene_vertex_bytes`` of positions cannot run
    is the raster instead.

    Raises
    ------
    IzbLimitError
        Something bands cannot help passes a limit (the image's size, the light grids).
    """
    if settings.method not in PIPELINE_METHODS:
        raise IzbValueError(
            f"method={settings.method!r} is not rendered by this pipeline (it renders {PIPELINE_METHODS}); "
            "a comparison method is registered by the module that brings its library in"
        )
    resolved = settings.for_image(width, height, device)
    walk = resolved.light_walk
    assert walk is not None  # for_image resolves it
    chosen_walk = settings.light_walk is None and walk != "raster"
    if chosen_walk and compute_walk_unavailable(limits, scene_vertex_bytes, walk) is not None:
        resolved = resolved.replace(light_walk="raster")
    settings = resolved
    rows = band_rows(limits, width, height, settings, light)
    bands = None if rows >= height else tuple(band_windows(height, rows))
    return FramePlan(settings, light, width, height, bands, walk_limit, limits.max_block_bytes // 4)


def compute_walk_unavailable(limits: GLLimits, scene_vertex_bytes: int, walk: str = "compute") -> str | None:
    """Why ``light_walk=walk`` (``"compute"`` or ``"hybrid"``) cannot run on this GL for a scene
    of ``scene_vertex_bytes`` of positions (None when it can): it binds storage blocks up to
    ``Binding.WALK_LARGE`` (the hybrid walk up to ``Binding.CULL_TRIANGLES``, read in the
    geometry stage too) and reads every position as one block."""
    last = Binding.WALK_LARGE if walk == "compute" else max(Binding.WALK_LARGE, Binding.CULL_TRIANGLES)
    if limits.storage_bindings <= last:
        return (
            f"light_walk={walk!r} binds storage buffers up to binding {int(last)}, and "
            f"this GL has {limits.storage_bindings} (GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS); use "
            "light_walk='raster'"
        )
    if walk == "hybrid" and limits.geometry_storage_blocks < 1:
        return (
            "light_walk='hybrid' reads the listed triangles in the geometry stage, where this GL "
            "has no storage blocks (GL_MAX_GEOMETRY_SHADER_STORAGE_BLOCKS); use light_walk='raster'"
        )
    if scene_vertex_bytes > limits.max_block_bytes:
        return (
            f"light_walk={walk!r} reads the scene's {scene_vertex_bytes:,} bytes of vertex positions "
            f"as one storage block, over this GL's {limits.max_block_bytes:,}-byte limit "
            "(GL_MAX_SHADER_STORAGE_BLOCK_SIZE); use light_walk='raster'"
        )
    return None


def cube_faces(light: Light, settings: Settings) -> bool:
    """Whether the IZB covers the light with the six faces of a cube: point lights."""
    return settings.method == "izb" and isinstance(light, PointLight)


def frusta_for(light: Light, settings: Settings) -> int:
    """Light frusta of a frame: six cube faces for an IZB point light, else the cascades (one for
    the shadow-map baseline)."""
    if cube_faces(light, settings):
        return 6
    return settings.resolved_cascades if settings.method == "izb" else 1


def grid_frusta_for(light: Light, settings: Settings) -> int:
    """Light grids a frame allocates: its frusta, and room for hot-spot frusta
    (``Settings.hot_spots``) where the layout has some (not a point light's cube)."""
    frusta = frusta_for(light, settings)
    if not settings.hot_spots or cube_faces(light, settings) or settings.method != "izb":
        return frusta
    return min(MAX_FRUSTA, frusta + MAX_HOT_SPOTS)


def storage_blocks(width: int, height: int, settings: Settings, light: Light) -> list[tuple[str, int, str]]:
    """The renderer's largest storage buffers for these settings: (what, bytes, what to lower)."""
    pixels = width * height
    # Exact insertion counts its pool while it renders (at least a node per pixel; a larger
    # pool splits the image then, Pipeline.render).
    nodes = NODES_PER_PIXEL if settings.spp > 1 and settings.insertion == "approximate" else 1
    frusta = grid_frusta_for(light, settings)
    size = f"{width}x{height}"
    blocks = [
        (
            f"the list nodes of {size} at spp={settings.spp}",
            pixels * 4 * nodes,
            "lower width/height" + (" or spp" if settings.spp > 1 else ""),
        ),
        (f"the sample records of {size}", pixels * 16, "lower width/height"),
        (
            f"the light grids ({frusta} x {settings.light_resolution}^2)",
            frusta * grid_texels(grid_side(settings)) * 4,
            "lower light_resolution" + (" or cascades" if frusta > 1 and frusta != 6 else ""),
        ),
    ]
    if settings.conservative_prepass and settings.method == "izb":
        blocks.append(
            (
                f"the conservative prepass's depths ({frusta} x {settings.light_resolution}^2)",
                frusta * grid_texels(grid_side(settings)) * 8,
                "lower light_resolution" + (" or cascades" if frusta > 1 and frusta != 6 else ""),
            )
        )
    if settings.occluders:
        blocks.append(
            (
                f"the blockers of {size} x {settings.spp} samples (occluders=True)",
                pixels * 8 * settings.spp,
                "lower width/height or spp",
            )
        )
    return blocks


def grid_side(settings: Settings) -> int:
    """The light grid's side of settings resolved for an image (``Settings.for_image``)."""
    if settings.light_resolution is None:
        raise ValueError("settings.light_resolution is resolved by Settings.for_image first")
    return settings.light_resolution


def check_limits(limits: GLLimits, width: int, height: int, settings: Settings, light: Light) -> None:
    """Raise :class:`IzbLimitError` when a texture or storage buffer would pass the GL's limits."""
    max_tex = limits.max_texture_size
    if max(width, height) > max_tex:
        raise IzbLimitError(
            f"image {width}x{height} exceeds this GL's texture limit {max_tex}; lower width/height"
        )
    for name, res in (
        ("light_resolution", grid_side(settings)),
        ("shadow_map_resolution", settings.effective_shadow_map_resolution),
    ):
        if res > max_tex:
            raise IzbLimitError(
                f"Settings.{name}={res} exceeds this GL's texture limit {max_tex}; lower {name}"
            )
    needs = [
        (
            settings.spp > 1 and settings.insertion == "exact",
            Binding.NODE_PIXELS,
            "insertion='exact'",
            "approximate",
        ),
        (settings.conservative_prepass, Binding.PREPASS, "conservative_prepass=True", "False"),
        (settings.hot_spots, Binding.HOT_TILES, "hot_spots=True", "False"),
    ]
    for wanted, binding, what, other in needs:
        if wanted and settings.method == "izb" and limits.storage_bindings <= binding:
            raise IzbLimitError(
                f"{what} binds storage buffers up to binding {int(binding)}, and this GL has "
                f"{limits.storage_bindings} (GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS); set it to {other}"
            )
    ssbo = limits.max_block_bytes
    for what, size, fix in storage_blocks(width, height, settings, light):
        if size > ssbo:
            raise IzbLimitError(
                f"{what} needs {size:,} bytes, over this GL's {ssbo:,}-byte storage-block limit "
                f"(GL_MAX_SHADER_STORAGE_BLOCK_SIZE); {fix}"
            )


def finer_light_grid(
    limits: GLLimits, width: int, height: int, settings: Settings, light: Light
) -> Settings | None:
    """``settings`` with a light grid twice as fine, or the finest that fits the GL's limits;
    ``None`` when no finer grid fits."""

    def fits(resolution: int) -> bool:
        try:
            check_limits(limits, width, height, settings.replace(light_resolution=resolution), light)
            return True
        except IzbLimitError:
            return False

    side = grid_side(settings)
    fitting, too_fine = side, min(2 * side, FINEST_LIGHT_GRID) + 1
    while too_fine - fitting > 1:
        middle = (fitting + too_fine) // 2
        fitting, too_fine = (middle, too_fine) if fits(middle) else (fitting, middle)
    return settings.replace(light_resolution=fitting) if fitting > side else None


def check_image_size(limits: GLLimits, width: int, height: int) -> None:
    """Raise :class:`IzbLimitError` when the image passes the GL's texture or viewport size.

    Bands cannot help there: every band draws its G-buffer through a viewport of the whole
    image's height (an off-centre window of it), which a driver would clamp, silently.
    """
    largest = limits.max_image_size
    if width > largest[0] or height > largest[1]:
        raise IzbLimitError(
            f"image {width}x{height} exceeds this GL's largest image {largest[0]}x{largest[1]} "
            "(GL_MAX_TEXTURE_SIZE, GL_MAX_VIEWPORT_DIMS); lower width/height"
        )


def band_rows(limits: GLLimits, width: int, height: int, settings: Settings, light: Light) -> int:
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
