#version 430
// Pass 5's triangle cull (Settings.frustum_culling), before each light frustum's raster: the
// paper (6.4) rasterises the whole scene once per cascade and names "culling geometry
// separately for each light frustum" as the way to make that cheaper. A thread per triangle
// of one chunk keeps the triangles whose conservative footprint may reach this frustum's grid,
// by the first part of the raster's own footprint test (common/light_footprint.glsl's
// footprint_box: in front of the frustum's furthest sample, its dilated box on the grid), and
// lists their corners' indices for one indirect draw. The vertex and geometry stages then run
// only on triangles that may shadow a sample of this frustum, and make the rest of the test
// themselves; the mask cannot change. With PLANE_CULLING it also drops the triangles the
// geometry stage would drop next: edge-on to the light, or with every sample in front. The
// list keeps the scene's order, so the draw (and with node removal the test counts) is the
// same every frame:
//  STAGE 0, a thread per triangle: each group of 64 marks its kept triangles in a 64-bit mask;
//  STAGE 1, one group: the groups' kept counts become their first places in the list (a scan);
//  STAGE 2, a thread per triangle: each kept triangle writes itself at its group's first place
//           plus the kept triangles before it in the group.
#ifndef STAGE
#error "STAGE must be defined (0: mark, 1: scan, 2: write)"
#endif
#ifndef COUNTERS
#error "COUNTERS must be defined (0/1)"
#endif
#if STAGE == 1
#define SCANNERS 1024
layout(local_size_x = SCANNERS) in;
#else
layout(local_size_x = 64) in;
#endif
#include "common/counters.glsl"
#include "common/dispatch.glsl"
#include "common/occluder_planes.glsl"
#include "common/light_footprint.glsl"
#include "common/scene_triangles.glsl"
#include "common/kept_triangles.glsl"     // stage 1 writes the draw's count
// Per group of 64 triangles: which it keeps (bit i: its triangle i), and how many (stage 0),
// then its first place in the kept list (stage 1).
struct CullGroup { uvec2 kept; uint count; uint first; };
layout(std430, binding = BINDING_CULL_GROUPS) buffer CullGroups { CullGroup cull_groups[]; };

uniform uint u_groups;          // groups of 64 triangles in this chunk

#if STAGE == 0
shared uint group_mask[2];

void main() {
    uint lid = gl_LocalInvocationIndex;
    if (lid < 2u) group_mask[lid] = 0u;
    barrier();
    uint group = linear_group_index();
    uint t = group * 64u + lid;
    if (t < u_triangles) {
        vec3 a, b, c;
        triangle_corners(t, a, b, c);
        vec2 p[3], lo, hi;
        float depth_min;
        bool exact_triangle;
        bool keep = footprint_box(a, b, c, footprint_margin(), p, lo, hi, depth_min, exact_triangle);
#if PLANE_CULLING
        // The geometry stage's next tests, for the triangles that pass: edge-on to the light,
        // or with every sample of the frustum in front of their plane.
        vec4 edge0, edge1, edge2, plane;
        keep = keep && occluder_planes(a, b, c, edge0, edge1, edge2, plane) && !samples_in_front(plane);
#endif
        if (keep) atomicOr(group_mask[lid >> 5u], 1u << (lid & 31u));
    }
    barrier();
    if (lid == 0u && group < u_groups) {
        uvec2 mask = uvec2(group_mask[0], group_mask[1]);
        cull_groups[group] = CullGroup(mask, uint(bitCount(mask.x) + bitCount(mask.y)), 0u);
    }
}
#elif STAGE == 1
shared uint partial[SCANNERS];

void main() {
    // Each invocation sums a run of groups, one invocation scans the runs' sums, and each then
    // hands out its run's places: at most u_groups / SCANNERS + 1 steps per invocation (well
    // inside a software driver's loop budget for any chunk one storage block holds).
    uint lid = gl_LocalInvocationIndex;
    uint run = (u_groups + SCANNERS - 1u) / SCANNERS;
    uint begin = min(lid * run, u_groups), end = min(begin + run, u_groups);
    uint sum = 0u;
    for (uint g = begin; g < end; ++g) sum += cull_groups[g].count;
    partial[lid] = sum;
    barrier();
    if (lid == 0u) {
        uint total = 0u;
        for (uint i = 0u; i < SCANNERS; ++i) {
            uint here = partial[i];
            partial[i] = total;
            total += here;
        }
        kept_index_count = 3u * total;
#if COUNTERS
        atomicAdd(counters[CTR_LIGHT_TRIANGLES], total);
#endif
    }
    barrier();
    uint first = partial[lid];
    for (uint g = begin; g < end; ++g) {
        cull_groups[g].first = first;
        first += cull_groups[g].count;
    }
}
#else
void main() {
    uint lid = gl_LocalInvocationIndex;
    uint group = linear_group_index();
    uint t = group * 64u + lid;
    if (t >= u_triangles) return;
    CullGroup g = cull_groups[group];
    uint word = lid >> 5u, bit = lid & 31u;
    if ((g.kept[word] & (1u << bit)) == 0u) return;
    // Kept triangles of the group before this one: the low words, then this word's lower bits.
    uint before = (word == 1u ? uint(bitCount(g.kept.x)) : 0u) + uint(bitCount(g.kept[word] & ((1u << bit) - 1u)));
    keep_triangle(g.first + before, t, u_first_triangle + t);
}
#endif
