//! Shader checks that need no device: naga parses and validates every stage, every file in
//! shaders/ belongs to a stage, and the structs shared with Rust have the same layout.

use hitex::gpu::shaders::{validate, STAGES};

#[test]
fn naga_validates_every_stage() {
    for (stage, _, _) in STAGES {
        validate(stage).unwrap_or_else(|e| panic!("shader stage {stage}:\n{e}"));
    }
}

#[test]
fn every_shader_file_is_compiled() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    for (sub, names) in [("", false), ("shared", true)] {
        for entry in std::fs::read_dir(dir.join(sub)).unwrap() {
            let entry = entry.unwrap();
            if entry.file_type().unwrap().is_dir() {
                assert_eq!(
                    entry.file_name(),
                    "shared",
                    "shaders/ holds stages and shared/"
                );
                continue;
            }
            let name = entry.file_name().into_string().unwrap();
            let stem = name.trim_end_matches(".wgsl");
            let known = if names {
                hitex::gpu::shaders::INCLUDES.contains(&stem)
            } else {
                STAGES.iter().any(|(s, _, _)| *s == stem)
            };
            assert!(
                known,
                "shaders/{sub}/{name} is not part of any stage in src/gpu/shaders.rs"
            );
        }
    }
}

/// (member offsets, size) of struct `name` in the composed `stage`.
fn wgsl_layout(stage: &str, name: &str) -> (Vec<(String, u32)>, u32) {
    let module = validate(stage).unwrap();
    for (_, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                let m = members
                    .iter()
                    .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                    .collect();
                return (m, *span);
            }
        }
    }
    panic!("struct {name} not found in stage {stage}");
}

#[test]
fn grid_vertex_layout_matches() {
    use hitex::texture::grid::GridVertex;
    let (m, size) = wgsl_layout("voxelize", "GridVertex");
    assert_eq!(size as usize, std::mem::size_of::<GridVertex>());
    assert_eq!(
        m,
        vec![
            (
                "cell".to_string(),
                std::mem::offset_of!(GridVertex, cell) as u32
            ),
            (
                "frac".to_string(),
                std::mem::offset_of!(GridVertex, frac) as u32
            ),
        ]
    );
}

#[test]
fn voxelize_params_layout_matches() {
    use hitex::build::voxelize::VoxelizeParams;
    let (m, size) = wgsl_layout("voxelize", "VoxelizeParams");
    assert_eq!(size as usize, std::mem::size_of::<VoxelizeParams>());
    assert_eq!(
        m,
        vec![
            (
                "dims".to_string(),
                std::mem::offset_of!(VoxelizeParams, dims) as u32
            ),
            (
                "brick_dims".to_string(),
                std::mem::offset_of!(VoxelizeParams, brick_dims) as u32
            ),
            (
                "hits".to_string(),
                std::mem::offset_of!(VoxelizeParams, hits) as u32
            ),
        ]
    );
}

/// The constants Rust and WGSL share are written once, in Rust: the prelude defines them and no
/// shader file writes its own copy; naga sees the values the Rust code uses.
#[test]
fn shared_constants_are_defined_once() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut files: Vec<std::path::PathBuf> = Vec::new();
    for sub in ["", "shared"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "wgsl") {
                files.push(p);
            }
        }
    }
    let consts = hitex::gpu::shaders::shared_constants();
    assert!(consts.len() >= 20);
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for (name, _) in &consts {
            assert!(
                !text.contains(&format!("const {name}:")),
                "{} defines {name}, which the prelude generates",
                f.display()
            );
        }
    }
    // The values naga sees in a composed stage are the Rust ones.
    let module = validate("cone_march").unwrap();
    let value = |name: &str| -> naga::Literal {
        let (_, c) = module
            .constants
            .iter()
            .find(|(_, c)| c.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("{name} not in cone_march"));
        match module.global_expressions[c.init] {
            naga::Expression::Literal(l) => l,
            ref e => panic!("{name}: {e:?}"),
        }
    };
    use hitex::model::march as m;
    assert_eq!(value("MAX_STEPS"), naga::Literal::U32(m::MAX_STEPS));
    assert_eq!(value("T_MIN"), naga::Literal::F32(m::T_MIN));
    assert_eq!(value("BEAM_HALF"), naga::Literal::F32(m::BEAM_HALF));
    assert_eq!(value("ACTIVE"), naga::Literal::U32(m::ACTIVE));
    assert_eq!(value("SHEET_SLAB"), naga::Literal::F32(m::SHEET_SLAB));
    assert_eq!(value("SHEET_SPREAD"), naga::Literal::U32(m::SHEET_SPREAD));
    assert_eq!(
        value("BRICK_WORDS"),
        naga::Literal::U32(hitex::texture::grid::BRICK_WORDS)
    );
    assert_eq!(
        value("EMPTY"),
        naga::Literal::U32(hitex::texture::brick_pool::EMPTY)
    );
}

/// Size of struct `name` in `stage`, for the uniform blocks shared with Rust.
fn wgsl_size(stage: &str, name: &str) -> usize {
    wgsl_layout(stage, name).1 as usize
}

#[test]
fn uniform_blocks_match_their_rust_twins() {
    use std::mem::size_of;
    assert_eq!(
        wgsl_size("pool", "PoolParams"),
        size_of::<hitex::build::pool::PoolParams>()
    );
    assert_eq!(
        wgsl_size("payload", "PayloadParams"),
        size_of::<hitex::build::payload::PayloadParams>()
    );
    assert_eq!(
        wgsl_size("reduce", "ReduceParams"),
        size_of::<hitex::build::reduce::ReduceParams>()
    );
    assert_eq!(
        wgsl_size("cone_march", "LevelInfo"),
        size_of::<hitex::render::march_layout::LevelInfo>()
    );
    assert_eq!(
        wgsl_size("cone_march", "RenderParams"),
        size_of::<hitex::render::march_layout::RenderParams>()
    );
    use hitex::render::march_layout as c;
    use std::mem::offset_of;
    let fields = |name: &str| -> Vec<(String, usize)> {
        wgsl_layout("cone_march", name)
            .0
            .into_iter()
            .map(|(n, o)| (n, o as usize))
            .collect()
    };
    let want = |v: &[(&str, usize)]| -> Vec<(String, usize)> {
        v.iter().map(|(n, o)| (n.to_string(), *o)).collect()
    };
    assert_eq!(
        fields("RenderParams"),
        want(&[
            ("eye", offset_of!(c::RenderParams, eye)),
            ("right", offset_of!(c::RenderParams, right)),
            ("up", offset_of!(c::RenderParams, up)),
            ("fwd", offset_of!(c::RenderParams, fwd)),
            ("sun", offset_of!(c::RenderParams, sun)),
            ("albedo", offset_of!(c::RenderParams, albedo)),
            ("size", offset_of!(c::RenderParams, size)),
            ("flags", offset_of!(c::RenderParams, flags)),
            ("top_lo", offset_of!(c::RenderParams, top_lo)),
            ("top_cell", offset_of!(c::RenderParams, top_cell)),
            ("top_dims", offset_of!(c::RenderParams, top_dims)),
            ("textures", offset_of!(c::RenderParams, textures)),
        ])
    );
    assert_eq!(
        wgsl_size("cone_march", "TextureInfo"),
        size_of::<c::TextureInfo>()
    );
    assert_eq!(
        fields("TextureInfo"),
        want(&[
            ("info", offset_of!(c::TextureInfo, info)),
            ("albedo", offset_of!(c::TextureInfo, albedo)),
            ("levels", offset_of!(c::TextureInfo, levels)),
        ])
    );
    assert_eq!(
        wgsl_size("cone_march", "Instance"),
        size_of::<c::InstanceGpu>()
    );
    assert_eq!(
        fields("Instance"),
        want(&[
            ("rot0", offset_of!(c::InstanceGpu, rot0)),
            ("rot1", offset_of!(c::InstanceGpu, rot1)),
            ("rot2", offset_of!(c::InstanceGpu, rot2)),
            ("eye", offset_of!(c::InstanceGpu, eye)),
            ("tint", offset_of!(c::InstanceGpu, tint)),
        ])
    );
    // The arrays take their lengths from the prelude; the uniform block fits what the device
    // is asked for.
    assert!(
        std::mem::size_of::<c::RenderParams>() as u64 <= hitex::gpu::context::UNIFORM_BYTES_NEEDED
    );
    assert_eq!(hitex::model::march::MAX_LEVELS, 16);
    assert_eq!(
        hitex::model::march::MAX_TEXTURES,
        16,
        "array<TextureInfo, 16> in cone_march.wgsl"
    );
}

#[test]
fn raster_params_match_the_shader() {
    assert_eq!(
        wgsl_size("raster", "RasterParams"),
        size_of::<hitex::render::raster::RasterParams>()
    );
    let (m, _) = wgsl_layout("raster", "RasterParams");
    let got: Vec<(&str, usize)> = m.iter().map(|(n, o)| (n.as_str(), *o as usize)).collect();
    use hitex::render::raster::RasterParams as P;
    use std::mem::offset_of;
    assert_eq!(
        got,
        [
            ("view_proj", offset_of!(P, view_proj)),
            ("light_proj", offset_of!(P, light_proj)),
            ("splits", offset_of!(P, splits)),
            ("offsets", offset_of!(P, offsets)),
            ("fwd", offset_of!(P, fwd)),
            ("sun", offset_of!(P, sun)),
            ("shade", offset_of!(P, shade)),
        ]
    );
}

/// Every bind-group layout the Rust side declares is the one naga reflects from the shader:
/// group 0, bindings 0..n in order, uniform / read-only / read-write storage as declared, and
/// every entry point the pipelines compile exists.
#[test]
fn bind_group_layouts_match_naga_reflection() {
    use hitex::gpu::context::Bind;
    let check = |stage: &str, binds: &[Bind], entries: &[&str]| {
        let module = validate(stage).unwrap();
        let mut got: Vec<(u32, Bind)> = module
            .global_variables
            .iter()
            .filter_map(|(_, g)| {
                let b = g.binding.as_ref()?;
                assert_eq!(b.group, 0, "{stage}: {:?} not in group 0", g.name);
                let kind = match g.space {
                    naga::AddressSpace::Uniform => Bind::Uniform,
                    naga::AddressSpace::Storage { access } => {
                        if access.contains(naga::StorageAccess::STORE) {
                            Bind::ReadWrite
                        } else {
                            Bind::Read
                        }
                    }
                    ref s => panic!("{stage}: {:?} in {s:?}", g.name),
                };
                Some((b.binding, kind))
            })
            .collect();
        got.sort_by_key(|(b, _)| *b);
        let want: Vec<(u32, Bind)> = binds
            .iter()
            .enumerate()
            .map(|(i, b)| (i as u32, *b))
            .collect();
        assert_eq!(got, want, "{stage}: bindings differ from the Rust layout");
        for e in entries {
            assert!(
                module.entry_points.iter().any(|p| p.name == *e),
                "{stage}: no entry point {e}"
            );
        }
    };
    for (stage, binds, entries) in hitex::build::pipelines::LAYOUTS {
        check(stage, binds, entries);
    }
    for (stage, binds, entries) in [
        hitex::build::pool::RANKS_LAYOUT,
        hitex::build::scan::SCAN_LAYOUT,
    ] {
        check(stage, binds, entries);
    }
    check(
        "cone_march",
        hitex::render::cone_march::MARCH_BINDS,
        &["vs_main", "fs_main"],
    );
}

/// The paged stages compiled for several pages: naga validates them, their bindings are the
/// Rust layout plus each paged array's further pages, and `pages::PAGED_STAGES` (what bounds the
/// page count on a device) counts the storage buffers each binds besides its paged arrays.
#[test]
fn paged_stages_match_their_layouts() {
    use hitex::gpu::context::{layout_entries, Bind};
    use hitex::gpu::shaders::source_paged;
    type Paged<'a> = (&'a str, &'a [Bind], &'a [(u32, Bind)]);
    let stages: [Paged; 3] = [
        (
            "payload",
            hitex::build::pipelines::LAYOUTS[2].1,
            hitex::build::pipelines::PAYLOAD_PAGED,
        ),
        (
            "reduce",
            hitex::build::pipelines::LAYOUTS[3].1,
            hitex::build::pipelines::REDUCE_PAGED,
        ),
        (
            "cone_march",
            hitex::render::cone_march::MARCH_BINDS,
            hitex::render::cone_march::MARCH_PAGED,
        ),
    ];
    for ((stage, binds, paged), (name, fixed, n)) in
        stages.iter().zip(hitex::gpu::pages::PAGED_STAGES)
    {
        assert_eq!(*stage, name);
        let storage = binds.iter().filter(|b| **b != Bind::Uniform).count() as u32;
        assert_eq!(
            (fixed, n),
            (storage - paged.len() as u32, paged.len() as u32),
            "{stage}"
        );
        for pages in [1, 3, hitex::gpu::pages::MAX_PAGES] {
            let src = source_paged(stage, pages, 12);
            let module = naga::front::wgsl::parse_str(&src)
                .unwrap_or_else(|e| panic!("{stage} ×{pages}: {}", e.emit_to_string(&src)));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::all(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("{stage} ×{pages}: {e:?}"));
            let mut got: Vec<u32> = module
                .global_variables
                .iter()
                .filter_map(|(_, g)| g.binding.as_ref().map(|b| b.binding))
                .collect();
            got.sort();
            let mut want: Vec<u32> = layout_entries(binds, paged, pages)
                .iter()
                .map(|e| e.0)
                .collect();
            want.sort();
            assert_eq!(got, want, "{stage} ×{pages}: bindings");
        }
    }
}
