// Shared by the stages that walk triangle×brick pairs (voxelize, payload).
//
// count_pairs gives each triangle the bricks of its voxel range, a prefix sum turns the counts into
// offsets, and visit_pair(p) tests the voxels of pair p's brick near the triangle's plane with the
// exact 13-axis SAT (Akenine-Möller), in f32 on vertices taken relative to the brick (integer part
// exact). For each voxel that overlaps it calls the stage's `pair_hit`; `pair_begin` may skip the
// pair, `pair_end` flushes what the stage gathered. The CPU mirror is src/cpu/voxelize.rs.

struct VoxelizeParams {
    // xyz: level-0 voxel dims; w: triangle count
    dims: vec4<u32>,
    // xyz: brick dims; w: triangle×brick pair count
    brick_dims: vec4<u32>,
    // x: capacity of fill_bricks' overlap list (0: fill_bricks records none)
    hits: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: VoxelizeParams;
@group(0) @binding(1) var<storage, read> vertices: array<GridVertex>;
@group(0) @binding(2) var<storage, read> indices: array<u32>;
@group(0) @binding(3) var<storage, read_write> pair_offsets: array<u32>;

struct VoxelRange {
    lo: vec3<i32>,
    hi: vec3<i32>,
}

// The pair being visited, for the stage hooks.
var<private> pair_tri: u32;
var<private> pair_brick: u32;
// Triangle vertices relative to the brick corner and its (unnormalized) normal.
var<private> pair_v: array<vec3<f32>, 3>;
var<private> pair_n: vec3<f32>;
// The brick mask words the pair's voxels can fall in: bits run in (z, y, x) order, so every
// voxel of the range lies between its first corner's bit and its last's.
var<private> pair_words: vec2<u32>;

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

// Projections of the triangle on the three axes u_j × e of edge e (components of e × v), and the
// half-box radius on each.
struct EdgeSpan {
    lo: vec3<f32>,
    hi: vec3<f32>,
    rad: vec3<f32>,
}

fn edge_span(e: vec3<f32>) -> EdgeSpan {
    let p0 = cross(e, pair_v[0]);
    let p1 = cross(e, pair_v[1]);
    let p2 = cross(e, pair_v[2]);
    let ae = abs(e);
    var sp: EdgeSpan;
    sp.lo = min(p0, min(p1, p2));
    sp.hi = max(p0, max(p1, p2));
    sp.rad = 0.5 * (vec3<f32>(ae.x + ae.y + ae.z) - ae);
    return sp;
}

fn separated(sp: EdgeSpan, t: vec3<f32>) -> bool {
    return any(sp.lo - t > sp.rad) || any(t - sp.hi > sp.rad);
}

// Voxels of slack, along a column or across a row, beyond where the plane or edge tests can pass.
const COLUMN_SLACK: f32 = 0.05;

// The centres x (as the uu coordinate, here in [cr.x, cr.y]) of row u = au where edge e's axis
// along w, (e × ctr)_w = e_u·x − e_uu·au, lies within the triangle's span on it widened by the
// box radius (where separated() cannot reject on that axis).
fn edge_columns(cr: vec2<f32>, sp: EdgeSpan, e: vec3<f32>, u: u32, uu: u32, w: u32, au: f32) -> vec2<f32> {
    // Widened by f32 rounding's share of the terms and by COLUMN_SLACK of the box radius.
    let tol = 1.0e-4 * (abs(sp.lo[w]) + abs(sp.hi[w]) + abs(e[uu] * au)) + COLUMN_SLACK * sp.rad[w];
    let lo = sp.lo[w] - sp.rad[w] + e[uu] * au - tol;
    let hi = sp.hi[w] + sp.rad[w] + e[uu] * au + tol;
    let k = e[u];
    if (k > 0.0) {
        return vec2<f32>(max(cr.x, lo / k), min(cr.y, hi / k));
    }
    if (k < 0.0) {
        return vec2<f32>(max(cr.x, hi / k), min(cr.y, lo / k));
    }
    if (lo > 0.0 || hi < 0.0) {
        return vec2<f32>(1.0, 0.0);
    }
    return cr;
}

fn visit_pair(p: u32) {
    let t = pair_triangle(p);
    let r = triangle_voxel_range(t);
    let blo = r.lo / i32(BRICK);
    let bd = r.hi / i32(BRICK) - blo + vec3<i32>(1);
    let local = i32(p - pair_offsets[t]);
    let b = blo + vec3<i32>(local % bd.x, (local / bd.x) % bd.y, local / (bd.x * bd.y));
    let bdims = vec3<i32>(params.brick_dims.xyz);
    pair_tri = t;
    pair_brick = u32(b.x + bdims.x * (b.y + bdims.y * b.z));
    if (!pair_begin()) {
        return;
    }
    let origin = b * i32(BRICK);
    let vlo = max(r.lo - origin, vec3<i32>(0));
    let vhi = min(r.hi - origin, vec3<i32>(i32(BRICK) - 1));
    let bits_lo = vlo.x + i32(BRICK) * (vlo.y + i32(BRICK) * vlo.z);
    let bits_hi = vhi.x + i32(BRICK) * (vhi.y + i32(BRICK) * vhi.z);
    pair_words = vec2<u32>(u32(bits_lo) >> 5u, u32(bits_hi) >> 5u);

    for (var k = 0u; k < 3u; k++) {
        let gv = vertices[indices[3u * t + k]];
        pair_v[k] = vec3<f32>(gv.cell.xyz - origin) + gv.frac.xyz;
    }
    let e0 = pair_v[1] - pair_v[0];
    let e1 = pair_v[2] - pair_v[1];
    let e2 = pair_v[0] - pair_v[2];
    let n = cross(e0, e1);
    pair_n = n;
    let s = dot(n, pair_v[0]);
    let nrad = 0.5 * (abs(n.x) + abs(n.y) + abs(n.z));

    // Brick-level plane test with half a voxel of slack: no voxel the exact test would accept
    // is skipped.
    let bc = (vec3<f32>(vlo) + vec3<f32>(vhi + vec3<i32>(1))) * 0.5;
    let bh = (vec3<f32>(vhi - vlo) + vec3<f32>(1.0)) * 0.5 + vec3<f32>(0.5);
    if (abs(dot(n, bc) - s) > dot(abs(n), bh)) {
        return;
    }

    // The 13 SAT axes. The three axes u_j × e of an edge e project a point c to the components of
    // e × c, so each edge is one vec3 test; the box normals are the bounding-box test.
    let vmin = min(pair_v[0], min(pair_v[1], pair_v[2]));
    let vmax = max(pair_v[0], max(pair_v[1], pair_v[2]));
    let s0 = edge_span(e0);
    let s1 = edge_span(e1);
    let s2 = edge_span(e2);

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
    var eu = vec3<i32>(0);
    eu[u] = 1;
    var euu = vec3<i32>(0);
    euu[uu] = 1;
    var ew = vec3<i32>(0);
    ew[w] = 1;
    let nu = dot(n, vec3<f32>(eu));
    let nuu = dot(n, vec3<f32>(euu));
    let nw = dot(n, vec3<f32>(ew));
    let wlo0 = dot(vlo, ew);
    let whi0 = dot(vhi, ew);
    for (var a = dot(vlo, eu); a <= dot(vhi, eu); a++) {
        // Columns of this row where the three edge axes along w (the projected triangle's edge
        // normals) can pass, plus COLUMN_SLACK.
        var cr = vec2<f32>(f32(dot(vlo, euu)), f32(dot(vhi, euu))) + vec2<f32>(0.5);
        cr = edge_columns(cr, s0, e0, u, uu, w, f32(a) + 0.5);
        cr = edge_columns(cr, s1, e1, u, uu, w, f32(a) + 0.5);
        cr = edge_columns(cr, s2, e2, u, uu, w, f32(a) + 0.5);
        let clo = max(dot(vlo, euu), i32(clamp(ceil(cr.x - 0.5 - COLUMN_SLACK), -1.0e6, 1.0e6)));
        let chi = min(dot(vhi, euu), i32(clamp(floor(cr.y - 0.5 + COLUMN_SLACK), -1.0e6, 1.0e6)));
        for (var c = clo; c <= chi; c++) {
            var wlo = wlo0;
            var whi = whi0;
            if (abs(nw) > 0.0) {
                // The plane test passes where |nw·(d + ½) − (s − nu·(a + ½) − nuu·(c + ½))| ≤
                // nrad, i.e. d + ½ within wc ± hr; COLUMN_SLACK covers f32 rounding.
                let wc = (s - nu * (f32(a) + 0.5) - nuu * (f32(c) + 0.5)) / nw - 0.5;
                let hr = 0.5 * (abs(nu) + abs(nuu)) / abs(nw) + 0.5 + COLUMN_SLACK;
                let lo_f = clamp(floor(wc - hr), -1.0e6, 1.0e6);
                let hi_f = clamp(floor(wc + hr), -1.0e6, 1.0e6);
                wlo = max(wlo, i32(lo_f));
                whi = min(whi, i32(hi_f));
            }
            for (var d = wlo; d <= whi; d++) {
                let l = eu * a + euu * c + ew * d;
                let ctr = vec3<f32>(l) + vec3<f32>(0.5);
                let hit = !(any(vmin - ctr > vec3<f32>(0.5)) || any(ctr - vmax > vec3<f32>(0.5))
                    || abs(dot(n, ctr) - s) > nrad
                    || separated(s0, cross(e0, ctr)) || separated(s1, cross(e1, ctr))
                    || separated(s2, cross(e2, ctr)));
                if (hit && pair_hit(l)) {
                    return;
                }
            }
        }
    }
    pair_end();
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
