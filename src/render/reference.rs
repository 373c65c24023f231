//! The ground-truth renderer (`--method reference`): a CPU ray tracer on the original triangles,
//! S×S stratified samples per pixel (cell centres of an S×S sub-grid), box filter, the DESIGN
//! shading model exactly (two-sided face normals), exact shadow rays. A median-split BVH in f64
//! keeps it usable on 10⁵ triangles; rayon spreads the rows over the cores.

use crate::render::camera::Camera;
use crate::render::scene::Instance;
use crate::texture::mesh::Mesh;
use glam::DVec3;
use rayon::prelude::*;

/// Light and samples: the same shading inputs the other renderers take.
#[derive(Clone, Copy, Debug)]
pub struct Shading {
    /// Unit vector toward the sun.
    pub light: crate::render::light::Light,
    /// Samples per pixel edge (S×S per pixel).
    pub samples: u32,
}

struct Node {
    lo: DVec3,
    hi: DVec3,
    /// Leaf: first triangle and count in `order`; inner: children.
    start: u32,
    count: u32,
    left: u32,
    right: u32,
}

/// A bounding-volume hierarchy over one mesh's triangles.
pub struct Bvh<'a> {
    mesh: &'a Mesh,
    tris: Vec<[DVec3; 3]>,
    order: Vec<u32>,
    nodes: Vec<Node>,
}

const LEAF: usize = 4;

/// A median-split BVH over `order` (items `bounds` and `centre` describe): nodes into `nodes`,
/// leaves of at most `leaf` items; returns the node's index. Both BVHs (triangles, instances)
/// are built by it.
fn build_nodes(
    nodes: &mut Vec<Node>,
    order: &mut [u32],
    start: usize,
    leaf: usize,
    bounds: &dyn Fn(u32) -> (DVec3, DVec3),
    centre: &dyn Fn(u32, usize) -> f64,
) -> u32 {
    let end = start + order.len();
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for &i in order.iter() {
        let (a, b) = bounds(i);
        lo = lo.min(a);
        hi = hi.max(b);
    }
    let id = nodes.len() as u32;
    nodes.push(Node {
        lo,
        hi,
        start: start as u32,
        count: (end - start) as u32,
        left: 0,
        right: 0,
    });
    if end - start <= leaf {
        return id;
    }
    let axis = (hi - lo).max_position();
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |a, b| centre(*a, axis).total_cmp(&centre(*b, axis)));
    let (l, r) = order.split_at_mut(mid);
    let left = build_nodes(nodes, l, start, leaf, bounds, centre);
    let right = build_nodes(nodes, r, start + mid, leaf, bounds, centre);
    let n = &mut nodes[id as usize];
    n.count = 0;
    n.left = left;
    n.right = right;
    id
}

impl<'a> Bvh<'a> {
    /// Builds the hierarchy by median splits.
    pub fn new(mesh: &'a Mesh) -> Self {
        let tris: Vec<[DVec3; 3]> = mesh
            .triangles
            .iter()
            .map(|t| t.map(|i| DVec3::from(mesh.positions[i as usize])))
            .collect();
        let mut order: Vec<u32> = (0..tris.len() as u32).collect();
        let mut nodes = Vec::new();
        if !order.is_empty() {
            let t = &tris;
            build_nodes(
                &mut nodes,
                &mut order,
                0,
                LEAF,
                &|i| {
                    let v = t[i as usize];
                    (v[0].min(v[1]).min(v[2]), v[0].max(v[1]).max(v[2]))
                },
                &|i, axis| {
                    let v = t[i as usize];
                    (v[0][axis] + v[1][axis] + v[2][axis]) / 3.0
                },
            );
        }
        Self {
            mesh,
            tris,
            order,
            nodes,
        }
    }
    /// Closest hit: (t, triangle) with t in (tmin, tmax).
    pub fn hit(
        &self,
        o: DVec3,
        d: DVec3,
        tmin: f64,
        mut tmax: f64,
        any: bool,
    ) -> Option<(f64, u32)> {
        let mut best = None;
        walk(&self.nodes, o, d, tmin, &mut tmax, |start, count, tmax| {
            for &i in &self.order[start as usize..(start + count) as usize] {
                if let Some(t) = intersect(self.tris[i as usize], o, d) {
                    if t > tmin && t < *tmax {
                        *tmax = t;
                        best = Some((t, i));
                        if any {
                            return true;
                        }
                    }
                }
            }
            false
        });
        best
    }
}

/// Visits the leaves of `nodes` the ray o + t·d may hit within (tmin, tmax): `leaf(start, count,
/// tmax)` tests a leaf's items, may shrink tmax, and returns true to stop.
fn walk(
    nodes: &[Node],
    o: DVec3,
    d: DVec3,
    tmin: f64,
    tmax: &mut f64,
    mut leaf: impl FnMut(u32, u32, &mut f64) -> bool,
) {
    if nodes.is_empty() {
        return;
    }
    let inv = d.recip();
    let mut stack = vec![0u32];
    while let Some(n) = stack.pop() {
        let node = &nodes[n as usize];
        let t0 = (node.lo - o) * inv;
        let t1 = (node.hi - o) * inv;
        let (tn, tf) = (t0.min(t1), t0.max(t1));
        let near = tn.max_element().max(tmin);
        let far = tf.min_element().min(*tmax);
        // NaN (0 · ∞ for rays in a slab's plane) keeps the node: never miss a hit.
        if near > far {
            continue;
        }
        if node.count > 0 {
            if leaf(node.start, node.count, tmax) {
                return;
            }
        } else {
            stack.push(node.left);
            stack.push(node.right);
        }
    }
}

/// Möller–Trumbore, closed triangle, both sides.
fn intersect(t: [DVec3; 3], o: DVec3, d: DVec3) -> Option<f64> {
    let e1 = t[1] - t[0];
    let e2 = t[2] - t[0];
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - t[0];
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    Some(e2.dot(q) * inv)
}

/// A BVH over instances (median split on box centres, one instance a leaf), each leaf entering
/// its mesh's BVH through the inverse transform: the ray's parameter t is the same in both spaces
/// (the direction is scaled, not renormalized), so hits compare across instances.
pub struct SceneBvh<'a> {
    meshes: Vec<Bvh<'a>>,
    instances: &'a [Instance],
    nodes: Vec<Node>,
    order: Vec<u32>,
}

impl<'a> SceneBvh<'a> {
    /// The hierarchy over instance boxes, each entering its mesh's hierarchy.
    pub fn new(meshes: &[&'a Mesh], instances: &'a [Instance]) -> Self {
        let meshes: Vec<Bvh<'a>> = meshes.iter().map(|m| Bvh::new(m)).collect();
        let boxes: Vec<(DVec3, DVec3)> = instances
            .iter()
            .map(|i| {
                let (lo, hi) = meshes[i.texture as usize]
                    .mesh
                    .bbox()
                    .unwrap_or(([0.0; 3], [0.0; 3]));
                i.world_box(DVec3::from(lo), DVec3::from(hi))
            })
            .collect();
        let mut order: Vec<u32> = (0..instances.len() as u32).collect();
        let mut nodes = Vec::new();
        if !order.is_empty() {
            let bx = &boxes;
            build_nodes(
                &mut nodes,
                &mut order,
                0,
                1,
                &|i| bx[i as usize],
                &|i, axis| bx[i as usize].0[axis] + bx[i as usize].1[axis],
            );
        }
        Self {
            meshes,
            instances,
            nodes,
            order,
        }
    }

    /// Closest hit: (t, instance, triangle) with t in (tmin, tmax); `any` stops at the first.
    pub fn hit(
        &self,
        o: DVec3,
        d: DVec3,
        tmin: f64,
        mut tmax: f64,
        any: bool,
    ) -> Option<(f64, u32, u32)> {
        let mut best = None;
        walk(&self.nodes, o, d, tmin, &mut tmax, |start, count, tmax| {
            for &ii in &self.order[start as usize..(start + count) as usize] {
                let i = &self.instances[ii as usize];
                let rt = i.rotation.transpose();
                let ol = rt * (o - i.translation) / i.scale;
                let dl = rt * d / i.scale;
                if let Some((t, tri)) =
                    self.meshes[i.texture as usize].hit(ol, dl, tmin, *tmax, any)
                {
                    *tmax = t;
                    best = Some((t, ii, tri));
                    if any {
                        return true;
                    }
                }
            }
            false
        });
        best
    }
}

/// Renders one mesh as it is: linear premultiplied RGBA (row 0 at the top).
pub fn render(mesh: &Mesh, cam: &Camera, sh: &Shading) -> Vec<[f32; 4]> {
    render_instanced(&[mesh], &[Instance::identity(0)], cam, sh)
}

/// Renders a scene of instances of `meshes`: linear premultiplied RGBA (row 0 at the top).
pub fn render_instanced(
    meshes: &[&Mesh],
    instances: &[Instance],
    cam: &Camera,
    sh: &Shading,
) -> Vec<[f32; 4]> {
    let bvh = SceneBvh::new(meshes, instances);
    let (w, h) = (cam.width, cam.height);
    let s = sh.samples.max(1);
    let scale = bvh
        .nodes
        .first()
        .map_or(1.0, |n| (n.hi - n.lo).length().max(1e-300));
    let eps = 1e-9 * scale;
    (0..w * h)
        .into_par_iter()
        .map(|i| {
            let (px, py) = ((i % w) as f64, (i / w) as f64);
            let mut acc = [0.0f64; 4];
            for sy in 0..s {
                for sx in 0..s {
                    let d = cam.ray_dir(
                        px + (sx as f64 + 0.5) / s as f64,
                        py + (sy as f64 + 0.5) / s as f64,
                    );
                    let Some((t, ii, tri)) = bvh.hit(cam.eye, d, 0.0, f64::INFINITY, false) else {
                        continue;
                    };
                    let inst = &instances[ii as usize];
                    let mb = &bvh.meshes[inst.texture as usize];
                    let v = mb.tris[tri as usize];
                    let mut n = (inst.rotation * (v[1] - v[0]).cross(v[2] - v[0])).normalize();
                    if n.dot(d) > 0.0 {
                        n = -n;
                    }
                    let p = cam.eye + d * t;
                    let lt = &sh.light;
                    let lit = n.dot(lt.sun).max(0.0);
                    let vis = if lt.shadows && lit > 0.0 {
                        let o = p + n * eps;
                        if bvh.hit(o, lt.sun, 0.0, f64::INFINITY, true).is_some() {
                            0.0
                        } else {
                            1.0
                        }
                    } else {
                        1.0
                    };
                    let alb = mb.mesh.face_albedo[tri as usize];
                    let k = lt.irradiance / std::f64::consts::PI * lit * vis + lt.ambient;
                    for c in 0..3 {
                        acc[c] += (alb[c] * inst.tint[c]) as f64 * k;
                    }
                    acc[3] += 1.0;
                }
            }
            let n = (s * s) as f64;
            [
                (acc[0] / n) as f32,
                (acc[1] / n) as f32,
                (acc[2] / n) as f32,
                (acc[3] / n) as f32,
            ]
        })
        .collect()
}
