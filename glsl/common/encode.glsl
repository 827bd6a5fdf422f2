// Shared encodings: null list pointer, order-preserving float <-> uint for atomics.
const uint IZB_NULL = 0xffffffffu;

// Maps floats to uints whose unsigned order matches the float order, so atomicMin /
// atomicMax on the uint give the float min / max (negative values included).
uint float_to_ordered(float f) {
    uint u = floatBitsToUint(f);
    return (u & 0x80000000u) != 0u ? ~u : (u | 0x80000000u);
}

float ordered_to_float(uint u) {
    return uintBitsToFloat((u & 0x80000000u) != 0u ? (u & 0x7fffffffu) : ~u);
}

// Sample-image w channel: what the pixel is.
const float SAMPLE_BACKGROUND = 0.0;
const float SAMPLE_AWAY = 1.0;      // a surface facing away from the light (or outside a spot cone)
const float SAMPLE_VALID = 2.0;     // a surface facing the light: its visibility is computed

// Counter slots (must match izbshadow/passes/counters.py).
const int CTR_PIXELS = 0;
const int CTR_IZB_NODES = 1;
const int CTR_LIGHT_FRAGMENTS = 2;
const int CTR_VISIBILITY_TESTS = 3;
const int CTR_NODES_REMOVED = 4;
const int CTR_MASK_UPDATES = 5;
const int CTR_MAX_LIST_LENGTH = 6;
const int CTR_OVERFLOW = 7;
const int CTR_VALID_PIXELS = 8;
const int CTR_TRIANGLES_RASTERIZED = 9;
