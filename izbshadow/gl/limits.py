"""The GL limits a renderer plans against, read once from a context."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import moderngl


@dataclass(frozen=True)
class GLLimits:
    """Sizes the driver allows: textures and viewports, one storage block, storage-block
    bindings (in all stages and in the geometry stage), and compute work groups."""

    max_texture_size: int
    max_viewport_dims: tuple[int, int]
    max_block_bytes: int
    storage_bindings: int
    geometry_storage_blocks: int
    max_compute_work_group_count: tuple[int, int, int]
    max_compute_work_group_invocations: int

    @classmethod
    def of(cls, ctx: moderngl.Context) -> GLLimits:
        info = ctx.info
        # Some moderngl versions leave these two out of ctx.info: assume what GL 4.5 drivers have.
        bindings = int(info.get("GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS", 32))
        geometry = int(info.get("GL_MAX_GEOMETRY_SHADER_STORAGE_BLOCKS", 1))
        view_w, view_h = (int(v) for v in info["GL_MAX_VIEWPORT_DIMS"])
        gx, gy, gz = (int(v) for v in info["GL_MAX_COMPUTE_WORK_GROUP_COUNT"])
        return cls(
            max_texture_size=int(info["GL_MAX_TEXTURE_SIZE"]),
            max_viewport_dims=(view_w, view_h),
            max_block_bytes=int(info["GL_MAX_SHADER_STORAGE_BLOCK_SIZE"]),
            storage_bindings=bindings,
            geometry_storage_blocks=geometry,
            max_compute_work_group_count=(gx, gy, gz),
            max_compute_work_group_invocations=int(info["GL_MAX_COMPUTE_WORK_GROUP_INVOCATIONS"]),
        )

    @property
    def max_image_size(self) -> tuple[int, int]:
        """The largest image a G-buffer can be: a texture, drawn through one viewport."""
        return (
            min(self.max_texture_size, self.max_viewport_dims[0]),
            min(self.max_texture_size, self.max_viewport_dims[1]),
        )

    def as_dict(self) -> dict[str, Any]:
        """The limits as ``device_info()["limits"]`` reports them."""
        return {
            "max_texture_size": self.max_texture_size,
            "max_ssbo_block_size": self.max_block_bytes,
            "max_viewport_dims": self.max_viewport_dims,
            "max_compute_work_group_count": self.max_compute_work_group_count,
            "max_compute_work_group_invocations": self.max_compute_work_group_invocations,
        }
