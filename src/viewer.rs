//! `hitex view`: the cone-march renderer in a resizable window (winit + egui). An egui panel
//! holds the LOD bias, level, compositing and density toggles, shadows, the sun and the build
//! resolution (rebuilt on a worker thread while the window stays live), with live stats. The
//! mouse orbits (left), pans (right or middle) and zooms (wheel). It redraws only when something
//! changed, so an idle window costs no CPU. `--screenshot` renders N frames into the window and
//! saves the last (scene and panel) for tests and docs.

use crate::auto::AutoOr;
use crate::error::Result;
use crate::gpu::context::GpuContext;
use crate::model::composite::Model;
use crate::render::camera::Camera;
use crate::render::cone_march::{GpuScene, Renderer};
use crate::render::march_layout::Settings;
use crate::render::textures::{BuildOptions, CullPolicy, Textures};
use crate::texture::pyramid::GpuPyramid;
use anyhow::anyhow;
use glam::DVec3;
use std::path::PathBuf;
use std::sync::mpsc::{channel, Receiver};
use std::sync::Arc;
use std::time::Instant;
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::window::{Window, WindowId};

/// The keys the panel lists (and the README).
pub const SHORTCUTS: &[(&str, &str)] = &[
    ("drag left", "orbit"),
    ("drag right / middle", "pan"),
    ("wheel", "zoom"),
    ("R", "reset view"),
    ("+ / -", "LOD bias ±0.25"),
    ("A, 0-9", "auto level, forced level"),
    ("S", "shadows"),
    ("E", "exponential transmittance"),
    ("I", "isotropic density"),
    ("Esc, Q", "quit"),
];

const BACKGROUND: wgpu::Color = wgpu::Color {
    r: 0.05,
    g: 0.06,
    b: 0.08,
    a: 1.0,
};

/// What the window shows: the scene (built on the window's own device when the viewer opens,
/// and kept there) and the initial settings.
pub struct Options {
    /// The scene's name, for the title.
    pub name: String,
    /// The textures and their instances, loaded; mesh textures are built when the window opens
    /// (a single mesh can then be rebuilt at another resolution).
    pub textures: Textures,
    /// The build resolution (`Auto`: from the view the window opens with).
    pub resolution: AutoOr<u32>,
    /// The cap of a resolution chosen from the view.
    pub max_resolution: u32,
    /// Initial shading and LOD (its camera is replaced by the orbit camera).
    pub settings: Settings,
    /// Window size.
    pub size: (u32, u32),
    /// Render `frames` frames, save the last here (PNG) and exit.
    pub screenshot: Option<PathBuf>,
    /// Frames before the screenshot.
    pub frames: u32,
}

/// Orbit camera around a target.
#[derive(Clone, Copy)]
struct Orbit {
    target: DVec3,
    yaw: f64,
    pitch: f64,
    dist: f64,
    fov_y: f64,
}

impl Orbit {
    fn framing(lo: [f64; 3], hi: [f64; 3]) -> Self {
        let c = Camera::default_for(lo, hi, false, 40.0, 1, 1);
        let d = c.eye - c.target;
        Orbit {
            target: c.target,
            yaw: d.x.atan2(d.z),
            pitch: (d.y / d.length()).asin(),
            dist: d.length(),
            fov_y: 40.0,
        }
    }

    fn camera(&self, w: u32, h: u32) -> Camera {
        let dir = DVec3::new(
            self.pitch.cos() * self.yaw.sin(),
            self.pitch.sin(),
            self.pitch.cos() * self.yaw.cos(),
        );
        Camera {
            eye: self.target + dir * self.dist,
            target: self.target,
            up: DVec3::Y,
            fov_y: self.fov_y,
            width: w.max(1),
            height: h.max(1),
        }
    }
}

struct Gfx {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    ctx: Arc<GpuContext>,
    pipes: Arc<crate::build::pipelines::Pipelines>,
    renderer: Renderer,
    scene: GpuScene,
    egui: egui::Context,
    egui_state: egui_winit::State,
    egui_renderer: egui_wgpu::Renderer,
}

struct App {
    opts: Options,
    gfx: Option<Gfx>,
    error: Option<crate::error::Error>,
    orbit: Orbit,
    home: Orbit,
    lod_bias: f32,
    level: Option<u32>,
    shadows: bool,
    exponential: bool,
    isotropic: bool,
    sun_azimuth: f32,
    sun_elevation: f32,
    resolution: u32,
    building: Option<(Receiver<crate::error::Result<GpuPyramid>>, Instant, u32)>,
    frame_ms: Option<f64>,
    frames: u32,
    buttons: [bool; 3],
    cursor: Option<(f64, f64)>,
}

/// Fails with one clear line when no display is there to open a window on.
pub fn check_display() -> Result<()> {
    let x = std::env::var_os("DISPLAY").is_some_and(|d| !d.is_empty());
    let wl = std::env::var_os("WAYLAND_DISPLAY").is_some_and(|d| !d.is_empty());
    if !x && !wl {
        crate::bail_input!("no display: hitex view needs an X11 display (DISPLAY is not set; run it under xvfb-run for a virtual one)");
    }
    Ok(())
}

/// Opens the window and runs until it is closed (or the screenshot is saved).
pub fn run(opts: Options) -> Result<()> {
    check_display()?;
    let event_loop =
        EventLoop::new().map_err(|e| anyhow!("no display: cannot open the window system ({e})"))?;
    event_loop.set_control_flow(ControlFlow::Wait);
    let (lo, hi) = opts.textures.world_box();
    let home = Orbit::framing(lo, hi);
    let s = opts.settings;
    let l = s.light.sun;
    let mut app = App {
        resolution: opts.resolution.value().unwrap_or(256),
        orbit: home,
        home,
        lod_bias: s.lod_bias as f32,
        level: s.level,
        shadows: s.light.shadows,
        exponential: s.model == Model::Exponential,
        isotropic: s.isotropic,
        sun_azimuth: l.x.atan2(l.z).to_degrees() as f32,
        sun_elevation: l.y.clamp(-1.0, 1.0).asin().to_degrees() as f32,
        opts,
        gfx: None,
        error: None,
        building: None,
        frame_ms: None,
        frames: 0,
        buttons: [false; 3],
        cursor: None,
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| anyhow!("window event loop: {e}"))?;
    match app.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

impl Options {
    fn levels(&self) -> u32 {
        self.textures
            .textures
            .iter()
            .map(|t| t.levels() as u32)
            .max()
            .unwrap_or(1)
    }
}

impl App {
    fn settings(&self, w: u32, h: u32) -> Settings {
        let (az, el) = (
            (self.sun_azimuth as f64).to_radians(),
            (self.sun_elevation as f64).to_radians(),
        );
        Settings {
            camera: self.orbit.camera(w, h),
            level: self.level,
            lod_bias: self.lod_bias as f64,
            model: if self.exponential {
                Model::Exponential
            } else {
                Model::Correlated
            },
            isotropic: self.isotropic,
            light: crate::render::light::Light {
                shadows: self.shadows,
                sun: DVec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos()),
                ..self.opts.settings.light
            },
        }
    }

    fn init(&mut self, el: &ActiveEventLoop) -> Result<()> {
        let (w, h) = self.opts.size;
        let attrs = Window::default_attributes()
            .with_title(format!("hitex view — {}", self.opts.name))
            .with_inner_size(winit::dpi::PhysicalSize::new(w, h));
        let window = Arc::new(
            el.create_window(attrs)
                .map_err(|e| anyhow!("cannot open a window: {e}"))?,
        );
        let mut desc =
            wgpu::InstanceDescriptor::new_with_display_handle(Box::new(el.owned_display_handle()));
        desc.backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::all());
        let instance = wgpu::Instance::new(desc);
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| anyhow!("cannot draw into the window: {e}"))?;
        let ctx = Arc::new(GpuContext::for_surface(&instance, &surface)?);
        eprintln!("hitex: adapter {}", ctx.adapter_line());
        let size = window.inner_size();
        let caps = surface.get_capabilities(
            ctx.adapter
                .as_ref()
                .expect("the viewer makes its own device"),
        );
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| f.is_srgb())
            .or_else(|| caps.formats.first().copied())
            .ok_or_else(|| anyhow!("the window offers no surface format"))?;
        let mut usage = wgpu::TextureUsages::RENDER_ATTACHMENT;
        if caps.usages.contains(wgpu::TextureUsages::COPY_SRC) {
            usage |= wgpu::TextureUsages::COPY_SRC;
        }
        let config = wgpu::SurfaceConfiguration {
            usage,
            format,
            color_space: wgpu::SurfaceColorSpace::Auto,
            width: size.width.max(1),
            height: size.height.max(1),
            desired_maximum_frame_latency: 2,
            present_mode: wgpu::PresentMode::Fifo,
            alpha_mode: caps.alpha_modes[0],
            view_formats: vec![],
        };
        surface.configure(&ctx.device, &config);
        let pipes = Arc::new(crate::build::pipelines::Pipelines::new(&ctx)?);
        let renderer = Renderer::new(&ctx)?;
        // Resolution auto: from the view the window opens with. The viewer never culls: its
        // camera can go anywhere.
        let (lo, hi) = self.opts.textures.world_box();
        let (w, h) = self.opts.size;
        let camera = Camera::default_for(lo, hi, false, 40.0, w, h);
        let reports = self.opts.textures.build(
            &ctx,
            &pipes,
            &BuildOptions {
                resolution: self.opts.resolution,
                max_resolution: self.opts.max_resolution,
                camera: Some(&camera),
                cull: CullPolicy::Off,
            },
        )?;
        for r in &reports {
            if let Some(res) = r.resolution {
                eprintln!("hitex: built {} at {res}", r.name);
                self.resolution = res;
            }
        }
        let scene = self.opts.textures.upload(&ctx, &renderer)?;
        let egui = egui::Context::default();
        let egui_state = egui_winit::State::new(
            egui.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            Some(ctx.limits.max_texture_dimension_2d as usize),
        );
        let egui_renderer = egui_wgpu::Renderer::new(&ctx.device, format, Default::default());
        self.gfx = Some(Gfx {
            window,
            surface,
            config,
            ctx,
            pipes,
            renderer,
            scene,
            egui,
            egui_state,
            egui_renderer,
        });
        Ok(())
    }

    /// The mesh of a scene that is one mesh as it is: the panel can rebuild it.
    fn rebuildable(&self) -> Option<&crate::texture::mesh::Mesh> {
        let t = &self.opts.textures;
        match (&t.textures[..], t.instances.len()) {
            ([one], 1) => one.mesh.as_ref(),
            _ => None,
        }
    }

    fn rebuild(&mut self) {
        let (Some(g), Some(mesh)) = (&self.gfx, self.rebuildable()) else {
            return;
        };
        let (ctx, pipes, mesh, res) = (
            g.ctx.clone(),
            g.pipes.clone(),
            mesh.clone(),
            self.resolution,
        );
        let (tx, rx) = channel();
        let window = g.window.clone();
        std::thread::spawn(move || {
            let r = crate::texture::fit::build_fitting(&ctx, &pipes, &mesh, res, false)
                .map(|f| f.pyramid);
            let _ = tx.send(r);
            window.request_redraw();
        });
        self.building = Some((rx, Instant::now(), res));
    }

    /// One frame: the scene, then the panel on top. Returns the image when `capture`.
    fn frame(&mut self, capture: bool) -> Result<Option<(Vec<u8>, u32, u32)>> {
        if let Some((rx, _, res)) = &self.building {
            if let Ok(r) = rx.try_recv() {
                let res = *res;
                self.building = None;
                let p = r?;
                let g = self.gfx.as_mut().unwrap();
                let t = &mut self.opts.textures.textures[0];
                t.gpu = Some(p);
                t.resolution = Some(res);
                g.scene = self.opts.textures.upload(&g.ctx, &g.renderer)?;
                if let Some(k) = self.level {
                    self.level = Some(k.min(self.opts.levels() - 1));
                }
            }
        }
        let (w, h) = {
            let g = self.gfx.as_ref().unwrap();
            (g.config.width, g.config.height)
        };
        let s = self.settings(w, h);
        // The panel first (its changes apply from the next frame).
        let raw = {
            let g = self.gfx.as_mut().unwrap();
            g.egui_state.take_egui_input(&g.window)
        };
        let egui_ctx = self.gfx.as_ref().unwrap().egui.clone();
        let mut reset = false;
        let mut rebuild = false;
        let full = egui_ctx.run_ui(raw, |ui| {
            egui::Panel::left("hitex panel").show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    self.panel(ui, &s, &mut reset, &mut rebuild);
                });
            });
        });
        if reset {
            self.orbit = self.home;
        }
        if rebuild && self.building.is_none() {
            self.rebuild();
        }
        let g = self.gfx.as_mut().unwrap();
        g.egui_state
            .handle_platform_output(&g.window, full.platform_output.clone());
        let tris = g
            .egui
            .tessellate(full.shapes.clone(), full.pixels_per_point);
        for (id, deltas) in &full.textures_delta.set {
            for delta in deltas {
                g.egui_renderer
                    .update_texture(&g.ctx.device, &g.ctx.queue, *id, delta);
            }
        }
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [w, h],
            pixels_per_point: full.pixels_per_point,
        };
        let frame = match g.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                g.surface.configure(&g.ctx.device, &g.config);
                g.window.request_redraw();
                return Ok(None);
            }
            _ => {
                g.window.request_redraw();
                return Ok(None);
            }
        };
        let view = frame.texture.create_view(&Default::default());
        let (_bufs, bg) = g.renderer.bind(&g.ctx, &g.scene, &s)?;
        let display = g
            .renderer
            .display_pipeline(&g.ctx, g.config.format, &g.scene)?;
        let mut prof = crate::gpu::context::Profiler::new(&g.ctx, 1);
        let mut enc = g.ctx.device.create_command_encoder(&Default::default());
        let extra =
            g.egui_renderer
                .update_buffers(&g.ctx.device, &g.ctx.queue, &mut enc, &tris, &screen);
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("view"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(BACKGROUND),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: prof.render_pass("cone march"),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&display);
            pass.set_bind_group(0, &bg, &[]);
            pass.draw(0..3, 0..1);
        }
        {
            let pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("panel"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Load,
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            let mut pass = pass.forget_lifetime();
            g.egui_renderer.render(&mut pass, &tris, &screen);
        }
        g.ctx
            .queue
            .submit(extra.into_iter().chain(std::iter::once(enc.finish())));
        // The screenshot: the frame as drawn, read back before it is presented.
        let shot = if capture {
            if !g.config.usage.contains(wgpu::TextureUsages::COPY_SRC) {
                crate::bail_input!(
                    "this window's surface cannot be read back (no COPY_SRC), so no screenshot"
                );
            }
            Some(g.ctx.read_texture(&frame.texture, w, h, 4)?)
        } else {
            None
        };
        g.window.pre_present_notify();
        g.ctx.queue.present(frame);
        for id in &full.textures_delta.free {
            g.egui_renderer.free_texture(id);
        }
        self.frame_ms = prof
            .finish(&g.ctx)?
            .first()
            .map(|(_, ms)| *ms)
            .or(self.frame_ms);
        let delay = full
            .viewport_output
            .get(&egui::ViewportId::ROOT)
            .map(|v| v.repaint_delay)
            .unwrap_or(std::time::Duration::MAX);
        if delay.is_zero() || self.building.is_some() {
            g.window.request_redraw();
        }
        let Some(bytes) = shot else {
            return Ok(None);
        };
        let bgra = matches!(
            g.config.format,
            wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
        );
        let rgba = bytes
            .chunks_exact(4)
            .flat_map(|px| {
                if bgra {
                    [px[2], px[1], px[0], 255]
                } else {
                    [px[0], px[1], px[2], 255]
                }
            })
            .collect();
        Ok(Some((rgba, w, h)))
    }

    fn panel(&mut self, ui: &mut egui::Ui, s: &Settings, reset: &mut bool, rebuild: &mut bool) {
        ui.heading("hitex");
        ui.label(&self.opts.name);
        ui.separator();
        let levels = self.opts.levels();
        ui.add(egui::Slider::new(&mut self.lod_bias, -2.0..=4.0).text("LOD bias"));
        egui::ComboBox::from_label("level")
            .selected_text(match self.level {
                None => "auto".to_string(),
                Some(k) => k.to_string(),
            })
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut self.level, None, "auto");
                for k in 0..levels {
                    ui.selectable_value(&mut self.level, Some(k), k.to_string());
                }
            });
        ui.checkbox(&mut self.shadows, "shadows");
        ui.checkbox(&mut self.exponential, "exponential transmittance");
        ui.checkbox(&mut self.isotropic, "isotropic density");
        ui.add(egui::Slider::new(&mut self.sun_azimuth, -180.0..=180.0).text("sun azimuth °"));
        ui.add(egui::Slider::new(&mut self.sun_elevation, -89.0..=89.0).text("sun elevation °"));
        if self.rebuildable().is_some() {
            ui.horizontal(|ui| {
                ui.add(
                    egui::DragValue::new(&mut self.resolution)
                        .range(8..=1024)
                        .prefix("resolution "),
                );
                let busy = self.building.is_some();
                if ui
                    .add_enabled(!busy, egui::Button::new("rebuild"))
                    .clicked()
                {
                    *rebuild = true;
                }
            });
            if let Some((_, t, res)) = &self.building {
                ui.horizontal(|ui| {
                    ui.spinner();
                    ui.label(format!(
                        "building at {res}: {:.1} s",
                        t.elapsed().as_secs_f64()
                    ));
                });
            }
        } else {
            ui.label(
                if self.opts.textures.instances.len() > 1 || self.opts.textures.textures.len() > 1 {
                    "(a scene file: its textures are built once, at their resolutions)"
                } else {
                    "(a saved pyramid: its resolution is fixed)"
                },
            );
        }
        if ui.button("reset view").clicked() {
            *reset = true;
        }
        ui.separator();
        let g = self.gfx.as_ref().unwrap();
        let (k0, k1) = crate::render::cone_march::levels_used(&g.scene, s);
        ui.label(format!(
            "frame GPU {}",
            self.frame_ms.map_or("n/a".into(), |m| format!("{m:.1} ms"))
        ));
        ui.label(format!("levels used {k0}..={k1} of 0..={}", levels - 1));
        ui.label(format!(
            "resolution {}",
            if self.opts.textures.textures.len() == 1 {
                self.opts.textures.textures[0]
                    .resolution
                    .map_or("(saved)".into(), |r| r.to_string())
            } else {
                "(per texture)".into()
            }
        ));
        egui::Grid::new("levels").striped(true).show(ui, |ui| {
            ui.label("level");
            ui.label("voxels");
            ui.label("KiB");
            ui.end_row();
            // Summed over the textures (a scene file may have several).
            for k in 0..self.opts.levels() as usize {
                let (mut voxels, mut bytes) = (0, 0);
                for t in &self.opts.textures.textures {
                    if let Some(&(v, b)) = t.level_sizes().get(k) {
                        voxels += v;
                        bytes += b;
                    }
                }
                ui.label(k.to_string());
                ui.label(voxels.to_string());
                ui.label(format!("{}", bytes / 1024));
                ui.end_row();
            }
        });
        ui.label(format!("adapter {}", g.ctx.adapter_line()));
        ui.separator();
        egui::CollapsingHeader::new("keys")
            .default_open(true)
            .show(ui, |ui| {
                for (k, what) in SHORTCUTS {
                    ui.label(format!("{k}: {what}"));
                }
            });
    }

    fn key(&mut self, key: &Key, el: &ActiveEventLoop) {
        let levels = self.opts.levels();
        match key {
            Key::Named(NamedKey::Escape) => el.exit(),
            Key::Character(c) => match c.as_str() {
                "q" | "Q" => el.exit(),
                "r" | "R" => self.orbit = self.home,
                "s" | "S" => self.shadows = !self.shadows,
                "e" | "E" => self.exponential = !self.exponential,
                "i" | "I" => self.isotropic = !self.isotropic,
                "a" | "A" => self.level = None,
                "+" | "=" => self.lod_bias = (self.lod_bias + 0.25).min(4.0),
                "-" => self.lod_bias = (self.lod_bias - 0.25).max(-2.0),
                d if d.len() == 1 && d.as_bytes()[0].is_ascii_digit() => {
                    let k = (d.as_bytes()[0] - b'0') as u32;
                    if k < levels {
                        self.level = Some(k);
                    }
                }
                _ => {}
            },
            _ => {}
        }
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.gfx.is_some() {
            return;
        }
        if let Err(e) = self.init(el) {
            self.error = Some(e);
            el.exit();
            return;
        }
        self.gfx.as_ref().unwrap().window.request_redraw();
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(g) = self.gfx.as_mut() else {
            return;
        };
        let response = g.egui_state.on_window_event(&g.window, &event);
        // egui asks to repaint on RedrawRequested itself; honouring that would redraw forever.
        if response.repaint && !matches!(event, WindowEvent::RedrawRequested) {
            g.window.request_redraw();
        }
        match event {
            WindowEvent::CloseRequested => el.exit(),
            WindowEvent::Resized(size) => {
                g.config.width = size.width.max(1);
                g.config.height = size.height.max(1);
                g.surface.configure(&g.ctx.device, &g.config);
                g.window.request_redraw();
            }
            WindowEvent::RedrawRequested => {
                let shooting = self.opts.screenshot.is_some();
                let last = shooting && self.frames + 1 >= self.opts.frames.max(1);
                match self.frame(last) {
                    Ok(img) => {
                        self.frames += 1;
                        if let (Some(path), Some((rgba, w, h))) = (&self.opts.screenshot, img) {
                            let r = image::RgbaImage::from_raw(w, h, rgba)
                                .ok_or_else(|| anyhow!("screenshot buffer size"))
                                .and_then(|img| {
                                    let mut png = std::io::Cursor::new(Vec::new());
                                    img.write_to(&mut png, image::ImageFormat::Png)?;
                                    Ok(crate::output::write_atomic(path, &png.into_inner())?)
                                });
                            if let Err(e) = r {
                                self.error = Some(e.into());
                            } else {
                                eprintln!(
                                    "hitex: wrote {} after {} frames",
                                    path.display(),
                                    self.frames
                                );
                            }
                            el.exit();
                        } else if shooting {
                            if let Some(g) = &self.gfx {
                                g.window.request_redraw();
                            }
                        }
                    }
                    Err(e) => {
                        self.error = Some(e);
                        el.exit();
                    }
                }
            }
            WindowEvent::KeyboardInput { event, .. }
                if !response.consumed && event.state == ElementState::Pressed =>
            {
                self.key(&event.logical_key, el);
                g_redraw(&self.gfx);
            }
            WindowEvent::MouseInput { state, button, .. } if !response.consumed => {
                let i = match button {
                    MouseButton::Left => 0,
                    MouseButton::Right => 1,
                    MouseButton::Middle => 2,
                    _ => return,
                };
                self.buttons[i] = state == ElementState::Pressed;
            }
            WindowEvent::CursorMoved { position, .. } => {
                let (x, y) = (position.x, position.y);
                if let Some((px, py)) = self.cursor {
                    let (dx, dy) = (x - px, y - py);
                    if !response.consumed && self.buttons[0] {
                        self.orbit.yaw -= dx * 0.01;
                        self.orbit.pitch = (self.orbit.pitch + dy * 0.01).clamp(-1.55, 1.55);
                        g_redraw(&self.gfx);
                    } else if !response.consumed && (self.buttons[1] || self.buttons[2]) {
                        let cam = self.orbit.camera(1, 1);
                        let f = cam.frame();
                        let k = self.orbit.dist * 0.0015;
                        self.orbit.target += (f.up * dy - f.right * dx) * k;
                        g_redraw(&self.gfx);
                    }
                }
                self.cursor = Some((x, y));
            }
            WindowEvent::MouseWheel { delta, .. } if !response.consumed => {
                let lines = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y as f64,
                    MouseScrollDelta::PixelDelta(p) => p.y / 40.0,
                };
                self.orbit.dist *= 0.9f64.powf(lines);
                g_redraw(&self.gfx);
            }
            _ => {}
        }
    }
}

fn g_redraw(g: &Option<Gfx>) {
    if let Some(g) = g {
        g.window.request_redraw();
    }
}
