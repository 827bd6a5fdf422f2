// The scene's triangles as storage blocks, for compute passes that take a triangle a thread
// (the compute walk, the per-frustum triangle cull, the speed-of-light planes): the indices of
// one chunk of triangles (a storage block holds at most GL_MAX_SHADER_STORAGE_BLOCK_SIZE
// bytes; izbshadow/pipeline/scene_buffers.py binds a chunk at a time) and every vertex position.
layout(std430, binding = BINDING_SCENE_INDICES) readonly buffer Indices { uint indices[]; };
layout(std430, binding = BINDING_SCENE_POSITIONS) readonly buffer Positions { float positions[]; };
uniform uint u_triangles;       // triangles in the bound chunk
uniform uint u_first_triangle;  // the chunk's first triangle in the scene

vec3 vertex(uint i) { return vec3(positions[3u * i], positions[3u * i + 1u], positions[3u * i + 2u]); }

// Triangle t of the bound chunk: its three scene-local corners.
void triangle_corners(uint t, out vec3 a, out vec3 b, out vec3 c) {
    a = vertex(indices[3u * t]);
    b = vertex(indices[3u * t + 1u]);
    c = vertex(indices[3u * t + 2u]);
}
