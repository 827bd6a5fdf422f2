"""Checks made before a render allocates or draws anything: argument types, sizes, and the
context's limits (texture sizes and storage-block sizes), each failing with the setting to
change."""

from __future__ import annotations

from typing import Any

from .camera import Camera
from .errors import IzbLimitError, IzbValueError
from .field_checks import image_size
from .lights import DirectionalLight, Light, PointLight, SpotLight
from .passes.common import NODES_PER_PIXEL
from .scene import Scene
from .settings import Settings


def check_size(width: object, height: object) -> None:
    """Refuse an image size that is not two positive integers (field_checks.image_size)."""
    image_size(width, height)


# Scene sizes (bounding-box diagonal, scene units) the float32 pipeline is checked for against
# Embree: ground_sphere (diagonal 40) scaled to diagonals 4e-8 ... 4e11 agreed on every pixel
# at 64x48; at 4e12 the IZB lost every shadow, at 4e-11 a few pixels, and below 4e-13 the
# camera saw nothing.
SCENE_DIAGONAL_RANGE = (1e-7, 1e11)


def check_scene(scene: object) -> None:
    if not isinstance(scene, Scene):
        raise IzbValueError(
            f"scene must be an izbshadow.Scene, got {type(scene).__name__} "
            "(use Scene(vertices, faces) or Scene.from_trimesh)"
        )
    lo, hi = SCENE_DIAGONAL_RANGE
    if scene.triangle_count and not lo <= scene.diagonal <= hi:
        raise IzbValueError(
            f"the scene's bounding box has a diagonal of {scene.diagonal:.3g} units; the GPU computes "
            f"in float32 and is checked for diagonals in [{lo:g}, {hi:g}]: scale the scene's vertices "
            "(and the camera and light positions) into that range, e.g. to metres"
        )


def check_inputs(scene: object, camera: object, light: object, settings: object) -> None:
    """What ``render()`` and ``speed_of_light()`` check first: the four arguments' types, and
    that the scene's size is within :data:`SCENE_DIAGONAL_RANGE`."""
    check_scene(scene)
    if not isinstance(camera, Camera):
        raise IzbValueError(f"camera must be an izbshadow.Camera, got {type(camera).__name__}")
    if not isinstance(light, (DirectionalLight, SpotLight, PointLight)):
        raise IzbValueError(
            f"light must be a DirectionalLight, SpotLight or PointLight, got {type(light).__name__}"
        )
    if not isinstance(settings, Settings):
        raise IzbValueError(f"settings must be an izbshadow.Settings, got {type(settings).__name__}")


def frusta_for(light: Light, settings: Settings) -> int:
    """Light frusta of a frame: six cube faces for an IZB point light, else the cascades (one for
    the shadow-map baseline)."""
    if settings.method != "izb":
        return 1
    return 6 if isinstance(light, PointLight) else settings.cascades


def storage_blocks(width: int, height: int, settings: Settings, light: Light) -> list[tuple[str, int, str]]:
    """The renderer's largest storage buffers for these settings: (what, bytes, what to lower)."""
    pixels = width * height
    nodes = NODES_PER_PIXEL if settings.spp > 1 else 1
    frusta = frusta_for(light, settings)
    size = f"{width}x{height}"
    return [
        (
            f"the list nodes of {size} at spp={settings.spp}",
            pixels * 4 * nodes,
            "lower width/height" + (" or spp" if settings.spp > 1 else ""),
        ),
        (f"the sample records of {size}", pixels * 16, "lower width/height"),
        (
            f"the light grids ({frusta} x {settings.light_resolution}^2)",
            frusta * settings.light_resolution**2 * 4,
            "lower light_resolution" + (" or cascades" if frusta > 1 and frusta != 6 else ""),
        ),
    ]


def check_limits(limits: dict[str, Any], width: int, height: int, settings: Settings, light: Light) -> None:
    """Raise :class:`IzbLimitError` when a texture or storage buffer would pass the GL's limits."""
    max_tex = int(limits["max_texture_size"])
    if max(width, height) > max_tex:
        raise IzbLimitError(
            f"image {width}x{height} exceeds this GL's texture limit {max_tex}; lower width/height"
        )
    for name, res in (
        ("light_resolution", settings.light_resolution),
        ("shadow_map_resolution", settings.effective_shadow_map_resolution),
    ):
        if res > max_tex:
            raise IzbLimitError(
                f"Settings.{name}={res} exceeds this GL's texture limit {max_tex}; lower {name}"
            )
    ssbo = int(limits["max_ssbo_block_size"])
    for what, size, fix in storage_blocks(width, height, settings, light):
        if size > ssbo:
            raise IzbLimitError(
                f"{what} needs {size:,} bytes, over this GL's {ssbo:,}-byte storage-block limit "
                f"(GL_MAX_SHADER_STORAGE_BLOCK_SIZE); {fix}"
            )


def finer_light_grid(
    limits: dict[str, Any], width: int, height: int, settings: Settings, light: Light
) -> Settings | None:
    """``settings`` with a light grid twice as fine, or the finest that fits the GL's limits
    (at the default 4 cascades of 2048², llvmpipe's 128 MiB storage block holds 2896²);
    ``None`` when no finer grid fits."""

    def fits(resolution: int) -> bool:
        try:
            check_limits(limits, width, height, settings.replace(light_resolution=resolution), light)
            return True
        except IzbLimitError:
            return False

    # Settings holds grids up to 16384 a side: search no further.
    fitting, too_fine = settings.light_resolution, min(2 * settings.light_resolution, 16384) + 1
    while too_fine - fitting > 1:
        middle = (fitting + too_fine) // 2
        fitting, too_fine = (middle, too_fine) if fits(middle) else (fitting, middle)
    return settings.replace(light_resolution=fitting) if fitting > settings.light_resolution else None
