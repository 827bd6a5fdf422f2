"""GL limits for planning tests that need no context: a GL 4.5 driver's, with changes."""

from __future__ import annotations

from typing import Any

from izbshadow.gl.limits import GLLimits

TYPICAL = GLLimits(
    max_texture_size=16384,
    max_viewport_dims=(16384, 16384),
    max_block_bytes=128 * 2**20,
    storage_bindings=32,
    geometry_storage_blocks=16,
    max_compute_work_group_count=(65535, 65535, 65535),
    max_compute_work_group_invocations=1024,
)


def limits_with(**changes: Any) -> GLLimits:
    """TYPICAL with some fields changed (GLLimits field names)."""
    import dataclasses

    return dataclasses.replace(TYPICAL, **changes)
