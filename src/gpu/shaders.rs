//! WGSL sources. WGSL has no includes, so each stage is prefixed with a prelude of the constants
//! Rust and WGSL share (generated from their one Rust definition) and the shared files it uses;
//! the naga test validates exactly these composed sources.

/// The include every stage starts with after the prelude (grid vertex, dispatch index).
pub const COMMON: &str = include_str!("../../shaders/shared/common.wgsl");
const PAIRS: &str = include_str!("../../shaders/shared/pairs.wgsl");
const FORMAT: &str = include_str!("../../shaders/shared/format.wgsl");
const STORE: &str = include_str!("../../shaders/shared/store.wgsl");

/// Shared include files (not stages of their own).
pub const INCLUDES: &[&str] = &["common", "pairs", "format", "store"];

/// (stage name, its includes after `common`, the stage's own file).
pub const STAGES: &[(&str, &[&str], &str)] = &[
    ("scan", &[], include_str!("../../shaders/scan.wgsl")),
    ("pool", &[], include_str!("../../shaders/pool.wgsl")),
    (
        "voxelize",
        &[PAIRS],
        include_str!("../../shaders/voxelize.wgsl"),
    ),
    (
        "payload",
        &[PAIRS, FORMAT, STORE],
        include_str!("../../shaders/payload.wgsl"),
    ),
    (
        "reduce",
        &[FORMAT, STORE],
        include_str!("../../shaders/reduce.wgsl"),
    ),
    (
        "cone_march",
        &[FORMAT],
        include_str!("../../shaders/cone_march.wgsl"),
    ),
    ("raster", &[], include_str!("../../shaders/raster.wgsl")),
    ("ranks", &[], include_str!("../../shaders/ranks.wgsl")),
];

/// Invocations per compute workgroup of every stage but the scan.
pub const WORKGROUP: u32 = 64;
/// Shadow-map cascades of the raster baseline (`src/render/raster.rs`).
pub const CASCADES: usize = 4;
/// Workgroups per dispatch row: wider dispatches wrap into y.
pub const ROW_GROUPS: u32 = 32768;
/// Threads per scan workgroup.
pub const SCAN_THREADS: u32 = 256;
/// Values each thread scans.
pub const PER_THREAD: u32 = 4;
/// Values per workgroup.
pub const BLOCK: u64 = (SCAN_THREADS * PER_THREAD) as u64;

/// The constants Rust and WGSL share, each written once in Rust: (name, WGSL literal).
pub fn shared_constants() -> Vec<(&'static str, String)> {
    use crate::model::march as m;
    use crate::texture::{brick_pool, format, grid};
    let u = |v: u64| format!("{v}u");
    let f = |v: f64| {
        let t = format!("{v:?}");
        if t.contains(['.', 'e']) {
            t
        } else {
            format!("{t}.0")
        }
    };
    let mut c = vec![
        ("BRICK", u(grid::BRICK as u64)),
        ("BRICK_WORDS", u(grid::BRICK_WORDS as u64)),
        ("BRICK_VOXELS", u(grid::BRICK_VOXELS as u64)),
        ("EMPTY", format!("0x{:x}u", brick_pool::EMPTY)),
        ("WORKGROUP", u(WORKGROUP as u64)),
        ("ROW_GROUPS", u(ROW_GROUPS as u64)),
        ("SCAN_THREADS", u(SCAN_THREADS as u64)),
        ("PER_THREAD", u(PER_THREAD as u64)),
        ("BLOCK", u(BLOCK)),
        ("PAYLOAD_WORDS", u(format::PAYLOAD_WORDS as u64)),
        ("SAMPLES", u(format::SAMPLES as u64)),
        ("FIX", f(format::FIX)),
        ("COVERAGE_WORDS", u(format::COVERAGE_WORDS)),
        ("AUTO_LEVEL", format!("0x{:x}u", m::AUTO_LEVEL)),
        ("MAX_STEPS", u(m::MAX_STEPS as u64)),
        ("T_MIN", f(m::T_MIN as f64)),
        ("BEAM_HALF", f(m::BEAM_HALF as f64)),
        ("CROSS_MARGIN", f(m::CROSS_MARGIN as f64)),
        ("SHEET_SLAB", f(m::SHEET_SLAB as f64)),
        ("SLAB_EPS", f(crate::model::slab::SLAB_EPS)),
        ("LAYER_SLAB_FACING", f(m::LAYER_SLAB_FACING as f64)),
        ("MAX_STRETCH", f(m::MAX_STRETCH as f64)),
        ("SHEET_SPREAD", u(m::SHEET_SPREAD as u64)),
        ("ACTIVE", u(m::ACTIVE as u64)),
        ("BURST", u(m::BURST as u64)),
        ("MAX_LEVELS", u(m::MAX_LEVELS as u64)),
        ("MAX_TEXTURES", u(m::MAX_TEXTURES as u64)),
        ("CASCADES", u(CASCADES as u64)),
    ];
    let v4 = |a: [u32; 4]| format!("vec4<u32>({}u, {}u, {}u, {}u)", a[0], a[1], a[2], a[3]);
    const SRC: [&str; 8] = [
        "L0_SRC0", "L0_SRC1", "L0_SRC2", "L0_SRC3", "L0_SRC4", "L0_SRC5", "L0_SRC6", "L0_SRC7",
    ];
    const DST: [&str; 8] = [
        "L0_DST0", "L0_DST1", "L0_DST2", "L0_DST3", "L0_DST4", "L0_DST5", "L0_DST6", "L0_DST7",
    ];
    for (e, (src, dst)) in format::level0_gather().into_iter().enumerate() {
        c.push((SRC[e], v4(src)));
        c.push((DST[e], v4(dst)));
    }
    c
}

/// The prelude every stage starts with: one `const` per shared constant.
pub fn prelude() -> String {
    let mut s = String::from("// Generated from the Rust definitions (src/gpu/shaders.rs).\n");
    for (name, value) in shared_constants() {
        let ty = if value.starts_with("vec4<u32>") {
            "vec4<u32>"
        } else if value.ends_with('u') {
            "u32"
        } else {
            "f32"
        };
        s.push_str(&format!("const {name}: {ty} = {value};\n"));
    }
    s
}

/// The composed source of `stage` with every paged array in one page.
pub fn source(stage: &str) -> String {
    source_paged(stage, 1, crate::gpu::pages::ONE_PAGE_SHIFT)
}

/// A paged array's declaration marker: `//@paged NAME ACCESS BINDING ROLE` on a line of its
/// own, where ACCESS is `read` or `read_write`, BINDING the array's (page 0's) binding and ROLE
/// numbers the stage's paged arrays (their further pages take `pages::page_binding`).
const PAGED: &str = "//@paged ";

/// The declarations and accessors a marker stands for: `pages` bindings `NAME_p0 …` and
/// `NAME_load(i)` (plus `NAME_store(i, v)` when writable), which pick page `i >> shift`. One
/// page is the plain array; more are one switch per access, so only a scene that needs them
/// pays for them.
pub fn expand_paged(line: &str, pages: u32, shift: u32) -> String {
    let f: Vec<&str> = line.trim_start_matches(PAGED).split_whitespace().collect();
    let [name, access, binding, role] = f[..] else {
        panic!("bad paged marker: {line}")
    };
    let binding: u32 = binding.parse().expect("paged binding");
    let role: u32 = role.parse().expect("paged role");
    let mut s = String::new();
    for p in 0..pages {
        let b = crate::gpu::pages::page_binding(binding, role, p);
        s.push_str(&format!(
            "@group(0) @binding({b}) var<storage, {access}> {name}_p{p}: array<u32>;\n"
        ));
    }
    let mask = format!("0x{:x}u", ((1u64 << shift) - 1) as u32);
    let body = |op: &dyn Fn(&str) -> String| -> String {
        if pages == 1 {
            return format!("    {}\n", op("i"));
        }
        let mut b = format!("    let o = i & {mask};\n    switch (i >> {shift}u) {{\n");
        for p in 1..pages {
            b.push_str(&format!(
                "        case {p}u: {{ {} }}\n",
                op_page(op, name, p)
            ));
        }
        b.push_str(&format!(
            "        default: {{ {} }}\n    }}\n",
            op_page(op, name, 0)
        ));
        b
    };
    s.push_str(&format!("fn {name}_load(i: u32) -> u32 {{\n"));
    s.push_str(&body(&|at: &str| format!("return {name}_p0[{at}];")));
    s.push_str("}\n");
    if access == "read_write" {
        s.push_str(&format!("fn {name}_store(i: u32, v: u32) {{\n"));
        s.push_str(&body(&|at: &str| format!("{name}_p0[{at}] = v;")));
        s.push_str("}\n");
    }
    s
}

/// `op` (written for page 0 at index `i`) for page `p` at the page-local index `o`.
fn op_page(op: &dyn Fn(&str) -> String, name: &str, p: u32) -> String {
    op("o").replace(&format!("{name}_p0["), &format!("{name}_p{p}["))
}

/// Replaces each paged marker of `src` by its expansion.
fn expand_all(src: &str, pages: u32, shift: u32) -> String {
    let mut out = String::with_capacity(src.len());
    for line in src.lines() {
        if line.trim_start().starts_with(PAGED) {
            out.push_str(&expand_paged(line.trim_start(), pages, shift));
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// The composed source of `stage` with its paged arrays in `pages` pages of 2^shift words:
/// the prelude, common, its includes, then its own file.
pub fn source_paged(stage: &str, pages: u32, shift: u32) -> String {
    let (_, includes, body) = STAGES
        .iter()
        .find(|(n, _, _)| *n == stage)
        .unwrap_or_else(|| panic!("unknown shader stage {stage}"));
    let mut s = prelude();
    s.push_str(COMMON);
    for inc in includes.iter() {
        s.push('\n');
        s.push_str(inc);
    }
    s.push('\n');
    s.push_str(body);
    expand_all(&s, pages, shift)
}

/// Parses and validates a composed stage with naga, without a device.
pub fn validate(stage: &str) -> Result<naga::Module, String> {
    let src = source(stage);
    let module = naga::front::wgsl::parse_str(&src).map_err(|e| e.emit_to_string(&src))?;
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .map_err(|e| format!("{stage}: {e:?}"))?;
    Ok(module)
}
