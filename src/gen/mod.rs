//! Procedural test assets: the arcade (a building interior), the bamboo (whole or its leaves), a clump of random leaves, the grove of
//! bamboo instances, gratings, a stand of thin culms and their seeded random numbers.

pub mod arcade;
pub mod bamboo;
pub mod clump;
pub mod grating;
pub mod grove;
pub mod rng;
pub mod stand;

/// The length of the union of intervals [a, b] (empty ones ignored): the exact coverage of
/// strips and culms seen along their common axis.
pub fn union_length(mut iv: Vec<[f64; 2]>) -> f64 {
    iv.retain(|[a, b]| b > a);
    iv.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let (mut covered, mut end) = (0.0, f64::NEG_INFINITY);
    for [a, b] in iv {
        if b > end {
            covered += b - a.max(end);
            end = b;
        }
    }
    covered
}

/// A triangle mesh as OBJ text after a `# header` line, with fixed formatting (six decimals)
/// so a generated asset is the same bytes on every machine.
pub fn obj_text(header: &str, m: &crate::texture::mesh::Mesh) -> String {
    use std::fmt::Write as _;
    let mut s = format!("# {header}\n");
    for v in &m.positions {
        let _ = writeln!(s, "v {:.6} {:.6} {:.6}", v[0], v[1], v[2]);
    }
    for t in &m.triangles {
        let _ = writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    s
}
