//! GPU voxelization (`shaders/voxelize.wgsl`) into the level-0 brick pool.
//!
//! Scheme: triangle×brick pairs via a prefix sum. Each triangle owns the bricks of its integer voxel
//! range; one invocation per pair tests only the voxels of that brick near the triangle's plane.
//! Why: one triangle spanning the grid becomes thousands of small, equal jobs instead of one
//! invocation looping over millions of voxels, and the work per pair is a brick face (O(B²)), so
//! total time grows with surface area (n²), not volume. Brick slots come from a prefix sum over
//! the brick flags in brick order, so the pool is byte-identical run to run.

use crate::brick_pool::BrickPool;
use crate::cpu::voxelize::pair_counts;
use crate::gpu::{GpuContext, Profiler};
use crate::grid::{Grid, GridMesh, BRICK_WORDS};
use crate::scan::{dispatch_dims, ScanPipelines};
use anyhow::{bail, Result};

/// Uniform block of `voxelize.wgsl` (`VoxelizeParams`); a test checks the layout against naga.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct VoxelizeParams {
    /// xyz: level-0 dims; w: triangle count.
    pub dims: [u32; 4],
    /// xyz: brick dims; w: triangle×brick pair count.
    pub brick_dims: [u32; 4],
}

/// Pair totals beyond this are refused (u32 offsets, with headroom).
const MAX_PAIRS: u64 = 1 << 31;

pub struct VoxelizePipelines {
    layout: wgpu::BindGroupLayout,
    count: wgpu::ComputePipeline,
    mark: wgpu::ComputePipeline,
    assign: wgpu::ComputePipeline,
    fill: wgpu::ComputePipeline,
}

impl VoxelizePipelines {
    pub fn new(ctx: &GpuContext) -> Self {
        let module = ctx
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("voxelize"),
                source: wgpu::ShaderSource::Wgsl(crate::shaders::source("voxelize").into()),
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
        let ro = wgpu::BufferBindingType::Storage { read_only: true };
        let rw = wgpu::BufferBindingType::Storage { read_only: false };
        let layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("voxelize"),
                entries: &[
                    entry(0, wgpu::BufferBindingType::Uniform),
                    entry(1, ro),
                    entry(2, ro),
                    entry(3, rw),
                    entry(4, rw),
                    entry(5, rw),
                    entry(6, rw),
                ],
            });
        let pl = ctx
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("voxelize"),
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
            count: make("count_pairs"),
            mark: make("mark_bricks"),
            assign: make("assign_slots"),
            fill: make("fill_bricks"),
            layout,
        }
    }
}

/// All compiled pipelines, built once per device (lavapipe compiles slowly).
pub struct Pipelines {
    pub scan: ScanPipelines,
    pub voxelize: VoxelizePipelines,
}

impl Pipelines {
    pub fn new(ctx: &GpuContext) -> Result<Self> {
        ctx.scoped("compiling shaders", || {
            Ok(Self {
                scan: ScanPipelines::new(ctx),
                voxelize: VoxelizePipelines::new(ctx),
            })
        })
    }
}

/// The level-0 pool, resident on the GPU.
pub struct GpuBrickPool {
    pub grid: Grid,
    pub bricks: u32,
    pub pairs: u64,
    /// Slot per brick, or EMPTY.
    pub index: wgpu::Buffer,
    /// BRICK_WORDS occupancy words per slot.
    pub masks: wgpu::Buffer,
    /// GPU ms per pass (empty without timestamp queries).
    pub timings: Vec<(String, f64)>,
}

impl GpuBrickPool {
    pub fn download(&self, ctx: &GpuContext) -> Result<BrickPool> {
        let index = ctx.read_u32s(&self.index, 0, self.grid.brick_count())?;
        let masks = ctx.read_u32s(&self.masks, 0, self.bricks as u64 * BRICK_WORDS as u64)?;
        Ok(BrickPool {
            grid: self.grid,
            index,
            masks,
        })
    }

    pub fn index_bytes(&self) -> u64 {
        self.grid.brick_count() * 4
    }

    pub fn mask_bytes(&self) -> u64 {
        self.bricks as u64 * BRICK_WORDS as u64 * 4
    }
}

fn largest_fitting(res: u32, bytes: u64, limit: u64, exponent: f64) -> u32 {
    ((res as f64) * (limit as f64 / bytes as f64).powf(1.0 / exponent)).floor() as u32
}

/// Voxelizes `mesh` on the GPU. `resolution` only serves error messages (largest that fits).
pub fn voxelize(ctx: &GpuContext, pipes: &Pipelines, mesh: &GridMesh) -> Result<GpuBrickPool> {
    let grid = mesh.grid;
    let nb = grid.brick_count();
    let longest = *grid.dims.iter().max().unwrap_or(&1);
    let limit = ctx.max_binding();
    if nb * 4 > limit {
        bail!(
            "the brick index of a {:?} grid needs {} MiB, over the device's {} MiB storage binding \
             limit; the largest resolution that fits is about {}",
            grid.dims,
            (nb * 4) >> 20,
            limit >> 20,
            largest_fitting(longest, nb * 4, limit, 3.0)
        );
    }
    let pairs: u64 = pair_counts(mesh).iter().sum();
    if pairs >= MAX_PAIRS {
        bail!("the mesh needs {pairs} triangle×brick pairs on this grid, over the {MAX_PAIRS} supported; lower --resolution");
    }
    let tris = mesh.triangles.len() as u64;
    ctx.check_binding("the vertex buffer", mesh.vertices.len() as u64 * 32)?;
    ctx.check_binding("the index buffer", tris * 12)?;

    ctx.scoped("voxelization", || {
        let p = &pipes.voxelize;
        let bd = grid.brick_dims();
        let params = VoxelizeParams {
            dims: [grid.dims[0], grid.dims[1], grid.dims[2], tris as u32],
            brick_dims: [bd[0], bd[1], bd[2], pairs as u32],
        };
        let params_buf = ctx.uniform("voxelize params", &params);
        let verts = ctx.storage_init("vertices", bytemuck::cast_slice(&mesh.vertices));
        let idx = ctx.storage_init("indices", bytemuck::cast_slice(&mesh.triangles));
        let offsets = ctx.storage("pair offsets", tris * 4);
        let flags = ctx.storage("brick flags", nb * 4);
        let index = ctx.storage("brick index", nb * 4);
        let dummy = ctx.storage("no pool yet", 64);
        let bind = |pool: &wgpu::Buffer| {
            let bufs = [&params_buf, &verts, &idx, &offsets, &flags, &index, pool];
            let entries: Vec<_> = bufs
                .iter()
                .enumerate()
                .map(|(i, b)| wgpu::BindGroupEntry {
                    binding: i as u32,
                    resource: b.as_entire_binding(),
                })
                .collect();
            ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("voxelize"),
                layout: &p.layout,
                entries: &entries,
            })
        };
        let bg = bind(&dummy);
        let mut prof = Profiler::new(ctx, 64);
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let run = |enc: &mut wgpu::CommandEncoder,
                   prof: &mut Profiler,
                   name: &str,
                   pipe: &wgpu::ComputePipeline,
                   bg: &wgpu::BindGroup,
                   n: u64| {
            let (gx, gy) = dispatch_dims(n.div_ceil(64));
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(name),
                timestamp_writes: prof.pass(name),
            });
            pass.set_pipeline(pipe);
            pass.set_bind_group(0, bg, &[]);
            pass.dispatch_workgroups(gx, gy, 1);
        };
        enc.clear_buffer(&flags, 0, None);
        run(&mut enc, &mut prof, "count_pairs", &p.count, &bg, tris);
        pipes
            .scan
            .scan(ctx, &mut enc, &mut prof, "scan_pairs", &offsets, tris);
        run(&mut enc, &mut prof, "mark_bricks", &p.mark, &bg, pairs);
        enc.copy_buffer_to_buffer(&flags, 0, &index, 0, nb * 4);
        let total = pipes
            .scan
            .scan(ctx, &mut enc, &mut prof, "scan_bricks", &index, nb);
        run(&mut enc, &mut prof, "assign_slots", &p.assign, &bg, nb);
        ctx.queue.submit([enc.finish()]);
        let bricks = ctx.read_u32s(&total, 0, 1)?[0];

        let mask_bytes = bricks as u64 * BRICK_WORDS as u64 * 4;
        if mask_bytes > limit {
            bail!(
                "the brick pool needs {} MiB, over the device's {} MiB storage binding limit; \
                 the largest resolution that fits is about {}",
                mask_bytes >> 20,
                limit >> 20,
                largest_fitting(longest, mask_bytes, limit, 2.0)
            );
        }
        let masks = ctx.storage("brick masks", mask_bytes);
        let bg = bind(&masks);
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&masks, 0, None);
        run(&mut enc, &mut prof, "fill_bricks", &p.fill, &bg, pairs);
        ctx.queue.submit([enc.finish()]);
        ctx.wait()?;
        let timings = prof.finish(ctx)?;
        Ok(GpuBrickPool {
            grid,
            bricks,
            pairs,
            index,
            masks,
            timings,
        })
    })
}
