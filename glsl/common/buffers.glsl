// Storage-buffer layout shared by the IZB passes (bindings match izbshadow/frame.py).
// Storage buffers, not images: on llvmpipe their stores are ~4x and their atomics ~2x faster.
#define BINDING_NEXT_NODES 0
#define BINDING_OCCLUDED 1
#define BINDING_COUNTERS 2
#define BINDING_PCF_LIT 3
#define BINDING_SAMPLES 4
#define BINDING_HEADS 5
#define BINDING_ZMAX 6
#define BINDING_LIST_LENGTH 7
#define BINDING_FRAMES 8
#define BINDING_EDGE_MASKS 9
#define BINDING_TEST_RECORDS 10
#define BINDING_OCCLUDER_PLANES 11
#define BINDING_SCENE_INDICES 12
#define BINDING_SCENE_POSITIONS 13
#define BINDING_WALK_TILES 14
#define BINDING_WALK_TILE_DEPTHS 15
#define BINDING_WALK_LARGE 16
#define BINDING_CULL_COMMAND 17
#define BINDING_CULL_KEPT 18
#define BINDING_CULL_TRIANGLES 19
#define BINDING_CULL_GROUPS 20

// Multi-sample IZB: up to this many list nodes per pixel; node handle = pixel * 8 + slot + 1.
#define NODES_PER_PIXEL 8u

// Per-pixel shadow-ray origin (xyz, scene-local) and what the pixel is (w: SAMPLE_*).
#define SAMPLES_BUFFER(qualifier) \
    layout(std430, binding = BINDING_SAMPLES) qualifier buffer Samples { vec4 samples[]; }

// Multi-sample pixels: (dot(N, D0), dot(N, Dx), dot(N, Dy), h) of the footprint
// (common/footprint.glsl); `samples` then holds (D0, kind).
#define FRAMES_BUFFER(qualifier) \
    layout(std430, binding = BINDING_FRAMES) qualifier buffer Frames { vec4 frames[]; }

// Per-texel list head (a node handle; 0 = empty list).
#define HEADS_BUFFER(qualifier) \
    layout(std430, binding = BINDING_HEADS) qualifier buffer Heads { uint izb_heads[]; }

// Per-texel light depth of the furthest node, as float bits (0 = empty texel).
#define ZMAX_BUFFER(qualifier) \
    layout(std430, binding = BINDING_ZMAX) qualifier buffer FurthestNode { uint furthest_depth[]; }

#define LIST_LENGTH_BUFFER(qualifier) \
    layout(std430, binding = BINDING_LIST_LENGTH) qualifier buffer ListLength { uint list_length[]; }

#define NEXT_NODES_BUFFER(qualifier) \
    layout(std430, binding = BINDING_NEXT_NODES) qualifier buffer NextNodes { uint next_node[]; }

#define OCCLUDED_BUFFER(qualifier) \
    layout(std430, binding = BINDING_OCCLUDED) qualifier buffer OccludedMasks { uint occluded[]; }

#define COUNTERS_BUFFER \
    layout(std430, binding = BINDING_COUNTERS) buffer Counters { uint counters[]; }

#define PCF_LIT_BUFFER(qualifier) \
    layout(std430, binding = BINDING_PCF_LIT) qualifier buffer LitFractions { float pcf_lit[]; }

// Speed of light (paper Table 2): every visibility test the list walk ran, as (pixel, triangle).
#define TEST_RECORDS_BUFFER \
    layout(std430, binding = BINDING_TEST_RECORDS) buffer TestRecords { uint record_count; uint record_pad; uvec2 records[]; }

// Speed of light: each triangle's four planes (common/occluder_planes.glsl), or zeros.
#define OCCLUDER_PLANES_BUFFER(qualifier) \
    layout(std430, binding = BINDING_OCCLUDER_PLANES) qualifier buffer OccluderPlanes { vec4 stored_planes[]; }
