// Grids of work groups larger than the dispatch limit (65,535 groups a dimension: llvmpipe
// silently runs none past it) run in parts (izbshadow/gl/dispatch.py, dispatch_2d), each part's
// first group in u_group_offset.
uniform ivec2 u_group_offset;
uniform int u_groups_x;         // dispatch_linear: groups per row of the folded grid

// This work group's place in the whole 2-D grid.
uvec2 grid_group_id() { return gl_WorkGroupID.xy + uvec2(u_group_offset); }

// A 1-D job folded into a 2-D grid of work groups (dispatch_linear), so no dimension passes the
// limit: this work group's index in the 1-D job.
uint linear_group_index() {
    return (gl_WorkGroupID.y + uint(u_group_offset.y)) * uint(u_groups_x) + gl_WorkGroupID.x
        + uint(u_group_offset.x);
}
