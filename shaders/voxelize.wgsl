// Exact conservative voxelization into a sparse brick pool (DESIGN step 3), on the pair walk of
// pairs.wgsl. mark_bricks flags bricks holding surface; a prefix sum in brick order assigns their
// slots (pool.wgsl); fill_bricks writes the occupancy bits. Both run the same arithmetic, so a
// brick is allocated iff it ends up with a voxel.

@group(0) @binding(4) var<storage, read_write> brick_flags: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read_write> brick_index: array<u32>;
@group(0) @binding(6) var<storage, read_write> pool: array<atomic<u32>>;
// Triangle×voxel overlaps per slot, so the payload stage can size its hit lists.
@group(0) @binding(7) var<storage, read_write> slot_hits: array<atomic<u32>>;
// The overlaps themselves, in the payload stage's hit format (per hit the triangle, its voxel —
// filled in by payload_raster once the voxel offsets exist — and slot << 9 | bit), so the payload
// stage need not walk the pairs again. Up to params.hits.x of them; counted in pair_hit_count.
@group(0) @binding(8) var<storage, read_write> pair_hits: array<u32>;
@group(0) @binding(9) var<storage, read_write> pair_hit_count: array<atomic<u32>>;
// scatter_hits: the overlaps regrouped by payload window (window_hits), for payloads that need
// several windows. window_bounds: [0] the overlaps, [1] the windows W, [2 + w] one past window
// w's last slot; window_cursor[w]: where window w's next overlap goes (its start, to begin with).
@group(0) @binding(10) var<storage, read_write> window_hits: array<u32>;
@group(0) @binding(11) var<storage, read> window_bounds: array<u32>;
@group(0) @binding(12) var<storage, read_write> window_cursor: array<atomic<u32>>;

const MODE_MARK: u32 = 0u;
const MODE_FILL: u32 = 1u;

var<private> mode: u32;
var<private> slot: u32;
var<private> bits: array<u32, 16>;
var<private> nhits: u32;

fn pair_begin() -> bool {
    if (mode == MODE_MARK) {
        return atomicLoad(&brick_flags[pair_brick]) == 0u;
    }
    slot = brick_index[pair_brick];
    nhits = 0u;
    for (var i = 0u; i < BRICK_WORDS; i++) {
        bits[i] = 0u;
    }
    return slot != EMPTY;
}

fn pair_hit(l: vec3<i32>) -> bool {
    if (mode == MODE_MARK) {
        atomicOr(&brick_flags[pair_brick], 1u);
        return true;
    }
    let bit = u32(l.x) + BRICK * (u32(l.y) + BRICK * u32(l.z));
    bits[bit >> 5u] |= 1u << (bit & 31u);
    nhits++;
    return false;
}

fn pair_end() {
    if (mode == MODE_FILL) {
        for (var i = pair_words.x; i <= pair_words.y; i++) {
            if (bits[i] != 0u) {
                atomicOr(&pool[slot * BRICK_WORDS + i], bits[i]);
            }
        }
        if (nhits > 0u) {
            atomicAdd(&slot_hits[slot], nhits);
        }
    }
}

// The pair's overlaps in bit order from list place h.
fn record_hits(h0: u32) {
    var h = h0;
    for (var i = pair_words.x; i <= pair_words.y; i++) {
        var w = bits[i];
        while (w != 0u) {
            let bit = 32u * i + firstTrailingBit(w);
            w &= w - 1u;
            pair_hits[3u * h] = pair_tri;
            pair_hits[2u + 3u * h] = (slot << 9u) | bit;
            h++;
        }
    }
}

// Per workgroup and window, the workgroup's overlaps in it, then where they go: one global
// reservation per window and workgroup instead of one per overlap (all lanes of both cores
// contended for the few window cursors). Up to SCATTER_WINDOWS windows; past that, each overlap
// reserves its own place.
const SCATTER_WINDOWS: u32 = 256u;
var<workgroup> wg_count: array<atomic<u32>, SCATTER_WINDOWS>;
var<workgroup> wg_base: array<u32, SCATTER_WINDOWS>;

@compute @workgroup_size(64)
fn scatter_hits(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let h = invocation_index(gid);
    let windows = window_bounds[1];
    let grouped = windows <= SCATTER_WINDOWS;
    let valid = h < window_bounds[0];
    var w = 0u;
    var t = 0u;
    var sb = 0u;
    var local = 0u;
    if (valid) {
        t = pair_hits[3u * h];
        sb = pair_hits[2u + 3u * h];
        let s = sb >> 9u;
        for (var i = 0u; i + 1u < windows; i++) {
            if (s >= window_bounds[2u + i]) {
                w = i + 1u;
            }
        }
        if (grouped) {
            local = atomicAdd(&wg_count[w], 1u);
        }
    }
    workgroupBarrier();
    if (grouped) {
        for (var c = li; c < windows; c += 64u) {
            let n = atomicLoad(&wg_count[c]);
            if (n > 0u) {
                wg_base[c] = atomicAdd(&window_cursor[c], n);
            }
        }
    }
    workgroupBarrier();
    if (valid) {
        var d = 0u;
        if (grouped) {
            d = wg_base[w] + local;
        } else {
            d = atomicAdd(&window_cursor[w], 1u);
        }
        window_hits[3u * d] = t;
        window_hits[2u + 3u * d] = sb;
    }
}

@compute @workgroup_size(64)
fn mark_bricks(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = invocation_index(gid);
    mode = MODE_MARK;
    if (p < params.brick_dims.w) {
        visit_pair(p);
    }
}

var<workgroup> wg_hits: atomic<u32>;
var<workgroup> wg_first: u32;

// The walk, then the workgroup's overlaps recorded from one reservation (one global add per
// workgroup: every lane of both cores added to the one counter before). Overlaps past the list's
// capacity are counted but not kept; the payload then walks the pairs itself.
@compute @workgroup_size(64)
fn fill_bricks(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let p = invocation_index(gid);
    mode = MODE_FILL;
    nhits = 0u;
    if (p < params.brick_dims.w) {
        visit_pair(p);
    }
    var local = 0u;
    if (nhits > 0u) {
        local = atomicAdd(&wg_hits, nhits);
    }
    workgroupBarrier();
    if (li == 0u) {
        wg_first = atomicAdd(&pair_hit_count[0], atomicLoad(&wg_hits));
    }
    workgroupBarrier();
    let h = wg_first + local;
    if (nhits > 0u && params.hits.x > 0u && h + nhits <= params.hits.x) {
        record_hits(h);
    }
}
