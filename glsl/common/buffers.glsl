// Storage blocks shared by the IZB passes. Their BINDING_* points, NODES_PER_PIXEL and the CTR_*
// counter slots are defines from izbshadow/pipeline/layout.py, given to every program.
// Storage buffers, not images: their stores and atomics are plain memory operations, which a
// software driver (llvmpipe) runs far more cheaply than image stores and image atomics.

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
#define FURTHEST_DEPTH_BUFFER(qualifier) \
    layout(std430, binding = BINDING_FURTHEST_DEPTH) qualifier buffer FurthestDepths { uint furthest_depth[]; }

#define LIST_LENGTH_BUFFER(qualifier) \
    layout(std430, binding = BINDING_LIST_LENGTH) qualifier buffer ListLength { uint list_length[]; }

#define NEXT_NODES_BUFFER(qualifier) \
    layout(std430, binding = BINDING_NEXT_NODES) qualifier buffer NextNodes { uint next_node[]; }

#define OCCLUDED_BUFFER(qualifier) \
    layout(std430, binding = BINDING_OCCLUDED) qualifier buffer OccludedMasks { uint occluded[]; }

#define PCF_LIT_BUFFER(qualifier) \
    layout(std430, binding = BINDING_PCF_LIT) qualifier buffer LitFractions { float pcf_lit[]; }

// Speed of light (paper Table 2): every visibility test the list walk ran, as (pixel, triangle).
#define TEST_RECORDS_BUFFER \
    layout(std430, binding = BINDING_TEST_RECORDS) buffer TestRecords { uint record_count; uint record_pad; uvec2 records[]; }

// Speed of light: each triangle's four planes (common/occluder_planes.glsl), or zeros.
#define OCCLUDER_PLANES_BUFFER(qualifier) \
    layout(std430, binding = BINDING_OCCLUDER_PLANES) qualifier buffer OccluderPlanes { vec4 stored_planes[]; }
