#version 430
// Pass 5's triangle cull (Settings.frustum_culling), before each light frustum's raster: the
// paper (6.4) rasterises the whole scene once per cascade and names "culling geometry
// separately for each light frustum" as the way to make that cheaper. A thread per triangle
// of one chunk keeps the triangles whose conservative footprint may reach this frustum's grid,
// by the first part of the raster's own footprint test (common/light_footprint.glsl's
// footprint_box: in front of the frustum's furthest sample, its dilated box on the grid), and
// lists their corners' indices for one indirect draw. The vertex and geometry stages then run
// only on triangles that may shadow a sample of this frustum, and make the rest of the test
// themselves; the mask cannot change.
layout(local_size_x = 64) in;
#include "common/encode.glsl"
#include "common/buffers.glsl"
#include "common/light.glsl"
#include "common/light_space.glsl"
#include "common/occluder_planes.glsl"
#include "common/light_footprint.glsl"
#include "common/scene_triangles.glsl"
#include "common/dispatch.glsl"

// DrawElementsIndirectCommand: index count (3 a kept triangle), instance count, first index,
// base vertex, base instance; the host writes (0, 1, 0, 0, 0) before each chunk.
layout(std430, binding = BINDING_CULL_COMMAND) buffer DrawCommand { uint kept_index_count; uint command_rest[4]; };
layout(std430, binding = BINDING_CULL_KEPT) writeonly buffer KeptIndices { uint kept_indices[]; };
// Each kept triangle's index in the scene: the raster's gl_PrimitiveID counts kept triangles.
layout(std430, binding = BINDING_CULL_TRIANGLES) writeonly buffer KeptTriangles { uint kept_triangles[]; };

COUNTERS_BUFFER;
uniform uint u_triangles;       // in this chunk
uniform uint u_first_triangle;  // the chunk's first triangle in the scene

// The group's kept triangles are counted here first, so one invocation a group, not every
// kept triangle, takes places in the list (and counts them) with a global atomic.
shared uint group_kept;
shared uint group_first;

void main() {
    if (gl_LocalInvocationIndex == 0u) group_kept = 0u;
    barrier();
    uint t = linear_group_index() * 64u + gl_LocalInvocationIndex;
    bool keep = false;
    if (t < u_triangles) {
        vec3 a, b, c;
        triangle_corners(t, a, b, c);
        vec2 p[3], lo, hi;
        float depth_min;
        bool exact_triangle;
        keep = footprint_box(a, b, c, footprint_margin(), p, lo, hi, depth_min, exact_triangle);
    }
    uint rank = keep ? atomicAdd(group_kept, 1u) : 0u;
    barrier();
    if (gl_LocalInvocationIndex == 0u && group_kept > 0u) {
        group_first = atomicAdd(kept_index_count, 3u * group_kept) / 3u;
#if COUNTERS
        atomicAdd(counters[CTR_LIGHT_TRIANGLES], group_kept);
#endif
    }
    barrier();
    if (!keep) return;
    uint slot = group_first + rank;
    kept_indices[3u * slot] = indices[3u * t];
    kept_indices[3u * slot + 1u] = indices[3u * t + 1u];
    kept_indices[3u * slot + 2u] = indices[3u * t + 2u];
    kept_triangles[slot] = u_first_triangle + t;
}
