"""Fit the light's frustum to the frame's visible samples (paper 5.2), on the host.

The bounds pass reduces the samples on the GPU; this module turns those few numbers
into matrices. Everything is scene-local and float64.

The light matrix handed to the shaders has four rows: clip x, clip y, *linear* light
depth (0 at the nearest possible occluder, 1 at the furthest sample; not divided by w)
and clip w. Linear depth keeps the z-cull comparison exact for perspective lights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import look_at_matrix
from .errors import IzbValueError
from .lights import DirectionalLight, Light, PointLight, SpotLight

# A single perspective frustum can hold samples up to this angle from its axis.
MAX_HALF_ANGLE_DEG = 85.0


@dataclass(frozen=True)
class LightFrustum:
    """The fitted light frustum of one frame.

    Attributes
    ----------
    view, proj : (4, 4) float64
        Scene-local light view and OpenGL projection (for users and the docs).
    matrix : (4, 4) float64
        Rows: clip x, clip y, linear depth, clip w (what the shaders use).
    half_extent : (2,) float64
        Half size of the frustum cross-section: world units (directional) or tangent units
        at unit distance (positional).
    depth_range : (2,) float64
        (near, far) along the light axis, world units.
    clip_w : float
        Positional lights: geometry closer than this to the light plane is clipped.
    positional : bool
    """

    view: np.ndarray
    proj: np.ndarray
    matrix: np.ndarray
    half_extent: np.ndarray
    depth_range: np.ndarray
    clip_w: float
    positional: bool

    def texel_depth(self, resolution: int) -> float:
        """One texel's width in linear-depth units (per unit distance for positional lights)."""
        width = 2.0 * float(self.half_extent.max()) / resolution
        near, far = self.depth_range
        return width / (far if self.positional else (far - near))


def _up_for(axis: np.ndarray) -> np.ndarray:
    return np.array([0.0, 1.0, 0.0]) if abs(axis[1]) < 0.99 else np.array([1.0, 0.0, 0.0])


def light_axis(light: Light, origin: np.ndarray, sample_center: np.ndarray | None) -> np.ndarray:
    """Unit axis of the light's frustum: its direction, or (point lights) towards the samples."""
    if isinstance(light, (DirectionalLight, SpotLight)):
        return np.asarray(light.direction, np.float64)
    assert isinstance(light, PointLight)
    if sample_center is None:
        raise IzbValueError("a point light needs the visible samples' bounds to aim its frustum")
    axis = sample_center - (light.position - origin)
    norm = np.linalg.norm(axis)
    if norm == 0.0:
        return np.array([0.0, -1.0, 0.0])
    return axis / norm


def light_view(light: Light, origin: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Scene-local light view matrix looking along ``axis`` (4, 4) float64."""
    if isinstance(light, DirectionalLight):
        return look_at_matrix(np.zeros(3), axis, _up_for(axis))
    position = np.asarray(light.position, np.float64) - origin
    return look_at_matrix(position, position + axis, _up_for(axis))


def _padded(lo: float, hi: float, resolution: int, floor: float) -> tuple[float, float]:
    """Centre and half size of [lo, hi], padded by a texel so rounding stays inside."""
    half = 0.5 * (hi - lo)
    pad = 2.0 * half / resolution + floor
    return 0.5 * (lo + hi), half + pad


def fit_light_frustum(
    light: Light,
    origin: np.ndarray,
    sample_min: np.ndarray,
    sample_max: np.ndarray,
    behind_count: int,
    scene_bounds_local: np.ndarray,
    resolution: int,
    axis: np.ndarray,
) -> LightFrustum:
    """Build the frustum from the light-space extents of the samples.

    Parameters
    ----------
    sample_min, sample_max : (3,) float64
        Directional: (x, y, depth) extents in light view space. Positional:
        (x/depth, y/depth, depth).
    behind_count
        Positional lights: samples at or behind the light's plane.
    scene_bounds_local : (2, 3) float64
        The scene's local AABB; every occluder lies inside it.
    """
    scale = float(np.abs(scene_bounds_local).max()) + 1e-30
    if isinstance(light, DirectionalLight):
        view = light_view(light, origin, axis)
        cx, hx = _padded(sample_min[0], sample_max[0], resolution, 1e-6 * scale)
        cy, hy = _padded(sample_min[1], sample_max[1], resolution, 1e-6 * scale)
        corners = np.array(np.meshgrid(*scene_bounds_local.T)).reshape(3, -1).T
        corner_depth = -(corners @ view[2, :3] + view[2, 3])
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
        view = light_view(light, origin, axis)
        limit = np.tan(np.radians(MAX_HALF_ANGLE_DEG))
        widest = float(np.abs(np.concatenate([sample_min[:2], sample_max[:2]])).max())
        if isinstance(light, PointLight) and (behind_count > 0 or widest > limit):
            raise IzbValueError(
                "the point light sees the visible samples over more than about "
                f"{2 * MAX_HALF_ANGLE_DEG:.0f} degrees, which one perspective frustum cannot hold; "
                "move the light outside the geometry it lights, aim a SpotLight, or use a "
                "DirectionalLight (six-frustum point lights arrive with the multi-frustum work)"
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
