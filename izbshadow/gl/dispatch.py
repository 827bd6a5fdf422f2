"""Program plumbing for any pass: uniforms from numpy values, dispatches split under the
per-dimension group limit, and a full-screen triangle."""

from __future__ import annotations

from collections.abc import Mapping

import moderngl
import numpy as np

# Drivers may ignore a dispatch of more than this many groups in one dimension (llvmpipe does,
# silently), so larger jobs are split.
MAX_GROUPS_PER_DIMENSION = 65535

Program = moderngl.Program | moderngl.ComputeShader


def set_uniforms(program: Program, values: Mapping[str, object]) -> None:
    """Set every uniform in ``values`` that the program uses (the compiler drops unused ones).

    4x4 matrices are given as numpy (4, 4) arrays (or (N, 4, 4) for a mat4[N]) in row-major
    maths order and uploaded column-major as GLSL expects; an integer array fills an int[], an
    (N, 4) array a vec4[N], and a 1-D array longer than 4 a float[] uniform.
    """
    for name, value in values.items():
        member = uniform(program, name)
        if member is None:
            continue
        # A (4, 4) array is a mat4, or a vec4[4] when the shader declares that (GL's own type).
        if isinstance(value, np.ndarray) and value.shape == (4, 4) and member.dimension == 16:
            member.write(np.ascontiguousarray(value.T, dtype=np.float32).tobytes())
        elif isinstance(value, np.ndarray) and value.ndim == 3 and value.shape[1:] == (4, 4):
            # An array of matrices, each column-major; the compiler may have trimmed the
            # array to the elements the shader reads.
            used = value[: member.array_length]
            member.write(np.ascontiguousarray(used.transpose(0, 2, 1), dtype=np.float32).tobytes())
        elif isinstance(value, np.ndarray) and value.dtype.kind == "i":
            used = value.reshape(-1)[: member.array_length]  # int or int[]
            member.write(np.ascontiguousarray(used, dtype=np.int32).tobytes())
        elif isinstance(value, np.ndarray) and value.ndim == 2 and value.shape[1] == 4:
            used = value[: member.array_length]  # vec4[]
            member.write(np.ascontiguousarray(used, dtype=np.float32).tobytes())
        elif isinstance(value, np.ndarray) and value.ndim == 1 and len(value) > 4:
            used = value[: member.array_length]
            member.write(np.ascontiguousarray(used, dtype=np.float32).tobytes())  # float[]
        elif isinstance(value, np.ndarray):
            member.value = tuple(float(v) for v in value.reshape(-1))
        else:
            member.value = value


def uniform(program: Program, name: str) -> moderngl.Uniform | None:
    """The program's uniform ``name``, or None where the compiler dropped it (or it names a
    block, not a uniform)."""
    if name not in program:
        return None
    member = program[name]
    return member if isinstance(member, moderngl.Uniform) else None


def dispatch_2d(
    shader: moderngl.ComputeShader, groups_x: int, groups_y: int, limit: int = MAX_GROUPS_PER_DIMENSION
) -> int:
    """Run ``shader`` over a groups_x x groups_y grid in tiles of at most ``limit`` per axis.

    The shader adds ``u_group_offset`` to ``gl_WorkGroupID.xy``. Returns the dispatch count.
    """
    dispatches = 0
    offset = uniform(shader, "u_group_offset")
    for y0 in range(0, groups_y, limit):
        for x0 in range(0, groups_x, limit):
            if offset is not None:
                offset.value = (x0, y0)
            shader.run(min(limit, groups_x - x0), min(limit, groups_y - y0), 1)
            dispatches += 1
    return dispatches


def dispatch_linear(shader: moderngl.ComputeShader, items: int, group_size: int) -> int:
    """Run a 1-D job of ``items`` over groups of ``group_size``, folded into a 2-D grid so no
    dimension passes the dispatch limit. The shader rebuilds its group index from
    ``u_groups_x`` and ``u_group_offset``."""
    groups = max(1, groups_for(items, group_size))
    groups_x = min(groups, 4096)
    set_uniforms(shader, {"u_groups_x": groups_x})
    return dispatch_2d(shader, groups_x, groups_for(groups, groups_x))


def groups_for(size: int, tile: int = 16) -> int:
    """Workgroups of ``tile`` threads needed to cover ``size`` items."""
    return (int(size) + tile - 1) // tile


class FullscreenTriangle:
    """An empty vertex array that draws one viewport-covering triangle (glsl/fullscreen.vert)."""

    def __init__(self, ctx: moderngl.Context, program: moderngl.Program) -> None:
        self.vao = ctx.vertex_array(program, [])

    def draw(self) -> None:
        self.vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        self.vao.release()
