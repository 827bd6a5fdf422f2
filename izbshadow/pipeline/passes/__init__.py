"""The pipeline's passes, one module each, named like their GLSL files (docs/pipeline.md).

Every pass of a frame has the shape of :class:`Pass`."""

from __future__ import annotations

from typing import Protocol

from izbshadow.pipeline.frame import Frame


class Pass(Protocol):
    """One pass of a frame: it owns its GL objects and releases them."""

    name: str

    def execute(self, frame: Frame) -> None:
        """Read what earlier passes left in ``frame`` and write what this pass makes."""

    @property
    def nbytes(self) -> int:
        """GPU memory the pass holds of its own (targets it reads belong to the frame)."""

    def release(self) -> None:
        """Release the pass's GL objects; idempotent."""
