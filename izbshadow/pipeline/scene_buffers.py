"""A scene's triangles on the GPU: positions, indices and packed per-face colours, uploaded
once and kept for the last few scenes; and the chunks compute passes bind them in."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterator

import moderngl
import numpy as np

from izbshadow.pipeline.layout import INDEX_BYTES, Binding
from izbshadow.scene import Scene

# Compute passes bind the indices a chunk of triangles at a time (one storage block each;
# glsl/common/scene_triangles.glsl). Chunks start at multiples of this many triangles, so
# their offsets stay far above any storage-offset alignment.
CHUNK_ALIGN = 1024

# A chunk of faces drawn with its own storage-block ranges starts at a multiple of this many
# faces, so its byte offsets (4 and 12 bytes per face) are multiples of 4 KiB: far more than
# any GL_SHADER_STORAGE_BUFFER_OFFSET_ALIGNMENT.
FACE_CHUNK_ALIGN = 1024
FACE_NORMAL_BYTES = 12  # three float32: the largest per-face record a storage block holds


def pack_rgba8(colors: np.ndarray) -> np.ndarray:
    """(M, 3) float colours in [0, 1] to (M,) uint32 RGBA8 (GLSL ``unpackUnorm4x8``)."""
    c = np.clip(np.round(np.asarray(colors, np.float64) * 255.0), 0, 255).astype(np.uint32)
    packed: np.ndarray = c[:, 0] | (c[:, 1] << 8) | (c[:, 2] << 16) | (np.uint32(255) << 24)
    return packed


def face_normals(scene: Scene) -> np.ndarray:
    """(M, 3) float32 unit geometric normals of the scene-local triangles (winding order)."""
    if scene.triangle_count == 0:
        return np.zeros((1, 3), np.float32)
    tri = scene.triangles_local().astype(np.float64)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return np.asarray(n / np.linalg.norm(n, axis=1, keepdims=True), np.float32)


def triangles_per_chunk(max_block_bytes: int) -> int:
    """The most triangles whose indices one storage block holds, a multiple of CHUNK_ALIGN."""
    return max(CHUNK_ALIGN, max_block_bytes // INDEX_BYTES // CHUNK_ALIGN * CHUNK_ALIGN)


def bind_index_chunks(indices: moderngl.Buffer, triangles: int, per_chunk: int) -> Iterator[tuple[int, int]]:
    """Bind each chunk's indices at Binding.SCENE_INDICES in turn, yielding (first triangle,
    triangles) while it is bound."""
    for first in range(0, triangles, per_chunk):
        count = min(per_chunk, triangles - first)
        indices.bind_to_storage_buffer(
            Binding.SCENE_INDICES, offset=INDEX_BYTES * first, size=INDEX_BYTES * count
        )
        yield first, count


class SceneBuffers:
    """GPU copies of one Scene; owned by a renderer, which releases them."""

    def __init__(self, ctx: moderngl.Context, scene: Scene) -> None:
        self.scene = scene
        self.triangle_count = scene.triangle_count
        faces = scene.faces if len(scene.faces) else np.zeros((1, 3), np.uint32)
        contents = [
            np.ascontiguousarray(scene.vertices_local, np.float32)
            if len(scene.vertices_local)
            else np.zeros(3, np.float32),
            np.ascontiguousarray(faces, np.uint32),
            pack_rgba8(scene.face_colors) if len(scene.faces) else np.zeros(1, np.uint32),
            face_normals(scene),
        ]
        made: list[moderngl.Buffer] = []
        try:
            for data in contents:
                made.append(ctx.buffer(data.tobytes()))
        except Exception:
            # Out of GPU memory part-way (a huge scene): give back what was made.
            for buffer in made:
                buffer.release()
            raise
        self.vertices, self.indices, self.face_colors, self.face_normals = made
        self._vaos: dict[int, moderngl.VertexArray] = {}
        self._ctx = ctx

    @property
    def nbytes(self) -> int:
        return self.vertices.size + self.indices.size + self.face_colors.size + self.face_normals.size

    def vertex_array(self, program: moderngl.Program) -> moderngl.VertexArray:
        """A VAO binding ``in_position`` of ``program`` to the positions (cached per program)."""
        key = program.glo
        if key not in self._vaos:
            self._vaos[key] = self._ctx.vertex_array(
                program,
                [(self.vertices, "3f", "in_position")],
                index_buffer=self.indices,
                index_element_size=4,
            )
        return self._vaos[key]

    def draw(self, program: moderngl.Program) -> None:
        """Draw every triangle with ``program``."""
        if self.triangle_count:
            self.vertex_array(program).render(moderngl.TRIANGLES, vertices=3 * self.triangle_count)

    def draw_with_faces(
        self, program: moderngl.Program, colors_binding: int, normals_binding: int, max_block_bytes: int
    ) -> None:
        """Draw every triangle with its per-face colour and normal bound as storage blocks.

        One block may hold at most ``max_block_bytes`` (GL_MAX_SHADER_STORAGE_BLOCK_SIZE), so a
        larger scene is drawn in chunks, each with its own ranges of the two buffers;
        ``gl_PrimitiveID`` restarts at every draw, so the shader indexes its chunk as it would
        the whole scene.
        """
        count = self.triangle_count
        if not count:
            return
        step = max(
            FACE_CHUNK_ALIGN, max_block_bytes // FACE_NORMAL_BYTES // FACE_CHUNK_ALIGN * FACE_CHUNK_ALIGN
        )
        vao = self.vertex_array(program)
        for first in range(0, count, step):
            faces = min(step, count - first)
            self.face_colors.bind_to_storage_buffer(colors_binding, offset=4 * first, size=4 * faces)
            self.face_normals.bind_to_storage_buffer(
                normals_binding, offset=FACE_NORMAL_BYTES * first, size=FACE_NORMAL_BYTES * faces
            )
            vao.render(moderngl.TRIANGLES, vertices=3 * faces, first=3 * first)

    def release(self) -> None:
        for vao in self._vaos.values():
            vao.release()
        self._vaos.clear()
        for buf in (self.vertices, self.indices, self.face_colors, self.face_normals):
            buf.release()


class SceneCache:
    """GPU copies of the last ``size`` scenes rendered, the least recently used released first.

    A scene is known by identity: a new :class:`Scene` object is uploaded again.
    """

    def __init__(self, ctx: moderngl.Context, size: int = 4) -> None:
        self.ctx = ctx
        self.size = size
        self._entries: OrderedDict[int, tuple[Scene, SceneBuffers]] = OrderedDict()

    def get(self, scene: Scene) -> SceneBuffers:
        key = id(scene)
        # The scene is kept beside its buffers, so its id cannot be reused while cached.
        if key in self._entries and self._entries[key][0] is scene:
            self._entries.move_to_end(key)
            return self._entries[key][1]
        buffers = SceneBuffers(self.ctx, scene)
        self._entries[key] = (scene, buffers)
        while len(self._entries) > self.size:
            _, (_, old) = self._entries.popitem(last=False)
            old.release()
        return buffers

    @property
    def nbytes(self) -> int:
        return sum(b.nbytes for _, b in self._entries.values())

    def release(self) -> None:
        for _, buffers in self._entries.values():
            buffers.release()
        self._entries.clear()
