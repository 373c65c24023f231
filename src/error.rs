//! The library's errors. Each names what went wrong in the caller's terms (a file, a texture, a
//! device limit), never a command-line flag: the binary maps the variants that a flag controls to
//! its own wording.

/// Returns `Error::Input` with a formatted message (the library's `bail!`).
#[macro_export]
#[doc(hidden)]
macro_rules! bail_input {
    ($($t:tt)*) => {
        return Err($crate::error::Error::Input(format!($($t)*)).into())
    };
}

/// What the library's fallible calls return.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything a library call can fail with.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// No GPU adapter (Vulkan, Metal, DX12 or GL) could be found.
    #[error("no GPU adapter found")]
    NoAdapter,
    /// The adapter refused to create a device.
    #[error("creating the GPU device: {0}")]
    DeviceRequest(String),
    /// The caller's device lacks features or limits the pipelines need; each entry names one
    /// (`max_storage_buffers_per_shader_stage: 8 < 13`).
    #[error("the GPU device lacks what hitex needs: {}", .missing.join(", "))]
    Unsupported {
        /// One line per shortfall.
        missing: Vec<String>,
    },
    /// An array would exceed the device's storage-binding size.
    #[error("{what} needs {} in one storage binding, over this device's limit of {}", size(*.bytes, true), size(*.limit, false))]
    BindingTooLarge {
        /// The array, in words a user knows ("the scene's payload").
        what: String,
        /// Its size.
        bytes: u64,
        /// The device's limit.
        limit: u64,
    },
    /// A pyramid at this resolution would not fit the device: counted from its occupancy before
    /// any payload work.
    #[error("{}{what} would need {}, over this device's limit of {}{}",
        .resolution.map(|n| format!("at resolution {n}, ")).unwrap_or_default(),
        size(*.bytes, true), size(*.limit, false),
        match .largest {
            Some(Some(m)) => format!("; the largest resolution that fits is {m}"),
            Some(None) => "; no resolution of 8 or more fits".to_string(),
            None => String::new(),
        })]
    DoesNotFit {
        /// The array, in words a user knows ("the pyramid's payload").
        what: String,
        /// Its size.
        bytes: u64,
        /// The device's limit.
        limit: u64,
        /// The resolution asked for, when the caller knows it.
        resolution: Option<u32>,
        /// The largest resolution that fits, when it was searched for (`Some(None)`: none does).
        largest: Option<Option<u32>>,
    },
    /// The GPU reported a validation error, ran out of memory or was lost.
    #[error("GPU {kind} in {what}: {message}")]
    Gpu {
        /// "validation error", "out of memory", "error" or "device lost".
        kind: &'static str,
        /// The work that failed.
        what: String,
        /// wgpu's message on one line.
        message: String,
    },
    /// A grid resolution outside 1..=max.
    #[error("resolution {n} is out of range: use 1..={max}")]
    Resolution {
        /// The resolution asked for.
        n: u32,
        /// The largest supported.
        max: u32,
    },
    /// An image size of zero or over a limit.
    #[error("image size {width}x{height}: width and height must be 1..={max}")]
    ImageSize {
        /// Width asked for.
        width: u32,
        /// Height asked for.
        height: u32,
        /// The limit (the library's, or the device's texture limit).
        max: u32,
    },
    /// A vertical field of view outside (0, 180) degrees.
    #[error(
        "field of view {0}: the vertical field of view must lie strictly between 0 and 180 degrees"
    )]
    FieldOfView(f64),
    /// The camera's eye and target coincide.
    #[error("the camera's eye and target coincide")]
    EyeAtTarget,
    /// The camera's up vector is parallel to its view direction.
    #[error("the camera's up vector is parallel to the view direction")]
    UpParallel,
    /// A raster sample count the supersampler cannot make.
    #[error("raster sample count {0}: use 1, or 4·n² up to 256 (4, 16, 64, …): 4× MSAA on an n×n supersampled image")]
    Samples(u32),
    /// A forced level the pyramid does not have.
    #[error("level {level}: the pyramid has levels 0..={top}")]
    Level {
        /// The level asked for.
        level: u32,
        /// The pyramid's coarsest level.
        top: u32,
    },
    /// Culling was asked for where the camera can see hidden voxels, or a culled pyramid was
    /// given a camera inside it.
    #[error("{0}")]
    Culling(String),
    /// The grid is too large for some stage (pairs, flood state): lower the resolution.
    #[error("{0}; lower the resolution")]
    GridTooLarge(String),
    /// Bad input: a mesh, scene file or `.htex` that cannot be used, named in the message.
    #[error("{0}")]
    Input(String),
}

impl From<anyhow::Error> for Error {
    /// Internal stages report through `anyhow`; a typed error they carry comes back as itself.
    fn from(e: anyhow::Error) -> Self {
        match e.downcast::<Error>() {
            Ok(e) => e,
            Err(e) => Error::Input(one_line(&format!("{e:#}"))),
        }
    }
}

/// Bytes in MiB (KiB below one MiB, so a small limit does not read 0), rounded up for what is
/// needed and down for a limit, so the two never print equal.
pub fn size(bytes: u64, up: bool) -> String {
    let (unit, name) = if bytes >= 1 << 20 {
        (1u64 << 20, "MiB")
    } else {
        (1 << 10, "KiB")
    };
    let n = if up {
        bytes.div_ceil(unit)
    } else {
        bytes / unit
    };
    format!("{n} {name}")
}

/// Collapses a message (wgpu's span multi-line errors) onto one line: the CLI's error contract.
pub fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}
