//! GPU exclusive prefix sum over u32 (`shaders/scan.wgsl`), recursive over block sums.

use crate::gpu::context::{Bind, GpuContext, Profiler, Stage};
use crate::gpu::shaders::BLOCK;

/// The scan's bindings and entry points.
pub const SCAN_LAYOUT: (&str, &[Bind], &[&str]) = (
    "scan",
    &[Bind::Uniform, Bind::ReadWrite, Bind::ReadWrite],
    &["scan_blocks", "add_block_offsets"],
);

/// The exclusive prefix sum's pipelines (`shaders/scan.wgsl`).
pub struct ScanPipelines {
    stage: Stage,
}

impl ScanPipelines {
    /// Compiles the scan's entry points.
    pub fn new(ctx: &GpuContext) -> Self {
        let (name, binds, entries) = SCAN_LAYOUT;
        Self {
            stage: Stage::new(ctx, name, binds, entries),
        }
    }

    /// Scans the first `n` words of `data` in place (exclusive) and returns a one-word buffer
    /// holding their total.
    pub fn scan(
        &self,
        ctx: &GpuContext,
        enc: &mut wgpu::CommandEncoder,
        prof: &mut Profiler,
        name: &str,
        data: &wgpu::Buffer,
        n: u64,
    ) -> wgpu::Buffer {
        let blocks = n.div_ceil(BLOCK).max(1);
        let sums = ctx.storage("scan sums", blocks * 4);
        let params = ctx.uniform("scan params", &[n as u32, 0, 0, 0]);
        let bg = self.stage.bind(ctx, &[&params, data, &sums]);
        self.stage
            .dispatch_groups(enc, prof, "scan_blocks", name, &bg, blocks);
        if blocks == 1 {
            return sums;
        }
        let total = self.scan(ctx, enc, prof, name, &sums, blocks);
        self.stage
            .dispatch_groups(enc, prof, "add_block_offsets", name, &bg, blocks);
        total
    }
}
