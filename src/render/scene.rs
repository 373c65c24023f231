//! Scenes of instances (DESIGN step 11): a TOML file names 3D textures (a mesh or a `.htex` each)
//! and places instances of them (translation, rotation, uniform scale, albedo tint). Every
//! renderer takes the same placement: the cone march enters each instance's pyramid through its
//! transform, the raster draws the mesh instanced, the reference traces a BVH over instances.
//!
//! ```toml
//! [[texture]]
//! name = "bamboo"
//! mesh = "bamboo.obj"        # or a .gltf / .glb (its placed meshes merged in its world), or
//!                            # htex = "bamboo.htex"; paths are relative to this file
//! resolution = 256           # voxels along the longest side (default: from the camera)
//!
//! [[instance]]
//! texture = "bamboo"
//! translate = [1.0, 0.0, 2.0]
//! rotate = [0.0, 30.0, 0.0]  # degrees about x, then y, then z (R = Rz·Ry·Rx)
//! scale = 1.1                # uniform
//! tint = [1.0, 0.9, 0.8]     # multiplies the albedo, each in [0, 1]
//! # or, instead of translate / rotate / scale, a 4×4 column-major matrix as glTF writes it
//! # (rotation, one scale and translation only):
//! # matrix = [1,0,0,0, 0,1,0,0, 0,0,1,0, 1,0,2,1]
//! ```

use crate::error::{Error, Result};
use glam::{DMat3, DVec3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// One placement of a texture: world = scale · rotation · local + translation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Instance {
    /// Which texture (index into the scene's textures).
    pub texture: u32,
    /// Rotation, local to world.
    pub rotation: DMat3,
    /// Uniform scale.
    pub scale: f64,
    /// Translation.
    pub translation: DVec3,
    /// Multiplies the texture's albedo.
    pub tint: [f32; 3],
}

impl Instance {
    /// The texture as it is: what a plain mesh or `.htex` is rendered as.
    pub fn identity(texture: u32) -> Self {
        Self {
            texture,
            rotation: DMat3::IDENTITY,
            scale: 1.0,
            translation: DVec3::ZERO,
            tint: [1.0; 3],
        }
    }

    /// The placement a 4×4 affine matrix (column-major, as glTF and a scene file's `matrix`
    /// write it) describes: its rotation, its one scale and its translation. A matrix that scales
    /// unevenly, shears, mirrors or is not affine has no such placement: the message says which.
    pub fn from_matrix(m: &[f64; 16], texture: u32) -> std::result::Result<Self, String> {
        let m = glam::DMat4::from_cols_array(m);
        let a = DMat3::from_mat4(m);
        let s = [a.x_axis.length(), a.y_axis.length(), a.z_axis.length()];
        let (lo, hi) = (s[0].min(s[1]).min(s[2]), s[0].max(s[1]).max(s[2]));
        if !m.is_finite() || !m.row(3).abs_diff_eq(glam::DVec4::W, 1e-9) || lo <= 1e-12 {
            return Err("the matrix is not an invertible affine placement".into());
        }
        if hi - lo > 1e-5 * hi {
            return Err(format!(
                "non-uniform scale ({:.6}, {:.6}, {:.6}) is not supported (an instance has one \
                 scale)",
                s[0], s[1], s[2]
            ));
        }
        let r = a * (1.0 / hi);
        if !(r.transpose() * r).abs_diff_eq(DMat3::IDENTITY, 1e-5) {
            return Err("the matrix shears, which an instance cannot place".into());
        }
        if r.determinant() < 0.0 {
            return Err("the matrix mirrors, which an instance cannot place".into());
        }
        Ok(Self {
            texture,
            rotation: r,
            scale: hi,
            translation: m.w_axis.truncate(),
            tint: [1.0; 3],
        })
    }

    /// A point in the texture's own coordinates, in the world.
    pub fn to_world(&self, p: DVec3) -> DVec3 {
        self.rotation * p * self.scale + self.translation
    }

    /// The inverse of `to_world`: a world point in the texture's own coordinates.
    pub fn to_local(&self, p: DVec3) -> DVec3 {
        self.rotation.transpose() * (p - self.translation) / self.scale
    }

    /// The world box around the transformed local box [lo, hi].
    pub fn world_box(&self, lo: DVec3, hi: DVec3) -> (DVec3, DVec3) {
        let mut a = DVec3::splat(f64::INFINITY);
        let mut b = DVec3::splat(f64::NEG_INFINITY);
        for c in 0..8 {
            let p = DVec3::new(
                if c & 1 != 0 { hi.x } else { lo.x },
                if c & 2 != 0 { hi.y } else { lo.y },
                if c & 4 != 0 { hi.z } else { lo.z },
            );
            let w = self.to_world(p);
            a = a.min(w);
            b = b.max(w);
        }
        (a, b)
    }
}

#[derive(Clone, Debug, PartialEq)]
/// Where a scene file's texture comes from.
pub enum Source {
    /// An OBJ mesh, built when the scene is rendered.
    Mesh(PathBuf),
    /// A saved pyramid.
    Htex(PathBuf),
}

#[derive(Clone, Debug, PartialEq)]
/// One `[[texture]]` of a scene file.
pub struct TextureSpec {
    /// The name instances use.
    pub name: String,
    /// The file it comes from (resolved against the scene file's folder).
    pub source: Source,
    /// None: chosen from the camera (`--resolution auto`), 256 where there is none.
    pub resolution: Option<u32>,
}

/// A parsed scene file: paths resolved against its folder, instances checked.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneFile {
    /// The textures, in file order.
    pub textures: Vec<TextureSpec>,
    /// The instances, in file order.
    pub instances: Vec<Instance>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileToml {
    #[serde(default)]
    texture: Vec<toml::Spanned<TextureToml>>,
    #[serde(default)]
    instance: Vec<toml::Spanned<InstanceToml>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TextureToml {
    name: String,
    mesh: Option<String>,
    htex: Option<String>,
    resolution: Option<u32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InstanceToml {
    texture: String,
    translate: Option<[f64; 3]>,
    rotate: Option<[f64; 3]>,
    scale: Option<f64>,
    matrix: Option<[f64; 16]>,
    tint: Option<[f64; 3]>,
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// R = Rz·Ry·Rx from degrees; exactly the identity for zeros.
pub fn rotation_from_degrees(r: [f64; 3]) -> DMat3 {
    let [x, y, z] = r.map(f64::to_radians);
    DMat3::from_rotation_z(z) * DMat3::from_rotation_y(y) * DMat3::from_rotation_x(x)
}

impl SceneFile {
    /// Reads and parses a scene file; errors name the file and line.
    pub fn load(path: &Path) -> Result<Self> {
        let name = path.display().to_string();
        let bytes =
            std::fs::read(path).map_err(|e| anyhow::anyhow!("{name}: cannot read it ({e})"))?;
        let text = String::from_utf8(bytes)
            .map_err(|_| anyhow::anyhow!("{name}: not a text file (invalid UTF-8)"))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Self::parse(&name, &text, dir)
    }

    /// Parses scene text; `dir` is what relative paths are resolved against. Every error is one
    /// line naming `name` and the line of the file.
    pub fn parse(name: &str, text: &str, dir: &Path) -> Result<Self> {
        let file: FileToml = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start));
            let msg = crate::error::one_line(e.message());
            match line {
                Some(l) => anyhow::anyhow!("{name}:{l}: {msg}"),
                None => anyhow::anyhow!("{name}: {msg}"),
            }
        })?;
        let mut textures: Vec<TextureSpec> = Vec::new();
        for t in &file.texture {
            let line = line_of(text, t.span().start);
            let t = t.get_ref();
            let at =
                |msg: String| Error::Input(format!("{name}:{line}: texture \"{}\": {msg}", t.name));
            if t.name.is_empty() {
                crate::bail_input!("{name}:{line}: a texture needs a non-empty name");
            }
            if textures.iter().any(|x| x.name == t.name) {
                return Err(at("named twice".into()));
            }
            let source = match (&t.mesh, &t.htex) {
                (Some(m), None) => Source::Mesh(dir.join(m)),
                (None, Some(h)) => Source::Htex(dir.join(h)),
                _ => return Err(at("give exactly one of mesh = \"…\" or htex = \"…\"".into())),
            };
            let resolution = t.resolution;
            if let Some(n) = resolution {
                crate::texture::grid::check_resolution(n).map_err(|e| at(e.to_string()))?;
            }
            textures.push(TextureSpec {
                name: t.name.clone(),
                source,
                resolution,
            });
        }
        let mut instances = Vec::new();
        for (i, s) in file.instance.iter().enumerate() {
            // The line is counted only for an error: counting it for every instance walked the
            // file once per instance (a grove of 65,536 took minutes).
            let start = s.span().start;
            let s = s.get_ref();
            let at = |msg: String| {
                let line = line_of(text, start);
                Error::Input(format!("{name}:{line}: instance {i}: {msg}"))
            };
            let texture = textures
                .iter()
                .position(|t| t.name == s.texture)
                .ok_or_else(|| at(format!("no texture named \"{}\"", s.texture)))?;
            let translate = s.translate.unwrap_or([0.0; 3]);
            let rotate = s.rotate.unwrap_or([0.0; 3]);
            let scale = s.scale.unwrap_or(1.0);
            let tint = s.tint.unwrap_or([1.0; 3]);
            if !translate.iter().chain(&rotate).all(|v| v.is_finite()) {
                return Err(at("translate and rotate must be finite".into()));
            }
            if !(scale.is_finite() && scale > 0.0) {
                return Err(at(format!("scale {scale} must be finite and > 0")));
            }
            if !tint.iter().all(|c| (0.0..=1.0).contains(c)) {
                return Err(at(format!("tint {tint:?} must lie in [0, 1]")));
            }
            let placed = match s.matrix {
                Some(_) if s.translate.is_some() || s.rotate.is_some() || s.scale.is_some() => {
                    return Err(at(
                        "give either matrix or translate / rotate / scale, not both".into(),
                    ));
                }
                Some(m) => Instance::from_matrix(&m, texture as u32).map_err(&at)?,
                None => Instance {
                    texture: texture as u32,
                    rotation: rotation_from_degrees(rotate),
                    scale,
                    translation: DVec3::from(translate),
                    tint: [1.0; 3],
                },
            };
            instances.push(Instance {
                tint: tint.map(|c| c as f32),
                ..placed
            });
        }
        if instances.is_empty() {
            crate::bail_input!("{name}: no [[instance]]: the scene would be empty");
        }
        Ok(Self {
            textures,
            instances,
        })
    }
}

/// A scene file's text placing `instances` of `textures` — (name, the file's path as written,
/// relative to the scene file; `.htex` or a mesh) — each instance by its matrix (exact in f64), so
/// `SceneFile::parse` reads back the same placements.
pub fn scene_file_text(textures: &[(String, String)], instances: &[Instance]) -> String {
    let mut doc = toml::Table::new();
    let tex: Vec<toml::Value> = textures
        .iter()
        .map(|(name, file)| {
            let mut t = toml::Table::new();
            t.insert("name".into(), name.clone().into());
            let key = if file.to_ascii_lowercase().ends_with(".htex") {
                "htex"
            } else {
                "mesh"
            };
            t.insert(key.into(), file.clone().into());
            t.into()
        })
        .collect();
    let inst: Vec<toml::Value> = instances
        .iter()
        .map(|i| {
            let mut t = toml::Table::new();
            t.insert(
                "texture".into(),
                textures[i.texture as usize].0.clone().into(),
            );
            let a = i.rotation * i.scale;
            let m = glam::DMat4::from_cols(
                a.x_axis.extend(0.0),
                a.y_axis.extend(0.0),
                a.z_axis.extend(0.0),
                i.translation.extend(1.0),
            );
            let nums: Vec<toml::Value> = m.to_cols_array().iter().map(|&v| v.into()).collect();
            t.insert("matrix".into(), nums.into());
            if i.tint != [1.0; 3] {
                let tint: Vec<toml::Value> = i.tint.iter().map(|&c| (c as f64).into()).collect();
                t.insert("tint".into(), tint.into());
            }
            t.into()
        })
        .collect();
    doc.insert("texture".into(), tex.into());
    doc.insert("instance".into(), inst.into());
    toml::to_string(&doc).expect("a table of strings and numbers serializes")
}

/// `--resolution auto` for a texture placed by `instances`: the voxel that matches the pixel
/// footprint at the nearest point of any instance (in the texture's own units: the footprint
/// over the instance's scale), capped at `max`. Returns (resolution, world distance to that
/// point). Instances whose box is farther than the best so far are not searched.
pub fn auto_resolution(
    mesh: &crate::texture::mesh::Mesh,
    instances: &[&Instance],
    cam: &crate::render::camera::Camera,
    max: u32,
) -> (u32, f64) {
    let Some((lo, hi)) = mesh.bbox() else {
        return (8, f64::INFINITY);
    };
    let (lo, hi) = (DVec3::from(lo), DVec3::from(hi));
    let longest = (hi - lo).max_element();
    // The finest need over the instances: longest / (distance · pixel angle / scale).
    let (mut best_need, mut best_d) = (0.0f64, f64::INFINITY);
    for i in instances {
        let eye = i.to_local(cam.eye);
        let box_d = (eye.clamp(lo, hi) - eye).length() * i.scale;
        let bound = longest * i.scale / (box_d * cam.pixel_angle());
        if bound <= best_need {
            continue;
        }
        let d = mesh
            .triangles
            .iter()
            .flatten()
            .map(|&v| (DVec3::from(mesh.positions[v as usize]) - eye).length_squared())
            .fold(f64::INFINITY, f64::min)
            .sqrt()
            * i.scale;
        let need = longest * i.scale / (d * cam.pixel_angle());
        if need > best_need {
            best_need = need;
            best_d = d;
        }
    }
    let n = if best_need.is_finite() {
        best_need.ceil()
    } else {
        f64::INFINITY
    };
    (n.clamp(8.0, max as f64) as u32, best_d)
}

/// The world box around every instance, given each texture's own box.
pub fn world_box(
    instances: &[Instance],
    local_box: impl Fn(u32) -> (DVec3, DVec3),
) -> (DVec3, DVec3) {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for i in instances {
        let (a, b) = local_box(i.texture);
        let (a, b) = i.world_box(a, b);
        lo = lo.min(a);
        hi = hi.max(b);
    }
    (lo, hi)
}

/// Is this path a scene file (by extension)?
pub fn is_scene_file(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<SceneFile> {
        SceneFile::parse("s.toml", text, Path::new("/d"))
    }

    const OK: &str = "[[texture]]\nname = \"a\"\nmesh = \"a.obj\"\n\n[[instance]]\ntexture = \"a\"\nrotate = [0, 90, 0]\nscale = 2\n";

    #[test]
    fn parses_and_resolves_paths() {
        let s = parse(OK).unwrap();
        assert_eq!(
            s.textures[0].source,
            Source::Mesh(PathBuf::from("/d/a.obj"))
        );
        assert_eq!(s.textures[0].resolution, None);
        let i = s.instances[0];
        let p = i.to_world(DVec3::X);
        assert!((p - DVec3::new(0.0, 0.0, -2.0)).length() < 1e-12, "{p}");
        assert_eq!(rotation_from_degrees([0.0; 3]), DMat3::IDENTITY);
    }

    #[test]
    fn matrices_place_instances_and_refuse_what_an_instance_cannot_be() {
        // Scene files and glTF share one reading: rotation, one scale, translation.
        let m = [
            0.0, 0.0, -2.0, 0.0, 0.0, 2.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 1.0,
        ];
        let i = Instance::from_matrix(&m, 4).unwrap();
        assert_eq!((i.texture, i.scale), (4, 2.0));
        assert_eq!(i.translation, DVec3::new(1.0, 2.0, 3.0));
        let p = i.to_world(DVec3::X);
        assert!((p - DVec3::new(1.0, 2.0, 1.0)).length() < 1e-12, "{p}");
        let id = [
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ];
        let with = |k: usize, v: f64| {
            let mut m = id;
            m[k] = v;
            Instance::from_matrix(&m, 0).unwrap_err()
        };
        assert!(with(0, 2.0).contains("non-uniform scale"));
        assert!(with(10, -1.0).contains("mirrors"));
        // Unit columns that are not orthogonal: a shear.
        let mut sh = id;
        (sh[4], sh[5]) = (0.6, 0.8);
        assert!(Instance::from_matrix(&sh, 0)
            .unwrap_err()
            .contains("shears"));
        assert!(with(3, 0.5).contains("not an invertible affine"));
        assert!(with(0, f64::NAN).contains("not an invertible affine"));
        let mirror = [
            -1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ];
        assert!(Instance::from_matrix(&mirror, 0)
            .unwrap_err()
            .contains("mirrors"));
        // In a scene file: exact, and exclusive with translate / rotate / scale.
        let text = OK.replace(
            "rotate = [0, 90, 0]\nscale = 2\n",
            "matrix = [0, 0, -2, 0, 0, 2, 0, 0, 2, 0, 0, 0, 1, 2, 3, 1]\n",
        );
        assert_eq!(
            parse(&text).unwrap().instances[0],
            Instance { texture: 0, ..i }
        );
        let both = OK.replace(
            "scale = 2\n",
            "matrix = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]\n",
        );
        let e = parse(&both).unwrap_err().to_string();
        assert!(e.contains("either matrix or translate"), "{e}");
        let sheared = OK.replace(
            "rotate = [0, 90, 0]\nscale = 2\n",
            "matrix = [1, 0, 0, 0, 0.6, 0.8, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]\n",
        );
        let e = parse(&sheared).unwrap_err().to_string();
        assert!(e.contains("instance 0") && e.contains("shears"), "{e}");
    }

    #[test]
    fn errors_name_the_line() {
        let cases = [
            (
                OK.replace("texture = \"a\"", "texture = \"b\""),
                ":5:",
                "no texture named",
            ),
            (OK.replace("scale = 2", "scale = -1"), ":5:", "scale"),
            (
                OK.replace("scale = 2", "scale = 2\ntint = [2, 0, 0]"),
                ":5:",
                "tint",
            ),
            (OK.replace("scale = 2", "sclae = 2"), ":8:", "unknown field"),
            (
                OK.replace("rotate = [0, 90, 0]", "rotate = [0, 90]"),
                ":7:",
                "",
            ),
            (OK.replace("mesh = \"a.obj\"", ""), ":1:", "exactly one of"),
            (
                OK.replace("name = \"a\"\n", "name = \"a\"\nresolution = 0\n"),
                ":1:",
                "resolution",
            ),
            (
                "[[texture]]\nname = \"a\"\nmesh = \"a.obj\"\n".to_string(),
                "",
                "no [[instance]]",
            ),
            ("[[instance]\n".to_string(), ":1:", ""),
        ];
        for (text, line, what) in cases {
            let e = parse(&text).unwrap_err().to_string();
            assert!(e.starts_with(&format!("s.toml{line}")), "{e}");
            assert!(e.contains(what), "{e}");
            assert!(!e.contains('\n'), "{e}");
        }
    }

    #[test]
    fn grove_parses_and_counts() {
        use crate::gen::grove::grove;
        let (text, obj, _) = grove(37, 3, "g");
        let s = parse(&text).unwrap();
        assert_eq!(s.instances.len(), 38);
        assert_eq!(s.textures.len(), 2);
        assert!(s.instances[1..].iter().all(|i| i.texture == 0));
        let m = crate::texture::mesh::Mesh::parse_obj("ground", obj.as_bytes(), None).unwrap();
        assert!(m.triangles.len() > 100);
        assert_eq!(grove(37, 3, "g").0, text, "deterministic");
        assert_ne!(grove(37, 4, "g").0, text, "the seed matters");
    }
}
