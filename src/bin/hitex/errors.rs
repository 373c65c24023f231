//! The one error line the binary prints: the library's typed errors, worded with the flags that
//! control them.

/// The error line: the library's typed errors that a flag controls say which flag.
pub fn message(e: &anyhow::Error) -> String {
    use hitex::error::Error as E;
    let flagged = e.chain().find_map(|c| c.downcast_ref::<E>()).and_then(|t| {
        Some(match t {
            E::NoAdapter => hitex::gpu::context::NO_ADAPTER.to_string(),
            E::Resolution { n, max } => format!("--resolution {n} is out of range: use 1..={max}"),
            E::ImageSize { width, height, max } => {
                format!("--size {width}x{height}: width and height must be 1..={max} on this device")
            }
            E::FieldOfView(f) => format!(
                "--fov-y {f}: the vertical field of view must lie strictly between 0 and 180 degrees"
            ),
            E::EyeAtTarget => "--eye and --target coincide".to_string(),
            E::UpParallel => "--up is parallel to the view direction".to_string(),
            E::Samples(n) => format!("--samples {n} for raster: use 1, or 4·n² up to 256 (4, 16, 64, …): 4× MSAA on an n×n supersampled image"),
            E::Level { level, top } => format!("--level {level}: the pyramid has levels 0..={top}"),
            E::GridTooLarge(m) => format!("{m}; lower --resolution"),
            _ => return None,
        })
    });
    // Context the CLI added (file names) stays in front of the flagged message.
    let text = match flagged {
        Some(m) => {
            let outer = e.chain().take_while(|c| c.downcast_ref::<E>().is_none());
            let mut parts: Vec<String> = outer.map(|c| c.to_string()).collect();
            parts.push(m);
            parts.join(": ")
        }
        None => format!("{e:#}"),
    };
    hitex::error::one_line(&text)
}
