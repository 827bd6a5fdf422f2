// The light raster's list of triangles to draw, with its indirect draw command: written by the
// per-frustum triangle cull (glsl/triangle_cull.comp, in the scene's order) or by the hybrid
// walk's triangle stage (glsl/light_walk.comp, the triangles too large to walk on compute).
// DrawElementsIndirectCommand: index count (3 a kept triangle), instance count, first index,
// base vertex, base instance; the host writes (0, 1, 0, 0, 0) before each chunk.
layout(std430, binding = BINDING_CULL_COMMAND) buffer DrawCommand { uint kept_index_count; uint command_rest[4]; };
layout(std430, binding = BINDING_CULL_KEPT) writeonly buffer KeptIndices { uint kept_indices[]; };
// Each kept triangle's index in the scene: the raster's gl_PrimitiveID counts kept triangles.
layout(std430, binding = BINDING_CULL_TRIANGLES) writeonly buffer KeptTriangles { uint kept_triangles[]; };

// Lists the bound chunk's triangle t (scene triangle `scene_triangle`) at `slot`.
void keep_triangle(uint slot, uint t, uint scene_triangle) {
    kept_indices[3u * slot] = indices[3u * t];
    kept_indices[3u * slot + 1u] = indices[3u * t + 1u];
    kept_indices[3u * slot + 2u] = indices[3u * t + 2u];
    kept_triangles[slot] = scene_triangle;
}
