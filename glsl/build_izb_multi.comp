#version 430
// Pass 3 for 8-32 samples per pixel (paper 5.3, 6.1, 6.2): each pixel's footprint on its
// tangent plane goes into the lists of the light texels it covers.
//  INSERTION_EXACT 1: a node in every texel the footprint's light-space quad touches, from a
//                     pool the host sizes between two runs: BUILD_STAGE 0 stores the samples
//                     and counts each pixel's texels, handing out pool ranges with one atomic
//                     per invocation; BUILD_STAGE 1 inserts. Each node names its pixel
//                     (node_pixels), so no pixel has a budget to overflow.
//                     SAMPLE_TEXELS 1 lists a pixel only in the texels that hold one of its
//                     samples (about SPP a frustum; four a sample on a texel corner), 0 in
//                     every texel its quad touches.
//  INSERTION_EXACT 0: 1 to 8 nodes along the footprint's long light-space axis, by its length
//                     in texels, or a lattice of rows where it is wider than the raster's
//                     band (the raster then dilates by a full texel), in eight preallocated
//                     nodes per pixel (node handle = pixel * 8 + slot + 1).
// A footprint goes into every light frustum it touches (cascades overlap by whole footprints,
// 6.4).
layout(local_size_x = 8, local_size_y = 8) in;
#ifndef PIXELS_PER_SIDE
#error "PIXELS_PER_SIDE must be defined (each invocation builds a square of this many pixels a side)"
#endif
#include "common/encode.glsl"
#include "common/buffers.glsl"
#include "common/counters.glsl"
#include "common/dispatch.glsl"
#include "common/gbuffer.glsl"
#include "common/camera.glsl"
#include "common/light.glsl"
#include "common/sample.glsl"
#include "common/light_space.glsl"
#include "common/footprint.glsl"
#include "common/frusta.glsl"
#include "common/loop_budget.glsl"
#ifndef NL_CULLING
#error "NL_CULLING must be defined (0/1)"
#endif
#ifndef COUNTERS
#error "COUNTERS must be defined (0/1)"
#endif
#ifndef LIST_LENGTHS
#error "LIST_LENGTHS must be defined (1: count each list's length and the longest)"
#endif
#ifndef INSERT_NODES
#error "INSERT_NODES must be defined (0/1)"
#endif
#ifndef INSERTION_EXACT
#error "INSERTION_EXACT must be defined (0 approximate, 1 exact)"
#endif
#if INSERTION_EXACT && !defined(BUILD_STAGE)
#error "BUILD_STAGE must be defined with INSERTION_EXACT (0 count the texels, 1 insert)"
#endif
#if INSERTION_EXACT && !defined(SAMPLE_TEXELS)
#error "SAMPLE_TEXELS must be defined with INSERTION_EXACT (1: the texels of the samples, 0: of the quad)"
#endif
#if !INSERTION_EXACT
#define BUILD_STAGE 1
#define SAMPLE_TEXELS 0
#endif
#ifndef PREPASS
#error "PREPASS must be defined (1: leave out the samples glsl/prepass.frag proves lit or shadowed)"
#endif

#if INSERTION_EXACT && BUILD_STAGE == 1
SAMPLES_BUFFER(readonly);       // stored by the count stage
FRAMES_BUFFER(readonly);
#else
SAMPLES_BUFFER(writeonly);
FRAMES_BUFFER(writeonly);
#endif
HEADS_BUFFER();
FURTHEST_DEPTH_BUFFER();
LIST_LENGTH_BUFFER();
NEXT_NODES_BUFFER(writeonly);
// The stage that stores the samples (and runs the prepass's proofs).
#define STORES_SAMPLES (!INSERTION_EXACT || BUILD_STAGE == 0)
#if SAMPLE_TEXELS || (PREPASS && STORES_SAMPLES)
uniform vec2 u_sample_offsets[SPP];
#endif
#if PREPASS && STORES_SAMPLES
#include "common/prepass.glsl"
#include "common/visibility_mask.glsl"
OCCLUDED_BUFFER(writeonly);
uint total_proven_lit = 0u, total_proven_shadowed = 0u, total_nodes_saved = 0u;

uint footprint_corners(vec3 d0, vec4 frame, out vec3 corners[4]);

// The pixel's samples the prepass proves lit (x) and shadowed (y), each at its own point
// (common/visibility_test.glsl's sample_point) in the frustum it belongs to. Only samples
// inside the footprint insertion uses (footprint_point's clamp) and in a frustum it is listed
// in: a sample beyond either may be one the walk leaves lit, which a proof must not change.
uvec2 prove_samples(vec3 d0, vec4 frame) {
    vec3 corners[4];
    uint listed_in = footprint_corners(d0, frame, corners);
    uvec2 proven = uvec2(0u);
    for (int i = 0; i < SPP; ++i) {
        vec2 o = u_sample_offsets[i];
        float facing = frame.x + o.x * frame.y + o.y * frame.z;
        if (!(facing <= 0.05 * frame.x)) continue;
        vec3 p = u_eye_local + (d0 + o.x * u_ray_dx + o.y * u_ray_dy) * (frame.w / facing);
        int f = frustum_of(p);
        if ((listed_in & (1u << uint(f))) == 0u) continue;
        vec4 lc = light_transform_in(f, p);
        vec2 uv = lc.xy / lc.w * 0.5 + 0.5;
        // Off the grid (or behind a positional light) no texel holds its bounds: no proof.
        if (!(lc.w > 0.0) || any(lessThan(uv, vec2(0.0))) || any(greaterThanEqual(uv, vec2(1.0)))) continue;
        ivec2 t = ivec2(floor(uv * float(u_light_res)));
        int proof = prepass_proof(grid_texel(uint(f) * grid_texels(), t), lc.z);
        if (proof == PROVEN_LIT) proven.x |= 1u << uint(i);
        if (proof == PROVEN_SHADOWED) proven.y |= 1u << uint(i);
    }
    return proven;
}

// The prepass's proofs for a pixel about to be listed: its proven-shadowed samples go into its
// mask now (the walk ORs in the rest, the same bits); true when every sample is proven, so it
// needs no node.
bool culled_by_prepass(uint pixel, vec3 d0, vec4 frame) {
    uvec2 proven = prove_samples(d0, frame);
#if !INSERTION_EXACT
    // Approximate insertion may leak a shadowed sample (its nodes miss a sliver of occluder):
    // a proof of shadow would mend it and so change the mask. Lit proofs never do.
    proven.y = 0u;
#endif
    if (proven.y != 0u) occluded[pixel] = proven.y;
    bool culled = (proven.x | proven.y) == FULL_MASK;
    if (culled) {
        total_proven_lit += uint(bitCount(proven.x));
        total_proven_shadowed += uint(bitCount(proven.y));
    }
    return culled;
}
#endif
#if SAMPLE_TEXELS
// The count stage's sample texels of a pixel listed in one frustum, in window mode, for the
// insert stage to link without placing its samples again: (window x | y << 14 | frustum << 28,
// the window's two bit words, the nodes' depth bits); x = NO_STORED_WINDOW: place them again.
layout(std430, binding = BINDING_SAMPLE_WINDOWS) buffer SampleWindows { uvec4 sample_windows[]; };
const uint NO_STORED_WINDOW = 0xFFFFFFFFu;
#endif
#if INSERTION_EXACT
// Each pixel's first node in the pool (the count stage's ranges; the insert stage reads them).
layout(std430, binding = BINDING_NODE_BASES) buffer NodeBases { uint node_base[]; };
layout(std430, binding = BINDING_NODE_PIXELS) writeonly buffer NodePixels { uint node_pixels[]; };
#endif

shared uint s_pixels, s_valid, s_nodes, s_max_length, s_overflow, s_coarse;
uniform float u_raster_dilation;    // texels the light raster dilates by (Settings.effective_dilation)

// This invocation's totals over its pixels, added to the group's and then the frame's counters
// at its end (add_invocation_counts, add_group_counts).
uint total_pixels = 0u, total_valid = 0u, total_nodes = 0u, total_overflow = 0u, total_coarse = 0u;
uint longest = 0u;      // the longest list it added to (LIST_LENGTHS)

// The pixel being inserted: the texels it has nodes in, and the texels it had no node left for.
uint inserted[NODES_PER_PIXEL];
uint inserted_count;
uint overflow;

// Links node `node` (its handle node + 1) into texel's list.
void link_node(uint node, uint texel, float depth) {
    next_node[node] = atomicExchange(izb_heads[texel], node + 1u);
    atomicMax(furthest_depth[texel], floatBitsToUint(max(depth, 0.0)));
#if LIST_LENGTHS
    longest = max(longest, atomicAdd(list_length[texel], 1u) + 1u);
#endif
}

void insert(uint pixel, uint texel, float depth) {
    for (uint k = 0u; k < inserted_count; ++k) {
        if (inserted[k] == texel) return;       // one node per texel and pixel
    }
    if (inserted_count == NODES_PER_PIXEL) { ++overflow; return; }
    uint slot = inserted_count++;
    inserted[slot] = texel;
    link_node(pixel * NODES_PER_PIXEL + slot, texel, depth);
}

// The footprint's two axes in texels (corner q[0] to q[1] is its x, q[1] to q[2] its y).
void footprint_axes(vec2 q[4], out vec2 axis_x, out vec2 axis_y) {
    axis_x = 0.5 * ((q[1] + q[2]) - (q[0] + q[3]));
    axis_y = 0.5 * ((q[2] + q[3]) - (q[0] + q[1]));
}

// Clips the segment a + t (b - a), t in [t0, t1], to the box [lo, hi]; false when none is left.
bool clip_segment(vec2 a, vec2 b, vec2 lo, vec2 hi, inout float t0, inout float t1) {
    vec2 d = b - a;
    for (int i = 0; i < 2; ++i) {
        if (abs(d[i]) < 1e-12) {
            if (a[i] < lo[i] || a[i] > hi[i]) return false;
            continue;
        }
        float ta = (lo[i] - a[i]) / d[i], tb = (hi[i] - a[i]) / d[i];
        t0 = max(t0, min(ta, tb));
        t1 = min(t1, max(ta, tb));
    }
    return t0 <= t1;
}

// Nodes along the segment centre +- axis / 2: `count` of them, or with `count` 0 one per texel
// of its length and at most `most`. Only the part within a texel of the grid gets nodes (the
// raster dilates by a texel): a footprint reaching past a grid cut to the scene's outline
// (light_fit.clamp_to_scene), or a pixel facing away that the grid was not fitted to, must not
// pile its nodes onto the border texels.
void insert_segment(
    uint pixel, vec2 centre, vec2 axis, int count, int most, float depth, float res, uint grid
) {
    float t0 = -0.5, t1 = 0.5;      // the segment is centre + t * axis
    if (!clip_segment(centre, centre + axis, vec2(-1.0), vec2(res + 1.0), t0, t1)) return;
    centre += 0.5 * (t0 + t1) * axis;   // the clipped part's middle and length
    axis *= t1 - t0;
    if (count == 0) count = clamp(int(ceil(length(axis))), 1, most);
    for (int k = 0; k < count; ++k) {
        vec2 p = clamp(centre + ((float(k) + 0.5) / float(count) - 0.5) * axis, vec2(0.0), vec2(res - 1.0));
        ivec2 t = ivec2(floor(p));
        insert(pixel, grid_texel(grid, t), depth);
    }
}

// Approximate insertion (6.1): nodes along the footprint's longer light-space axis, one per
// texel of its length, at most `budget` (the slots left for this frustum), so it never
// overflows: a longer footprint gets its nodes spread further apart.
void insert_along_axis(uint pixel, vec2 q[4], float depth, float res, uint grid, uint budget) {
    vec2 axis_x, axis_y;
    footprint_axes(q, axis_x, axis_y);
    vec2 axis = dot(axis_x, axis_x) >= dot(axis_y, axis_y) ? axis_x : axis_y;
    vec2 centre = 0.25 * (q[0] + q[1] + q[2] + q[3]);
    insert_segment(pixel, centre, axis, 0, int(max(budget, 1u)), depth, res, grid);
}

// Approximate insertion. A footprint no wider than the raster's band (2 x dilation) gets the
// paper's line of nodes (insert_along_axis); a wider one, whose sides a line leaves uncovered,
// a lattice of rows along its long axis, a band width apart each way, or past its `budget` the
// lattice within it that is spaced the closest: covering the footprint's width as well as its
// length leaves fewer of its samples to miss an occluder, for a few more nodes.
void insert_approximate(uint pixel, vec2 q[4], float depth, float res, uint grid, uint budget) {
    vec2 axis_x, axis_y;
    footprint_axes(q, axis_x, axis_y);
    bool x_long = dot(axis_x, axis_x) >= dot(axis_y, axis_y);
    vec2 major = x_long ? axis_x : axis_y, minor = x_long ? axis_y : axis_x;
    float long_side = length(major), short_side = length(minor);
    int nodes = int(max(budget, 1u));
    if (short_side <= 2.0 * u_raster_dilation || nodes < 2) {
        insert_along_axis(pixel, q, depth, res, grid, budget);
        return;
    }
    float reach = 2.0 * u_raster_dilation;
    // Counted in floats: a footprint next to a spot light's plane can span 2^31 texels, which
    // would overflow an int (and a NaN side fails the comparison into the search below).
    float want_rows = ceil(short_side / reach), want_columns = ceil(long_side / reach);
    int rows = 1, columns = nodes;
    if (want_rows * want_columns <= float(nodes)) {
        rows = int(want_rows);
        columns = int(want_columns);
    } else {
        float best = 3.0e38;
        for (int r = 1; r <= nodes; ++r) {
            int c = nodes / r;
            float spacing = max(long_side / float(c), short_side / float(r));
            if (spacing < best) { best = spacing; rows = r; columns = c; }
        }
    }
    vec2 centre = 0.25 * (q[0] + q[1] + q[2] + q[3]);
    for (int j = 0; j < rows; ++j) {
        vec2 row_centre = centre + ((float(j) + 0.5) / float(rows) - 0.5) * minor;
        insert_segment(pixel, row_centre, major, columns, columns, depth, res, grid);
    }
}

// Approximate insertion's nodes each cover about a band width (2 x dilation) of the footprint
// each way: would this footprint (corners in texels) need more than its `budget` nodes to be
// covered? Then some of its samples may miss an occluder.
bool coarse_footprint(vec2 q[4], uint budget) {
    vec2 axis_x, axis_y;
    footprint_axes(q, axis_x, axis_y);
    float reach = 2.0 * u_raster_dilation;
    float across = max(ceil(length(axis_x) / reach), 1.0) * max(ceil(length(axis_y) / reach), 1.0);
    return across > float(max(budget, 1u));
}

#if INSERTION_EXACT
// The texels of light-grid row `row` that the convex quad q touches (closed sets), as the
// columns [x0, x1] clamped to the grid; false when none. The quad's part within the row's slab
// is convex, its corners the ends of its edges clipped to the slab, so their x range is the
// span: one pass over four edges per row, whatever the footprint's size. Widened by a hair
// against rounding: an extra node costs a test, a missing one a wrong sample.
void span_of_edge(vec2 a, vec2 b, float y0, float y1, inout float lo, inout float hi) {
    float t0 = 0.0, t1 = 1.0, dy = b.y - a.y;
    if (dy == 0.0) {
        if (a.y < y0 || a.y > y1) return;
    } else {
        precise float ta = (y0 - a.y) / dy, tb = (y1 - a.y) / dy;
        t0 = max(t0, min(ta, tb));
        t1 = min(t1, max(ta, tb));
        if (t0 > t1) return;
    }
    precise float xa = a.x + t0 * (b.x - a.x), xb = a.x + t1 * (b.x - a.x);
    lo = min(lo, min(xa, xb));
    hi = max(hi, max(xa, xb));
}

// The four edges written out, not looped: a software driver counts every loop iteration
// against its budget, and a large footprint runs this for each of its rows.
bool row_span(vec2 q[4], int row, float res, out int x0, out int x1) {
    const float HAIR = 1e-3;
    float y0 = float(row) - HAIR, y1 = float(row) + 1.0 + HAIR;
    float lo = 3.0e38, hi = -3.0e38;
    span_of_edge(q[0], q[1], y0, y1, lo, hi);
    span_of_edge(q[1], q[2], y0, y1, lo, hi);
    span_of_edge(q[2], q[3], y0, y1, lo, hi);
    span_of_edge(q[3], q[0], y0, y1, lo, hi);
    lo -= HAIR;
    hi += HAIR;
    if (!(lo <= hi) || hi < 0.0 || lo > res) return false;
    x0 = int(floor(clamp(lo, 0.0, res - 1.0)));
    x1 = int(floor(clamp(hi, 0.0, res - 1.0)));
    return true;
}

// The rows of the grid the quad's box spans, clamped to the grid; false when it lies wholly
// off the grid (no texel to list it in, see insert_segment) or is not finite.
bool footprint_rows(vec2 q[4], float res, out int r0, out int r1) {
    vec2 box_lo = min(min(q[0], q[1]), min(q[2], q[3])), box_hi = max(max(q[0], q[1]), max(q[2], q[3]));
    if (any(isnan(box_lo)) || any(isnan(box_hi)) || any(isinf(box_lo)) || any(isinf(box_hi))) return false;
    if (any(lessThan(box_hi, vec2(0.0))) || any(greaterThan(box_lo, vec2(res)))) return false;
    r0 = int(floor(clamp(box_lo.y - 1e-3, 0.0, res - 1.0)));
    r1 = int(floor(clamp(box_hi.y + 1e-3, 0.0, res - 1.0)));
    return true;
}

// Count stage: the texels of frustum grid `grid` that the quad q touches.
uint count_exact(vec2 q[4], float res) {
    int r0, r1, x0, x1;
    if (!footprint_rows(q, res, r0, r1)) return 0u;
    uint count = 0u;
    for (int row = r0; row <= r1; ++row) {
        if (row_span(q, row, res, x0, x1)) count += uint(x1 - x0 + 1);
    }
    return count;
}

// Insert stage: the pixel's texels in the order count_exact counts them, its k-th in pool node
// range.x + k. One dispatch inserts the k in [u_first_ordinal, u_end_ordinal): a software
// driver's loop budget takes footprints of many thousands of texels in several (passes/
// build_izb.py). The two stages run the same code on the same stored floats; a texel past the
// pixel's count all the same is counted as overflow, never written over a neighbour's nodes.
uniform uint u_first_ordinal;
uniform uint u_end_ordinal;
uint ordinal;       // of the pixel's next texel
void insert_exact(uint pixel, vec2 q[4], float depth, float res, uint grid, uvec2 range) {
    int r0, r1, x0, x1;
    if (!footprint_rows(q, res, r0, r1)) return;
    for (int row = r0; row <= r1 && ordinal < u_end_ordinal; ++row) {
        if (!row_span(q, row, res, x0, x1)) continue;
        uint span = uint(x1 - x0 + 1);
        if (ordinal + span <= u_first_ordinal) {
            ordinal += span;        // the whole row belongs to an earlier dispatch
            continue;
        }
        uint skip = ordinal < u_first_ordinal ? u_first_ordinal - ordinal : 0u;
        ordinal += skip;
        for (int x = x0 + int(skip); x <= x1 && ordinal < u_end_ordinal; ++x, ++ordinal) {
            if (ordinal >= range.y) {
                ++overflow;
                continue;
            }
            link_node(range.x + ordinal, grid_texel(grid, ivec2(x, row)), depth);
            node_pixels[range.x + ordinal] = pixel;
            ++inserted_count;
        }
    }
}
#endif

#if SAMPLE_TEXELS
// The texels of frustum f's grid that hold one of the pixel's samples: a triangle that shadows
// a sample covers the texel it lies in, so a node there is all the sample needs, and a texel
// the quad only grazes between samples needs none. Every sample whose eye ray meets its plane
// in front of the eye (far ones beyond footprint_point's clamp too), widened by a hair (one on
// a texel border goes into both); those more than a texel off the grid are left out
// (insert_segment). Within an 8x8-texel window (most footprints) the texels are bits of a
// 64-bit mask; a wider spread keeps a list without repeats, in sample order. Either way the
// count and insert stages see the same texels in the same order; every node gets the pixel's
// furthest sample depth.
const float SAMPLE_HAIR = 1e-3;
uint texel_bits[2];             // window mode: bit x + 8 y of the window at texel_window
ivec2 texel_window;
bool texel_window_mode;
uint sample_texels[4 * SPP];    // list mode, in sample order
uint sample_texel_count;
float sample_texel_depth;

void add_sample_texel(uint texel) {
    for (uint k = 0u; k < sample_texel_count; ++k) {
        if (sample_texels[k] == texel) return;
    }
    sample_texels[sample_texel_count++] = texel;
}

// The window's first texel: the quad's least corner, less a hair, on the grid (NaN: texel 0).
ivec2 quad_window(vec2 q[4], float res) {
    vec2 least = min(min(q[0], q[1]), min(q[2], q[3])) - SAMPLE_HAIR;
    return ivec2(floor(clamp(least, vec2(0.0), vec2(res - 1.0))));
}

void mark_window_texel(ivec2 t) {
    int bit = (t.y - texel_window.y) * 8 + (t.x - texel_window.x);
    if (bit < 32) texel_bits[0] |= 1u << uint(bit);
    else texel_bits[1] |= 1u << uint(bit - 32);
}

// Where a pixel's samples fall in frustum f's grid: a sample at offset o lies at
// eye + ray(o) * (h / facing(o)), the ray and facing affine in o, so its light clip coordinates
// (x, y, linear depth, w; a directional light's w is 1) are at_eye + along(o) * (h / facing(o)).
struct SampleMap {
    vec4 at_eye, along0, along_x, along_y;
};

SampleMap sample_map(int f, vec3 d0) {
    mat4 m = u_light_matrices[f];
    SampleMap map;
    map.at_eye = m * vec4(u_eye_local, 1.0);
    map.along0 = m * vec4(d0, 0.0);
    map.along_x = m * vec4(u_ray_dx, 0.0);
    map.along_y = m * vec4(u_ray_dy, 0.0);
    return map;
}

// Sample i's texel coordinates and light depth; false when insertion leaves it out (its eye ray
// misses the plane, it lies behind a positional light, or more than a texel off the grid).
// precise: the count and insert stages are separate programs, and must get the same texels.
bool sample_texel(SampleMap map, vec4 frame, int i, float res, out vec2 q, out float depth) {
    vec2 o = u_sample_offsets[i];
    precise float facing = frame.x + o.x * frame.y + o.y * frame.z;
    precise vec4 lc = map.at_eye + (map.along0 + o.x * map.along_x + o.y * map.along_y) * (frame.w / facing);
#if LIGHT_POSITIONAL
    precise vec2 texels = (lc.xy / lc.w * 0.5 + 0.5) * res;
    bool in_front = lc.w > 0.0;
#else
    precise vec2 texels = (lc.xy * 0.5 + 0.5) * res;
    bool in_front = true;
#endif
    q = texels;
    depth = lc.z;
    return facing < 0.0 && in_front
        && all(greaterThanEqual(q, vec2(-1.0))) && all(lessThanEqual(q, vec2(res + 1.0)));
}

// The texels within a hair of texel coordinates q, as their least and greatest (equal but on
// a texel border), clamped to the grid.
void hair_texels(vec2 q, float res, out ivec2 lo, out ivec2 hi) {
    lo = ivec2(floor(clamp(q - SAMPLE_HAIR, vec2(0.0), vec2(res - 1.0))));
    hi = ivec2(floor(clamp(q + SAMPLE_HAIR, vec2(0.0), vec2(res - 1.0))));
}

// The frusta the pixel's samples are listed in: its footprint's (frusta_of_footprint), and
// where footprint_point clamped a corner (a footprint seen nearly edge-on, whose far samples
// lie beyond the quad) also every fitted cascade past the nearest listed and the parents of
// its hot spots (a point light's cube: every fitted face), so a far sample is listed wherever
// a grid holds it.
bool grazing_footprint(vec4 frame) {
    bool grazing = false;
    for (int k = 0; k < 4; ++k) {
        vec2 o = vec2(k == 1 || k == 2 ? 0.5 : -0.5, k >= 2 ? 0.5 : -0.5);
        grazing = grazing || !(frame.x + o.x * frame.y + o.y * frame.z <= 0.05 * frame.x);
    }
    return grazing;
}

uint sample_frusta(uint frusta, bool grazing) {
    if (!grazing) return frusta;
    uint fitted = u_fitted_frusta & ((1u << uint(u_base_frusta)) - 1u);
#if FRUSTUM_LAYOUT == LAYOUT_CUBE
    return frusta | fitted;
#else
    for (int h = 0; h < u_hot_count; ++h) {
        if ((frusta & (1u << uint(u_base_frusta + h))) != 0u) frusta |= 1u << uint(u_hot_parents[h]);
    }
    uint nearest = frusta & fitted & (~(frusta & fitted) + 1u);
    return frusta | (fitted & ~(nearest - 1u));
#endif
}


// `window`: the texel of the footprint quad's least corner, where the window starts; `depth`
// the quad corners' furthest light depth, which bounds its samples' unless it is `grazing`.
void list_sample_texels(int f, vec3 d0, vec4 frame, float res, ivec2 window, float depth, bool grazing) {
    SampleMap map = sample_map(f, d0);
    sample_texel_depth = depth;
    sample_texel_count = 0u;
    texel_bits[0] = 0u;
    texel_bits[1] = 0u;
    texel_window = window;
    texel_window_mode = true;
    for (int i = 0; i < SPP; ++i) {
        vec2 q;
        float sample_depth;
        if (!sample_texel(map, frame, i, res, q, sample_depth)) continue;
        ivec2 lo, hi;
        hair_texels(q, res, lo, hi);
        // Only a grazing footprint's far samples lie deeper than its corners.
        if (grazing) sample_texel_depth = max(sample_texel_depth, sample_depth);
        if (any(lessThan(lo, window)) || any(greaterThanEqual(hi, window + 8))) texel_window_mode = false;
        if (!texel_window_mode) continue;
        mark_window_texel(lo);
        if (all(equal(lo, hi))) continue;   // a sample on a texel border: every texel it touches
        mark_window_texel(ivec2(hi.x, lo.y));
        mark_window_texel(ivec2(lo.x, hi.y));
        mark_window_texel(hi);
    }
    if (texel_window_mode) {
        sample_texel_count = uint(bitCount(texel_bits[0]) + bitCount(texel_bits[1]));
        return;
    }
    // Spread wider than the window: a list, again from the first sample.
    uint grid = uint(f) * grid_texels();
    for (int i = 0; i < SPP; ++i) {
        vec2 q;
        float sample_depth;
        if (!sample_texel(map, frame, i, res, q, sample_depth)) continue;
        ivec2 lo, hi;
        hair_texels(q, res, lo, hi);
        add_sample_texel(grid_texel(grid, lo));
        if (hi.x != lo.x) add_sample_texel(grid_texel(grid, ivec2(hi.x, lo.y)));
        if (hi.y != lo.y) {
            add_sample_texel(grid_texel(grid, ivec2(lo.x, hi.y)));
            if (hi.x != lo.x) add_sample_texel(grid_texel(grid, hi));
        }
    }
}

// Insert stage: the listed texels in order (window bits from the lowest), the k-th in pool
// node range.x + k (insert_exact's dispatch split and overflow rule).
void insert_sample_texels(uint pixel, int f, uvec2 range) {
    uint grid = uint(f) * grid_texels();
    uint bits[2] = uint[2](texel_bits[0], texel_bits[1]);
    for (uint k = 0u; k < sample_texel_count && ordinal < u_end_ordinal; ++k, ++ordinal) {
        uint texel;
        if (texel_window_mode) {
            int word = bits[0] != 0u ? 0 : 1;
            int bit = findLSB(bits[word]);
            bits[word] &= bits[word] - 1u;
            bit += 32 * word;
            texel = grid_texel(grid, texel_window + ivec2(bit & 7, bit >> 3));
        } else {
            texel = sample_texels[k];
        }
        if (ordinal < u_first_ordinal) continue;
        if (ordinal >= range.y) {
            ++overflow;
            continue;
        }
        link_node(range.x + ordinal, texel, sample_texel_depth);
        node_pixels[range.x + ordinal] = pixel;
        ++inserted_count;
    }
}
#endif

// The footprint's corners in frustum f's light texel coordinates (q) and their furthest light
// depth. False when a corner is not in front of the light.
bool footprint_in_frustum(int f, vec3 corners[4], float res, out vec2 q[4], out float depth) {
    depth = 0.0;
    bool in_front = true;
    for (int k = 0; k < 4; ++k) {
        precise vec4 lc = light_transform_in(f, corners[k]);
        in_front = in_front && lc.w > 0.0;
        precise vec2 texels = (lc.xy / lc.w * 0.5 + 0.5) * res;
        q[k] = texels;
        depth = max(depth, lc.z);
    }
    return in_front;
}

#if STORES_SAMPLES
// Step 1: the pixel's sample (eye ray D0 and kind) and footprint frame (common/footprint.glsl)
// into `samples` and `frames`; `valid` when it faces the light. False for the background.
bool store_sample(ivec2 pix, uint pixel, out vec3 d0, out vec4 frame, out bool valid) {
    vec4 gp = texelFetch(u_gposition, pix, 0);
    d0 = pixel_ray(pix, u_screen.y);
    if (gp.w == 0.0) {
        samples[pixel] = vec4(d0, SAMPLE_BACKGROUND);
        return false;
    }
    vec3 n = surface_normal(gp);
    valid = faces_light(gp.xyz, n);
    vec3 raised = ray_origin(gp.xyz, n);
    frame = vec4(dot(n, d0), dot(n, u_ray_dx), dot(n, u_ray_dy), dot(n, raised - u_eye_local));
    samples[pixel] = vec4(d0, valid ? SAMPLE_VALID : SAMPLE_AWAY);
    frames[pixel] = frame;
    return true;
}
#endif

// The footprint's corners on its tangent plane, and the frusta it touches.
uint footprint_corners(vec3 d0, vec4 frame, out vec3 corners[4]) {
    const vec2 corner_offsets[4] = vec2[4](vec2(-0.5, -0.5), vec2(0.5, -0.5), vec2(0.5, 0.5), vec2(-0.5, 0.5));
    // precise: the count and insert stages are separate programs, and must get the same texels.
    for (int k = 0; k < 4; ++k) {
        precise vec3 corner = footprint_point(u_eye_local, d0, frame, corner_offsets[k]);
        corners[k] = corner;
    }
    return frusta_of_footprint(corners);
}

#if INSERTION_EXACT
uint current_pixel;     // the count stage's pixel (count_pixel)
// Count stage: the nodes the pixel's footprint needs, over every frustum it touches.
uint count_footprint(vec3 d0, vec4 frame, float res) {
    vec3 corners[4];
    uint frusta = footprint_corners(d0, frame, corners);
#if SAMPLE_TEXELS
    bool grazing = grazing_footprint(frame);
    frusta = sample_frusta(frusta, grazing);
    uvec4 stored = uvec4(NO_STORED_WINDOW, 0u, 0u, 0u);
#endif
    uint count = 0u;
    for (int f = 0; f < u_frustum_count; ++f) {
        if ((frusta & (1u << uint(f))) == 0u) continue;
        vec2 q[4];
        float depth;
#if SAMPLE_TEXELS
        footprint_in_frustum(f, corners, res, q, depth);
        list_sample_texels(f, d0, frame, res, quad_window(q, res), depth, grazing);
        count += sample_texel_count;
        if (texel_window_mode && bitCount(frusta) == 1) {
            stored = uvec4(uint(texel_window.x) | (uint(texel_window.y) << 14) | (uint(f) << 28),
                           texel_bits[0], texel_bits[1], floatBitsToUint(sample_texel_depth));
        }
#else
        if (footprint_in_frustum(f, corners, res, q, depth)) count += count_exact(q, res);
#endif
    }
#if SAMPLE_TEXELS
    sample_windows[current_pixel] = stored;
#endif
    return count;
}
#endif

// Step 2: the pixel's footprint into the lists of every frustum it touches: exact insertion
// from its pool range, approximate in its eight slots shared out among the frusta;
// inserted_count and overflow then hold what it got and what it missed.
uint total_hot = 0u;     // Settings.hot_spots: pixels listed in a hot-spot frustum

#if INSERTION_EXACT
// After a pixel's texels: fewer than the count stage handed out (the stages disagreed) is
// counted as overflow too, as more is: a node either way that one of them did not place.
void count_shortfall(uvec2 range) {
    if (ordinal < u_end_ordinal && ordinal < range.y) overflow += range.y - ordinal;
}
#endif

#if SAMPLE_TEXELS
// The insert stage for a pixel whose count stage stored its texels: true when it did.
bool insert_stored(uint pixel, uvec2 range) {
    uvec4 stored = sample_windows[pixel];
    if (stored.x == NO_STORED_WINDOW) return false;
    int f = int(stored.x >> 28);
    if (u_first_ordinal == 0u && f >= u_base_frusta) ++total_hot;
    texel_window = ivec2(stored.x & 0x3FFFu, (stored.x >> 14) & 0x3FFFu);
    texel_bits[0] = stored.y;
    texel_bits[1] = stored.z;
    texel_window_mode = true;
    sample_texel_count = uint(bitCount(stored.y) + bitCount(stored.z));
    sample_texel_depth = uintBitsToFloat(stored.w);
    insert_sample_texels(pixel, f, range);
    return true;
}
#endif

void insert_footprint(uint pixel, vec3 d0, vec4 frame, float res) {
    inserted_count = 0u;
    overflow = 0u;
#if INSERTION_EXACT
    uvec2 range = uvec2(node_base[2u * pixel], node_base[2u * pixel + 1u]);
    if (range.y <= u_first_ordinal) return;     // all its nodes are in earlier dispatches
    ordinal = 0u;
#endif
#if SAMPLE_TEXELS
    if (insert_stored(pixel, range)) {
        count_shortfall(range);
        return;
    }
#endif
    vec3 corners[4];
    uint frusta = footprint_corners(d0, frame, corners);
#if SAMPLE_TEXELS
    bool grazing = grazing_footprint(frame);
    frusta = sample_frusta(frusta, grazing);
#endif
#if INSERTION_EXACT
    if (u_first_ordinal == 0u && (frusta >> uint(u_base_frusta)) != 0u) ++total_hot;
#else
    if ((frusta >> uint(u_base_frusta)) != 0u) ++total_hot;
#endif
    uint frusta_left = uint(bitCount(frusta));
    for (int f = 0; f < u_frustum_count; ++f) {
        if ((frusta & (1u << uint(f))) == 0u) continue;
        // The slots still free, shared fairly among this and the remaining frusta.
        uint budget = (NODES_PER_PIXEL - inserted_count) / frusta_left--;
        uint grid = uint(f) * grid_texels();
        vec2 q[4];
        float depth;
#if SAMPLE_TEXELS
        footprint_in_frustum(f, corners, res, q, depth);
        list_sample_texels(f, d0, frame, res, quad_window(q, res), depth, grazing);
        insert_sample_texels(pixel, f, range);
        continue;
#endif
        if (!footprint_in_frustum(f, corners, res, q, depth)) continue;
#if INSERTION_EXACT
        insert_exact(pixel, q, depth, res, grid, range);
#else
        if (coarse_footprint(q, budget)) ++total_coarse;
        insert_approximate(pixel, q, depth, res, grid, budget);
#endif
    }
#if INSERTION_EXACT
    count_shortfall(range);
#endif
}

// Whether a pixel gets nodes: INSERT_NODES, and facing the light unless NL_CULLING is off.
bool listed(bool valid) {
    return INSERT_NODES == 1 && (valid || NL_CULLING == 0);
}

#if BUILD_STAGE == 0
// Count stage, one pixel: its sample, and the nodes it will need (0 when it gets none).
uint count_pixel(ivec2 pix, float res) {
    uint pixel = uint(pix.y * u_screen.x + pix.x);
    current_pixel = pixel;
    vec3 d0;
    vec4 frame;
    bool valid;
    if (!store_sample(pix, pixel, d0, frame, valid)) return 0u;
    ++total_pixels;
    if (valid) ++total_valid;
    if (!listed(valid)) return 0u;
#if PREPASS
    if (valid && culled_by_prepass(pixel, d0, frame)) {
#if COUNTERS
        total_nodes_saved += count_footprint(d0, frame, res);
#endif
        return 0u;
    }
#endif
    return count_footprint(d0, frame, res);
}
#else
// Insert stage (or approximate insertion's only stage), one pixel: its sample (stored by the
// count stage under exact insertion) and its nodes; counted in this invocation's totals.
void build_pixel(ivec2 pix, float res) {
    uint pixel = uint(pix.y * u_screen.x + pix.x);
    vec3 d0;
    vec4 frame;
    bool valid;
#if INSERTION_EXACT
    vec4 sample_record = samples[pixel];
    if (sample_record.w == SAMPLE_BACKGROUND) return;
    d0 = sample_record.xyz;
    frame = frames[pixel];
    valid = sample_record.w == SAMPLE_VALID;
#else
    if (!store_sample(pix, pixel, d0, frame, valid)) return;
    ++total_pixels;
    if (valid) ++total_valid;
#endif
    if (!listed(valid)) return;
#if PREPASS && !INSERTION_EXACT
    if (valid && culled_by_prepass(pixel, d0, frame)) return;
#endif
    insert_footprint(pixel, d0, frame, res);
    total_nodes += inserted_count;
    total_overflow += overflow;
}
#endif

// This invocation's PIXELS_PER_SIDE-square block of the work group's pixels.
void build_block() {
    ivec2 base = ivec2(grid_group_id()) * (8 * PIXELS_PER_SIDE)
        + ivec2(gl_LocalInvocationID.xy) * PIXELS_PER_SIDE;
    float res = float(u_light_res);
#if BUILD_STAGE == 0
    // Every pixel's count, then one pool range for the block, handed out in pixel order.
    uint counts[PIXELS_PER_SIDE * PIXELS_PER_SIDE];
    uint block_total = 0u, largest = 0u;
    for (int j = 0; j < PIXELS_PER_SIDE; ++j) {
        for (int i = 0; i < PIXELS_PER_SIDE; ++i) {
            ivec2 pix = base + ivec2(i, j);
            uint count = any(greaterThanEqual(pix, u_screen)) ? 0u : count_pixel(pix, res);
            counts[j * PIXELS_PER_SIDE + i] = count;
            largest = max(largest, count);
            // Saturating: the host refuses a pool of 2^32 nodes or more (node_pool_wrapped).
            block_total = block_total + count < block_total ? 0xFFFFFFFFu : block_total + count;
        }
    }
    uint first = block_total == 0u ? 0u : atomicAdd(counters[CTR_NODE_POOL], block_total);
    if (first + block_total < first || block_total == 0xFFFFFFFFu) atomicOr(counters[CTR_NODE_POOL_WRAPPED], 1u);
    if (largest > 0u) atomicMax(counters[CTR_LARGEST_FOOTPRINT], largest);
    // Every pixel's range, empty ones too: the insert stage reads each listed pixel's.
    for (int j = 0; j < PIXELS_PER_SIDE; ++j) {
        for (int i = 0; i < PIXELS_PER_SIDE; ++i) {
            ivec2 pix = base + ivec2(i, j);
            if (any(greaterThanEqual(pix, u_screen))) continue;
            uint count = counts[j * PIXELS_PER_SIDE + i];
            uint pixel = uint(pix.y * u_screen.x + pix.x);
            node_base[2u * pixel] = first;
            node_base[2u * pixel + 1u] = count;
            first += count;
        }
    }
#else
    for (int j = 0; j < PIXELS_PER_SIDE; ++j) {
        for (int i = 0; i < PIXELS_PER_SIDE; ++i) {
            ivec2 pix = base + ivec2(i, j);
            if (any(greaterThanEqual(pix, u_screen))) continue;
            build_pixel(pix, res);
        }
    }
#endif
}

// The group's totals in shared memory start at zero (before the first barrier).
void clear_group_counts() {
    if (gl_LocalInvocationIndex == 0u) {
        s_pixels = 0u; s_valid = 0u; s_nodes = 0u; s_max_length = 0u; s_overflow = 0u; s_coarse = 0u;
    }
}

// Step 3, before the barrier: this invocation's totals into the group's.
void add_invocation_counts() {
#if COUNTERS
    if (total_pixels > 0u) {
        atomicAdd(s_pixels, total_pixels);
        atomicAdd(s_valid, total_valid);
    }
    if (total_nodes > 0u) atomicAdd(s_nodes, total_nodes);
#endif
#if LIST_LENGTHS
    if (longest > 0u) atomicMax(s_max_length, longest);
#endif
    if (total_overflow > 0u) atomicAdd(s_overflow, total_overflow);
    if (total_coarse > 0u) atomicAdd(s_coarse, total_coarse);
#if COUNTERS
    if (total_hot > 0u) atomicAdd(counters[CTR_HOT_SPOT_SAMPLES], total_hot);
#endif
#if PREPASS && STORES_SAMPLES && COUNTERS
    // Straight to the frame's counters, one atomic each an invocation.
    if (total_proven_lit > 0u) atomicAdd(counters[CTR_PREPASS_LIT], total_proven_lit);
    if (total_proven_shadowed > 0u) atomicAdd(counters[CTR_PREPASS_SHADOWED], total_proven_shadowed);
    if (total_nodes_saved > 0u) atomicAdd(counters[CTR_PREPASS_NODES_SAVED], total_nodes_saved);
#endif
}

// Step 3, after the barrier, in one invocation: the group's totals into the frame's counters.
void add_group_counts() {
#if COUNTERS
    if (s_pixels > 0u) atomicAdd(counters[CTR_PIXELS], s_pixels);
    if (s_valid > 0u) atomicAdd(counters[CTR_VALID_PIXELS], s_valid);
    if (s_nodes > 0u) atomicAdd(counters[CTR_IZB_NODES], s_nodes);
#endif
#if LIST_LENGTHS
    if (s_max_length > 0u) atomicMax(counters[CTR_MAX_LIST_LENGTH], s_max_length);
#endif
    if (s_overflow > 0u) atomicAdd(counters[CTR_OVERFLOW], s_overflow);
    if (s_coarse > 0u) atomicAdd(counters[CTR_COARSE_FOOTPRINTS], s_coarse);
}

void main() {
    clear_group_counts();
    barrier();
    build_block();
    // A footprint of thousands of texels loops that often: a cut loop would drop nodes.
    check_loop_budget();
    add_invocation_counts();
    barrier();
    if (gl_LocalInvocationIndex == 0u) add_group_counts();
}
