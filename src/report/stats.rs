//! `hitex stats`: what the build made and what it cost, per level, as text or one JSON object.

use crate::build::pipelines::Pipelines;
use crate::error::Result;
use crate::gpu::context::GpuContext;
use crate::texture::grid::{GridMesh, BRICK};
use crate::texture::pyramid::{build, GpuPyramid};
use serde_json::{json, Value};
use std::time::Instant;

fn round3(x: f64) -> f64 {
    (x * 1e3).round() / 1e3
}

fn round6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// Builds the pyramid of `mesh` and reports it. `load_ms`: time spent loading and converting.
pub fn build_report(
    ctx: &GpuContext,
    pipes: &Pipelines,
    mesh: &GridMesh,
    scene: &str,
    load_ms: f64,
) -> Result<(GpuPyramid, Value)> {
    let t = Instant::now();
    let pyr = build(ctx, pipes, mesh)?;
    let build_wall_ms = t.elapsed().as_secs_f64() * 1e3;
    let json = report(ctx, &pyr, Some(mesh), scene, load_ms, Some(build_wall_ms));
    Ok((pyr, json))
}

/// The per-level report of a pyramid on the GPU.
pub fn report(
    ctx: &GpuContext,
    pyr: &GpuPyramid,
    mesh: Option<&GridMesh>,
    scene: &str,
    load_ms: f64,
    build_wall_ms: Option<f64>,
) -> Value {
    let mut levels = Vec::new();
    let (mut all_voxels, mut all_bytes) = (0u64, 0u64);
    for (k, l) in pyr.levels.iter().enumerate() {
        let prefix = format!("L{k}/");
        let mut gpu = serde_json::Map::new();
        let mut level_ms = 0.0;
        for (name, ms) in pyr.gpu_ms.iter().filter(|(n, _)| n.starts_with(&prefix)) {
            let pass = &name[prefix.len()..];
            let prev = gpu.get(pass).and_then(Value::as_f64).unwrap_or(0.0);
            gpu.insert(pass.to_string(), json!(round3(prev + ms)));
            level_ms += ms;
        }
        let tables = 8 * l.bricks as u64;
        let total = l.total_bytes();
        all_voxels += l.voxels as u64;
        all_bytes += total;
        levels.push(json!({
            "level": k,
            "voxel_size": l.grid.h,
            "dims": l.grid.dims,
            "grid_voxels": l.grid.voxel_count(),
            "voxels": l.voxels,
            "bricks": l.bricks,
            "bytes": { "index": l.index_bytes(), "masks": l.mask_bytes(), "tables": tables,
                       "payload": l.payload_bytes(), "total": total },
            "bytes_per_voxel": if l.voxels > 0 { round3(total as f64 / l.voxels as f64) } else { 0.0 },
            "gpu_ms": gpu,
            "gpu_total_ms": round3(level_ms),
            "culled": 0,
        }));
    }
    let mut gpu_ms = serde_json::Map::new();
    for (name, ms) in &pyr.gpu_ms {
        let pass = name.split('/').nth(1).unwrap_or(name);
        let prev = gpu_ms.get(pass).and_then(Value::as_f64).unwrap_or(0.0);
        gpu_ms.insert(pass.to_string(), json!(round3(prev + ms)));
    }
    let wall: serde_json::Map<String, Value> = pyr
        .wall_ms
        .iter()
        .map(|(k, v)| (k.clone(), json!(round3(*v))))
        .collect();
    let g = pyr.levels[0].grid;
    json!({
        "scene": scene,
        "adapter": ctx.adapter_line(),
        "grid": { "origin": g.origin, "voxel_size": g.h, "dims": g.dims },
        "brick_size": BRICK,
        "triangles": mesh.map(|m| m.input_triangles),
        "degenerate_triangles": mesh.map(|m| m.degenerate),
        "albedo_channel": pyr.levels.first().is_some_and(|l| l.stride > crate::texture::format::PAYLOAD_WORDS),
        "pairs": pyr.pairs,
        "culled": false,
        "levels": levels,
        "voxels": all_voxels,
        "bytes": all_bytes,
        "bytes_per_voxel": if all_voxels > 0 { round3(all_bytes as f64 / all_voxels as f64) } else { 0.0 },
        "pages": {
            "page_bytes": ctx.page_size(),
            "max_pages": ctx.max_pages(),
            "scene_payload": ctx.pages_for(pyr.levels.iter().map(|l| l.payload_bytes() / 4).sum()),
        },
        "gpu_ms": gpu_ms,
        "gpu_total_ms": round3(pyr.gpu_ms.iter().map(|(_, m)| m).sum()),
        "stage_wall_ms": wall,
        "build_wall_ms": build_wall_ms.map(round3),
        "load_ms": round3(load_ms),
    })
}

/// The human-readable form of a report (the columns of the paper's Table 1, and more).
pub fn format_text(j: &Value) -> String {
    let mut s = String::new();
    let g = &j["grid"];
    s += &format!("scene      {}\n", j["scene"].as_str().unwrap_or(""));
    s += &format!("adapter    {}\n", j["adapter"].as_str().unwrap_or(""));
    s += &format!(
        "grid       origin {} voxel {} dims {}\n",
        g["origin"], g["voxel_size"], g["dims"]
    );
    if j["triangles"].is_null() {
        s += &format!(
            "triangles  (a saved pyramid); albedo channel: {}\n",
            j["albedo_channel"]
        );
    } else {
        s += &format!(
            "triangles  {} ({} degenerate, dropped); albedo channel: {}\n",
            j["triangles"], j["degenerate_triangles"], j["albedo_channel"]
        );
    }
    if j["culled"].as_bool() == Some(true) {
        s += "culled     hidden voxels dropped (non-empty counts voxels with payload)\n";
    }
    s += "level  resolution        grid voxels   non-empty   culled     bricks   bytes        B/voxel  GPU ms\n";
    for l in j["levels"].as_array().into_iter().flatten() {
        let d = &l["dims"];
        s += &format!(
            "{:<6} {:<17} {:<13} {:<11} {:<10} {:<8} {:<12} {:<8.2} {:.2}\n",
            l["level"].to_string(),
            format!("{}x{}x{}", d[0], d[1], d[2]),
            l["grid_voxels"].to_string(),
            l["voxels"].to_string(),
            l["culled"].to_string(),
            l["bricks"].to_string(),
            l["bytes"]["total"].to_string(),
            l["bytes_per_voxel"].as_f64().unwrap_or(0.0),
            l["gpu_total_ms"].as_f64().unwrap_or(0.0),
        );
    }
    s += &format!(
        "all levels {} voxels, {} bytes, {} B/voxel",
        j["voxels"], j["bytes"], j["bytes_per_voxel"]
    );
    let p = &j["pages"];
    s += &format!(
        "\npages      the scene's payload in {} of {} bytes (this device binds up to {})\ngpu ms    ",
        p["scene_payload"], p["page_bytes"], p["max_pages"]
    );
    for (k, v) in j["gpu_ms"].as_object().into_iter().flatten() {
        s += &format!(" {k} {v}");
    }
    s += &format!(
        "\ntotal      gpu {} ms, build wall {} ms ({}), load {} ms\n",
        j["gpu_total_ms"], j["build_wall_ms"], j["stage_wall_ms"], j["load_ms"]
    );
    if let Some(beams) = j["beams"].as_array() {
        s += "beams      level  L    beams  mean |err| exponential  correlated   (signed: exp, corr)\n";
        for b in beams {
            s += &format!(
                "           {:<6} {:<4} {:<6} {:<22} {:<12} ({}, {})\n",
                b["level"].to_string(),
                b["length"].to_string(),
                b["beams"].to_string(),
                b["exponential_mean_abs_error"].to_string(),
                b["correlated_mean_abs_error"].to_string(),
                b["exponential_mean_signed_error"],
                b["correlated_mean_signed_error"],
            );
        }
    }
    s
}

/// `stats --beams`: the DESIGN default sample (seeded, 1,000 beams per level and axis, L ∈ {1, 4,
/// 16}, R = 16), summarized per level and length.
pub fn beam_report(p: &crate::texture::pyramid::Pyramid, mesh: &GridMesh) -> Result<Value> {
    let beams = crate::report::beams::default_sample(p, 1000, &[1, 4, 16], 1);
    let ms = crate::report::beams::measure(p, mesh, &beams, 16)?;
    Ok(crate::report::beams::summarize(&ms)
        .into_iter()
        .map(|((level, length), s)| {
            json!({
                "level": level, "length": length, "beams": s[0] as u64,
                "exponential_mean_abs_error": round6(s[1]),
                "correlated_mean_abs_error": round6(s[2]),
                "exponential_mean_signed_error": round6(s[3]),
                "correlated_mean_signed_error": round6(s[4]),
            })
        })
        .collect())
}

/// `hitex stats` of any scene (`scene_file`: a scene file, even of one instance): one mesh (built at `resolution`; with `beams`, the beam
/// transmittance measured on its triangles), one saved pyramid (its culling per level), or a
/// scene file (each texture at its own resolution, the instances and everything the renderer
/// keeps).
#[allow(clippy::too_many_arguments)]
pub fn scene_stats(
    ctx: &GpuContext,
    pipes: &Pipelines,
    mut t: crate::render::textures::Textures,
    name: &str,
    scene_file: bool,
    resolution: u32,
    beams: bool,
    load_ms: f64,
) -> Result<Value> {
    if !scene_file {
        let x = &t.textures[0];
        if let Some(mesh) = &x.mesh {
            let gm = GridMesh::fit(mesh, resolution)?;
            let (gp, mut report) = build_report(ctx, pipes, &gm, name, load_ms)
                .map_err(|e| crate::texture::fit::with_largest(ctx, pipes, mesh, resolution, e))?;
            if beams {
                let p = gp.download(ctx)?;
                report["beams"] = beam_report(&p, &gm)?;
            }
            return Ok(report);
        }
        let p = x.pyramid.as_ref().expect("a loaded pyramid");
        if beams {
            crate::bail_input!("{name}: beam transmittance needs the mesh (the truth is measured on its triangles)");
        }
        let gp = p.upload(ctx)?;
        let mut report = self::report(ctx, &gp, None, name, load_ms, None);
        report["culled"] = json!(p.culled);
        for (l, c) in report["levels"]
            .as_array_mut()
            .unwrap()
            .iter_mut()
            .zip(crate::build::cull::culled_per_level(p))
        {
            l["culled"] = json!(c);
        }
        return Ok(report);
    }
    if beams {
        crate::bail_input!("{name}: beam transmittance measures one mesh; give it the mesh");
    }
    t.build(ctx, pipes, &Default::default())?;
    let mut textures = Vec::new();
    let mut bytes = 0u64;
    for x in &t.textures {
        let uploaded;
        let gp = match (&x.gpu, &x.pyramid) {
            (Some(g), _) => g,
            (None, Some(p)) => {
                uploaded = p.upload(ctx)?;
                &uploaded
            }
            _ => unreachable!("built above"),
        };
        let mut r = self::report(ctx, gp, None, &x.name, 0.0, None);
        let count = t
            .instances
            .iter()
            .filter(|i| t.textures[i.texture as usize].name == x.name)
            .count();
        r["instances"] = json!(count);
        r["resolution"] = json!(x.resolution);
        bytes += r["bytes"].as_u64().unwrap_or(0);
        textures.push(r);
    }
    let r = crate::render::cone_march::Renderer::new(ctx)?;
    let gs = t.upload(ctx, &r)?;
    Ok(json!({
        "scene": name, "load_ms": load_ms, "textures": textures,
        "instances": t.instances.len(), "triangles": t.triangles(),
        "top_grid": {"dims": gs.top.dims, "bytes": gs.top.cells.len() * 4},
        "pyramid_bytes": bytes, "render_bytes": gs.bytes,
    }))
}

/// The text `hitex stats` prints for what `scene_stats` reports.
pub fn format_scene(report: &Value) -> String {
    let Some(textures) = report["textures"].as_array() else {
        return format_text(report);
    };
    let mut s = String::new();
    for t in textures {
        s += &format_text(t);
        s += &format!("instances  {} of this texture\n\n", t["instances"]);
    }
    s += &format!(
        "scene      {}: {} instances standing for {} triangles; top grid {} ({} bytes); pyramids {} bytes, on the GPU {} bytes\n",
        report["scene"].as_str().unwrap_or(""),
        report["instances"],
        report["triangles"],
        report["top_grid"]["dims"],
        report["top_grid"]["bytes"],
        report["pyramid_bytes"],
        report["render_bytes"]
    );
    s
}
