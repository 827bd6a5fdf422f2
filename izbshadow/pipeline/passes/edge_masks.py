"""The edge-mask lookup tables of 8-32-spp visibility tests (paper section 4) on the GPU, shared
by the light raster, the compute walk and the speed-of-light pass."""

from __future__ import annotations

import moderngl
import numpy as np

from izbshadow.gl.dispatch import Program, set_uniforms, uniform
from izbshadow.pipeline.layout import Binding
from izbshadow.sampling import build_edge_mask_table
from izbshadow.settings import Settings


class EdgeMaskTables:
    """The tables (angles x distances, row-major) of the last ``KEPT`` sample patterns in use,
    built once each; owns and releases them."""

    KEPT = 2  # two spp or patterns alternating keep their tables; a sweep does not pile them up

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self._tables: dict[tuple[object, ...], moderngl.Buffer] = {}

    def table(self, settings: Settings) -> moderngl.Buffer:
        """The table of ``settings``' sample pattern and resolution."""
        key = (settings.spp, settings.sample_pattern, settings.lut_resolution)
        table = self._tables.pop(key, None)
        if table is None:
            masks = build_edge_mask_table(settings.pattern, settings.lut_resolution).masks
            table = self.ctx.buffer(np.ascontiguousarray(masks, np.uint32).tobytes())
        self._tables[key] = table  # most recently used last
        while len(self._tables) > self.KEPT:
            self._tables.pop(next(iter(self._tables))).release()
        return table

    def bind(self, program: Program, settings: Settings) -> None:
        """At 8-32 spp: the table and the sample offsets that common/visibility_test.glsl reads
        (nothing at 1 spp)."""
        if settings.spp == 1:
            return
        self.table(settings).bind_to_storage_buffer(Binding.EDGE_MASKS)
        set_uniforms(program, {"u_edge_mask_size": tuple(settings.lut_resolution[::-1])})
        offsets = uniform(program, "u_sample_offsets")
        if offsets is not None:
            offsets.write(np.ascontiguousarray(settings.pattern, np.float32).tobytes())

    @property
    def nbytes(self) -> int:
        return sum(table.size for table in self._tables.values())

    def release(self) -> None:
        for table in self._tables.values():
            table.release()
        self._tables.clear()
