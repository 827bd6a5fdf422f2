// A pixel's visibility mask: bit i for its sample i, SPP samples (1, 8, 16 or 32).
#ifndef SPP
#error "SPP must be defined (samples per pixel)"
#endif
const uint FULL_MASK = SPP == 32 ? 0xffffffffu : ((1u << SPP) - 1u);
