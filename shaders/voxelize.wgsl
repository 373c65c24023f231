// Exact conservative voxelization into a sparse brick pool (DESIGN step 3).
//
// A voxel is occupied iff the closed triangle overlaps the closed voxel box: the 13-axis
// separating-axis test of Akenine-Möller, here in f32 on vertices taken relative to the brick
// (integer part exact), so precision does not depend on where the mesh is. The CPU mirror
// (src/cpu/voxelize.rs) runs the same test in f64.
//
// Work is split into triangle×brick pairs: count_pairs gives each triangle the bricks of its
// voxel range, a prefix sum turns the counts into offsets, and one invocation per pair tests only
// the voxels of its brick near the triangle's plane (a w-range per column along the plane's
// dominant axis). A triangle spanning the grid thus spreads over thousands of invocations, and the
// work per pair stays O(B²) rather than O(B³).
//
// mark_bricks flags bricks holding surface; a prefix sum in brick order assigns their slots
// (assign_slots); fill_bricks writes the occupancy bits. Both tests are the same arithmetic, so a
// brick is allocated iff it ends up with a voxel.

struct VoxelizeParams {
    // xyz: level-0 voxel dims; w: triangle count
    dims: vec4<u32>,
    // xyz: brick dims; w: triangle×brick pair count
    brick_dims: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: VoxelizeParams;
@group(0) @binding(1) var<storage, read> vertices: array<GridVertex>;
@group(0) @binding(2) var<storage, read> indices: array<u32>;
@group(0) @binding(3) var<storage, read_write> pair_offsets: array<u32>;
@group(0) @binding(4) var<storage, read_write> brick_flags: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read_write> brick_index: array<u32>;
@group(0) @binding(6) var<storage, read_write> pool: array<atomic<u32>>;

struct VoxelRange {
    lo: vec3<i32>,
    hi: vec3<i32>,
}

// Voxels whose closed box can touch the triangle: [min cell − 1, max cell] clamped to the grid.
// Integer-only, so the CPU (pair_count) computes exactly the same range.
fn triangle_voxel_range(t: u32) -> VoxelRange {
    let c0 = vertices[indices[3u * t]].cell.xyz;
    let c1 = vertices[indices[3u * t + 1u]].cell.xyz;
    let c2 = vertices[indices[3u * t + 2u]].cell.xyz;
    let d = vec3<i32>(params.dims.xyz);
    var r: VoxelRange;
    r.lo = max(min(min(c0, c1), c2) - vec3<i32>(1), vec3<i32>(0));
    r.hi = min(max(max(c0, c1), c2), d - vec3<i32>(1));
    return r;
}

fn range_empty(r: VoxelRange) -> bool {
    return any(r.lo > r.hi);
}

@compute @workgroup_size(64)
fn count_pairs(@builtin(global_invocation_id) gid: vec3<u32>) {
    let t = invocation_index(gid);
    if (t >= params.dims.w) {
        return;
    }
    let r = triangle_voxel_range(t);
    var count = 0u;
    if (!range_empty(r)) {
        let bd = vec3<u32>(r.hi / i32(BRICK) - r.lo / i32(BRICK) + vec3<i32>(1));
        count = bd.x * bd.y * bd.z;
    }
    pair_offsets[t] = count;
}

// The triangle owning pair p: the last t with pair_offsets[t] <= p (offsets are exclusive sums).
fn pair_triangle(p: u32) -> u32 {
    var lo = 0u;
    var hi = params.dims.w;
    while (hi - lo > 1u) {
        let mid = (lo + hi) / 2u;
        if (pair_offsets[mid] <= p) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return lo;
}

const MODE_MARK: u32 = 0u;
const MODE_FILL: u32 = 1u;

fn visit_pair(p: u32, mode: u32) {
    let t = pair_triangle(p);
    let r = triangle_voxel_range(t);
    let blo = r.lo / i32(BRICK);
    let bd = r.hi / i32(BRICK) - blo + vec3<i32>(1);
    let local = i32(p - pair_offsets[t]);
    let b = blo + vec3<i32>(local % bd.x, (local / bd.x) % bd.y, local / (bd.x * bd.y));
    let bdims = vec3<i32>(params.brick_dims.xyz);
    let bi = u32(b.x + bdims.x * (b.y + bdims.y * b.z));
    var slot = EMPTY;
    if (mode == MODE_MARK) {
        if (atomicLoad(&brick_flags[bi]) != 0u) {
            return;
        }
    } else {
        slot = brick_index[bi];
        if (slot == EMPTY) {
            return;
        }
    }
    let origin = b * i32(BRICK);
    let vlo = max(r.lo - origin, vec3<i32>(0));
    let vhi = min(r.hi - origin, vec3<i32>(i32(BRICK) - 1));

    // Triangle relative to the brick corner: the integer part is exact.
    var v: array<vec3<f32>, 3>;
    for (var k = 0u; k < 3u; k++) {
        let gv = vertices[indices[3u * t + k]];
        v[k] = vec3<f32>(gv.cell.xyz - origin) + gv.frac.xyz;
    }
    let e0 = v[1] - v[0];
    let e1 = v[2] - v[1];
    let e2 = v[0] - v[2];
    let n = cross(e0, e1);

    // The 13 axes (3 box normals, the triangle normal, 9 edge × box-normal crosses) with the
    // triangle's projection interval and the half-box radius on each.
    var axis: array<vec4<f32>, 13>;
    var span: array<vec2<f32>, 13>;
    axis[0] = vec4<f32>(1.0, 0.0, 0.0, 0.0);
    axis[1] = vec4<f32>(0.0, 1.0, 0.0, 0.0);
    axis[2] = vec4<f32>(0.0, 0.0, 1.0, 0.0);
    axis[3] = vec4<f32>(n, 0.0);
    var edges = array<vec3<f32>, 3>(e0, e1, e2);
    for (var i = 0u; i < 3u; i++) {
        let e = edges[i];
        axis[4u + 3u * i] = vec4<f32>(0.0, -e.z, e.y, 0.0);
        axis[5u + 3u * i] = vec4<f32>(e.z, 0.0, -e.x, 0.0);
        axis[6u + 3u * i] = vec4<f32>(-e.y, e.x, 0.0, 0.0);
    }
    for (var i = 0u; i < 13u; i++) {
        let a = axis[i].xyz;
        let p0 = dot(a, v[0]);
        let p1 = dot(a, v[1]);
        let p2 = dot(a, v[2]);
        span[i] = vec2<f32>(min(p0, min(p1, p2)), max(p0, max(p1, p2)));
        axis[i].w = 0.5 * (abs(a.x) + abs(a.y) + abs(a.z));
    }

    // Brick-level plane test with half a voxel of slack: no voxel the exact test would accept
    // is skipped.
    let bc = (vec3<f32>(vlo) + vec3<f32>(vhi + vec3<i32>(1))) * 0.5;
    let bh = (vec3<f32>(vhi - vlo) + vec3<f32>(1.0)) * 0.5 + vec3<f32>(0.5);
    if (abs(dot(n, bc) - span[3].x) > dot(abs(n), bh)) {
        return;
    }

    // Columns along the dominant axis w of the normal; only voxels near the plane are tested.
    let an = abs(n);
    var w = 2u;
    if (an.x >= an.y && an.x >= an.z) {
        w = 0u;
    } else if (an.y >= an.z) {
        w = 1u;
    }
    let u = (w + 1u) % 3u;
    let uu = (w + 2u) % 3u;
    let s = span[3].x;
    var bits: array<u32, 16>;
    for (var i = 0u; i < BRICK_WORDS; i++) {
        bits[i] = 0u;
    }
    var found = false;
    for (var a = vlo[u]; a <= vhi[u]; a++) {
        for (var c = vlo[uu]; c <= vhi[uu]; c++) {
            var wlo = vlo[w];
            var whi = vhi[w];
            if (an[w] > 0.0) {
                let wc = (s - n[u] * (f32(a) + 0.5) - n[uu] * (f32(c) + 0.5)) / n[w];
                let hr = 0.5 * (an[u] + an[uu]) / an[w] + 1.5;
                let lo_f = clamp(floor(wc - hr), -1.0e6, 1.0e6);
                let hi_f = clamp(floor(wc + hr), -1.0e6, 1.0e6);
                wlo = max(wlo, i32(lo_f));
                whi = min(whi, i32(hi_f));
            }
            for (var d = wlo; d <= whi; d++) {
                var l = vec3<i32>(0);
                l[u] = a;
                l[uu] = c;
                l[w] = d;
                let ctr = vec3<f32>(l) + vec3<f32>(0.5);
                var hit = true;
                for (var i = 0u; i < 13u; i++) {
                    let tc = dot(axis[i].xyz, ctr);
                    if (span[i].x - tc > axis[i].w || tc - span[i].y > axis[i].w) {
                        hit = false;
                        break;
                    }
                }
                if (hit) {
                    if (mode == MODE_MARK) {
                        atomicOr(&brick_flags[bi], 1u);
                        return;
                    }
                    let bit = u32(l.x) + BRICK * (u32(l.y) + BRICK * u32(l.z));
                    bits[bit >> 5u] |= 1u << (bit & 31u);
                    found = true;
                }
            }
        }
    }
    if (found) {
        for (var i = 0u; i < BRICK_WORDS; i++) {
            if (bits[i] != 0u) {
                atomicOr(&pool[slot * BRICK_WORDS + i], bits[i]);
            }
        }
    }
}

@compute @workgroup_size(64)
fn mark_bricks(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = invocation_index(gid);
    if (p < params.brick_dims.w) {
        visit_pair(p, MODE_MARK);
    }
}

@compute @workgroup_size(64)
fn fill_bricks(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = invocation_index(gid);
    if (p < params.brick_dims.w) {
        visit_pair(p, MODE_FILL);
    }
}

// brick_index holds the exclusive prefix sum of the flags: keep it where the brick is flagged.
@compute @workgroup_size(64)
fn assign_slots(@builtin(global_invocation_id) gid: vec3<u32>) {
    let b = invocation_index(gid);
    let nb = params.brick_dims.x * params.brick_dims.y * params.brick_dims.z;
    if (b < nb && atomicLoad(&brick_flags[b]) == 0u) {
        brick_index[b] = EMPTY;
    }
}
