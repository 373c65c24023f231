//! Loading and validating triangle meshes. Coordinates stay in f64 until the grid conversion
//! (`grid.rs`): a mesh 500 m wide at 447 km from the origin must voxelize as precisely as one at
//! the origin, and f32 parsing alone already moves vertices by a quarter metre there.

use crate::error::Result;
use anyhow::Context as _;
use std::path::Path;

/// Albedo used where the OBJ names no material (DESIGN "Load and validate").
pub const DEFAULT_ALBEDO: [f32; 3] = [0.8, 0.8, 0.8];

#[derive(Clone, Debug, Default)]
/// A triangle mesh in f64 (DESIGN step 1).
pub struct Mesh {
    /// Where it came from, for error messages.
    pub name: String,
    /// Vertex positions.
    pub positions: Vec<[f64; 3]>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
    /// One albedo per triangle, from the MTL `Kd`.
    pub face_albedo: Vec<[f32; 3]>,
    /// What the loader read but the renderers ignore (texture maps, transparency), one line
    /// each, for the caller to show.
    pub warnings: Vec<String>,
}

impl Mesh {
    /// A mesh from positions and triangles, default albedo.
    pub fn from_triangles(name: &str, positions: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Self {
        let face_albedo = vec![DEFAULT_ALBEDO; triangles.len()];
        Self {
            name: name.to_string(),
            positions,
            triangles,
            face_albedo,
            warnings: Vec::new(),
        }
    }

    /// Loads an OBJ: polygons triangulated, all objects and groups merged into one mesh.
    pub fn load_obj(path: &Path) -> Result<Self> {
        let name = path.display().to_string();
        let bytes = std::fs::read(path).with_context(|| format!("cannot read {name}"))?;
        Self::parse_obj(&name, &bytes, path.parent())
    }

    /// Parses OBJ text; `dir` is where MTL files are looked up (none: materials are ignored).
    pub fn parse_obj(name: &str, bytes: &[u8], dir: Option<&Path>) -> Result<Self> {
        let text = std::str::from_utf8(bytes)
            .map_err(|e| anyhow::anyhow!("{name}: not an OBJ text file ({e})"))?;
        if text.bytes().any(|b| b == 0) {
            crate::bail_input!("{name}: not an OBJ text file (contains NUL bytes)");
        }
        let opts = tobj::LoadOptions {
            triangulate: true,
            single_index: false,
            ignore_points: true,
            ignore_lines: true,
        };
        let mut reader = std::io::BufReader::new(text.as_bytes());
        let dir = dir.map(Path::to_path_buf);
        // An MTL outside the OBJ's folder is refused (tobj's callback can only fail, so the
        // reason waits here).
        let refused = std::cell::RefCell::new(None::<String>);
        let loaded = tobj::load_obj_buf(&mut reader, &opts, |mtl| match &dir {
            Some(d) => {
                let rel = mtl.to_string_lossy();
                match crate::texture::asset_file::resolve_inside(name, d, &rel, "mtllib") {
                    Ok(Some(file)) => tobj::load_mtl(file),
                    Ok(None) => Err(tobj::LoadError::OpenFileFailed),
                    Err(e) => {
                        *refused.borrow_mut() = Some(e.to_string());
                        Err(tobj::LoadError::OpenFileFailed)
                    }
                }
            }
            None => Err(tobj::LoadError::OpenFileFailed),
        });
        if let Some(e) = refused.into_inner() {
            crate::bail_input!("{e}");
        }
        let (models, materials) = match loaded {
            Ok(x) => x,
            Err(e) => crate::bail_input!("{name}: {}", describe_obj_error(text, e)),
        };
        let materials = materials.unwrap_or_default();
        let mut used = vec![false; materials.len()];
        for model in &models {
            if let Some(u) = model.mesh.material_id.and_then(|i| used.get_mut(i)) {
                *u = true;
            }
        }
        let mut mesh = Mesh {
            name: name.to_string(),
            ..Default::default()
        };
        // Each material's map_Kd, decoded once for all the objects that use it.
        let mut maps: Vec<Option<crate::texture::albedo_map::AlbedoMap>> =
            materials.iter().map(|_| None).collect();
        for model in &models {
            let m = &model.mesh;
            let base = mesh.positions.len() as u64;
            let nverts = m.positions.len() / 3;
            for p in m.positions.chunks_exact(3) {
                mesh.positions.push([p[0], p[1], p[2]]);
            }
            let mat = m.material_id.and_then(|i| materials.get(i));
            let albedo = mat
                .and_then(|mat| mat.diffuse)
                .map(|d| [d[0] as f32, d[1] as f32, d[2] as f32])
                .unwrap_or(DEFAULT_ALBEDO);
            // map_Kd: each face takes the map's mean over its UVs (OBJ's v runs up the image).
            if let (Some(i), Some(d)) = (m.material_id, &dir) {
                if let Some(f) = materials.get(i).and_then(|x| x.diffuse_texture.as_ref()) {
                    if maps[i].is_none() && !m.texcoord_indices.is_empty() {
                        let what = format!("{name}: map_Kd \"{f}\"");
                        let bytes = crate::texture::asset_file::read_inside(name, d, f, "map_Kd")?;
                        maps[i] = Some(crate::texture::albedo_map::AlbedoMap::decode(
                            &what, &bytes,
                        )?);
                    }
                }
            }
            let map = m
                .material_id
                .and_then(|i| maps.get(i))
                .and_then(Option::as_ref)
                .filter(|_| !m.texcoord_indices.is_empty());
            let uv_of = |k: usize| -> [f32; 2] {
                let t = m.texcoord_indices[k] as usize;
                match m.texcoords.get(2 * t..2 * t + 2) {
                    Some(c) => [c[0] as f32, 1.0 - c[1] as f32],
                    None => [f32::NAN; 2],
                }
            };
            for (f, t) in m.indices.chunks_exact(3).enumerate() {
                if let Some(&bad) = t.iter().find(|&&i| i as usize >= nverts) {
                    crate::bail_input!(
                        "{name}: face {} of object '{}' uses vertex index {} but only {} exist",
                        f + 1,
                        model.name,
                        bad as u64 + 1,
                        nverts
                    );
                }
                let tri = [t[0] as u64 + base, t[1] as u64 + base, t[2] as u64 + base];
                if tri.iter().any(|&i| i > u32::MAX as u64) {
                    crate::bail_input!("{name}: more than 2^32 vertices");
                }
                mesh.triangles.push(tri.map(|i| i as u32));
                let mut a = albedo;
                if let Some(map) = map {
                    if let Some(c) = map.triangle_mean([0, 1, 2].map(|k| uv_of(3 * f + k))) {
                        a = [0, 1, 2].map(|k| a[k] * c[k]);
                    }
                }
                mesh.face_albedo.push(a);
            }
        }
        if let Some(i) = mesh
            .positions
            .iter()
            .position(|p| p.iter().any(|c| !c.is_finite()))
        {
            let line = nonfinite_vertex_line(text)
                .map(|(v, l)| format!("vertex {v} (line {l})"))
                .unwrap_or_else(|| format!("vertex {}", i + 1));
            crate::bail_input!("{name}: {line} has a non-finite coordinate");
        }
        if mesh.triangles.is_empty() {
            crate::bail_input!("{name}: the mesh has no triangles");
        }
        for (m, _) in materials.iter().zip(&used).filter(|(_, u)| **u) {
            let mut ignored = Vec::new();
            if m.diffuse_texture.is_some()
                && !models.iter().any(|x| !x.mesh.texcoord_indices.is_empty())
            {
                ignored.push("map_Kd (the faces have no vt)".to_string());
            } else if m.diffuse_texture.is_some() {
                ignored.push("map_Kd's variation inside a face (each takes its mean)".to_string());
            }
            for (key, map) in [
                ("map_d", &m.dissolve_texture),
                ("bump/norm", &m.normal_texture),
            ] {
                if let Some(f) = map {
                    ignored.push(format!("{key} {f}"));
                }
            }
            if m.dissolve.is_some_and(|d| d < 1.0) {
                ignored.push("d < 1 (transparency)".to_string());
            }
            if !ignored.is_empty() {
                mesh.warnings.push(format!(
                    "{name}: material '{}': {} ignored (the albedo is Kd × map_Kd's alpha-weighted \
                     mean over each face)",
                    m.name,
                    ignored.join(", ")
                ));
            }
        }
        Ok(mesh)
    }

    /// Finite coordinates and indices in range; errors name the vertex or face.
    pub fn validate(&self) -> Result<()> {
        for (i, p) in self.positions.iter().enumerate() {
            if p.iter().any(|c| !c.is_finite()) {
                crate::bail_input!(
                    "{}: vertex {} has a non-finite coordinate",
                    self.name,
                    i + 1
                );
            }
        }
        for (f, t) in self.triangles.iter().enumerate() {
            if let Some(&bad) = t.iter().find(|&&i| i as usize >= self.positions.len()) {
                crate::bail_input!(
                    "{}: face {} uses vertex {} but only {} exist",
                    self.name,
                    f + 1,
                    bad as u64 + 1,
                    self.positions.len()
                );
            }
        }
        if self.face_albedo.len() != self.triangles.len() {
            crate::bail_input!(
                "{}: {} albedos for {} faces",
                self.name,
                self.face_albedo.len(),
                self.triangles.len()
            );
        }
        Ok(())
    }

    /// Bounding box of the vertices that faces use.
    pub fn bbox(&self) -> Option<([f64; 3], [f64; 3])> {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for t in &self.triangles {
            for &i in t {
                let p = self.positions[i as usize];
                for a in 0..3 {
                    lo[a] = lo[a].min(p[a]);
                    hi[a] = hi[a].max(p[a]);
                }
            }
        }
        (!self.triangles.is_empty()).then_some((lo, hi))
    }

    /// True when every face has the same albedo, so the pyramid need not carry it.
    pub fn uniform_albedo(&self) -> bool {
        self.face_albedo.windows(2).all(|w| w[0] == w[1])
    }
}

/// tobj's errors name no line; find the first line that breaks the rule it complains about.
fn describe_obj_error(text: &str, e: tobj::LoadError) -> String {
    use tobj::LoadError as E;
    let mut nverts: i64 = 0;
    for (l, line) in text.lines().enumerate() {
        let mut w = line.split_whitespace();
        match w.next() {
            Some("v") => {
                nverts += 1;
                let ok = w
                    .clone()
                    .take(3)
                    .filter(|s| s.parse::<f64>().is_ok())
                    .count()
                    == 3;
                if !ok && matches!(e, E::PositionParseError) {
                    return format!("line {}: bad vertex '{}'", l + 1, line.trim());
                }
            }
            Some("f") if matches!(e, E::FaceParseError | E::FaceVertexOutOfBounds) => {
                let parts: Vec<&str> = w.collect();
                for p in &parts {
                    let idx = p.split('/').next().unwrap_or("");
                    match idx.parse::<i64>() {
                        Ok(i) if i != 0 && (i > 0 && i <= nverts || i < 0 && -i <= nverts) => {}
                        Ok(i) => {
                            return format!(
                                "line {}: face uses vertex index {i} but only {nverts} vertices precede it",
                                l + 1
                            )
                        }
                        Err(_) => return format!("line {}: bad face '{}'", l + 1, line.trim()),
                    }
                }
                if parts.len() < 3 && matches!(e, E::FaceParseError) {
                    return format!("line {}: a face needs at least 3 vertices", l + 1);
                }
            }
            _ => {}
        }
    }
    format!("not a valid OBJ file ({e})")
}

/// (1-based vertex number, 1-based line) of the first `v` line with a non-finite coordinate.
fn nonfinite_vertex_line(text: &str) -> Option<(usize, usize)> {
    let mut v = 0;
    for (l, line) in text.lines().enumerate() {
        let mut w = line.split_whitespace();
        if w.next() == Some("v") {
            v += 1;
            if w.take(3)
                .any(|s| s.parse::<f64>().map_or(true, |x| !x.is_finite()))
            {
                return Some((v, l + 1));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygons_are_triangulated_and_objects_merged() {
        let obj = b"o a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\no b\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf 5 6 7\n";
        let m = Mesh::parse_obj("t", obj, None).unwrap();
        assert_eq!(m.triangles.len(), 3);
        assert_eq!(m.positions.len(), 7);
        assert!(m.face_albedo.iter().all(|a| *a == DEFAULT_ALBEDO));
    }

    #[test]
    fn coordinates_parse_in_f64() {
        let obj = b"v 2678219.123456 1243079.654321 396.5\nv 2678220 1243079 396\nv 2678219 1243080 397\nf 1 2 3\n";
        let m = Mesh::parse_obj("t", obj, None).unwrap();
        assert_eq!(m.positions[0][0], 2678219.123456);
    }

    #[test]
    fn errors_name_the_line() {
        let e = Mesh::parse_obj(
            "m.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 nan\nf 1 2 4\n",
            None,
        );
        let e = format!("{:#}", e.unwrap_err());
        assert!(e.contains("m.obj") && e.contains("line 4"), "{e}");
        let e = Mesh::parse_obj("m.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", None);
        let e = format!("{:#}", e.unwrap_err());
        assert!(e.contains("line 4") && e.contains("index 7"), "{e}");
    }
}
