"""Pass 2: scene bounds -> light frustum (paper 5.2)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import moderngl
import numpy as np

from ..light_fit import fit_light_frustum, light_axis, light_view
from ..lights import PointLight
from ..shaders import ShaderLibrary
from .common import dispatch_2d, groups_for, set_uniforms

if TYPE_CHECKING:
    from ..frame import Frame

_EMPTY_BOUNDS = np.array([0xFFFFFFFF] * 3 + [0] * 3 + [0, 0], dtype=np.uint32)


def ordered_to_float(keys: np.ndarray) -> np.ndarray:
    """Inverse of GLSL ``float_to_ordered`` (glsl/common/encode.glsl)."""
    keys = np.asarray(keys, dtype=np.uint32)
    negative = (keys & np.uint32(0x80000000)) == 0
    bits = np.where(negative, ~keys, keys & np.uint32(0x7FFFFFFF)).astype(np.uint32)
    return bits.view(np.float32).astype(np.float64)


class BoundsPass:
    """Reduce the valid samples on the GPU and fit the light's frustum to them.

    Reads: G-buffer position and normal. Writes: ``frame.frustum`` (``None`` when no pixel
    faces the light) and ``frame.extra["valid_samples"]``.
    """

    name = "bounds"

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary) -> None:
        self.ctx = ctx
        self.shaders = shaders

    def _reduce(self, frame: Frame, mode: int, light_view: np.ndarray) -> tuple[np.ndarray, ...]:
        shader = self.shaders.compute(
            "bounds.comp",
            {"BOUNDS_MODE": mode, "SPP": frame.settings.spp, **frame.light_defines},
            label="izb.bounds",
        )
        set_uniforms(shader, {**frame.uniforms, "u_light_view": light_view})
        buffers = frame.buffers
        buffers.bounds.write(_EMPTY_BOUNDS.tobytes())
        buffers.bounds.bind_to_storage_buffer(0)
        frame.screen.position.use(0)
        frame.screen.normal.use(1)
        # 8x8 invocations of 4x4 pixels each: a group covers 32x32 pixels (glsl/bounds.comp).
        dispatch_2d(shader, groups_for(frame.width, 32), groups_for(frame.height, 32))
        self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)
        raw = np.frombuffer(buffers.bounds.read(), dtype=np.uint32)
        return ordered_to_float(raw[0:3]), ordered_to_float(raw[3:6]), int(raw[6]), int(raw[7])

    def execute(self, frame: Frame) -> None:
        scene = frame.scene.scene
        origin = scene.origin
        center = None
        if isinstance(frame.light, PointLight):
            lo, hi, count, _ = self._reduce(frame, 0, np.eye(4))
            frame.extra["valid_samples"] = count
            if count == 0:
                frame.frustum = None
                return
            center = 0.5 * (lo + hi)
        axis = light_axis(frame.light, origin, center)
        lo, hi, count, behind = self._reduce(frame, 1, light_view(frame.light, origin, axis))
        frame.extra["valid_samples"] = count
        if count == 0:
            frame.frustum = None
            return
        frame.frustum = fit_light_frustum(
            frame.light,
            origin,
            lo,
            hi,
            behind,
            scene.bounds - origin,
            frame.light_resolution,
            axis,
        )

    def release(self) -> None:
        """Nothing of its own."""
