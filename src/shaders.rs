//! WGSL sources. WGSL has no includes, so each stage is prefixed with the shared files it uses;
//! the naga test validates exactly these composed sources.

pub const COMMON: &str = include_str!("../shaders/common.wgsl");

/// (stage name, the stage's own file). Every stage is compiled as `COMMON + file`.
pub const STAGES: &[(&str, &str)] = &[
    ("scan", include_str!("../shaders/scan.wgsl")),
    ("voxelize", include_str!("../shaders/voxelize.wgsl")),
];

/// The composed source of `stage`.
pub fn source(stage: &str) -> String {
    let body = STAGES
        .iter()
        .find(|(n, _)| *n == stage)
        .map(|(_, s)| *s)
        .unwrap_or_else(|| panic!("unknown shader stage {stage}"));
    format!("{COMMON}\n{body}")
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
