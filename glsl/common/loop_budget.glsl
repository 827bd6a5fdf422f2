// llvmpipe's loop limit, detected. It gives each shader invocation (each SIMD vector of them)
// 65,535 loop iterations in all, counted over every loop the invocation runs, and once they are
// spent it ends every loop after one iteration, silently: a long list walk, or many walks in
// one compute invocation, would stop part-way and leave shadowed samples lit. With LOOP_CANARY
// (software drivers), check_loop_budget() at the end of an invocation runs a two-iteration
// loop: cut to one, it counts the invocation in CTR_LOOPS_CUT, and the renderer renders the
// frame again over a finer grid (izbshadow/pipeline/pipeline.py). The budget belongs to the SIMD
// vector, so the check may be skipped in lanes whose loops ran short: one lane that runs it
// sees the vector's budget.
#include "common/counters.glsl"

#ifndef LOOP_CANARY
#error "LOOP_CANARY must be defined (1: count invocations whose loops a software driver cut short)"
#endif
#if LOOP_CANARY
uniform int u_canary_loops;     // 2, from the host, so no compiler can unroll the canary away
void check_loop_budget() {
    int ran = 0;
    for (int i = 0; i < u_canary_loops; ++i) ++ran;
    if (ran != u_canary_loops) atomicAdd(counters[CTR_LOOPS_CUT], 1u);
}
#else
void check_loop_budget() {}
#endif
