// Shared encodings: list node handles, order-preserving float <-> uint for atomics.

// List pointers are node handles: 0 is the end of a list, pixel p is handle p + 1.
// Zero as the terminator matters: fragment-shader helper lanes read 0 from memory, so their
// list walks end at once instead of spinning to the driver's loop limit (seen on llvmpipe).
const uint IZB_NULL = 0u;
uint node_handle(uint pixel) { return pixel + 1u; }
uint node_pixel(uint handle) { return handle - 1u; }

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
