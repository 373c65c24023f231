// The mesh raster baseline (DESIGN "Three renderers"): the triangles themselves, MSAA (and
// supersampled by the host), shaded with the one model every renderer uses:
//     L = albedo · (E/π · max(0, n·l) · V + A)
// with the face normal flipped toward the viewer. V comes from cascaded shadow maps: the view's
// depth range cut into CASCADES slices, each with its own orthographic depth map from the sun
// fitted to the slice (and the scene), compared with a 2×2 filtered lookup.
// Meshes are drawn instanced: vertices relative to the mesh's centre, each instance's transform
// (scale · rotation, and the translation relative to the eye, computed in f64 on the host), so
// far-off scenes keep their precision.

struct RasterParams {
    // eye-relative world → clip
    view_proj: mat4x4<f32>,
    // per cascade: eye-relative world → shadow map clip (orthographic from the sun)
    light_proj: array<mat4x4<f32>, CASCADES>,
    // view depth where each cascade ends
    splits: vec4<f32>,
    // normal offset per cascade (a fifth of its texels, world units)
    offsets: vec4<f32>,
    // xyz: view direction (depth = dot(p, fwd)); w: the cascade the shadow pass draws
    fwd: vec4<f32>,
    // xyz: unit vector toward the sun; w: E/π
    sun: vec4<f32>,
    // x: ambient A; y: 1 = shadows; z: shadow-map depth bias
    shade: vec4<f32>,
}

@group(0) @binding(0) var<uniform> rp: RasterParams;
@group(0) @binding(1) var shadow_map: texture_depth_2d_array;
@group(0) @binding(2) var shadow_sampler: sampler_comparison;

struct VertexIn {
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) albedo: vec3<f32>,
    // the instance: columns of scale · rotation, eye-relative translation, tint
    @location(3) m0: vec3<f32>,
    @location(4) m1: vec3<f32>,
    @location(5) m2: vec3<f32>,
    @location(6) m3: vec3<f32>,
    @location(7) tint: vec3<f32>,
}

fn world(v: VertexIn) -> vec3<f32> {
    return v.m0 * v.pos.x + v.m1 * v.pos.y + v.m2 * v.pos.z + v.m3;
}

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) pos: vec3<f32>,
    @location(1) @interpolate(flat) normal: vec3<f32>,
    @location(2) @interpolate(flat) albedo: vec3<f32>,
}

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var o: VertexOut;
    let p = world(v);
    o.clip = rp.view_proj * vec4<f32>(p, 1.0);
    o.pos = p;
    // Uniform scale: the normal turns with the rotation (normalized in the fragment stage).
    o.normal = v.m0 * v.normal.x + v.m1 * v.normal.y + v.m2 * v.normal.z;
    o.albedo = v.albedo * v.tint;
    return o;
}

// The depth pass from the sun, into cascade fwd.w.
@vertex
fn vs_shadow(v: VertexIn) -> @builtin(position) vec4<f32> {
    return rp.light_proj[u32(rp.fwd.w)] * vec4<f32>(world(v), 1.0);
}

fn visibility(p: vec3<f32>, n: vec3<f32>) -> f32 {
    if (rp.shade.y != 1.0) {
        return 1.0;
    }
    // The first cascade whose slice holds the point's view depth.
    let d = dot(p, rp.fwd.xyz);
    var k = 0u;
    for (var i = 0u; i + 1u < CASCADES; i++) {
        if (d > rp.splits[i]) {
            k = i + 1u;
        }
    }
    let c = rp.light_proj[k] * vec4<f32>(p + n * rp.offsets[k], 1.0);
    let uv = vec2<f32>(c.x * 0.5 + 0.5, 0.5 - c.y * 0.5);
    if (any(uv < vec2<f32>(0.0)) || any(uv > vec2<f32>(1.0))) {
        return 1.0;
    }
    return textureSampleCompareLevel(shadow_map, shadow_sampler, uv, k, c.z - rp.shade.z);
}

@fragment
fn fs_main(f: VertexOut) -> @location(0) vec4<f32> {
    var n = normalize(f.normal);
    // Two-sided: the side facing the eye (at the origin).
    if (dot(n, f.pos) > 0.0) {
        n = -n;
    }
    let lit = max(0.0, dot(n, rp.sun.xyz));
    var v = 1.0;
    if (lit > 0.0) {
        v = visibility(f.pos, n);
    }
    let c = f.albedo * (rp.sun.w * lit * v + rp.shade.x);
    return vec4<f32>(c, 1.0);
}
