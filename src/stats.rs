//! `hitex stats`: what the build made and what it cost, as text or one JSON object.

use crate::gpu::GpuContext;
use crate::grid::{GridMesh, BRICK};
use crate::voxelize::{voxelize, Pipelines};
use anyhow::Result;
use serde_json::{json, Value};
use std::time::Instant;

pub struct BuildReport {
    pub json: Value,
}

/// Builds the level-0 pool of `mesh` and reports it. `load_ms` is the time spent loading the file.
pub fn build_report(
    ctx: &GpuContext,
    pipes: &Pipelines,
    mesh: &GridMesh,
    scene: &str,
    load_ms: f64,
) -> Result<BuildReport> {
    let t = Instant::now();
    let pool = voxelize(ctx, pipes, mesh)?;
    let build_wall_ms = t.elapsed().as_secs_f64() * 1e3;
    let cpu = pool.download(ctx)?;
    let voxels = cpu.voxel_count();
    let gpu_total: f64 = pool.timings.iter().map(|(_, ms)| ms).sum();
    let mut gpu_ms = serde_json::Map::new();
    for (name, ms) in &pool.timings {
        gpu_ms.insert(name.clone(), json!(round3(*ms)));
    }
    let index = pool.index_bytes();
    let masks = pool.mask_bytes();
    let g = mesh.grid;
    let json = json!({
        "scene": scene,
        "adapter": ctx.adapter_line(),
        "grid": { "origin": g.origin, "voxel_size": g.h, "dims": g.dims },
        "brick_size": BRICK,
        "triangles": mesh.input_triangles,
        "degenerate_triangles": mesh.degenerate,
        "pairs": pool.pairs,
        "levels": [{
            "level": 0,
            "dims": g.dims,
            "voxels": voxels,
            "bricks": pool.bricks,
            "bytes": { "index": index, "masks": masks, "total": index + masks },
            "bytes_per_voxel": if voxels > 0 { (index + masks) as f64 / voxels as f64 } else { 0.0 },
        }],
        "voxels": voxels,
        "bricks": pool.bricks,
        "bytes": { "index": index, "masks": masks, "total": index + masks },
        "gpu_ms": gpu_ms,
        "gpu_total_ms": round3(gpu_total),
        "build_wall_ms": round3(build_wall_ms),
        "load_ms": round3(load_ms),
    });
    Ok(BuildReport { json })
}

fn round3(x: f64) -> f64 {
    (x * 1e3).round() / 1e3
}

/// The human-readable form of a report.
pub fn format_text(j: &Value) -> String {
    let mut s = String::new();
    let g = &j["grid"];
    s += &format!("scene      {}\n", j["scene"].as_str().unwrap_or(""));
    s += &format!("adapter    {}\n", j["adapter"].as_str().unwrap_or(""));
    s += &format!(
        "grid       origin {} voxel {} dims {}\n",
        g["origin"], g["voxel_size"], g["dims"]
    );
    s += &format!(
        "triangles  {} ({} degenerate, dropped)\n",
        j["triangles"], j["degenerate_triangles"]
    );
    s += "level  dims              voxels      bricks   bytes(index+masks)  B/voxel\n";
    for l in j["levels"].as_array().into_iter().flatten() {
        s += &format!(
            "{:<6} {:<17} {:<11} {:<8} {:<19} {:.2}\n",
            l["level"].to_string(),
            l["dims"].to_string(),
            l["voxels"].to_string(),
            l["bricks"].to_string(),
            l["bytes"]["total"].to_string(),
            l["bytes_per_voxel"].as_f64().unwrap_or(0.0)
        );
    }
    s += "gpu ms    ";
    for (k, v) in j["gpu_ms"].as_object().into_iter().flatten() {
        s += &format!(" {k} {v}");
    }
    s += &format!(
        "\ntotal      gpu {} ms, build wall {} ms, load {} ms\n",
        j["gpu_total_ms"], j["build_wall_ms"], j["load_ms"]
    );
    s
}
