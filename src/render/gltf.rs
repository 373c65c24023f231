//! glTF 2.0 scenes (`.gltf` with external or data-URI buffers, `.glb`): each mesh a node uses
//! becomes one 3D texture, and the node hierarchy is flattened into instances of them, so a mesh
//! that several nodes place is built once and marched through each placement.
//!
//! Read: triangles (indexed or not, u8/u16/u32 indices; strips and fans are split into
//! triangles), POSITION, COLOR_0, TEXCOORD_n and the material's baseColorFactor and
//! baseColorTexture (PNG or JPEG, sRGB, the sampler's wrap modes, KHR_texture_transform), which
//! give each triangle its albedo: the factor times the mean of its vertices' colours times the
//! map's alpha-weighted mean over the triangle (`texture::albedo_map`). Within one triangle the
//! albedo does not vary yet, and alpha does not yet cut coverage.
//!
//! Placements are TRS or matrix nodes whose scale is uniform; a non-uniform scale, a shear or a
//! mirroring is refused in one line, since an instance is a rotation, one scale and a
//! translation. Everything else a file uses that changes the image (alpha modes, a map's
//! variation inside a triangle, one-sided materials, emission, NORMAL, extensions) is named in
//! one warning each; nothing is dropped silently.
//!
//! Buffers and images are read only from inside the asset's folder (`texture::asset_file`): a
//! URI that is absolute, names a scheme or climbs out with `..` is refused before anything is
//! opened.

use crate::error::{Error, Result};
use crate::render::scene::Instance;
use crate::texture::albedo_map::{AlbedoMap, Wrap};
use crate::texture::mesh::Mesh;
use glam::DMat4;
use std::path::Path;

/// Deepest node hierarchy followed (a degenerate chain stops here with one line).
pub const MAX_NODE_DEPTH: usize = 256;

/// A loaded glTF scene: one mesh per glTF mesh that a node places, the placements, and what
/// the loader ignored (for the caller to print).
#[derive(Debug)]
pub struct GltfScene {
    /// The meshes, in the order instances name them (`Instance::texture`).
    pub meshes: Vec<Mesh>,
    /// One per node with a mesh, in the order the scene's node trees are walked.
    pub instances: Vec<Instance>,
    /// One line per feature the file uses that the renderer ignores.
    pub warnings: Vec<String>,
}

impl GltfScene {
    /// Every placement's triangles in one mesh, in the glTF's world coordinates: what a scene
    /// file's `mesh = "tree.glb"` builds as one texture.
    pub fn merged(&self, name: &str) -> Mesh {
        let mut out = Mesh {
            name: name.to_string(),
            ..Default::default()
        };
        for i in &self.instances {
            let m = &self.meshes[i.texture as usize];
            let base = out.positions.len() as u32;
            out.positions.extend(
                m.positions
                    .iter()
                    .map(|&p| i.to_world(glam::DVec3::from(p)).to_array()),
            );
            out.triangles
                .extend(m.triangles.iter().map(|t| t.map(|v| v + base)));
            out.face_albedo.extend_from_slice(&m.face_albedo);
        }
        out
    }
}

/// Whether `path` names a glTF file (`.gltf` or `.glb`).
pub fn is_gltf(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"))
}

/// Loads a `.gltf` or `.glb` file.
pub fn load(path: &Path) -> Result<GltfScene> {
    let name = path.display().to_string();
    let bytes =
        std::fs::read(path).map_err(|e| Error::Input(format!("{name}: cannot read ({e})")))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    parse(&name, &bytes, dir)
}

/// Parses glTF JSON or a GLB container; external buffers are read from `dir`.
///
/// The `gltf` crate indexes some arrays without bounds checks while it validates and reads (an
/// accessor index past the accessors panics there), so a malformed file must not reach the
/// caller as a panic: the parse runs under `catch_unwind`, with the panic's report silenced on
/// this thread only, and such a file is one error like any other.
pub fn parse(name: &str, bytes: &[u8], dir: &Path) -> Result<GltfScene> {
    quiet_panics::install();
    quiet_panics::QUIET.with(|q| q.set(true));
    let r = std::panic::catch_unwind(|| parse_unguarded(name, bytes, dir));
    quiet_panics::QUIET.with(|q| q.set(false));
    r.unwrap_or_else(|p| {
        let why = p
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| p.downcast_ref::<&str>().copied())
            .unwrap_or("inconsistent indices");
        let at = quiet_panics::WHERE.with(|w| w.take());
        // A panic outside the glTF crates is this module's bug: the message says where.
        let ours = if at.contains("gltf-json") || at.contains("/gltf-") {
            String::new()
        } else {
            format!("; hitex's glTF reader failed at {at}")
        };
        Err(Error::Input(format!(
            "{name}: not a valid glTF 2.0 file ({}{ours})",
            crate::error::one_line(why)
        )))
    })
}

/// A panic hook that stays silent while this thread parses a glTF file and otherwise defers
/// to the hook it replaced.
mod quiet_panics {
    use std::cell::Cell;
    use std::sync::Once;

    thread_local! {
        pub static QUIET: Cell<bool> = const { Cell::new(false) };
        /// Where the last silenced panic happened (file:line).
        pub static WHERE: Cell<String> = const { Cell::new(String::new()) };
    }
    static INSTALL: Once = Once::new();

    pub fn install() {
        INSTALL.call_once(|| {
            let previous = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                if QUIET.with(Cell::get) {
                    let at = info
                        .location()
                        .map_or(String::new(), |l| format!("{}:{}", l.file(), l.line()));
                    WHERE.with(|w| w.set(at));
                } else {
                    previous(info);
                }
            }));
        });
    }
}

fn parse_unguarded(name: &str, bytes: &[u8], dir: &Path) -> Result<GltfScene> {
    let g = gltf::Gltf::from_slice(bytes)
        .map_err(|e| Error::Input(format!("{name}: not a valid glTF 2.0 file ({e})")))?;
    let doc = &g.document;
    let mut buffers = Vec::new();
    for b in doc.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => g.blob.clone().ok_or_else(|| {
                Error::Input(format!(
                    "{name}: buffer {} is the GLB binary chunk, which the file lacks",
                    b.index()
                ))
            })?,
            gltf::buffer::Source::Uri(uri) => read_uri(name, dir, uri, "buffer")?,
        };
        if data.len() < b.length() {
            return Err(Error::Input(format!(
                "{name}: buffer {} holds {} bytes, but the file says {}",
                b.index(),
                data.len(),
                b.length()
            )));
        }
        buffers.push(data);
    }
    let mut warnings = Vec::new();
    warn_ignored(name, doc, &mut warnings);
    let maps = read_maps(name, doc, dir, &buffers)?;

    let scene = doc.default_scene().or_else(|| doc.scenes().next());
    let roots: Vec<gltf::Node> = match &scene {
        Some(s) => s.nodes().collect(),
        None => {
            // No scene: every node no other node names as a child is a root.
            let mut child = vec![false; doc.nodes().len()];
            for n in doc.nodes() {
                for c in n.children() {
                    child[c.index()] = true;
                }
            }
            doc.nodes().filter(|n| !child[n.index()]).collect()
        }
    };
    let mut texture_of = vec![None::<u32>; doc.meshes().len()];
    let mut meshes = Vec::new();
    let mut instances = Vec::new();
    let mut stack: Vec<(gltf::Node, DMat4, usize)> = roots
        .into_iter()
        .rev()
        .map(|n| (n, DMat4::IDENTITY, 0))
        .collect();
    // glTF's nodes form a forest: a node reached twice (a cycle, or two parents) would make
    // the walk exponential, so it is refused.
    let mut seen = vec![false; doc.nodes().len()];
    while let Some((node, parent, depth)) = stack.pop() {
        if depth >= MAX_NODE_DEPTH {
            return Err(Error::Input(format!(
                "{name}: node {} lies more than {MAX_NODE_DEPTH} levels deep",
                node.index()
            )));
        }
        if std::mem::replace(&mut seen[node.index()], true) {
            return Err(Error::Input(format!(
                "{name}: node {} is reached twice (the node hierarchy must be a forest: no \
                 cycles, one parent each)",
                node.index()
            )));
        }
        let local = DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(f64::from)));
        let world = parent * local;
        if let Some(m) = node.mesh() {
            let t = match texture_of[m.index()] {
                Some(t) => t,
                None => {
                    let t = meshes.len() as u32;
                    meshes.push(read_mesh(name, &m, &buffers, &maps)?);
                    texture_of[m.index()] = Some(t);
                    t
                }
            };
            let placed = Instance::from_matrix(&world.to_cols_array(), t)
                .map_err(|e| Error::Input(format!("{name}: node {}: {e}", node.index())))?;
            instances.push(placed);
        }
        for c in node.children().collect::<Vec<_>>().into_iter().rev() {
            stack.push((c, world, depth + 1));
        }
    }
    if instances.is_empty() {
        return Err(Error::Input(format!(
            "{name}: no node of the scene places a mesh"
        )));
    }
    Ok(GltfScene {
        meshes,
        instances,
        warnings,
    })
}

/// One glTF mesh, all its triangle primitives merged, each triangle's albedo from its material.
fn read_mesh(
    name: &str,
    m: &gltf::Mesh,
    buffers: &[Vec<u8>],
    maps: &[Option<Map>],
) -> Result<Mesh> {
    let label = match m.name() {
        Some(n) => format!("{name}: mesh \"{n}\""),
        None => format!("{name}: mesh {}", m.index()),
    };
    let mut mesh = Mesh {
        name: label.clone(),
        ..Default::default()
    };
    for (pi, p) in m.primitives().enumerate() {
        let what = format!("{label}, primitive {pi}");
        use gltf::mesh::Mode;
        let mode = p.mode();
        if !matches!(
            mode,
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            return Err(Error::Input(format!(
                "{what}: {mode:?} are not supported (triangles only)"
            )));
        }
        // Every element an accessor claims must fit in the file's bytes: a sparse accessor
        // without a buffer view would otherwise make `count` zeros out of nothing.
        let bytes: usize = buffers.iter().map(Vec::len).sum();
        let accessors = p
            .attributes()
            .map(|(_, a)| a)
            .chain(p.indices())
            .collect::<Vec<_>>();
        if let Some(a) = accessors
            .iter()
            .find(|a| a.count().saturating_mul(a.size().max(1)) > bytes)
        {
            return Err(Error::Input(format!(
                "{what}: accessor {} claims {} elements, more than the file's {bytes} bytes hold",
                a.index(),
                a.count()
            )));
        }
        let r = p.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
        let positions: Vec<[f32; 3]> = r
            .read_positions()
            .ok_or_else(|| Error::Input(format!("{what}: no POSITION data")))?
            .collect();
        let n = positions.len();
        let order: Vec<u32> = match r.read_indices() {
            Some(ix) => ix.into_u32().collect(),
            None => (0..n as u32).collect(),
        };
        if let Some(&bad) = order.iter().find(|&&i| i as usize >= n) {
            return Err(Error::Input(format!(
                "{what}: index {bad} names a vertex past its {n}"
            )));
        }
        let colors: Option<Vec<[f32; 3]>> = r.read_colors(0).map(|c| c.into_rgb_f32().collect());
        if colors.as_ref().is_some_and(|c| c.len() != n) {
            return Err(Error::Input(format!(
                "{what}: COLOR_0 has {} entries for {n} vertices",
                colors.as_ref().map_or(0, Vec::len)
            )));
        }
        let pbr = p.material().pbr_metallic_roughness();
        let factor = pbr.base_color_factor();
        // The base colour map and the UVs (transformed) that address it.
        let mut mapped: Option<(&Map, Vec<[f32; 2]>)> = None;
        if let Some(info) = pbr.base_color_texture() {
            let map = maps[info.texture().index()]
                .as_ref()
                .expect("every base colour map is read");
            let tt = info.texture_transform();
            let set = tt
                .as_ref()
                .and_then(|t| t.tex_coord())
                .unwrap_or(info.tex_coord());
            let uv: Vec<[f32; 2]> = r
                .read_tex_coords(set)
                .ok_or_else(|| {
                    Error::Input(format!(
                        "{what}: its baseColorTexture reads TEXCOORD_{set}, which it lacks"
                    ))
                })?
                .into_f32()
                .collect();
            if uv.len() != n {
                return Err(Error::Input(format!(
                    "{what}: TEXCOORD_{set} has {} entries for {n} vertices",
                    uv.len()
                )));
            }
            let uv = match tt {
                Some(t) => {
                    let ([ox, oy], [sx, sy], r) = (t.offset(), t.scale(), t.rotation());
                    let (c, s) = (r.cos(), r.sin());
                    uv.iter()
                        .map(|&[u, v]| {
                            [c * sx * u + s * sy * v + ox, -s * sx * u + c * sy * v + oy]
                        })
                        .collect()
                }
                None => uv,
            };
            mapped = Some((map, uv));
        }
        let base = mesh.positions.len() as u32;
        mesh.positions
            .extend(positions.iter().map(|v| v.map(f64::from)));
        let tris: Vec<[u32; 3]> = match mode {
            Mode::Triangles => order.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
            // Strip: every other triangle swaps two corners to keep the winding.
            Mode::TriangleStrip => (2..order.len())
                .map(|i| {
                    if i % 2 == 0 {
                        [order[i - 2], order[i - 1], order[i]]
                    } else {
                        [order[i - 1], order[i - 2], order[i]]
                    }
                })
                .collect(),
            _ => (2..order.len())
                .map(|i| [order[0], order[i - 1], order[i]])
                .collect(),
        };
        for t in tris {
            let mut albedo = [factor[0], factor[1], factor[2]];
            if let Some((map, uv)) = &mapped {
                let m = map
                    .map
                    .triangle_mean(t.map(|v| uv[v as usize]))
                    .unwrap_or(map.mean);
                for k in 0..3 {
                    albedo[k] *= m[k];
                }
            }
            if let Some(c) = &colors {
                for (k, a) in albedo.iter_mut().enumerate() {
                    *a *= t.iter().map(|&v| c[v as usize][k]).sum::<f32>() / 3.0;
                }
            }
            mesh.triangles.push(t.map(|v| v + base));
            mesh.face_albedo.push(albedo.map(|a| a.clamp(0.0, 1.0)));
        }
    }
    mesh.validate()?;
    if mesh.bbox().is_none() {
        return Err(Error::Input(format!("{label}: the mesh has no triangles")));
    }
    Ok(mesh)
}

/// A base colour map and its alpha-weighted mean (the colour of a triangle whose points are
/// all transparent).
struct Map {
    map: AlbedoMap,
    mean: [f32; 3],
}

/// Every texture a material's baseColorTexture names, decoded (None: no material uses it).
fn read_maps(
    name: &str,
    doc: &gltf::Document,
    dir: &Path,
    buffers: &[Vec<u8>],
) -> Result<Vec<Option<Map>>> {
    let mut maps: Vec<Option<Map>> = (0..doc.textures().len()).map(|_| None).collect();
    for m in doc.materials() {
        let Some(info) = m.pbr_metallic_roughness().base_color_texture() else {
            continue;
        };
        let tex = info.texture();
        if maps[tex.index()].is_some() {
            continue;
        }
        let img = tex.source();
        let what = format!("{name}: image {}", img.index());
        let bytes = match img.source() {
            gltf::image::Source::View { view, .. } => buffers
                .get(view.buffer().index())
                .and_then(|b| b.get(view.offset()..view.offset().checked_add(view.length())?))
                .ok_or_else(|| {
                    Error::Input(format!("{what}: its buffer view lies outside the buffer"))
                })?
                .to_vec(),
            gltf::image::Source::Uri { uri, .. } => read_uri(name, dir, uri, "image")?,
        };
        let mut map = AlbedoMap::decode(&what, &bytes)?;
        let wrap = |w: gltf::texture::WrappingMode| match w {
            gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
            gltf::texture::WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
            gltf::texture::WrappingMode::ClampToEdge => Wrap::ClampToEdge,
        };
        let sampler = tex.sampler();
        map.wrap = [wrap(sampler.wrap_s()), wrap(sampler.wrap_t())];
        let mean = map.mean().unwrap_or([1.0; 3]);
        maps[tex.index()] = Some(Map { map, mean });
    }
    Ok(maps)
}

/// One warning per feature in use that the renderer does not show.
fn warn_ignored(name: &str, doc: &gltf::Document, out: &mut Vec<String>) {
    for e in doc
        .extensions_used()
        .filter(|e| *e != "KHR_texture_transform")
    {
        out.push(format!("{name}: extension {e} is ignored"));
    }
    let mut one_sided = false;
    for m in doc.materials() {
        let label = match m.name() {
            Some(n) => format!("material \"{n}\""),
            None => format!("material {}", m.index().map_or(0, |i| i)),
        };
        let pbr = m.pbr_metallic_roughness();
        let mut ignored = Vec::new();
        if pbr.base_color_texture().is_some() {
            ignored.push("baseColorTexture's variation inside a triangle (each takes its mean)");
        }
        if m.alpha_mode() != gltf::material::AlphaMode::Opaque {
            ignored.push(match m.alpha_mode() {
                gltf::material::AlphaMode::Mask => "alphaMode MASK",
                _ => "alphaMode BLEND",
            });
        }
        if pbr.base_color_factor()[3] < 1.0 {
            ignored.push("baseColorFactor's alpha");
        }
        if pbr.metallic_roughness_texture().is_some()
            || pbr.metallic_factor() != 1.0
            || pbr.roughness_factor() != 1.0
        {
            ignored.push("metallic-roughness");
        }
        if m.emissive_factor() != [0.0; 3] || m.emissive_texture().is_some() {
            ignored.push("emission");
        }
        if m.normal_texture().is_some() {
            ignored.push("normalTexture");
        }
        if m.occlusion_texture().is_some() {
            ignored.push("occlusionTexture");
        }
        if !ignored.is_empty() {
            out.push(format!(
                "{name}: {label}: {} ignored (the albedo is baseColorFactor × COLOR_0 × the \
                 map's alpha-weighted mean over each triangle)",
                ignored.join(", ")
            ));
        }
        one_sided |= !m.double_sided();
    }
    if one_sided {
        out.push(format!(
            "{name}: one-sided materials render two-sided (the shading model is two-sided)"
        ));
    }
    let prims = || {
        doc.meshes()
            .flat_map(|m| m.primitives().collect::<Vec<_>>())
    };
    let normals = prims()
        .filter(|p| p.get(&gltf::Semantic::Normals).is_some())
        .count();
    let morphs = prims().filter(|p| p.morph_targets().len() > 0).count();
    for (what, n) in [
        ("animations", doc.animations().len()),
        ("skins", doc.skins().len()),
        ("cameras", doc.cameras().len()),
        ("primitives' morph targets", morphs),
        (
            "primitives' NORMAL (the renderers shade by face normals, two-sided)",
            normals,
        ),
    ] {
        if n > 0 {
            out.push(format!("{name}: {n} {what} ignored"));
        }
    }
}

/// The bytes a URI names: a base64 data URI, or a file inside `dir`.
fn read_uri(name: &str, dir: &Path, uri: &str, what: &str) -> Result<Vec<u8>> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let Some((_, data)) = rest.split_once(";base64,") else {
            return Err(Error::Input(format!(
                "{name}: a {what}'s data URI is not base64"
            )));
        };
        return base64_decode(data).ok_or_else(|| {
            Error::Input(format!("{name}: a {what}'s data URI holds invalid base64"))
        });
    }
    let rel = percent_decode(uri)
        .ok_or_else(|| Error::Input(format!("{name}: {what} URI \"{uri}\" is malformed")))?;
    crate::texture::asset_file::read_inside(name, dir, &rel, what)
}

/// `%XX` escapes decoded (URIs in glTF are URI references); None on a bad escape or non-UTF-8.
fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// Standard base64 (padding optional, no whitespace); None on any other character.
pub fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let val = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    };
    let s = s.trim_end_matches('=').as_bytes();
    if s.len() % 4 == 1 {
        return None;
    }
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    for chunk in s.chunks(4) {
        let mut acc = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            acc |= val(c)? << (18 - 6 * i);
        }
        let bytes = acc.to_be_bytes();
        out.extend_from_slice(&bytes[1..chunk.len()]);
    }
    Some(out)
}

/// Standard base64 with padding (the tests' and generators' data URIs).
pub fn base64_encode(b: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(b.len().div_ceil(3) * 4);
    for c in b.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for i in 0..4 {
            if i <= c.len() {
                out.push(A[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trips() {
        for n in 0..40usize {
            let b: Vec<u8> = (0..n).map(|i| (i * 37 + 11) as u8).collect();
            assert_eq!(base64_decode(&base64_encode(&b)).unwrap(), b);
        }
        assert_eq!(base64_decode("aGk=").unwrap(), b"hi");
        assert!(base64_decode("a$==").is_none());
        assert!(base64_decode("a").is_none());
    }

    /// A one-primitive glTF of `pos` drawn as `mode`, unindexed.
    fn doc(pos: &[[f32; 3]], mode: u32) -> String {
        let bin: Vec<u8> = bytemuck::cast_slice(pos).to_vec();
        serde_json::json!({
            "asset": { "version": "2.0" },
            "scenes": [{ "nodes": [0] }],
            "nodes": [{ "mesh": 0 }],
            "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 }, "mode": mode }] }],
            "buffers": [{ "byteLength": bin.len(),
                "uri": format!("data:application/octet-stream;base64,{}", base64_encode(&bin)) }],
            "bufferViews": [{ "buffer": 0, "byteLength": bin.len() }],
            "accessors": [{ "bufferView": 0, "componentType": 5126, "count": pos.len(),
                "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0] }]
        })
        .to_string()
    }

    #[test]
    fn strips_and_fans_become_triangles_of_one_winding() {
        let quad = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
        ];
        let fan = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let dir = std::env::temp_dir();
        for (mode, pos, want) in [
            (5, &quad, vec![[0, 1, 2], [2, 1, 3]]),
            (6, &fan, vec![[0, 1, 2], [0, 2, 3]]),
            (4, &fan, vec![[0, 1, 2]]),
        ] {
            let g = parse("t.gltf", doc(pos, mode).as_bytes(), &dir).unwrap();
            let m = &g.meshes[0];
            assert_eq!(m.triangles, want, "mode {mode}");
            // Every triangle faces +z: the strip's odd triangles keep the winding.
            for t in &m.triangles {
                let p = t.map(|v| glam::DVec3::from(m.positions[v as usize]));
                assert!(
                    (p[1] - p[0]).cross(p[2] - p[0]).z > 0.0,
                    "mode {mode}: {t:?}"
                );
            }
        }
    }

    #[test]
    fn uris_outside_the_folder_are_refused() {
        let d = std::env::temp_dir();
        for uri in [
            "../x.bin",
            "/etc/passwd",
            "a/../../x",
            "file:///etc/passwd",
            "C:\\x",
            "%2e%2e/x",
        ] {
            let e = read_uri("t.gltf", &d, uri, "buffer")
                .unwrap_err()
                .to_string();
            assert!(e.contains("leaves the asset's folder"), "{uri}: {e}");
        }
    }
}
