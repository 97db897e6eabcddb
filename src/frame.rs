//! The frame-step loop: take the latest silhouette, spawn or clear (the one
//! point of the frame where particles are added or removed), step the
//! simulation for the frame's time, build the instances to draw.
//!
//! Time comes in as an argument, so tests drive the loop with a fake clock.

use capture::{FrameSource, Silhouette};
use render::ParticleInstance;
use sph_core::{Material, NewParticle, Particles, Solver, Vec2};
use springs::Springs;
use std::time::Instant;

use crate::capture_link::{CaptureCommand, CaptureLink, CaptureMode};
use crate::config::{Config, Mode, SpawnPolicy};

/// What happened in one frame, for logs, the overlay and tests.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameStats {
    /// Particles after the frame.
    pub particles: usize,
    /// A body was spawned.
    pub spawned: bool,
    /// The tank was cleared (key, cap or low frame rate).
    pub cleared: Option<&'static str>,
    /// Substeps taken.
    pub substeps: u32,
    /// Smoothed frames per second of the real loop.
    pub fps: f32,
    /// Time capture spent on its newest frame [ms] (on its own thread when
    /// capture runs on one).
    pub capture_ms: f32,
    /// Simulation [ms].
    pub sim_ms: f32,
    /// Instance building [ms].
    pub build_ms: f32,
}

/// The show's state.
pub struct Show {
    /// Effective configuration.
    pub config: Config,
    /// The tank.
    pub particles: Particles,
    /// Jelly links.
    pub springs: Springs,
    /// Solver scratch and counters.
    pub solver: Solver,
    capture: CaptureLink,
    silhouette: Silhouette,
    /// Instances for the renderer, rebuilt each frame.
    pub instances: Vec<ParticleInstance>,
    /// Show time [s] (simulated).
    pub time: f64,
    last_spawn: f64,
    was_present: bool,
    spawn_requested: bool,
    clear_requested: Option<&'static str>,
    /// Bodies spawned since start.
    pub spawns: u64,
    /// Clears since start.
    pub clears: u64,
    /// Paused: nothing moves.
    pub paused: bool,
    last_wall: Option<f64>,
    /// The capture section as the config file last said it, to tell a
    /// reload's own changes from the choices B and M made since.
    file_capture: capture::PixelizeParams,
    fps: f32,
    slow_since: Option<f64>,
    stats: FrameStats,
}

impl std::fmt::Debug for Show {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Show")
            .field("particles", &self.particles.len())
            .field("time", &self.time)
            .finish()
    }
}

impl Show {
    /// A show on `source`, with `fallback` (the demo) when the source fails;
    /// capture runs as `mode` says.
    pub fn new(
        config: Config,
        source: Box<dyn FrameSource>,
        fallback: Option<Box<dyn FrameSource>>,
        mode: CaptureMode,
    ) -> Self {
        let cap = config.show.particle_cap;
        let timeout = config.show.source_timeout;
        let file_capture = config.capture;
        Self {
            capture: CaptureLink::new(mode, source, fallback, config.capture, timeout),
            particles: Particles::with_capacity(cap + 8192),
            springs: Springs::new(config.springs),
            solver: Solver::for_params(&config.sph),
            silhouette: Silhouette::default(),
            instances: Vec::with_capacity(cap + 8192),
            config,
            time: 0.0,
            last_spawn: f64::NEG_INFINITY,
            was_present: false,
            spawn_requested: false,
            clear_requested: None,
            spawns: 0,
            clears: 0,
            paused: false,
            last_wall: None,
            file_capture,
            fps: 60.0,
            slow_since: None,
            stats: FrameStats::default(),
        }
    }

    /// Name of the frame source in use.
    pub fn source_name(&self) -> &str {
        self.capture.source_name()
    }

    /// Asks for a spawn at the next frame.
    pub fn request_spawn(&mut self) {
        self.spawn_requested = true;
    }

    /// Asks for a clear at the next frame.
    pub fn request_clear(&mut self) {
        self.clear_requested = Some("key");
    }

    /// Takes a new configuration while the show runs (a reloaded config
    /// file). Solver, springs, view and show settings apply from the next
    /// frame; capture settings from the next camera frame. A new tank, particle
    /// spacing or rest density makes the particles in the tank meaningless, so
    /// the tank is cleared then; returns whether it was.
    pub fn apply_config(&mut self, new: Config) -> bool {
        let (old, now) = (&self.config.sph, &new.sph);
        let structural = old.tank != now.tank
            || old.particle_spacing != now.particle_spacing
            || old.rest_density != now.rest_density;
        // B and M change the capture settings at run time; a reload keeps
        // those choices unless the file itself changed that key since the
        // last load (the show's config is the one place the state lives).
        let mut new = new;
        let from_file = new.capture;
        if new.capture.background == self.file_capture.background {
            new.capture.background = self.config.capture.background;
        }
        if new.capture.mirror == self.file_capture.mirror {
            new.capture.mirror = self.config.capture.mirror;
        }
        self.file_capture = from_file;
        if self.config.capture != new.capture {
            self.capture.command(CaptureCommand::SetParams(new.capture));
        }
        self.springs.params = new.springs;
        self.config = new;
        if structural {
            self.clear_requested = Some("new tank or particle size");
        }
        structural
    }

    /// Takes the next frame as the empty background (switching the white-wall
    /// rule to a calibrated background, in the show's config too).
    pub fn recalibrate(&mut self) {
        self.config.capture.background = capture::BackgroundMode::Calibrated;
        self.capture.command(CaptureCommand::Recalibrate);
    }

    /// Flips the mirror setting.
    pub fn toggle_mirror(&mut self) {
        self.config.capture.mirror = !self.config.capture.mirror;
        self.capture
            .command(CaptureCommand::SetMirror(self.config.capture.mirror));
    }

    /// Starts the tank afresh after a frame panicked: particles, links and
    /// solver scratch are rebuilt empty, whatever state the panic left them in.
    /// Capture, configuration, counters and counts are kept.
    pub fn recover(&mut self) {
        let cap = self.config.show.particle_cap;
        self.particles = Particles::with_capacity(cap + 8192);
        self.springs = Springs::new(self.config.springs);
        let counters = std::mem::take(&mut self.solver.counters);
        self.solver = Solver::for_params(&self.config.sph);
        self.solver.counters = counters;
        self.instances.clear();
        self.clears += 1;
    }

    /// [`Self::frame`], with a panic caught: logged, the tank started afresh
    /// ([`Self::recover`]), and its message returned. The exhibition's last
    /// line of defence; a panic is a bug to fix, not a way of working.
    pub fn frame_guarded(&mut self, wall: f64) -> Result<(), String> {
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            self.frame(wall);
        }));
        result.map_err(|panic| {
            let msg = crate::panic::message(&*panic);
            log::error!("a frame panicked ({msg}); starting the tank afresh");
            self.recover();
            msg
        })
    }

    /// The newest good silhouette (what the next spawn is made of).
    pub fn silhouette(&self) -> &Silhouette {
        &self.silhouette
    }

    /// Stats of the last frame.
    pub fn stats(&self) -> &FrameStats {
        &self.stats
    }

    /// One frame at wall-clock time `wall` [s] (any monotonic clock; tests
    /// pass a fake one).
    pub fn frame(&mut self, wall: f64) -> &FrameStats {
        self.measure_fps(wall);
        self.poll_capture();
        let t1 = Instant::now();

        // The one structural point of the frame.
        let mut cleared = None;
        if let Some(why) = self.clear_requested {
            cleared = Some(why);
        } else if self
            .slow_since
            .is_some_and(|s| wall - s >= self.config.show.reset_after as f64)
        {
            cleared = Some("low frame rate");
            self.slow_since = None;
        }
        if let Some(why) = cleared {
            self.clear(why);
        }
        self.clear_requested = None;
        let spawned = self.maybe_spawn();
        if let Some(remap) = self.particles.apply_removals() {
            self.springs.remap(remap);
        }

        let mut substeps = 0;
        if !self.paused {
            let dt = self.config.show.frame_dt;
            let report = self.solver.step_frame_with(
                &mut self.particles,
                &self.config.sph,
                dt,
                &mut self.springs,
            );
            substeps = report.substeps;
            self.springs.tear(&self.particles);
            // Particles the divergence guard gave up on go now, links with them.
            if let Some(remap) = self.particles.apply_removals() {
                self.springs.remap(remap);
            }
            self.time += dt as f64;
        }
        let t2 = Instant::now();
        self.build_instances();
        let t3 = Instant::now();
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f32() * 1e3;
        self.stats = FrameStats {
            particles: self.particles.len(),
            spawned,
            cleared,
            substeps,
            fps: self.fps,
            capture_ms: self.capture.busy_ms(),
            sim_ms: ms(t1, t2),
            build_ms: ms(t2, t3),
        };
        &self.stats
    }

    fn measure_fps(&mut self, wall: f64) {
        if let Some(last) = self.last_wall {
            let dt = (wall - last).max(1e-6);
            // Smooth over about half a second of wall time, whatever the rate.
            let alpha = 1.0 - (-dt / 0.5).exp() as f32;
            self.fps += (1.0 / dt as f32 - self.fps) * alpha;
            let reset = self.config.show.reset_fps;
            if reset > 0.0 && self.fps < reset && !self.particles.is_empty() {
                self.slow_since.get_or_insert(wall);
            } else {
                self.slow_since = None;
            }
        }
        self.last_wall = Some(wall);
    }

    fn poll_capture(&mut self) {
        if let Some(silhouette) = self.capture.poll(self.time) {
            self.silhouette = silhouette;
        }
    }

    fn clear(&mut self, why: &'static str) {
        log::info!("clearing {} particles ({why})", self.particles.len());
        self.particles.mark_all_removed();
        self.clears += 1;
    }

    fn maybe_spawn(&mut self) -> bool {
        let show = self.config.show;
        let present = self.silhouette.present;
        let due = match show.spawn {
            SpawnPolicy::Interval => {
                present && self.time - self.last_spawn >= show.spawn_interval as f64
            }
            SpawnPolicy::Arrival => present && !self.was_present,
            SpawnPolicy::Key => false,
        };
        self.was_present = present;
        if !(due || self.spawn_requested) || self.silhouette.cells.is_empty() {
            self.spawn_requested = false;
            return false;
        }
        self.spawn_requested = false;
        let alive = self.particles.len() - self.particles.pending_removals();
        if alive + self.silhouette.cells.len() > show.particle_cap {
            self.clear("particle cap");
            if let Some(remap) = self.particles.apply_removals() {
                self.springs.remap(remap);
            }
        }
        self.spawn_body();
        self.last_spawn = self.time;
        true
    }

    /// Maps the silhouette into the upper part of the tank, one particle per
    /// object cell, horizontally where the visitor stands.
    fn spawn_body(&mut self) {
        let sph = &self.config.sph;
        let s = sph.particle_spacing;
        let sil = &self.silhouette;
        let (tw, th) = (sph.tank.width, sph.tank.height);
        let body_w = sil.cols as f32 * s;
        let mean_col = sil.cells.iter().map(|c| c.col as f32).sum::<f32>() / sil.cells.len() as f32;
        let min_row = sil.cells.iter().map(|c| c.row).min().unwrap_or(0) as f32;
        // The visitor's place in the frame picks the place in the tank.
        let centre = (mean_col + 0.5) / sil.cols as f32 * tw;
        let left = (centre - (mean_col + 0.5) * s).clamp(0.5 * s, (tw - body_w).max(0.5 * s));
        let top = th - self.config.show.spawn_margin - 0.5 * s;
        let material = match self.config.show.mode {
            Mode::Water => Material::Water,
            Mode::Jelly => Material::Jelly,
            Mode::Mixed if self.spawns.is_multiple_of(2) => Material::Jelly,
            Mode::Mixed => Material::Water,
        };
        let cells = sil.cells.iter().map(|c| NewParticle {
            pos: Vec2::new(
                (left + (c.col as f32 + 0.5) * s).clamp(0.0, tw),
                (top - (c.row as f32 - min_row) * s).clamp(0.0, th),
            ),
            vel: Vec2::ZERO,
            color: c.color,
        });
        let (_, range) = self.particles.spawn_body(cells, material, sph.rest_density);
        if material == Material::Jelly {
            self.springs.link_body(&self.particles, range, s);
        }
        self.spawns += 1;
    }

    fn build_instances(&mut self) {
        let radius = self.config.show.particle_radius * self.config.sph.particle_spacing;
        build_instances(&self.particles, radius, &mut self.instances);
    }

    /// The overlay's lines: rate, count, mode, source; per-stage timings.
    pub fn overlay_lines(&self) -> [String; 2] {
        let s = &self.stats;
        let paused = if self.paused { " | paused" } else { "" };
        [
            format!(
                "{:.0} fps | {} particles | {} | source: {}{paused}",
                s.fps,
                s.particles,
                format!("{:?}", self.config.show.mode).to_lowercase(),
                self.source_name(),
            ),
            format!(
                "capture {:.1} ms | sim {:.1} ms ({} substeps) | build {:.1} ms",
                s.capture_ms, s.sim_ms, s.substeps, s.build_ms
            ),
        ]
    }

    /// The overlay as one line, for the log.
    pub fn overlay(&self) -> String {
        self.overlay_lines().join(" | ")
    }
}

/// The renderer's instances for `particles`, hexagons of circumradius
/// `radius` [m], into `out` (cleared first, its allocation kept).
pub fn build_instances(particles: &Particles, radius: f32, out: &mut Vec<ParticleInstance>) {
    out.clear();
    out.extend(
        particles
            .pos
            .iter()
            .zip(&particles.color)
            .map(|(p, c)| ParticleInstance {
                pos: p.to_array(),
                radius,
                color: [quantize(c[0]), quantize(c[1]), quantize(c[2]), 255],
            }),
    );
}

/// 0..1 to a byte; NaN becomes 0.
fn quantize(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}
