//! `rutsubo soak`: the real frame loop, headless and as fast as the machine
//! allows, for minutes of show time on the demo source, with spawning, the
//! auto-clear and the particle cap on, the modes cycling, and an offscreen
//! render every k-th frame. It checks every frame and ends with one line:
//!
//! `soak: sim_minutes=M frames=F spawns=S clears=C max_particles=P nan=0
//! escaped=0 diverged=D panics=0 rss_start_mb=A rss_end_mb=B rss_max_mb=C ...`
//!
//! and fails (see [`SoakReport::failures`]) on a non-finite or escaped
//! particle, a panic, resident memory that keeps growing, or a remote
//! control that stopped answering. Throughout, a [`venue::Venue`] sends
//! random OSC packets, edits the config file and clears the tank.

mod venue;

use crate::io::driver::{Clock, Driver};
use crate::{CaptureMode, Config, Error, Mode, Show};
use render::{Gpu, Offscreen, ParticlePipeline, TextOverlay};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// How to soak.
#[derive(Clone, Copy, Debug)]
pub struct SoakOptions {
    /// Show time to run [min].
    pub minutes: f32,
    /// Render offscreen every this many frames (0: never).
    pub render_every: u32,
    /// Offscreen size [px].
    pub size: (u32, u32),
    /// Show time each mode runs before the next [s].
    pub mode_period: f32,
    /// Seed of the venue's random OSC packets, config edits and clears.
    pub seed: u64,
}

impl Default for SoakOptions {
    fn default() -> Self {
        Self {
            minutes: 1.0,
            render_every: 30,
            size: (640, 360),
            mode_period: 20.0,
            seed: 1,
        }
    }
}

/// What a soak saw.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SoakReport {
    /// Show time run [min].
    pub sim_minutes: f64,
    /// Frames stepped.
    pub frames: u64,
    /// Bodies spawned.
    pub spawns: u64,
    /// Tank clears (key, cap, low frame rate, recovery).
    pub clears: u64,
    /// Most particles at once.
    pub max_particles: usize,
    /// Particles seen non-finite after a frame (the guard must catch them first).
    pub nan: u64,
    /// Particles seen outside the tank after a frame.
    pub escaped: u64,
    /// Particles the divergence guard removed.
    pub diverged: u64,
    /// Panics anywhere in the process.
    pub panics: u64,
    /// Resident memory before the first frame, at the end, at most [MB].
    pub rss_start_mb: f64,
    /// See `rss_start_mb`.
    pub rss_end_mb: f64,
    /// See `rss_start_mb`.
    pub rss_max_mb: f64,
    /// Most resident memory between the end of the warm-up and half-time:
    /// the plateau the end is compared with [MB].
    pub rss_plateau_mb: f64,
    /// Offscreen frames rendered.
    pub rendered: u64,
    /// Frames per second of wall time over the run.
    pub fps: f64,
    /// Wall time [s].
    pub wall_s: f64,
    /// OSC packets the venue sent (garbage included).
    pub osc_sent: u64,
    /// Of those, commands the show did.
    pub osc_done: u64,
    /// Of those, packets or commands it refused (logged, the show went on).
    pub osc_refused: u64,
    /// Config file edits saved (broken ones and removals included).
    pub edits: u64,
    /// Reloads that took the edited file.
    pub reloads: u64,
    /// Reloads that refused it and kept the running config.
    pub reloads_refused: u64,
}

/// Memory growth allowed over the plateau: 10 % plus 16 MB for allocator noise.
const RSS_MARGIN: (f64, f64) = (1.10, 16.0);

impl SoakReport {
    /// Why this soak failed; empty when it passed.
    pub fn failures(&self) -> Vec<String> {
        let mut f = Vec::new();
        if self.nan > 0 {
            f.push(format!("{} non-finite particles", self.nan));
        }
        if self.escaped > 0 {
            f.push(format!("{} particles left the tank", self.escaped));
        }
        if self.panics > 0 {
            f.push(format!("{} panics", self.panics));
        }
        // A packet's commands count once each, a bundle is never sent, and
        // the last packet may still be in flight when the run ends: a show
        // that answered fewer than nine in ten stopped listening.
        let answered = self.osc_done + self.osc_refused;
        if self.osc_sent >= 10 && answered * 10 < self.osc_sent * 9 {
            f.push(format!(
                "the remote control stopped answering: {answered} of {} packets answered",
                self.osc_sent
            ));
        }
        let limit = self.rss_plateau_mb * RSS_MARGIN.0 + RSS_MARGIN.1;
        if self.rss_plateau_mb > 0.0 && self.rss_end_mb > limit {
            f.push(format!(
                "memory kept growing: {:.1} MB at the end against a plateau of {:.1} MB",
                self.rss_end_mb, self.rss_plateau_mb
            ));
        }
        f
    }
}

impl std::fmt::Display for SoakReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "soak: sim_minutes={:.1} frames={} spawns={} clears={} max_particles={} nan={} escaped={} diverged={} panics={} rss_start_mb={:.1} rss_end_mb={:.1} rss_max_mb={:.1} rss_plateau_mb={:.1} rendered={} fps={:.1} wall_s={:.0} osc_sent={} osc_done={} osc_refused={} edits={} reloads={} reloads_refused={}",
            self.sim_minutes,
            self.frames,
            self.spawns,
            self.clears,
            self.max_particles,
            self.nan,
            self.escaped,
            self.diverged,
            self.panics,
            self.rss_start_mb,
            self.rss_end_mb,
            self.rss_max_mb,
            self.rss_plateau_mb,
            self.rendered,
            self.fps,
            self.wall_s,
            self.osc_sent,
            self.osc_done,
            self.osc_refused,
            self.edits,
            self.reloads,
            self.reloads_refused,
        )
    }
}

/// Resident memory of this process [MB], from /proc (0 where there is none).
pub fn rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
            line.split_whitespace().nth(1)?.parse::<f64>().ok()
        })
        .map_or(0.0, |kb| kb / 1024.0)
}

static PANICS: AtomicU64 = AtomicU64::new(0);

/// Counts every panic of the process (any thread), then reports it as usual.
fn count_panics() {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            PANICS.fetch_add(1, Ordering::Relaxed);
            default(info);
        }));
    });
}

/// The soak's offscreen drawing, where there is an adapter.
struct Drawing {
    gpu: Gpu,
    pipeline: ParticlePipeline,
    overlay: TextOverlay,
    target: Offscreen,
}

impl Drawing {
    /// An offscreen target of `size` pixels; `None` (said once) without an
    /// adapter, unless one is required.
    fn open(size: (u32, u32)) -> Result<Option<Self>, Error> {
        match Gpu::headless_with_limits(&crate::show::gpu_solver::solver_limits) {
            Ok(gpu) => Ok(Some(Self {
                pipeline: Offscreen::pipeline(&gpu),
                overlay: Offscreen::overlay(&gpu),
                target: Offscreen::new(&gpu, size.0, size.1),
                gpu,
            })),
            Err(e) if std::env::var_os(render::REQUIRE_GPU_ENV).is_some() => {
                Err(Error::GpuRequired(e))
            }
            Err(e) => {
                log::warn!("soak: {e}; running without rendering");
                Ok(None)
            }
        }
    }

    /// Draws the show's frame `f` with its overlay and reads it back;
    /// whether that worked (a failure is logged).
    fn draw(&mut self, show: &Show, f: u64) -> bool {
        let lines = show.overlay_lines();
        self.overlay.set_text(&[&lines[0], &lines[1]], 1);
        show.set_pictures(&self.gpu, &mut self.pipeline);
        let tank = show.config().sph.tank;
        let img = self.target.render_with_overlay(
            &self.gpu,
            &mut self.pipeline,
            Some(&mut self.overlay),
            [tank.width, tank.height],
            &show.config().view,
            show.drawn(),
        );
        img.map_err(|e| log::error!("soak: frame {f}: {e}")).is_ok()
    }
}

/// Adds to `report` the show's particles that are not finite or outside
/// the tank this frame.
fn check_particles(show: &Show, report: &mut SoakReport) {
    let tank = show.config().sph.tank;
    let (w, h) = (tank.width, tank.height);
    let p = show.particles();
    report.max_particles = report.max_particles.max(p.len());
    report.nan += p
        .pos()
        .iter()
        .zip(p.vel())
        .filter(|(x, v)| !(x.is_finite() && v.is_finite()))
        .count() as u64;
    report.escaped += p
        .pos()
        .iter()
        .filter(|x| x.is_finite() && !((0.0..=w).contains(&x.x) && (0.0..=h).contains(&x.y)))
        .count() as u64;
}

/// The soak's frames, counted in show time.
#[derive(Clone, Copy, Debug)]
struct Schedule {
    /// Frames to run.
    frames: u64,
    /// Frames a second.
    second: u64,
    /// Frames each mode runs before the next.
    mode_frames: u64,
    /// Frames of warm-up before the memory plateau is measured (the first
    /// quarter of the run, at most two minutes of show time); it is
    /// measured up to half-time.
    warmup: u64,
}

impl Schedule {
    fn new(frame_dt: f64, options: &SoakOptions) -> Self {
        let frames = (options.minutes as f64 * 60.0 / frame_dt).round().max(1.0) as u64;
        let second = ((1.0 / frame_dt).round() as u64).max(1);
        Self {
            frames,
            second,
            mode_frames: ((options.mode_period as f64 / frame_dt).round() as u64).max(1),
            warmup: (frames / 4).min(120 * second),
        }
    }
}

/// Runs the soak on `config` (loaded with `sets` on top, which the venue's
/// config edits keep); `Err` only when it cannot start (no adapter while one
/// is required, no loopback socket, no temporary folder).
pub fn run(config: Config, sets: &[String], options: SoakOptions) -> Result<SoakReport, Error> {
    count_panics();
    let panics_before = PANICS.load(Ordering::Relaxed);
    let mut drawing = Drawing::open(options.size)?;
    let frame_dt = config.show.frame_dt as f64;
    let plan = Schedule::new(frame_dt, &options);
    let (mut venue, (listener, watch)) = venue::Venue::open(&config, sets, options.seed)?;
    let source = Box::new(capture::DemoSource::default());
    let mut show = Show::new(config, source, None, CaptureMode::Thread);
    if let Some(d) = &drawing {
        // Simulated where it is drawn, as in the window.
        show.share_device(&d.gpu);
    }
    let modes = [Mode::Water, Mode::Jelly, Mode::Mixed];
    let mut report = SoakReport {
        rss_start_mb: rss_mb(),
        ..Default::default()
    };
    eprintln!(
        "soak: started: {} frames, {} min of show time",
        plan.frames, options.minutes
    );
    let start = Instant::now();
    let mut driver = Driver::new(Clock::Real(start))
        .with_osc(Some(listener))
        .with_watch(Some(watch));
    for f in 0..plan.frames {
        if crate::quit_requested() {
            log::info!("soak: quit requested after {f} frames");
            break;
        }
        show.set_mode(modes[(f / plan.mode_frames) as usize % modes.len()]);
        if venue.before_frame(f, plan.second, &mut show) {
            let said = driver.reload(&mut show, false);
            venue.reloaded(said.as_deref());
        }
        // A frame that panics is logged, and counted by the hook.
        driver.step(&mut show)?;
        report.frames += 1;
        check_particles(&show, &mut report);
        let render_now =
            options.render_every > 0 && (f + 1).is_multiple_of(options.render_every as u64);
        if let Some(drawing) = &mut drawing
            && render_now
            && drawing.draw(&show, f)
        {
            report.rendered += 1;
        }
        // Memory once a second of show time: reading /proc every frame
        // would be work in the loop being measured.
        if f.is_multiple_of(plan.second) {
            let rss = rss_mb();
            report.rss_max_mb = report.rss_max_mb.max(rss);
            if f >= plan.warmup && f <= plan.frames / 2 {
                report.rss_plateau_mb = report.rss_plateau_mb.max(rss);
            }
        }
        if f > 0 && f.is_multiple_of(600 * plan.second) {
            // Every ten minutes of show time, for long runs.
            log::info!(
                "soak: {:.0} min: {}",
                f as f64 * frame_dt / 60.0,
                show.overlay()
            );
        }
    }
    report.wall_s = start.elapsed().as_secs_f64();
    report.sim_minutes = report.frames as f64 * frame_dt / 60.0;
    report.panics = PANICS.load(Ordering::Relaxed) - panics_before;
    finish(&mut report, &mut show, &mut driver, &venue);
    Ok(report)
}

/// Fills in what the show, the remote control and the venue counted over
/// the run, once the packets still in flight had a moment to arrive.
fn finish(report: &mut SoakReport, show: &mut Show, driver: &mut Driver, venue: &venue::Venue) {
    report.spawns = show.spawns();
    report.clears = show.clears();
    report.diverged = show.tank().counters().diverged;
    report.rss_end_mb = rss_mb();
    std::thread::sleep(std::time::Duration::from_millis(200));
    driver.poll_osc(show);
    let counts = venue.counts();
    (report.osc_sent, report.edits) = (counts.osc_sent, counts.edits);
    (report.reloads, report.reloads_refused) = (counts.reloads, counts.reloads_refused);
    if let Some(osc) = driver.osc() {
        (report.osc_done, report.osc_refused) = (osc.done, osc.refused);
    }
    report.rss_max_mb = report.rss_max_mb.max(report.rss_end_mb);
    report.fps = report.frames as f64 / report.wall_s.max(1e-9);
}
