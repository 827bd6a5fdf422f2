"""Fit the light's frusta to the frame's visible samples (paper 5.2, 6.4), on the host.

The bounds pass reduces the samples on the GPU; this module plans the frusta (cascades that
split the visible eye depths logarithmically, the six faces of a cube for point lights, or
one frustum) and turns the reduced extents into matrices. Everything is scene-local float64.

Each frustum's light matrix has four rows: clip x, clip y, *linear* light depth (0 at the
nearest possible occluder, 1 at the frustum's furthest sample; not divided by w) and clip w.
Linear depth keeps the z-cull comparison exact for perspective lights too.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from izbshadow.camera import look_at_matrix
from izbshadow.errors import IzbValueError
from izbshadow.lights import DirectionalLight, Light, PointLight, SpotLight
from izbshadow.pipeline.layout import LAYOUT_CASCADES, LAYOUT_CUBE
from izbshadow.result import LightFrustum

# A single perspective frustum can hold samples up to this angle from its axis.
MAX_HALF_ANGLE_DEG = 85.0

# Cube faces: +x, -x, +y, -y, +z, -z (the order of frustum_of() in glsl/common/frusta.glsl).
CUBE_AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], np.float64)


@dataclass(frozen=True)
class FrustumPlan:
    """How the visible samples are split among light frusta, before fitting.

    ``views`` (F, 4, 4): each frustum's light view. ``splits`` (F + 1,): cascade boundaries in
    eye depth (cascade layout; the outer two are -inf and +inf).
    """

    layout: int
    views: np.ndarray
    splits: np.ndarray

    @property
    def count(self) -> int:
        return len(self.views)


def _up_for(axis: np.ndarray) -> np.ndarray:
    return np.array([0.0, 1.0, 0.0]) if abs(axis[1]) < 0.99 else np.array([1.0, 0.0, 0.0])


def light_axis(light: Light, origin: np.ndarray, sample_center: np.ndarray | None) -> np.ndarray:
    """Unit axis of a single frustum: the light's direction, or (point lights) towards the samples."""
    if isinstance(light, (DirectionalLight, SpotLight)):
        return np.asarray(light.direction, np.float64)
    assert isinstance(light, PointLight)
    if sample_center is None:
        raise IzbValueError("a point light needs the visible samples' bounds to aim its frustum")
    axis = sample_center - (light.position - origin)
    norm = np.linalg.norm(axis)
    if norm == 0.0:
        return np.array([0.0, -1.0, 0.0])
    return np.asarray(axis / norm, np.float64)


def light_view(light: Light, origin: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Scene-local light view matrix looking along ``axis`` (4, 4) float64."""
    if isinstance(light, DirectionalLight):
        return look_at_matrix(np.zeros(3), axis, _up_for(axis))
    assert isinstance(light, (SpotLight, PointLight))
    position = np.asarray(light.position, np.float64) - origin
    return look_at_matrix(position, position + axis, _up_for(axis))


def cascade_splits(
    near: float, far: float, count: int, fractions: Sequence[float] | None = None
) -> np.ndarray:
    """Logarithmic split depths over [near, far] (sample-distribution shadow maps): (count + 1,),
    with the outer boundaries opened to -inf and +inf so every sample has a cascade.

    ``fractions`` (``count - 1`` increasing values in (0, 1)) places the inner splits on the
    logarithmic scale, near * (far / near) ** t; ``None`` spaces them evenly."""
    near = max(float(near), 1e-12)
    far = max(float(far), near)
    t = np.arange(count + 1) / count if fractions is None else np.array([0.0, *fractions, 1.0])
    splits = near * (far / near) ** t
    splits[0], splits[-1] = -np.inf, np.inf
    return splits


def plan_frusta(
    light: Light,
    origin: np.ndarray,
    cascades: int,
    eye_depth_range: tuple[float, float],
    sample_center: np.ndarray | None,
    cube: bool,
    split_fractions: Sequence[float] | None = None,
) -> FrustumPlan:
    """The frusta of one frame: a cube for point lights (when ``cube``), else ``cascades``
    splits of the visible eye depths (at ``split_fractions``, see :func:`cascade_splits`),
    all looking along the light's axis."""
    if cube:
        assert isinstance(light, PointLight)  # only point lights get cube faces
        position = np.asarray(light.position, np.float64) - origin
        views = np.stack([look_at_matrix(position, position + a, _up_for(a)) for a in CUBE_AXES])
        return FrustumPlan(LAYOUT_CUBE, views, np.array([-np.inf, np.inf]))
    view = light_view(light, origin, light_axis(light, origin, sample_center))
    return FrustumPlan(
        LAYOUT_CASCADES,
        np.repeat(view[None], cascades, axis=0),
        cascade_splits(*eye_depth_range, cascades, split_fractions),
    )


# Directions in the light's image plane along which the bounds pass measures each cascade's
# samples (glsl/bounds.comp, ROT_*): k * 22.5 degrees, k = 0..7; 0 is x and 4 is y.
FIT_ANGLES = np.arange(8) * (np.pi / 8)
# A turned grid must save at least this fraction of the area to be used: equal fits keep the
# light's own axes, so frusta do not flip between near-equal rotations.
MIN_ROTATION_GAIN = 0.05


def rotated_extents(lo: np.ndarray, hi: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """The smallest of four bounding rectangles of a cascade's samples in the light's image plane.

    Parameters
    ----------
    lo, hi : (8,) float64
        The samples' least and greatest coordinate along each direction of ``FIT_ANGLES``.

    Returns
    -------
    angle
        Radians to turn the light's x axis by (0 when turning saves too little).
    rect_lo, rect_hi : (2,) float64
        The rectangle's extents along the turned x and y axes.
    """
    width = np.asarray(hi, np.float64) - np.asarray(lo, np.float64)
    area = width[:4] * width[4:]
    k = int(np.argmin(area))
    if not area[k] < (1.0 - MIN_ROTATION_GAIN) * area[0]:
        k = 0
    return float(FIT_ANGLES[k]), np.array([lo[k], lo[k + 4]]), np.array([hi[k], hi[k + 4]])


def turned_view(view: np.ndarray, angle: float) -> np.ndarray:
    """``view`` (4, 4) turned by ``angle`` about its own z axis (the light's axis): the new x is
    the direction at ``angle`` from the old x, the new y is 90 degrees further."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.array(view, np.float64)
    out[0], out[1] = c * view[0] + s * view[1], -s * view[0] + c * view[1]
    return out


def _padded(lo: float, hi: float, resolution: int, floor: float) -> tuple[float, float]:
    """Centre and half size of [lo, hi], padded by a texel so rounding stays inside."""
    half = 0.5 * (hi - lo)
    pad = 2.0 * half / resolution + floor
    return 0.5 * (lo + hi), half + pad


def box_corners(bounds: np.ndarray) -> np.ndarray:
    """The eight corners (8, 3) float64 of an axis-aligned box given as (2, 3) (min, max)."""
    corners: np.ndarray = np.array(np.meshgrid(*np.asarray(bounds, np.float64).T)).reshape(3, -1).T
    return corners


# A frustum fitted to footprints may be clamped to the scene's outline in the light's image
# plane when that cuts its area by at least this factor (see clamp_to_scene).
MAX_STRETCH = 4.0


def clamp_to_scene(
    light: Light,
    view: np.ndarray,
    sample_min: np.ndarray,
    sample_max: np.ndarray,
    scene_bounds_local: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The samples' x/y extents cut to the scene's outline in the light's image plane, when
    that cuts their area by ``MAX_STRETCH`` or more; else unchanged.

    A sample whose shadow ray leaves the scene's outline has no occluder, so the grid need
    not cover it. Points on surfaces never lie outside; 8-32 spp footprints seen nearly edge-on
    reach far beyond, and one of them can stretch a cascade many times over (coarse texels,
    very long lists). Cutting only large stretches keeps ordinary frames as they were: a
    tighter grid there adds approximate-insertion nodes (docs/experiments.md). Extents as in
    :func:`fit_light_frustum`.
    """
    lv = box_corners(scene_bounds_local) @ view[:3, :3].T + view[:3, 3]
    if isinstance(light, DirectionalLight):
        xy = lv[:, :2]
    else:
        depth = -lv[:, 2]
        if not (depth > 0).all():
            return sample_min, sample_max  # the scene reaches behind the light: no outline
        xy = lv[:, :2] / depth[:, None]
    lo = np.maximum(sample_min[:2], xy.min(0))
    hi = np.minimum(sample_max[:2], xy.max(0))
    if not (hi > lo).all():
        return sample_min, sample_max
    area = float(np.prod(np.asarray(sample_max[:2]) - np.asarray(sample_min[:2])))
    if not area >= MAX_STRETCH * float(np.prod(hi - lo)):
        return sample_min, sample_max
    return np.concatenate([lo, sample_min[2:]]), np.concatenate([hi, sample_max[2:]])


# A positional light's widened frustum stays within this tangent (89 degrees) of its axis.
WIDEST_TANGENT = 57.0


def widen_sparse_extents(
    sample_min: np.ndarray,
    sample_max: np.ndarray,
    samples: int,
    resolution: int,
    limit: float,
    positional: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """The x/y extents widened about their centre until a ``resolution``² grid over them holds
    at most ``limit`` texels per sample (pixel; unchanged where it already does).

    A grid fitted to few samples (a small subject in a big image, a fine grid over a small
    one) has texels much smaller than their pixels' footprints, which approximate 8-32-spp
    insertion cannot cover with its few nodes; coarser texels make the footprints a few texels
    wide again. Extents as in :func:`fit_light_frustum` (``positional``: x/depth, y/depth, kept
    within ``WIDEST_TANGENT`` of the light's axis). Safe for the mask at any width: a sample is
    listed in the frustum its position picks, and every occluder towards the light lies in it.
    """
    if samples <= 0 or limit <= 0:
        return sample_min, sample_max
    widen = resolution / np.sqrt(limit * samples)
    if not widen > 1.0:
        return sample_min, sample_max
    centre = 0.5 * (sample_min[:2] + sample_max[:2])
    half = 0.5 * (sample_max[:2] - sample_min[:2]) * widen
    if positional:
        half = np.minimum(
            half, np.maximum(WIDEST_TANGENT - np.abs(centre), 0.5 * (sample_max[:2] - sample_min[:2]))
        )
    return (
        np.concatenate([centre - half, sample_min[2:]]),
        np.concatenate([centre + half, sample_max[2:]]),
    )


def fit_light_frustum(
    light: Light,
    view: np.ndarray,
    sample_min: np.ndarray,
    sample_max: np.ndarray,
    behind_count: int,
    scene_bounds_local: np.ndarray,
    resolution: int,
    check_width: bool = True,
) -> LightFrustum:
    """Build one frustum from the light-space extents of its samples.

    Parameters
    ----------
    view : (4, 4) float64
        The frustum's light view.
    sample_min, sample_max : (3,) float64
        Directional: (x, y, depth) extents in light view space. Positional:
        (x/depth, y/depth, depth).
    behind_count
        Positional lights: samples at or behind the light's plane.
    scene_bounds_local : (2, 3) float64
        The scene's local AABB; every occluder lies inside it.
    check_width
        Refuse a point light's samples that one frustum cannot hold (single-frustum use).
    """
    scale = float(np.abs(scene_bounds_local).max()) + 1e-30
    if isinstance(light, DirectionalLight):
        cx, hx = _padded(sample_min[0], sample_max[0], resolution, 1e-6 * scale)
        cy, hy = _padded(sample_min[1], sample_max[1], resolution, 1e-6 * scale)
        corner_depth = -(box_corners(scene_bounds_local) @ view[2, :3] + view[2, 3])
        near = min(float(corner_depth.min()), float(sample_min[2]))
        far = float(sample_max[2])
        span = max(far - near, 1e-6 * scale)
        near, far = near - 1e-4 * span, far + 1e-4 * span
        proj = np.array(
            [
                [1 / hx, 0, 0, -cx / hx],
                [0, 1 / hy, 0, -cy / hy],
                [0, 0, -2 / (far - near), -(far + near) / (far - near)],
                [0, 0, 0, 1],
            ]
        )
        depth_row = (-view[2] - near * np.array([0, 0, 0, 1.0])) / (far - near)
        clip_w = 0.0
    else:
        limit = np.tan(np.radians(MAX_HALF_ANGLE_DEG))
        widest = float(np.abs(np.concatenate([sample_min[:2], sample_max[:2]])).max())
        if check_width and isinstance(light, PointLight) and (behind_count > 0 or widest > limit):
            raise IzbValueError(
                "the point light sees the visible samples over more than about "
                f"{2 * MAX_HALF_ANGLE_DEG:.0f} degrees, which one perspective frustum cannot hold; "
                "move the light outside the geometry it lights, aim a SpotLight, or use "
                "method='izb' (which gives point lights six frusta)"
            )
        cx, hx = _padded(sample_min[0], sample_max[0], resolution, 1e-7)
        cy, hy = _padded(sample_min[1], sample_max[1], resolution, 1e-7)
        far = float(sample_max[2]) * (1 + 1e-4) + 1e-6 * scale
        clip_w = 1e-5 * far
        proj = np.array(
            [
                [1 / hx, 0, cx / hx, 0],
                [0, 1 / hy, cy / hy, 0],
                [0, 0, (far + clip_w) / (clip_w - far), 2 * far * clip_w / (clip_w - far)],
                [0, 0, -1, 0],
            ]
        )
        depth_row = -view[2] / far
        near = 0.0
    matrix = proj @ view
    matrix[2] = depth_row
    return LightFrustum(
        view=view,
        proj=proj,
        matrix=matrix,
        half_extent=np.array([hx, hy]),
        depth_range=np.array([near, far]),
        clip_w=clip_w,
        positional=not isinstance(light, DirectionalLight),
    )
