//! The GPU context: one headless device shared by every stage, plus the small amount of plumbing
//! (error scopes, read-back, timestamp queries) that keeps wgpu's failure modes out of the stages.

use crate::error::Result;
use crate::error::{one_line, Error};
use crate::gpu::shaders::{ROW_GROUPS, SCAN_THREADS, WORKGROUP};
use anyhow::anyhow;
use std::sync::{Arc, Mutex};
use wgpu::util::DeviceExt;

/// The line printed when no adapter exists; CI and users grep for it.
pub const NO_ADAPTER: &str =
    "no Vulkan adapter: install mesa-vulkan-drivers (lavapipe) or a GPU driver";

/// A wgpu device and queue with what the stages need to know of them (limits, timestamps) and the error plumbing that turns wgpu failures into `Error`s.
pub struct GpuContext {
    /// The adapter, when this context made the device (None over a caller's device).
    pub adapter: Option<wgpu::Adapter>,
    /// The device every stage runs on.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// The adapter's description, when known.
    pub info: Option<wgpu::AdapterInfo>,
    /// The device's limits (the adapter's own, when hitex made the device).
    pub limits: wgpu::Limits,
    /// Timestamp queries are optional: without them stage timings are simply absent.
    pub timestamps: bool,
    /// A storage-binding size below the device's, so that what does not fit a large device can
    /// be exercised on a small grid (`HITEX_MAX_BINDING`, `set_binding_cap`); None: the
    /// device's own.
    binding_cap: Option<u64>,
    /// The page size of arrays split over several bindings (`HITEX_PAGE_BYTES`,
    /// `set_page_bytes`); None: the largest power of two one binding holds.
    page_bytes: Option<u64>,
    /// Test hook (`set_poison_written`): `storage_written` fills its buffers with a non-zero
    /// pattern.
    poison_written: bool,
    /// Errors that escaped every error scope (the default handler would panic instead); only on
    /// a device this context made, since the handler belongs to whoever made the device.
    uncaptured: Arc<Mutex<Vec<String>>>,
    /// Why the device was lost, once it is (likewise only on our own device).
    lost: Arc<Mutex<Option<String>>>,
}

/// Storage buffers the largest stage binds at once (payload.wgsl).
pub const STORAGE_BUFFERS_NEEDED: u32 = 16;
/// The largest uniform block (the cone march's `RenderParams`; a test checks it fits).
pub const UNIFORM_BYTES_NEEDED: u64 = 16 << 10;

/// The limits hitex's pipelines need of a device, beside wgpu's defaults; everything larger only
/// raises the grids it can hold. A caller making a device for hitex asks for at least these
/// (ideally the adapter's own limits, which bound the resolution).
pub fn required_limits() -> wgpu::Limits {
    wgpu::Limits {
        max_storage_buffers_per_shader_stage: STORAGE_BUFFERS_NEEDED,
        max_compute_workgroup_size_x: SCAN_THREADS,
        max_compute_invocations_per_workgroup: SCAN_THREADS,
        max_compute_workgroups_per_dimension: ROW_GROUPS,
        max_bind_groups: 1,
        max_uniform_buffer_binding_size: UNIFORM_BYTES_NEEDED,
        ..wgpu::Limits::downlevel_defaults()
    }
}

/// What `device_limits` lacks of `required_limits()`, one line per shortfall.
pub fn missing_limits(have: &wgpu::Limits) -> Vec<String> {
    let need = required_limits();
    let mut out = Vec::new();
    let mut check = |name: &str, have: u64, need: u64| {
        if have < need {
            out.push(format!("{name}: {have} < {need}"));
        }
    };
    check(
        "max_storage_buffers_per_shader_stage",
        have.max_storage_buffers_per_shader_stage as u64,
        need.max_storage_buffers_per_shader_stage as u64,
    );
    check(
        "max_compute_workgroup_size_x",
        have.max_compute_workgroup_size_x as u64,
        need.max_compute_workgroup_size_x as u64,
    );
    check(
        "max_compute_invocations_per_workgroup",
        have.max_compute_invocations_per_workgroup as u64,
        need.max_compute_invocations_per_workgroup as u64,
    );
    check(
        "max_compute_workgroups_per_dimension",
        have.max_compute_workgroups_per_dimension as u64,
        need.max_compute_workgroups_per_dimension as u64,
    );
    check(
        "max_compute_workgroup_storage_size",
        have.max_compute_workgroup_storage_size as u64,
        need.max_compute_workgroup_storage_size as u64,
    );
    check("max_bind_groups", have.max_bind_groups as u64, 1);
    check(
        "max_uniform_buffer_binding_size",
        have.max_uniform_buffer_binding_size,
        need.max_uniform_buffer_binding_size,
    );
    check(
        "max_storage_buffer_binding_size",
        have.max_storage_buffer_binding_size,
        need.max_storage_buffer_binding_size,
    );
    out
}

/// The environment variable that caps the storage-binding size (tests of what does not fit).
pub const BINDING_CAP_VAR: &str = "HITEX_MAX_BINDING";
/// The smallest cap accepted: one brick's masks and a few hundred voxels' payload.
pub const MIN_BINDING_CAP: u64 = 4096;

/// `HITEX_MAX_BINDING` as bytes (a multiple of 4, at least `MIN_BINDING_CAP`), None when unset.
pub fn binding_cap_from_env() -> Result<Option<u64>, Error> {
    let Ok(v) = std::env::var(BINDING_CAP_VAR) else {
        return Ok(None);
    };
    match v.trim().parse::<u64>() {
        Ok(b) if b >= MIN_BINDING_CAP && b % 4 == 0 => Ok(Some(b)),
        _ => Err(Error::Input(format!(
            "{BINDING_CAP_VAR}={v}: expected a byte count, a multiple of 4 and at least {MIN_BINDING_CAP}"
        ))),
    }
}

impl GpuContext {
    /// Creates its own headless device. Vulkan first (lavapipe in CI), then whatever else wgpu
    /// offers; `WGPU_BACKEND` narrows the search.
    pub fn new() -> Result<Self, Error> {
        pollster::block_on(Self::new_async())
    }

    async fn new_async() -> Result<Self, Error> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::all());
        let instance = wgpu::Instance::new(desc);
        Self::from_instance(&instance, None).await
    }

    /// The device for a window: an adapter that can present to `surface` (the viewer).
    pub fn for_surface(
        instance: &wgpu::Instance,
        surface: &wgpu::Surface<'_>,
    ) -> Result<Self, Error> {
        pollster::block_on(Self::from_instance(instance, Some(surface)))
    }

    /// A context over the caller's device and queue (an engine's own). The device's limits are
    /// checked against `required_limits()` here, so a shortfall is one `Error::Unsupported`
    /// listing what is missing rather than a validation error mid-build. Timestamps are used
    /// when the device was created with `Features::TIMESTAMP_QUERY`. hitex installs no error
    /// handler on a device it does not own: it reports through error scopes only.
    pub fn from_device(device: &wgpu::Device, queue: &wgpu::Queue) -> Result<Self, Error> {
        let limits = device.limits();
        let missing = missing_limits(&limits);
        if !missing.is_empty() {
            return Err(Error::Unsupported { missing });
        }
        Ok(Self {
            adapter: None,
            device: device.clone(),
            queue: queue.clone(),
            info: None,
            timestamps: device.features().contains(wgpu::Features::TIMESTAMP_QUERY),
            limits,
            binding_cap: binding_cap_from_env()?,
            page_bytes: crate::gpu::pages::page_bytes_from_env()?,
            poison_written: false,
            uncaptured: Arc::new(Mutex::new(Vec::new())),
            lost: Arc::new(Mutex::new(None)),
        })
    }

    async fn from_instance(
        instance: &wgpu::Instance,
        surface: Option<&wgpu::Surface<'_>>,
    ) -> Result<Self, Error> {
        let adapter = instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                compatible_surface: surface,
                ..Default::default()
            })
            .await
            .map_err(|_| Error::NoAdapter)?;
        let info = adapter.get_info();
        let adapter_limits = adapter.limits();
        let missing = missing_limits(&adapter_limits);
        if !missing.is_empty() {
            return Err(Error::Unsupported { missing });
        }
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let mut features = wgpu::Features::empty();
        if timestamps {
            features |= wgpu::Features::TIMESTAMP_QUERY;
        }
        // Ask for the adapter's own limits: the stages check their buffers against these before
        // dispatch, so a too-large grid becomes a clear error rather than a validation panic.
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("hitex"),
                required_features: features,
                required_limits: adapter_limits.clone(),
                ..Default::default()
            })
            .await
            .map_err(|e| Error::DeviceRequest(one_line(&e.to_string())))?;
        let uncaptured = Arc::new(Mutex::new(Vec::new()));
        let sink = uncaptured.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut v) = sink.lock() {
                v.push(e.to_string());
            }
        }));
        let lost = Arc::new(Mutex::new(None));
        let lost_sink = lost.clone();
        device.set_device_lost_callback(move |reason, msg| {
            if let Ok(mut l) = lost_sink.lock() {
                *l = Some(format!("{reason:?}: {msg}"));
            }
        });
        let limits = device.limits();
        Ok(Self {
            adapter: Some(adapter),
            device,
            queue,
            info: Some(info),
            limits,
            timestamps,
            binding_cap: binding_cap_from_env()?,
            page_bytes: crate::gpu::pages::page_bytes_from_env()?,
            poison_written: false,
            uncaptured,
            lost,
        })
    }

    /// One line naming the adapter, for stderr and `--json`.
    pub fn adapter_line(&self) -> String {
        match &self.info {
            Some(i) => format!("{} ({:?}, {})", i.name, i.backend, i.driver_info),
            None => "the caller's device".to_string(),
        }
    }

    /// Largest buffer that can be bound as one storage binding (or the cap, when lower).
    pub fn max_binding(&self) -> u64 {
        self.limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size)
            .min(self.binding_cap.unwrap_or(u64::MAX))
    }

    /// Sets the page size of paged arrays (the payload): a power of two of at least
    /// `pages::MIN_PAGE_BYTES` bytes, or None for the largest one binding holds. Pages change
    /// neither the pyramid nor the image, only what fits (`paged_limit`).
    pub fn set_page_bytes(&mut self, bytes: Option<u64>) -> Result<()> {
        if let Some(b) = bytes {
            if b < crate::gpu::pages::MIN_PAGE_BYTES || !b.is_power_of_two() {
                return Err(Error::Input(format!(
                    "page size {b} bytes: use a power of two of at least {}",
                    crate::gpu::pages::MIN_PAGE_BYTES
                )));
            }
        }
        self.page_bytes = bytes;
        Ok(())
    }

    /// Caps the storage-binding size below the device's (bytes, a multiple of 4 of at least
    /// `MIN_BINDING_CAP`), or None for the device's own: what does not fit a large device then
    /// shows on a small grid.
    pub fn set_binding_cap(&mut self, bytes: Option<u64>) -> Result<()> {
        if let Some(b) = bytes {
            if b < MIN_BINDING_CAP || b % 4 != 0 {
                return Err(Error::Input(format!(
                    "binding cap {b} bytes: use a multiple of 4 of at least {MIN_BINDING_CAP}"
                )));
            }
        }
        self.binding_cap = bytes;
        Ok(())
    }

    /// Makes `storage_written` fill each buffer with a non-zero pattern before handing it out
    /// (for tests: fresh memory on lavapipe is zero anyway, so a pass that reads such a buffer
    /// before writing it shows only as a changed pyramid under this).
    pub fn set_poison_written(&mut self, on: bool) {
        self.poison_written = on;
    }

    /// log2 of the words per page of a paged array: the page size asked for, at most what one
    /// binding holds.
    pub fn page_shift(&self) -> u32 {
        let bytes = self.page_bytes.unwrap_or(u64::MAX).min(self.max_binding());
        (bytes / 4).max(1).ilog2()
    }

    /// Bytes per page.
    pub fn page_size(&self) -> u64 {
        4 << self.page_shift()
    }

    /// Pages of one array every paged stage can bind (`pages::max_pages`).
    pub fn max_pages(&self) -> u32 {
        crate::gpu::pages::max_pages(&self.limits)
    }

    /// The largest paged array (the payload) in bytes: pages × page size.
    pub fn paged_limit(&self) -> u64 {
        self.max_pages() as u64 * self.page_size()
    }

    /// Pages an array of `words` needs here.
    pub fn pages_for(&self, words: u64) -> u32 {
        words.div_ceil(1 << self.page_shift()).max(1) as u32
    }

    /// Fails with a clear message when `bytes` cannot be bound as one storage buffer.
    pub fn check_binding(&self, what: &str, bytes: u64) -> Result<()> {
        if bytes > self.max_binding() {
            return Err(Error::BindingTooLarge {
                what: what.to_string(),
                bytes,
                limit: self.max_binding(),
            });
        }
        Ok(())
    }

    /// `what`, a paged array, with the pages it may span here: "… (in at most 11 pages of
    /// 128 MiB)".
    pub fn in_pages(&self, what: &str) -> String {
        format!(
            "{what} (in at most {} pages of {})",
            self.max_pages(),
            crate::error::size(self.page_size(), false)
        )
    }

    /// Fails with a clear message when `bytes` cannot be bound as one paged array.
    pub fn check_paged(&self, what: &str, bytes: u64) -> Result<()> {
        if bytes > self.paged_limit() {
            return Err(Error::BindingTooLarge {
                what: self.in_pages(what),
                bytes,
                limit: self.paged_limit(),
            });
        }
        Ok(())
    }

    /// Runs `f` inside validation and out-of-memory error scopes and turns what they catch
    /// into an error naming `what`.
    pub fn scoped<T, E: From<Error>>(
        &self,
        what: &str,
        f: impl FnOnce() -> std::result::Result<T, E>,
    ) -> std::result::Result<T, E> {
        self.check_lost(what)?;
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let val = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = f();
        let v = pollster::block_on(val.pop());
        let o = pollster::block_on(oom.pop());
        let gpu = |kind, message: &str| Error::Gpu {
            kind,
            what: what.to_string(),
            message: one_line(message),
        };
        if let Some(e) = v {
            return Err(gpu("validation error", &e.to_string()).into());
        }
        if let Some(e) = o {
            return Err(gpu("out of memory", &e.to_string()).into());
        }
        if let Some(e) = self.uncaptured.lock().ok().and_then(|mut v| v.pop()) {
            return Err(gpu("error", &e).into());
        }
        self.check_lost(what)?;
        out
    }

    /// An error once the device is lost (driver reset, or destroyed): no work can follow.
    pub fn check_lost(&self, what: &str) -> crate::error::Result<()> {
        if let Some(why) = self.lost.lock().ok().and_then(|l| l.clone()) {
            return Err(Error::Gpu {
                kind: "device lost",
                what: what.to_string(),
                message: one_line(&why),
            });
        }
        Ok(())
    }

    /// A storage buffer holding `data` (4 bytes where it is empty: zero-length bindings are invalid).
    pub fn storage_init(&self, label: &str, data: &[u8]) -> wgpu::Buffer {
        // Zero-length bindings are invalid; a 4-byte dummy stands in for empty inputs.
        let padded;
        let contents = if data.is_empty() {
            padded = [0u8; 4];
            &padded[..]
        } else {
            data
        };
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
            })
    }

    /// An uninitialised storage buffer of `bytes` (rounded up to 4).
    pub fn storage(&self, label: &str, bytes: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: bytes.max(4).next_multiple_of(4),
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// A storage buffer of `bytes` that every pass writes before it reads any of it (a list
    /// under its count, an array every voxel of which is written): on Vulkan it is made through
    /// wgpu-hal, which wgpu takes as initialised, so it is not zero-filled before its first use
    /// (lavapipe's fill of fresh memory). Elsewhere the same as [`Self::storage`].
    pub fn storage_written(&self, label: &str, bytes: u64) -> wgpu::Buffer {
        let size = bytes.max(4).next_multiple_of(4);
        let usage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST;
        let desc = wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        };
        // SAFETY: the buffer is made by this device with the descriptor's size and usages, it is
        // not empty, and its callers write every word before they read it (the contract above),
        // which is what "initialized" guards.
        unsafe {
            use wgpu::hal::Device as _;
            let made = self
                .device
                .as_hal::<wgpu::hal::api::Vulkan>()
                .and_then(|hal| {
                    hal.create_buffer(&wgpu::hal::BufferDescriptor {
                        label: Some(label),
                        size,
                        usage: wgpu::BufferUses::STORAGE_READ_ONLY
                            | wgpu::BufferUses::STORAGE_READ_WRITE
                            | wgpu::BufferUses::COPY_SRC
                            | wgpu::BufferUses::COPY_DST,
                        memory_flags: wgpu::hal::MemoryFlags::empty(),
                    })
                    .ok()
                });
            let buf = match made {
                Some(raw) => self
                    .device
                    .create_buffer_from_hal::<wgpu::hal::api::Vulkan>(raw, &desc),
                None => self.device.create_buffer(&desc),
            };
            if self.poison_written {
                self.queue.write_buffer(&buf, 0, &vec![0xa5; size as usize]);
            }
            buf
        }
    }

    /// A uniform buffer holding `value`.
    pub fn uniform<T: bytemuck::Pod>(&self, label: &str, value: &T) -> wgpu::Buffer {
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytemuck::bytes_of(value),
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            })
    }

    /// Copies `bytes` bytes of `src` (from `offset`) back to the CPU, waiting for the GPU.
    pub fn read_bytes(&self, src: &wgpu::Buffer, offset: u64, bytes: u64) -> Result<Vec<u8>> {
        if bytes == 0 {
            return Ok(Vec::new());
        }
        let size = bytes.next_multiple_of(4);
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(src, offset, &staging, 0, size);
        self.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        self.wait()?;
        rx.recv()
            .map_err(|_| anyhow!("GPU read-back was dropped"))?
            .map_err(|e| anyhow!("GPU read-back failed: {e}"))?;
        let view = staging
            .get_mapped_range(..)
            .map_err(|e| anyhow!("GPU read-back mapping failed: {e:?}"))?;
        let out = view[..bytes as usize].to_vec();
        drop(view);
        staging.unmap();
        Ok(out)
    }

    /// Copies a 2D texture of `w`×`h` texels of `bpp` bytes back to the CPU, rows packed.
    pub fn read_texture(&self, tex: &wgpu::Texture, w: u32, h: u32, bpp: u32) -> Result<Vec<u8>> {
        let row = (w as u64 * bpp as u64).next_multiple_of(256);
        let buf = self.storage("image readback", row * h as u64);
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.copy_texture_to_buffer(
            tex.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &buf,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row as u32),
                    rows_per_image: Some(h),
                },
            },
            wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
        );
        self.queue.submit([enc.finish()]);
        let bytes = self.read_bytes(&buf, 0, row * h as u64)?;
        let packed = (w * bpp) as usize;
        Ok(bytes
            .chunks_exact(row as usize)
            .flat_map(|r| &r[..packed])
            .copied()
            .collect())
    }

    /// `words` u32s of `src` from word `offset_words`, read back.
    pub fn read_u32s(&self, src: &wgpu::Buffer, offset_words: u64, words: u64) -> Result<Vec<u32>> {
        let b = self.read_bytes(src, offset_words * 4, words * 4)?;
        Ok(bytemuck::pod_collect_to_vec(&b))
    }

    /// Blocks until all submitted work is done.
    pub fn wait(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: None,
            })
            .map_err(|e| anyhow!("waiting for the GPU: {e}"))?;
        self.check_lost("waiting for the GPU")
    }
}

/// Timestamp queries around compute passes, resolved into milliseconds per named pass.
pub struct Profiler {
    set: Option<wgpu::QuerySet>,
    names: Vec<String>,
    capacity: u32,
    /// Prepended to pass names (e.g. "L2/"), so levels can be told apart.
    pub scope: String,
}

impl Profiler {
    /// A profiler for up to `capacity` passes (none recorded without timestamp queries).
    pub fn new(ctx: &GpuContext, capacity: u32) -> Self {
        let set = (ctx.timestamps && capacity > 0).then(|| {
            ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("timestamps"),
                ty: wgpu::QueryType::Timestamp,
                count: capacity * 2,
            })
        });
        Self {
            set,
            names: Vec::new(),
            capacity,
            scope: String::new(),
        }
    }

    /// Timestamp writes for the next pass, named `name`; `None` when the device has no timestamps
    /// or the profiler is full.
    pub fn pass(&mut self, name: &str) -> Option<wgpu::ComputePassTimestampWrites<'_>> {
        let set = self.set.as_ref()?;
        let i = self.names.len() as u32;
        if i >= self.capacity {
            return None;
        }
        self.names.push(format!("{}{name}", self.scope));
        Some(wgpu::ComputePassTimestampWrites {
            query_set: set,
            beginning_of_pass_write_index: Some(2 * i),
            end_of_pass_write_index: Some(2 * i + 1),
        })
    }

    /// The same for a render pass.
    pub fn render_pass(&mut self, name: &str) -> Option<wgpu::RenderPassTimestampWrites<'_>> {
        let w = self.pass(name)?;
        Some(wgpu::RenderPassTimestampWrites {
            query_set: w.query_set,
            beginning_of_pass_write_index: w.beginning_of_pass_write_index,
            end_of_pass_write_index: w.end_of_pass_write_index,
        })
    }

    /// Resolves the recorded passes; passes sharing a name are summed.
    pub fn finish(self, ctx: &GpuContext) -> Result<Vec<(String, f64)>> {
        let Some(set) = self.set else {
            return Ok(Vec::new());
        };
        let n = self.names.len() as u32;
        if n == 0 {
            return Ok(Vec::new());
        }
        let buf = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("timestamps"),
            size: 16 * n as u64,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        enc.resolve_query_set(&set, 0..2 * n, &buf, 0);
        ctx.queue.submit([enc.finish()]);
        let raw: Vec<u64> =
            bytemuck::pod_collect_to_vec(&ctx.read_bytes(&buf, 0, 16 * n as u64)?);
        let period = ctx.queue.get_timestamp_period() as f64;
        let mut out: Vec<(String, f64)> = Vec::new();
        for (i, name) in self.names.into_iter().enumerate() {
            let ms = raw[2 * i + 1].saturating_sub(raw[2 * i]) as f64 * period * 1e-6;
            match out.iter_mut().find(|(n, _)| *n == name) {
                Some((_, t)) => *t += ms,
                None => out.push((name, ms)),
            }
        }
        Ok(out)
    }
}

/// Kinds of binding a compute stage declares, in binding order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bind {
    /// A uniform block.
    Uniform,
    /// A read-only storage buffer.
    Read,
    /// A read-write storage buffer.
    ReadWrite,
}

impl Bind {
    /// The wgpu binding type.
    pub fn buffer_type(self) -> wgpu::BufferBindingType {
        match self {
            Bind::Uniform => wgpu::BufferBindingType::Uniform,
            Bind::Read => wgpu::BufferBindingType::Storage { read_only: true },
            Bind::ReadWrite => wgpu::BufferBindingType::Storage { read_only: false },
        }
    }
}

/// A stage's bind-group layout: (stage, its bindings in order, its entry points).
pub type Layout = (&'static str, &'static [Bind], &'static [&'static str]);

/// The bind-group layout of `binds` (buffers only, binding 0 first) seen by `visibility`.
pub fn buffer_layout(
    ctx: &GpuContext,
    label: &str,
    binds: &[Bind],
    visibility: wgpu::ShaderStages,
) -> wgpu::BindGroupLayout {
    paged_layout(ctx, label, binds, &[], 1, visibility)
}

/// Every binding of a stage: `binds` (binding 0 first), then pages 1.. of each paged array
/// (`paged`: page 0's binding and access, in role order) at `pages::page_binding`.
pub fn layout_entries(binds: &[Bind], paged: &[(u32, Bind)], pages: u32) -> Vec<(u32, Bind)> {
    let mut all: Vec<(u32, Bind)> = binds
        .iter()
        .enumerate()
        .map(|(i, b)| (i as u32, *b))
        .collect();
    for (role, &(first, b)) in paged.iter().enumerate() {
        for p in 1..pages {
            all.push((crate::gpu::pages::page_binding(first, role as u32, p), b));
        }
    }
    all
}

/// The bind-group entries of `buffers` (binding 0 first; a paged array's place holds its page
/// 0) and of pages 1..`pages` of each array in `arrays` (`Paged::bound`), at the bindings that
/// `paged` (page 0's binding and access, in role order) gives them: `layout_entries`' order.
pub fn paged_entries<'a>(
    buffers: &[&'a wgpu::Buffer],
    paged: &[(u32, Bind)],
    pages: u32,
    arrays: &[&[&'a wgpu::Buffer]],
) -> Vec<wgpu::BindGroupEntry<'a>> {
    debug_assert!(pages == 1 || arrays.len() == paged.len());
    let mut entries: Vec<_> = buffers
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource: b.as_entire_binding(),
        })
        .collect();
    for (role, (&(first, _), arr)) in paged.iter().zip(arrays).enumerate() {
        for p in 1..pages {
            entries.push(wgpu::BindGroupEntry {
                binding: crate::gpu::pages::page_binding(first, role as u32, p),
                resource: arr[p as usize].as_entire_binding(),
            });
        }
    }
    entries
}

/// The value for `key` in `cache`, made by `make` on first use (inside an error scope named
/// `what`) and shared after: the stages compiled for a page count.
pub fn made_once<K: std::hash::Hash + Eq + Copy, V>(
    ctx: &GpuContext,
    cache: &Mutex<std::collections::HashMap<K, Arc<V>>>,
    key: K,
    what: &str,
    make: impl FnOnce() -> V,
) -> Result<Arc<V>> {
    let mut m = cache.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(v) = m.get(&key) {
        return Ok(v.clone());
    }
    let v = ctx.scoped(what, || Ok::<_, Error>(Arc::new(make())))?;
    m.insert(key, v.clone());
    Ok(v)
}

/// The bind-group layout of `layout_entries`.
pub fn paged_layout(
    ctx: &GpuContext,
    label: &str,
    binds: &[Bind],
    paged: &[(u32, Bind)],
    pages: u32,
    visibility: wgpu::ShaderStages,
) -> wgpu::BindGroupLayout {
    let entries: Vec<_> = layout_entries(binds, paged, pages)
        .into_iter()
        .map(|(i, b)| wgpu::BindGroupLayoutEntry {
            binding: i,
            visibility,
            ty: wgpu::BindingType::Buffer {
                ty: b.buffer_type(),
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        })
        .collect();
    ctx.device
        .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &entries,
        })
}

/// A stage's bind-group layout and its compiled entry points.
pub struct Stage {
    /// The stage's bind-group layout.
    pub layout: wgpu::BindGroupLayout,
    pipelines: Vec<(&'static str, wgpu::ComputePipeline)>,
    /// Its paged arrays (page 0's binding and access), in role order.
    paged: Vec<(u32, Bind)>,
    /// Pages it binds of each.
    pub pages: u32,
}

impl Stage {
    /// Compiles `entries` of the composed WGSL `stage` against one layout of `binds`.
    pub fn new(ctx: &GpuContext, stage: &str, binds: &[Bind], entries: &[&'static str]) -> Self {
        Self::new_paged(
            ctx,
            stage,
            binds,
            entries,
            &[],
            1,
            crate::gpu::pages::ONE_PAGE_SHIFT,
        )
    }

    /// The same with its paged arrays (`paged`) in `pages` pages of 2^shift words.
    pub fn new_paged(
        ctx: &GpuContext,
        stage: &str,
        binds: &[Bind],
        entries: &[&'static str],
        paged: &[(u32, Bind)],
        pages: u32,
        shift: u32,
    ) -> Self {
        let src = crate::gpu::shaders::source_paged(stage, pages, shift);
        let module = ctx
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(stage),
                source: wgpu::ShaderSource::Wgsl(src.into()),
            });
        let layout = paged_layout(ctx, stage, binds, paged, pages, wgpu::ShaderStages::COMPUTE);
        let pl = ctx
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(stage),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
        let pipelines = entries
            .iter()
            .map(|&name| {
                let p = ctx
                    .device
                    .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                        label: Some(name),
                        layout: Some(&pl),
                        module: &module,
                        entry_point: Some(name),
                        compilation_options: Default::default(),
                        cache: None,
                    });
                (name, p)
            })
            .collect();
        Self {
            layout,
            pipelines,
            paged: paged.to_vec(),
            pages,
        }
    }

    /// A bind group of `buffers`, binding 0 first.
    pub fn bind(&self, ctx: &GpuContext, buffers: &[&wgpu::Buffer]) -> wgpu::BindGroup {
        self.bind_paged(ctx, buffers, &[])
    }

    /// A bind group of `buffers` (binding 0 first; a paged array's place holds its page 0) and
    /// the further pages of `paged` (`Paged::bound`), in role order.
    pub fn bind_paged(
        &self,
        ctx: &GpuContext,
        buffers: &[&wgpu::Buffer],
        paged: &[&[&wgpu::Buffer]],
    ) -> wgpu::BindGroup {
        let entries = paged_entries(buffers, &self.paged, self.pages, paged);
        ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &self.layout,
            entries: &entries,
        })
    }

    /// Records one pass of entry point `name` over `n` invocations (workgroups of WORKGROUP).
    pub fn dispatch(
        &self,
        enc: &mut wgpu::CommandEncoder,
        prof: &mut Profiler,
        name: &str,
        bg: &wgpu::BindGroup,
        n: u64,
    ) {
        if n > 0 {
            self.dispatch_groups(enc, prof, name, name, bg, n.div_ceil(WORKGROUP as u64));
        }
    }

    /// Records one pass of entry point `entry` over `groups` workgroups (wrapping into y),
    /// timed under `label`.
    pub fn dispatch_groups(
        &self,
        enc: &mut wgpu::CommandEncoder,
        prof: &mut Profiler,
        entry: &str,
        label: &str,
        bg: &wgpu::BindGroup,
        groups: u64,
    ) {
        let pipe = &self
            .pipelines
            .iter()
            .find(|(n, _)| *n == entry)
            .unwrap_or_else(|| panic!("no entry point {entry}"))
            .1;
        let (gx, gy) = dispatch_dims(groups);
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(label),
            timestamp_writes: prof.pass(label),
        });
        pass.set_pipeline(pipe);
        pass.set_bind_group(0, bg, &[]);
        pass.dispatch_workgroups(gx, gy, 1);
    }
}

/// Workgroup counts for `groups` groups, wrapping into y past ROW_GROUPS.
pub fn dispatch_dims(groups: u64) -> (u32, u32) {
    if groups <= ROW_GROUPS as u64 {
        (groups.max(1) as u32, 1)
    } else {
        (ROW_GROUPS, groups.div_ceil(ROW_GROUPS as u64) as u32)
    }
}
