// Shared by every stage: grid constants, the vertex format and the 2D dispatch convention.
// The constants (BRICK, EMPTY, WORKGROUP, ROW_GROUPS, …) come from the prelude src/gpu/shaders.rs
// generates from the Rust definitions; GridVertex and VoxelizeParams are checked by a test.

// Dispatches wider than this many workgroups wrap into the y dimension.

// Position in voxels = cell + frac, frac in [0, 1): exact integer part, f32 fraction.
struct GridVertex {
    cell: vec4<i32>,
    frac: vec4<f32>,
}

fn invocation_index(gid: vec3<u32>) -> u32 {
    return gid.x + gid.y * (ROW_GROUPS * WORKGROUP);
}

// A 32-bit integer hash with full avalanche (lowbias32). Mirror: src/cpu/reduce.rs hash_u32.
fn hash_u32(x0: u32) -> u32 {
    var x = x0;
    x ^= x >> 16u;
    x *= 0x7feb352du;
    x ^= x >> 15u;
    x *= 0x846ca68bu;
    x ^= x >> 16u;
    return x;
}
