//! WGSL sources. WGSL has no includes, so each stage is prefixed with the shared files it uses;
//! the naga test validates exactly these composed sources.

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
];

/// The composed source of `stage`: common, its includes, then its own file.
pub fn source(stage: &str) -> String {
    let (_, includes, body) = STAGES
        .iter()
        .find(|(n, _, _)| *n == stage)
        .unwrap_or_else(|| panic!("unknown shader stage {stage}"));
    let mut s = String::from(COMMON);
    for inc in includes.iter() {
        s.push('\n');
        s.push_str(inc);
    }
    s.push('\n');
    s.push_str(body);
    s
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
