// Brick-pool bookkeeping shared by every level: slots from the scanned flags, the slot → brick
// table, and the per-slot voxel counts whose prefix sum places each brick's compact voxel list
// (the paper's list structure, Fig. 1).

struct PoolParams {
    // xyz: brick dims of the level; w: allocated slots
    brick_dims: vec4<u32>,
}

@group(0) @binding(0) var<uniform> pp: PoolParams;
@group(0) @binding(1) var<storage, read_write> flags: array<u32>;
@group(0) @binding(2) var<storage, read_write> index: array<u32>;
@group(0) @binding(3) var<storage, read_write> slot_brick: array<u32>;
@group(0) @binding(4) var<storage, read_write> masks: array<u32>;
@group(0) @binding(5) var<storage, read_write> voxel_offsets: array<u32>;

// index holds the exclusive prefix sum of the flags: keep it where the brick is flagged.
@compute @workgroup_size(64)
fn assign_slots(@builtin(global_invocation_id) gid: vec3<u32>) {
    let b = invocation_index(gid);
    let nb = pp.brick_dims.x * pp.brick_dims.y * pp.brick_dims.z;
    if (b >= nb) {
        return;
    }
    if (flags[b] == 0u) {
        index[b] = EMPTY;
    } else {
        slot_brick[index[b]] = b;
    }
}

@compute @workgroup_size(64)
fn count_voxels(@builtin(global_invocation_id) gid: vec3<u32>) {
    let s = invocation_index(gid);
    if (s >= pp.brick_dims.w) {
        return;
    }
    var n = 0u;
    for (var i = 0u; i < BRICK_WORDS; i++) {
        n += countOneBits(masks[s * BRICK_WORDS + i]);
    }
    voxel_offsets[s] = n;
}
