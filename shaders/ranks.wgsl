// Per slot and mask word of a level: the texture-local number of the word's first voxel, which
// the cone march adds to the rank of a bit within the word to find the voxel's payload. Run when
// a pyramid built on the GPU is placed into a scene's concatenated arrays (the CPU mirror is
// `scene_arrays` in src/render/march_layout.rs).

struct RankParams {
    slots: u32,
    // texture-local number of the level's first voxel
    voxel_base: u32,
    // where the level's ranks start in the scene's array
    out_base: u32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> rp: RankParams;
@group(0) @binding(1) var<storage, read> masks: array<u32>;
@group(0) @binding(2) var<storage, read> voxel_offsets: array<u32>;
@group(0) @binding(3) var<storage, read_write> ranks: array<u32>;

@compute @workgroup_size(WORKGROUP)
fn mask_ranks(@builtin(global_invocation_id) gid: vec3<u32>) {
    let s = invocation_index(gid);
    if (s >= rp.slots) {
        return;
    }
    var r = rp.voxel_base + voxel_offsets[s];
    for (var w = 0u; w < BRICK_WORDS; w++) {
        ranks[rp.out_base + s * BRICK_WORDS + w] = r;
        r += countOneBits(masks[s * BRICK_WORDS + w]);
    }
}
