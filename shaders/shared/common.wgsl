// Shared by every stage: grid constants, the vertex format and the 2D dispatch convention.
// Rust mirrors: src/grid.rs (BRICK, GridVertex), src/voxelize.rs (VoxelizeParams); a test checks them.

const BRICK: u32 = 8u;
const BRICK_WORDS: u32 = 16u;
const BRICK_VOXELS: u32 = 512u;
const EMPTY: u32 = 0xffffffffu;
const WORKGROUP: u32 = 64u;
// Dispatches wider than this many workgroups wrap into the y dimension.
const ROW_GROUPS: u32 = 32768u;

// Position in voxels = cell + frac, frac in [0, 1): exact integer part, f32 fraction.
struct GridVertex {
    cell: vec4<i32>,
    frac: vec4<f32>,
}

fn invocation_index(gid: vec3<u32>) -> u32 {
    return gid.x + gid.y * (ROW_GROUPS * WORKGROUP);
}
