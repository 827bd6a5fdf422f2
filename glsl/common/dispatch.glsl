// A 1-D job folded into a 2-D grid of work groups (izbshadow/passes/common.py, dispatch_linear),
// so no dimension passes the dispatch limit (65,535 groups: llvmpipe silently runs none past it).
uniform ivec2 u_group_offset;
uniform int u_groups_x;

// This work group's index in the 1-D job.
uint linear_group_index() {
    return (gl_WorkGroupID.y + uint(u_group_offset.y)) * uint(u_groups_x) + gl_WorkGroupID.x
        + uint(u_group_offset.x);
}
