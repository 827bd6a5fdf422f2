// One occluder triangle against one texel's list (paper 4, 5.5, 6.6-6.8), shared by the light
// raster's fragment stage and the compute walk (glsl/light_walk.comp). RECORD_TESTS also lists
// every test run, for the speed-of-light pass.
#include "common/encode.glsl"
#include "common/buffers.glsl"
#include "common/counters.glsl"
#include "common/visibility_test.glsl"
#ifndef NODE_REMOVAL
#error "NODE_REMOVAL must be defined (0/1)"
#endif
#ifndef SKIP_UNCHANGED
#error "SKIP_UNCHANGED must be defined (0/1)"
#endif
#ifndef PIPELINED
#error "PIPELINED must be defined (0/1)"
#endif
#ifndef COUNTERS
#error "COUNTERS must be defined (0/1)"
#endif
#ifndef RECORD_TESTS
#error "RECORD_TESTS must be defined (1: also list every test for the speed-of-light pass)"
#endif
#ifndef ATTRIBUTION
#error "ATTRIBUTION must be defined (0 off; Settings.occluders: 1 nearest distance, 2 its triangle)"
#endif

HEADS_BUFFER();
NEXT_NODES_BUFFER();
OCCLUDED_BUFFER();
#if RECORD_TESTS
TEST_RECORDS_BUFFER;
uniform uint u_record_capacity;
#endif
#if ATTRIBUTION
// Per sample (distance bits of its nearest blocker, that blocker's triangle; sample i of a pixel
// at pixel * SPP + i): the walk runs
// twice, first for the least distance (atomicMin on non-negative float bits orders as the
// floats), then for the least triangle at exactly that distance, so ties and thread order
// cannot change the answer. Node removal is off: every blocker of a pixel is tested.
layout(std430, binding = BINDING_BLOCKERS) buffer Blockers { uvec2 blockers[]; };
#endif

// What one walk did, for the counters; `visited` (nodes walked) for the loop-budget canary.
struct WalkCounts { uint tests; uint updates; uint removed; uint visited; };

void walk_list(uint texel, Occluder occluder, uint triangle, inout WalkCounts counts) {
    uint node = izb_heads[texel];
    uint prev = IZB_NULL;
#if PIPELINED
    SampleRecord record = load_sample(node != IZB_NULL ? pixel_of(node) : 0u);
#endif
    while (node != IZB_NULL) {
        ++counts.visited;
        uint pixel = pixel_of(node);
        uint next = next_node[node - 1u];
#if PIPELINED
        // Software pipelining (6.8): start the next node's loads before this node's test.
        SampleRecord next_record = load_sample(next != IZB_NULL ? pixel_of(next) : pixel);
#else
        SampleRecord record = load_sample(pixel);
#endif
#if SPP == 1 && NODE_REMOVAL && !ATTRIBUTION
        // A 1-spp pixel's one node sits in one list, and the walk that shadows it unlinks it:
        // reached, its mask is still 0 (bar a race, which only tests it once more). No load.
        const uint mask = 0u;
#else
        uint mask = occluded[pixel];
#endif
        bool unlink = false;
#if NODE_REMOVAL
        unlink = mask == FULL_MASK;     // fully shadowed by earlier triangles: drop it (6.6)
#endif
#if ATTRIBUTION == 2
        bool skip = mask == 0u;     // the masks are final: a lit pixel has no blocker to name
#else
        const bool skip = false;
#endif
        if (!unlink && !skip) {
            ++counts.tests;
#if RECORD_TESTS
            uint slot = atomicAdd(record_count, 1u);
            if (slot < u_record_capacity) records[slot] = uvec2(pixel, triangle);
#endif
            uint hit = occluded_samples(occluder, record);
#if ATTRIBUTION
#if ALPHA_TEST
            hit = alpha_filter(hit, occluder, triangle, record);
#endif
            for (uint bits = hit; bits != 0u; bits &= bits - 1u) {
                int i = findLSB(bits);
#if SPP == 1
                vec3 origin = record.origin;
#else
                vec3 origin = sample_point(record, i);
#endif
                uint slot = pixel * uint(SPP) + uint(i);
                uint distance_bits = floatBitsToUint(shadow_ray_distance(occluder, origin));
#if ATTRIBUTION == 1
                atomicMin(blockers[slot].x, distance_bits);
#else
                if (distance_bits == blockers[slot].x) atomicMin(blockers[slot].y, triangle);
#endif
            }
#if ATTRIBUTION == 2
            hit = 0u;   // the masks are final: the second walk only names the blockers
#endif
#elif ALPHA_TEST
            hit = (hit & mask) | alpha_filter(hit & ~mask, occluder, triangle, record);
#endif
#if SKIP_UNCHANGED
            uint added = hit & ~mask;       // only write what changes (6.7)
#else
            uint added = hit;
#endif
            if (added != 0u) {
                atomicOr(occluded[pixel], added);
                ++counts.updates;
            }
#if NODE_REMOVAL
            unlink = (mask | hit) == FULL_MASK;
#endif
        }
        if (unlink) {
            // No atomics needed: a race only leaves a shadowed node linked (6.6).
            if (prev == IZB_NULL) izb_heads[texel] = next;
            else next_node[prev - 1u] = next;
            ++counts.removed;
        } else {
            prev = node;
        }
        node = next;
#if PIPELINED
        record = next_record;
#endif
    }
}

// Adds one invocation's walk counts to the frame's counters.
void add_walk_counts(WalkCounts counts) {
#if COUNTERS
    if (counts.tests > 0u) atomicAdd(counters[CTR_VISIBILITY_TESTS], counts.tests);
    if (counts.updates > 0u) atomicAdd(counters[CTR_MASK_UPDATES], counts.updates);
    if (counts.removed > 0u) atomicAdd(counters[CTR_NODES_REMOVED], counts.removed);
#endif
}
