// The frame's counters: one uint per slot, at the CTR_* indices (izbshadow/pipeline/layout.py,
// COUNTER_SLOTS), read back after the frame.
layout(std430, binding = BINDING_COUNTERS) buffer Counters { uint counters[]; };
