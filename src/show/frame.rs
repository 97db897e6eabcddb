//! The frame-step loop: take the latest silhouette, ask the policy whether to
//! clear or spawn (the one point of the frame where particles are added or
//! removed), move the live shadow, step the tank for the frame's time, build
//! the instances to draw.
//!
//! Time comes in as an argument, so tests drive the loop with a fake clock.
//! Keys, the config reload and the runners change the show through its
//! methods only.

use capture::{FrameSource, Silhouette};
use render::ParticleInstance;
use sph_core::{Material, Particles};
use std::time::Instant;

use crate::config::{Config, ConfigChanges, Mode};
use crate::show::capture_link::{CaptureCommand, CaptureLink, CaptureMode};
use crate::show::journal::Event;
use crate::show::pictures::Pictures;
use crate::show::placement;
use crate::show::policy::{Inputs, Policy};
use crate::show::tank::Tank;
use crate::show::touch::Touch;
use crate::show::view::{self, OverlayFacts};

pub use crate::show::view::FrameStats;

/// Room kept in the tank's columns beyond the particle cap (a body spawned
/// at the cap).
const HEADROOM: usize = 8192;

/// A frame that panicked and was caught ([`Show::frame_guarded`]).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("a frame panicked ({message})")]
pub struct FramePanic {
    /// The panic's text.
    pub message: String,
}

/// The show's state.
pub struct Show {
    config: Config,
    tank: Tank,
    policy: Policy,
    touch: Touch,
    capture: CaptureLink,
    silhouette: Silhouette,
    instances: Vec<ParticleInstance>,
    /// The jelly bodies' pictures and their triangles (the `picture` style).
    pictures: Pictures,
    /// Where particle 0 is among the instances (after the shadow's).
    first_particle: u32,
    time: f64,
    spawns: u64,
    clears: u64,
    paused: bool,
    /// The capture section as the config file last said it, to tell a
    /// reload's own changes from the choices B and M made since.
    file_capture: capture::PixelizeParams,
    stats: FrameStats,
    /// The verbs called since the last frame, kept while recording.
    journal: Option<Vec<Event>>,
    /// A silhouette handed in for the next frame (a replay), in place of
    /// capture's.
    fed: Option<Silhouette>,
    /// A picture handed in for the next jelly spawn (a replay), in place of
    /// one cut out of the silhouette's frame.
    fed_picture: Option<capture::Picture>,
    /// Whether this frame took a new silhouette.
    fresh: bool,
}

impl std::fmt::Debug for Show {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Show")
            .field("particles", &self.tank.len())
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
        let mut tank = Tank::new(&config.sph, config.springs, cap + HEADROOM);
        tank.set_threads(config.show.threads);
        // Nothing in the show reads a particle's density or pressure: the
        // GPU's solver leaves them on the device. What the show reads of
        // the particles (to draw them, tear links, melt colours) may be a
        // frame old: the GPU's frame never waits for its own readback.
        tank.keep_density_and_pressure(false);
        tank.set_readback(sph_core::Readback::FrameLate);
        Self {
            capture: CaptureLink::new(mode, source, fallback, config.capture, timeout),
            tank,
            policy: Policy::default(),
            touch: Touch::default(),
            silhouette: Silhouette::default(),
            instances: Vec::with_capacity(cap + HEADROOM),
            pictures: Pictures::default(),
            first_particle: 0,
            config,
            time: 0.0,
            spawns: 0,
            clears: 0,
            paused: false,
            file_capture,
            stats: FrameStats::default(),
            journal: None,
            fed: None,
            fed_picture: None,
            fresh: false,
        }
    }

    /// Starts (or stops) keeping the verbs called, for a recording.
    pub fn keep_journal(&mut self, on: bool) {
        self.journal = on.then(Vec::new);
    }

    /// The verbs called since the last take, in order.
    pub fn take_journal(&mut self) -> Vec<Event> {
        self.journal
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    fn note(&mut self, event: Event) {
        if let Some(j) = &mut self.journal {
            j.push(event);
        }
    }

    /// The silhouette the last frame took, when it was a new one.
    pub fn fresh_silhouette(&self) -> Option<&Silhouette> {
        self.fresh.then_some(&self.silhouette)
    }

    /// Hands in the silhouette the next frame takes, as if capture had just
    /// delivered it (a replay).
    pub fn feed_silhouette(&mut self, silhouette: Silhouette) {
        self.fed = Some(silhouette);
    }

    /// Hands in the picture the next jelly spawn takes (a replay: the one
    /// the recorded show cut out of its camera frame).
    pub fn feed_picture(&mut self, picture: capture::Picture) {
        self.fed_picture = Some(picture);
    }

    /// The effective configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The tank: particles, links, solver counters.
    pub fn tank(&self) -> &Tank {
        &self.tank
    }

    /// The tank's particles: under the GPU's solver, those of the frame
    /// before the last until [`Self::settle`] or the next frame.
    pub fn particles(&self) -> &Particles {
        self.tank.particles()
    }

    /// Brings the particles up to the last frame, waiting for the device
    /// where they are still on their way back (a bench; the show's frames
    /// need not).
    pub fn settle(&mut self) {
        self.tank.settle();
    }

    /// Instances for the renderer, rebuilt each frame: the shadow, then the
    /// particles.
    pub fn instances(&self) -> &[ParticleInstance] {
        &self.instances
    }

    /// What the renderer draws: [`Self::instances`], where the particles'
    /// positions are taken from the buffer the GPU's solver left them in,
    /// not sent again, when it runs on the renderer's device (the one
    /// [`Self::share_device`] was given: draw on that one).
    pub fn drawn(&self) -> render::Instances<'_> {
        let positions =
            self.tank
                .device_positions()
                .map(|(buffer, count)| render::DevicePositions {
                    buffer,
                    first: self.first_particle as usize,
                    count,
                });
        render::Instances {
            all: &self.instances,
            positions,
        }
    }

    /// The jelly bodies' pictures and, in the `picture` style, their
    /// triangles as the last frame left them.
    pub fn pictures(&self) -> &Pictures {
        &self.pictures
    }

    /// Hands the pictures to `pipeline` for the frames it draws next (every
    /// runner calls it before drawing; it uploads only what changed).
    pub fn set_pictures(&self, gpu: &render::Gpu, pipeline: &mut render::ParticlePipeline) {
        let p = &self.pictures;
        pipeline.set_pictures(
            &gpu.device,
            &gpu.queue,
            p.atlas_size(),
            &p.slots(),
            p.mesh(self.first_particle),
        );
    }

    /// Show time [s] (simulated).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Bodies spawned since start.
    pub fn spawns(&self) -> u64 {
        self.spawns
    }

    /// Clears since start (key, cap, low frame rate, a frame that panicked).
    pub fn clears(&self) -> u64 {
        self.clears
    }

    /// Whether nothing moves.
    pub fn paused(&self) -> bool {
        self.paused
    }

    /// The live shadow touching the water, when there is one.
    pub fn shadow(&self) -> Option<&sph_core::KinematicSolid> {
        self.touch.solid()
    }

    /// Where the simulation runs and why, once `sph.solver` (`auto`,
    /// `gpu-flip`) made it a choice.
    pub fn solver_choice(&self) -> Option<&str> {
        self.tank.solver_choice()
    }

    /// Simulates on `gpu`'s device from now on where the GPU's solver runs
    /// or is chosen later: one device for simulation and drawing, the one
    /// the window presents from. Its errors stop the solver as its own
    /// device's would (the frames go on on the CPU). A device opened
    /// without the solver's limits is left to drawing.
    pub fn share_device(&mut self, gpu: &render::Gpu) {
        let shared = sph_gpu::Compute::shared(
            gpu.device.clone(),
            gpu.queue.clone(),
            gpu.adapter.get_info(),
        );
        match shared {
            Ok(compute) => {
                gpu.on_error(compute.error_listener());
                self.tank.share_device(compute);
            }
            Err(e) => log::info!("the GPU's solver keeps a device of its own: {e}"),
        }
    }

    /// The method the simulation runs (for `auto`, the one it chose).
    pub fn solver_kind(&self) -> sph_core::SolverKind {
        self.tank.solver_kind()
    }

    /// Name of the frame source in use.
    pub fn source_name(&self) -> &str {
        self.capture.source_name()
    }

    /// Asks for a spawn at the next frame.
    pub fn request_spawn(&mut self) {
        self.note(Event::Spawn);
        self.policy.request_spawn();
    }

    /// Asks for a clear at the next frame.
    pub fn request_clear(&mut self) {
        self.note(Event::Clear);
        self.policy.request_clear("key");
    }

    /// Sets the material of the next bodies.
    pub fn set_mode(&mut self, mode: Mode) {
        self.note(Event::Mode(mode));
        self.config.show.mode = mode;
    }

    /// Pauses or resumes the simulation (capture and drawing go on).
    pub fn toggle_pause(&mut self) {
        self.note(Event::Pause);
        self.paused = !self.paused;
    }

    /// Takes a new configuration while the show runs (a reloaded config
    /// file). Solver, springs, view and show settings apply from the next
    /// frame; capture settings from the next camera frame. A new tank, particle
    /// spacing or rest density makes the particles in the tank meaningless, so
    /// the tank is cleared then; returns whether it was. A configuration
    /// that changes nothing (a slider held still) is not journaled.
    pub fn apply_config(&mut self, new: Config) -> bool {
        if new == self.config && new.capture == self.file_capture {
            return false;
        }
        if self.journal.is_some() {
            self.note(match ConfigChanges::between(&self.config, &new) {
                Ok(changes) => Event::Changes(changes),
                Err(_) => Event::Config(Box::new(new.clone())),
            });
        }
        let (old, now) = (&self.config.sph, &new.sph);
        let structural = old.tank != now.tank
            || old.particle_spacing != now.particle_spacing
            || old.rest_density != now.rest_density;
        // B and M change the capture settings at run time; a reload keeps
        // those choices unless the file itself changed that key since the
        // last load (the show's config is the one place the state lives).
        let mut new = new;
        let from_file = new.capture;
        if new.capture.segmentation == self.file_capture.segmentation {
            new.capture.segmentation = self.config.capture.segmentation;
        }
        if new.capture.mirror == self.file_capture.mirror {
            new.capture.mirror = self.config.capture.mirror;
        }
        self.file_capture = from_file;
        if self.config.capture != new.capture {
            self.capture.command(CaptureCommand::SetParams(new.capture));
        }
        self.tank.set_spring_params(new.springs);
        self.tank.set_threads(new.show.threads);
        self.config = new;
        if structural {
            self.policy.request_clear("new tank or particle size");
        }
        structural
    }

    /// Takes the next frame as the empty background (switching the white-wall
    /// rule to a calibrated background, in the show's config too).
    pub fn recalibrate(&mut self) {
        self.note(Event::Recalibrate);
        self.config.capture.segmentation = capture::Segmentation::Calibrated;
        self.capture.command(CaptureCommand::Recalibrate);
    }

    /// Flips the mirror setting.
    pub fn toggle_mirror(&mut self) {
        self.note(Event::Mirror);
        self.config.capture.mirror = !self.config.capture.mirror;
        self.capture
            .command(CaptureCommand::SetMirror(self.config.capture.mirror));
    }

    /// Replaces the tank's contents with a prepared scene (benches): its
    /// jelly bodies are linked.
    pub fn load_scene(&mut self, particles: Particles) {
        self.tank.load(particles, &self.config.sph);
    }

    /// Starts the tank afresh after a frame panicked: particles, links,
    /// shadow and solver scratch are rebuilt empty, whatever state the panic
    /// left them in. Capture, configuration, counters and counts are kept.
    pub fn recover(&mut self) {
        let cap = self.config.show.particle_cap;
        self.tank
            .reset(&self.config.sph, self.config.springs, cap + HEADROOM);
        self.touch.clear();
        self.instances.clear();
        self.pictures.clear();
        self.clears += 1;
    }

    /// [`Self::frame`], with a panic caught: logged, the tank started afresh
    /// ([`Self::recover`]), and its message returned. The exhibition's last
    /// line of defence; a panic is a bug to fix, not a way of working.
    pub fn frame_guarded(&mut self, wall: f64) -> Result<(), FramePanic> {
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            self.frame(wall);
        }));
        result.map_err(|panic| {
            let e = FramePanic {
                message: crate::show::panic::message(&*panic),
            };
            log::error!("{e}; starting the tank afresh");
            self.recover();
            e
        })
    }

    /// For the panic drill only: breaks the tank as a bug would, so that the
    /// next frame panics.
    #[doc(hidden)]
    pub fn break_tank_for_drill(&mut self) {
        self.tank.break_columns_for_drill();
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
        let fresh = self.poll_capture();
        let t0 = Instant::now();
        let decision = self.policy.decide(
            &self.config.show,
            Inputs {
                wall,
                time: self.time,
                present: self.silhouette.present,
                body_cells: self.silhouette.cells.len(),
                alive: self.tank.alive(),
            },
        );
        // The one structural point of the frame.
        if let Some(why) = decision.clear {
            log::info!("clearing {} particles ({why})", self.tank.len());
            self.tank.clear();
            self.clears += 1;
        }
        self.tank.remove_marked();
        if decision.spawn {
            self.spawn_body();
        }
        self.pictures.follow(&self.tank);
        let touch_start = Instant::now();
        if self.config.show.touch {
            let (sph, touch) = (&self.config.sph, &self.config.touch);
            self.touch
                .update(&self.silhouette, fresh, self.time, sph, touch);
        } else {
            self.touch.clear();
        }
        let t1 = Instant::now();

        let mut substeps = 0;
        let before = {
            let c = self.tank.counters();
            (c.touched, c.bus_bytes, c.device_waits)
        };
        if !self.paused {
            let dt = self.config.show.frame_dt;
            let report = self.tank.step(&self.config.sph, dt, self.touch.solid());
            substeps = report.substeps;
            self.time += dt as f64;
        }
        let t2 = Instant::now();
        self.build_instances();
        let t3 = Instant::now();
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f32() * 1e3;
        self.stats = FrameStats {
            particles: self.tank.len(),
            spawned: decision.spawn,
            cleared: decision.clear,
            substeps,
            fps: self.policy.fps(),
            capture_ms: self.capture.busy_ms(),
            touch_ms: ms(touch_start, t1),
            touched: self.tank.counters().touched - before.0,
            bus_bytes: self.tank.counters().bus_bytes.saturating_sub(before.1),
            device_waits: self.tank.counters().device_waits.saturating_sub(before.2),
            // The structural edit and the step, as before touch came in.
            sim_ms: ms(t0, touch_start) + ms(t1, t2),
            build_ms: ms(t2, t3),
        };
        &self.stats
    }

    /// Takes the newest silhouette (handed in, or capture's); true when
    /// there was a new one. Colours are kept at 8 bits a channel, what the
    /// screen shows, so that a recording holds them exactly.
    fn poll_capture(&mut self) -> bool {
        let new = self.fed.take().or_else(|| self.capture.poll(self.time));
        self.fresh = match new {
            Some(mut silhouette) => {
                for c in &mut silhouette.cells {
                    c.color = c.color.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() / 255.0);
                }
                self.silhouette = silhouette;
                true
            }
            None => false,
        };
        self.fresh
    }

    /// A body from the silhouette, of the material the mode says.
    fn spawn_body(&mut self) {
        let material = match self.config.show.mode {
            Mode::Water => Material::Water,
            Mode::Jelly => Material::Jelly,
            Mode::Mixed if self.spawns.is_multiple_of(2) => Material::Jelly,
            Mode::Mixed => Material::Water,
        };
        let body = placement::body(
            &self.silhouette,
            &self.config.sph,
            self.config.show.spawn_margin,
        );
        let lattice = placement::cells(&self.silhouette);
        let id = self.tank.spawn(body, &lattice, material, &self.config.sph);
        if self.config.sph.material(material).linked {
            let grid = (self.silhouette.cols, self.silhouette.rows);
            let made = self
                .fed_picture
                .take()
                .or_else(|| Pictures::cut_out(&self.silhouette));
            if let Some(made) = made {
                if self.journal.is_some() {
                    self.note(Event::Picture(Box::new(made.clone())));
                }
                self.pictures.keep(id, made, grid);
            }
        }
        self.spawns += 1;
    }

    fn build_instances(&mut self) {
        let radius = self.config.show.particle_radius * self.config.sph.particle_spacing;
        self.instances.clear();
        if let Some(solid) = self.touch.solid() {
            view::push_shadow(
                solid,
                &self.config.touch,
                &self.config.view,
                radius,
                &mut self.instances,
            );
        }
        self.first_particle = self.instances.len() as u32;
        view::push_particles(self.tank.particles(), radius, &mut self.instances);
        if self.config.view.style.layers().pictures {
            self.pictures.build(&self.tank);
        }
    }

    /// The overlay's lines: rate, count, mode, source; per-stage timings.
    pub fn overlay_lines(&self) -> [String; 2] {
        view::overlay_lines(OverlayFacts {
            stats: &self.stats,
            mode: self.config.show.mode,
            source: self.source_name(),
            paused: self.paused,
            touch: self.config.show.touch,
        })
    }

    /// The overlay as one line, for the log.
    pub fn overlay(&self) -> String {
        self.overlay_lines().join(" | ")
    }
}
