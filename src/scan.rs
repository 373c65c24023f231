//! GPU exclusive prefix sum over u32 (`shaders/scan.wgsl`), recursive over block sums.

use crate::gpu::{GpuContext, Profiler};

const BLOCK: u64 = 1024;
const ROW_GROUPS: u32 = 32768;

pub struct ScanPipelines {
    layout: wgpu::BindGroupLayout,
    blocks: wgpu::ComputePipeline,
    add: wgpu::ComputePipeline,
}

/// Workgroup counts for `groups` groups, wrapping into y past ROW_GROUPS (common.wgsl).
pub fn dispatch_dims(groups: u64) -> (u32, u32) {
    if groups <= ROW_GROUPS as u64 {
        (groups.max(1) as u32, 1)
    } else {
        (ROW_GROUPS, groups.div_ceil(ROW_GROUPS as u64) as u32)
    }
}

impl ScanPipelines {
    pub fn new(ctx: &GpuContext) -> Self {
        let module = ctx
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("scan"),
                source: wgpu::ShaderSource::Wgsl(crate::shaders::source("scan").into()),
            });
        let entry = |b: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
            binding: b,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let rw = wgpu::BufferBindingType::Storage { read_only: false };
        let layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("scan"),
                entries: &[
                    entry(0, wgpu::BufferBindingType::Uniform),
                    entry(1, rw),
                    entry(2, rw),
                ],
            });
        let pl = ctx
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("scan"),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
        let make = |name: &str| {
            ctx.device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(name),
                    layout: Some(&pl),
                    module: &module,
                    entry_point: Some(name),
                    compilation_options: Default::default(),
                    cache: None,
                })
        };
        Self {
            blocks: make("scan_blocks"),
            add: make("add_block_offsets"),
            layout,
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
        let bg = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("scan"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: params.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: data.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: sums.as_entire_binding(),
                },
            ],
        });
        let (gx, gy) = dispatch_dims(blocks);
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(name),
                timestamp_writes: prof.pass(name),
            });
            pass.set_pipeline(&self.blocks);
            pass.set_bind_group(0, &bg, &[]);
            pass.dispatch_workgroups(gx, gy, 1);
        }
        if blocks == 1 {
            return sums;
        }
        let total = self.scan(ctx, enc, prof, name, &sums, blocks);
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(name),
                timestamp_writes: prof.pass(name),
            });
            pass.set_pipeline(&self.add);
            pass.set_bind_group(0, &bg, &[]);
            pass.dispatch_workgroups(gx, gy, 1);
        }
        total
    }
}
