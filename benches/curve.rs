//! The particles-vs-fps curve (the paper's Fig. 4) for this machine.
//!
//! For every solver (each at its defaults: FLIP at real gravity, WCSPH as the
//! paper ran it at slow-motion gravity) and each particle count, the real
//! frame loop ([`rutsubo::Show::frame`]) runs a pool of water with a jelly
//! body falling into it, and the frame is drawn offscreen and read back, as
//! the headless mode does. Two rates per count, medians over the measured
//! frames (the worst simulation frame is printed and written too):
//! - `sim_fps`: one frame of simulation (all substeps for 1/60 s), up to
//!   its particles back on the CPU (the show lets a GPU's land a frame
//!   late, at the next frame's start; the bench waits for them);
//! - `frame_fps`: simulation, instance build, render and readback.
//!
//! `gpu-flip` rows appear where wgpu opens an adapter: at 100,000 to
//! 2,000,000 particles on a hardware GPU, at 1,000 to 16,000 on a software
//! one (lavapipe), where they say only that the GPU's solver runs. Each
//! row also has the solver's bytes across the bus and blocking waits a
//! frame (medians; 0 for the CPU's solvers; the renderer's uploads are not
//! in them).
//!
//! Writes `target/curve/curve.csv` and `target/curve/curve.svg` and prints
//! where, with the counts at which the full frame falls to 60, 30 and 10 fps.
//!
//! Then the cost of drawing each style (`view.style`) alone: a settled pool
//! of 10,000, 50,000 and 200,000 particles drawn at 1280 x 720 and
//! 1920 x 1080 and read back, the median of the frames, written to
//! `target/curve/styles.csv` (`cargo bench --bench curve -- styles` measures
//! only this). `RUTSUBO_BENCH_QUICK=1` measures fewer counts and frames.

mod common;

use capture::{CaptureError, Frame, FrameSource};
use common::{filter_words, median, names};
use plotters::prelude::*;
use render::{DrawStyle, Gpu, Offscreen, ViewStyle};
use rutsubo::{CaptureMode, Config, Show, SpawnPolicy};
use sph_core::{Params, scenario};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// A source that never delivers: the curve measures the tank, not capture.
struct NoFrames;

impl FrameSource for NoFrames {
    fn name(&self) -> String {
        "none".into()
    }
    fn frame_at(&mut self, _time: f64) -> Result<Option<Frame>, CaptureError> {
        Ok(None)
    }
}

/// One measured count.
#[derive(Clone, Copy, Debug)]
struct Point {
    solver: &'static str,
    particles: usize,
    sim_fps: f64,
    frame_fps: f64,
    sim_ms: f64,
    build_ms: f64,
    render_ms: f64,
    substeps: f64,
    sim_worst_ms: f64,
    /// The solver's bytes to and from the device a frame (gpu-flip; the
    /// renderer's uploads are not counted).
    bus_bytes: f64,
    /// The solver's blocking waits on the device a frame (gpu-flip).
    waits: f64,
}

/// The solvers, each at its own defaults: the CPU's FLIP, the GPU's where
/// an adapter opens (`software`: lavapipe or another software adapter,
/// whose rate says nothing of a GPU's; measured at small counts only, for
/// correctness), and WCSPH.
fn solvers(gpu_flip: Option<bool>) -> Vec<(&'static str, Params)> {
    let with = |solver| Params {
        solver,
        ..Params::default()
    };
    let mut all = vec![("flip", with(sph_core::SolverKind::Flip))];
    if gpu_flip.is_some() {
        all.push(("gpu-flip", with(sph_core::SolverKind::GpuFlip)));
    }
    all.push(("wcsph", Params::paper_wcsph()));
    all
}

/// Which rate of a point to plot.
type Rate = fn(&Point) -> f64;

/// Frame size of the rendered picture (a projector's 720p).
const SIZE: (u32, u32) = (1280, 720);

fn measure(solver: (&'static str, Params), n: usize, gpu: Option<&Gpu>, quick: bool) -> Point {
    let mut config = Config {
        sph: solver.1,
        ..Config::default()
    };
    let (particles, _) = scenario::pool_with_falling_body(&mut config.sph, n);
    config.show.spawn = SpawnPolicy::Key;
    config.show.reset_fps = 0.0;
    config.show.particle_cap = 2_000_000;
    let mut show = Show::new(config, Box::new(NoFrames), None, CaptureMode::Inline);
    show.load_scene(particles);
    let tank = [show.config().sph.tank.width, show.config().sph.tank.height];
    let mut render = gpu.map(|g| (g, Offscreen::pipeline(g), Offscreen::new(g, SIZE.0, SIZE.1)));

    let (warmup, min_frames, budget) = if quick {
        (2, 3, Duration::from_secs(1))
    } else {
        (5, 10, Duration::from_secs(5))
    };
    let (mut sim, mut build, mut draw, mut full, mut substeps) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut bus, mut waits) = (Vec::new(), Vec::new());
    let start = Instant::now();
    for f in 0.. {
        let t0 = Instant::now();
        let stats = show.frame(f as f64 / 60.0).clone();
        // The GPU's particles come back a frame late in the show, and the
        // device's work would be timed in the drawing after it: the bench
        // waits for them, so that the simulation's time is the device's
        // too (the show's own frame overlaps it with the CPU's work).
        let settling = Instant::now();
        show.settle();
        let t1 = Instant::now();
        if let Some((g, pipeline, target)) = &mut render {
            show.set_pictures(g, pipeline);
            let img = target.render(g, pipeline, tank, &show.config().view, show.instances());
            if let Err(e) = img {
                panic!("rendering {n} particles: {e}");
            }
        }
        let t2 = Instant::now();
        if f < warmup {
            continue;
        }
        sim.push(stats.sim_ms as f64 + (t1 - settling).as_secs_f64() * 1e3);
        build.push(stats.build_ms as f64);
        draw.push((t2 - t1).as_secs_f64() * 1e3);
        full.push((t2 - t0).as_secs_f64() * 1e3);
        substeps.push(stats.substeps as f64);
        bus.push(stats.bus_bytes as f64);
        waits.push(stats.device_waits as f64);
        if sim.len() >= min_frames && start.elapsed() > budget {
            break;
        }
    }
    assert_eq!(show.particles().len(), n, "particles were lost");
    let sim_worst_ms = sim.iter().copied().fold(0.0, f64::max);
    let sim_ms = median(&mut sim);
    let render_ms = median(&mut draw);
    Point {
        solver: solver.0,
        sim_worst_ms,
        particles: n,
        sim_fps: 1e3 / sim_ms,
        frame_fps: if render.is_some() {
            1e3 / median(&mut full)
        } else {
            f64::NAN
        },
        sim_ms,
        build_ms: median(&mut build),
        render_ms,
        substeps: median(&mut substeps),
        bus_bytes: median(&mut bus),
        waits: median(&mut waits),
    }
}

/// The count where `fps` falls through `level`, interpolated log-log between
/// the two measured counts around it.
fn count_at(points: &[Point], fps: impl Fn(&Point) -> f64, level: f64) -> String {
    let first = &points[0];
    if fps(first) < level {
        return format!("< {}", first.particles);
    }
    for w in points.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        if fps(a) >= level && fps(b) < level {
            let (la, lb) = (fps(a).ln(), fps(b).ln());
            let t = (la - level.ln()) / (la - lb);
            let (na, nb) = ((a.particles as f64).ln(), (b.particles as f64).ln());
            let n = (na + t * (nb - na)).exp();
            return format!("{:.0}", (n / 100.0).round() * 100.0);
        }
    }
    format!("> {}", points.last().expect("points").particles)
}

fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

fn out_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target"))
        .join("curve")
}

fn write_csv(path: &std::path::Path, points: &[Point]) -> std::io::Result<()> {
    let mut text = String::from(
        "solver,particles,sim_fps,frame_fps,sim_ms,build_ms,render_ms,substeps,sim_worst_ms,bus_bytes,waits\n",
    );
    for p in points {
        text += &format!(
            "{},{},{:.2},{:.2},{:.3},{:.3},{:.3},{:.1},{:.3},{:.0},{:.1}\n",
            p.solver,
            p.particles,
            p.sim_fps,
            p.frame_fps,
            p.sim_ms,
            p.build_ms,
            p.render_ms,
            p.substeps,
            p.sim_worst_ms,
            p.bus_bytes,
            p.waits
        );
    }
    std::fs::write(path, text)
}

fn draw(path: &std::path::Path, points: &[Point], machine: &str) -> Result<(), String> {
    let root = SVGBackend::new(path, (900, 630)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (plot, footer) = root.split_vertically(600);
    let n_max = points.iter().map(|p| p.particles).max().expect("points") as f64 * 1.3;
    let n_min = points.iter().map(|p| p.particles).min().expect("points") as f64 / 1.3;
    let fps_max = points
        .iter()
        .map(|p| p.sim_fps.max(p.frame_fps.max(0.0)))
        .fold(60.0, f64::max)
        * 1.5;
    let fps_min = points
        .iter()
        .map(|p| {
            p.sim_fps.min(if p.frame_fps.is_nan() {
                p.sim_fps
            } else {
                p.frame_fps
            })
        })
        .fold(10.0, f64::min)
        / 1.5;
    let mut chart = ChartBuilder::on(&plot)
        .caption(
            "Rutsubo: frames per second against particles",
            ("sans-serif", 22),
        )
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(60)
        .build_cartesian_2d((n_min..n_max).log_scale(), (fps_min..fps_max).log_scale())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("particles")
        .y_desc("frames per second")
        .x_label_formatter(&|n| format!("{:.0}k", n / 1000.0))
        .y_label_formatter(&|f| format!("{f:.0}"))
        .draw()
        .map_err(|e| e.to_string())?;
    for (level, label, color) in [
        (60.0, "60 fps (display)", BLUE),
        (10.0, "10 fps (reset)", RED),
    ] {
        chart
            .draw_series(LineSeries::new(
                [(n_min, level), (n_max, level)],
                color.mix(0.5).stroke_width(1),
            ))
            .map_err(|e| e.to_string())?
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.mix(0.5)));
    }
    let series: [(&str, &str, Rate, RGBColor); 6] = [
        (
            "flip",
            "FLIP simulation",
            |p| p.sim_fps,
            RGBColor(30, 120, 60),
        ),
        (
            "flip",
            "FLIP full frame (sim + build + render + readback)",
            |p| p.frame_fps,
            BLACK,
        ),
        (
            "gpu-flip",
            "GPU FLIP simulation (readback included)",
            |p| p.sim_fps,
            RGBColor(40, 90, 200),
        ),
        (
            "gpu-flip",
            "GPU FLIP full frame",
            |p| p.frame_fps,
            RGBColor(120, 150, 230),
        ),
        (
            "wcsph",
            "WCSPH simulation (slow-motion gravity)",
            |p| p.sim_fps,
            RGBColor(150, 200, 160),
        ),
        (
            "wcsph",
            "WCSPH full frame",
            |p| p.frame_fps,
            RGBColor(150, 150, 150),
        ),
    ];
    for (solver, label, fps, color) in series {
        let data: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.solver == solver && fps(p).is_finite())
            .map(|p| (p.particles as f64, fps(p)))
            .collect();
        if data.is_empty() {
            continue;
        }
        chart
            .draw_series(LineSeries::new(data.clone(), color.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
        chart
            .draw_series(data.iter().map(|&p| Circle::new(p, 3, color.filled())))
            .map_err(|e| e.to_string())?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK.mix(0.3))
        .draw()
        .map_err(|e| e.to_string())?;
    footer
        .draw(&Text::new(
            machine.to_string(),
            (70, 5),
            ("sans-serif", 13).into_font().color(&BLACK.mix(0.7)),
        ))
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// The median time [ms] to draw `n` particles of a settled pool in `style`
/// into a target of `size` and read it back. For `picture` every particle
/// is taken as a pictured jelly's (the worst case): a triangle of the
/// atlas each, its vertices uploaded every frame as the show does.
fn style_cost(gpu: &Gpu, style: DrawStyle, size: (u32, u32), n: usize, quick: bool) -> f64 {
    let config = Config::default();
    let mut params = config.sph;
    let particles = scenario::settled_tank_with(&mut params, n);
    let mut instances = Vec::new();
    let radius = config.show.particle_radius * params.particle_spacing;
    rutsubo::show::view::push_particles(&particles, radius, &mut instances);
    let view = ViewStyle {
        style,
        ..config.view
    };
    let tank = [params.tank.width, params.tank.height];
    let mut pipeline = Offscreen::pipeline(gpu);
    let target = Offscreen::new(gpu, size.0, size.1);
    let (warmup, frames) = if quick { (1, 3) } else { (2, 9) };
    let slot = rutsubo::show::pictures::SLOT;
    let atlas = (
        slot.0 * rutsubo::show::pictures::SLOTS.0,
        slot.1 * rutsubo::show::pictures::SLOTS.1,
    );
    let picture: Vec<u8> = (0..slot.0 * slot.1)
        .flat_map(|i| [(i % 251) as u8, (i / slot.0 % 253) as u8, 128, 255])
        .collect();
    let pictured = [render::PictureSlot {
        index: 0,
        rect: [0, 0, slot.0, slot.1],
        generation: 1,
        rgba: &picture,
    }];
    let (uw, uh) = (
        slot.0 as f32 / atlas.0 as f32,
        slot.1 as f32 / atlas.1 as f32,
    );
    // A triangle a particle, over it, the next and the one a row above
    // (the pool's particles are laid in rows: their neighbours), each at
    // its place in a picture.
    let uv: Vec<[f32; 2]> = (0..particles.len())
        .map(|i| {
            [
                (i % 64) as f32 / 64.0 * uw,
                (i / 64 % 96) as f32 / 96.0 * uh,
            ]
        })
        .collect();
    let pos = particles.pos();
    let row = pos.iter().take_while(|p| p.y == pos[0].y).count().max(1) as u32;
    let corners: Vec<u32> = (0..particles.len().saturating_sub(row as usize + 1) as u32)
        .flat_map(|i| [i, i + 1, i + row])
        .collect();
    let mesh = render::PictureMesh {
        generation: 1,
        first: 0,
        uv: &uv,
        corners: &corners,
    };
    let mut ms = Vec::new();
    for f in 0..warmup + frames {
        let t = Instant::now();
        if style == DrawStyle::Picture {
            pipeline.set_pictures(&gpu.device, &gpu.queue, atlas, &pictured, mesh);
        }
        if let Err(e) = target.render(gpu, &mut pipeline, tank, &view, &instances) {
            panic!("drawing {n} particles as {}: {e}", style.name());
        }
        if f >= warmup {
            ms.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    median(&mut ms)
}

/// Every style's drawing cost at each size and count, printed and written
/// to `styles.csv` in `dir`.
fn style_costs(gpu: &Gpu, adapter: &str, dir: &std::path::Path, quick: bool) {
    let mut text = String::from("adapter,width,height,particles,style,render_ms\n");
    for size in [(1280, 720), (1920, 1080)] {
        for n in [10_000, 50_000, 200_000] {
            let costs: Vec<_> = DrawStyle::ALL
                .iter()
                .map(|&style| (style, style_cost(gpu, style, size, n, quick)))
                .collect();
            let line: Vec<String> = costs
                .iter()
                .map(|(style, ms)| format!("{} {ms:.2} ms", style.name()))
                .collect();
            eprintln!(
                "styles: {}x{} {n:>7} particles: {} (drawn and read back)",
                size.0,
                size.1,
                line.join(", ")
            );
            for (style, ms) in costs {
                text += &format!(
                    "\"{adapter}\",{},{},{n},{},{ms:.3}\n",
                    size.0,
                    size.1,
                    style.name()
                );
            }
        }
    }
    let csv = dir.join("styles.csv");
    std::fs::write(&csv, text).unwrap_or_else(|e| panic!("{}: {e}", csv.display()));
    println!("styles: wrote {}", csv.display());
}

fn main() {
    let words = filter_words();
    let (curve, styles) = (names(&words, "curve"), names(&words, "curve-styles"));
    if !curve && !styles {
        return;
    }
    let quick = std::env::var_os("RUTSUBO_BENCH_QUICK").is_some();
    let gpu = match Gpu::headless() {
        Ok(g) => Some(g),
        Err(e) if std::env::var_os(render::REQUIRE_GPU_ENV).is_some() => {
            panic!("{} is set but: {e}", render::REQUIRE_GPU_ENV)
        }
        Err(e) => {
            eprintln!("curve: no adapter ({e}); measuring the simulation only");
            None
        }
    };
    let adapter = gpu
        .as_ref()
        .map_or("no adapter".into(), |g| g.adapter_name());
    let threads = rayon::current_num_threads();
    let machine = format!(
        "{} | {threads} threads | {adapter} | {}x{} offscreen",
        cpu_name(),
        SIZE.0,
        SIZE.1
    );
    eprintln!("curve: {machine}{}", if quick { " (quick)" } else { "" });
    let dir = out_dir();
    if let Err(e) = std::fs::create_dir_all(&dir) {
        panic!("{}: {e}", dir.display());
    }
    if !curve {
        match &gpu {
            Some(g) => style_costs(g, &adapter, &dir, quick),
            None => eprintln!("styles: no adapter, nothing to draw"),
        }
        return;
    }
    let counts: Vec<usize> = if quick {
        vec![1_000, 4_000, 16_000, 64_000, 256_000]
    } else {
        vec![
            1_000, 2_000, 4_000, 8_000, 16_000, 32_000, 64_000, 128_000, 256_000, 400_000,
        ]
    };
    // Whether the GPU's FLIP has an adapter, and whether it is hardware.
    let gpu_flip = match sph_gpu::Compute::open() {
        Ok(c) => {
            let hardware = c.is_hardware();
            eprintln!(
                "curve: gpu-flip on {}{}",
                c.describe(),
                if hardware {
                    ""
                } else {
                    " - a software adapter: its rows check that the GPU's solver runs, at small counts; they are not GPU speeds"
                }
            );
            Some(hardware)
        }
        Err(e) => {
            eprintln!("curve: no gpu-flip rows ({e})");
            None
        }
    };
    let mut points = Vec::new();
    for solver in solvers(gpu_flip) {
        let mut mine: Vec<Point> = Vec::new();
        let software = solver.0 == "gpu-flip" && gpu_flip == Some(false);
        let counts: Vec<usize> = match (solver.0, gpu_flip) {
            ("gpu-flip", Some(false)) => vec![1_000, 4_000, 16_000],
            // The counts for a GPU, the million the target.
            ("gpu-flip", Some(true)) => vec![100_000, 250_000, 500_000, 1_000_000, 2_000_000],
            _ => counts.clone(),
        };
        let mut n_next = counts.clone().into_iter();
        while let Some(n) = n_next.next().or_else(|| {
            // Past the list, go on doubling while the simulation still holds 10 fps.
            let last: &Point = mine.last()?;
            (!software && last.sim_fps >= 10.0 && last.particles < 2_000_000)
                .then(|| last.particles * 2)
        }) {
            let p = measure(solver, n, gpu.as_ref(), quick);
            eprintln!(
                "curve: {} {:>7} particles: sim {:7.1} fps ({:.2} ms, worst {:.2} ms, {:.0} substeps), frame {:7.1} fps (build {:.2} ms, render {:.2} ms), bus {:.0} B and {:.1} waits a frame",
                p.solver,
                p.particles,
                p.sim_fps,
                p.sim_ms,
                p.sim_worst_ms,
                p.substeps,
                p.frame_fps,
                p.build_ms,
                p.render_ms,
                p.bus_bytes,
                p.waits
            );
            mine.push(p);
        }
        points.extend(mine);
    }
    let csv = dir.join("curve.csv");
    let svg = dir.join("curve.svg");
    write_csv(&csv, &points).unwrap_or_else(|e| panic!("{}: {e}", csv.display()));
    draw(&svg, &points, &machine).unwrap_or_else(|e| panic!("{}: {e}", svg.display()));
    let rate = if gpu.is_some() {
        "full frame"
    } else {
        "simulation"
    };
    let fps = |p: &Point| {
        if gpu.is_some() {
            p.frame_fps
        } else {
            p.sim_fps
        }
    };
    for (name, _) in solvers(gpu_flip) {
        let mine: Vec<Point> = points
            .iter()
            .filter(|p| p.solver == name)
            .copied()
            .collect();
        println!(
            "curve: {name}: {rate} at 60 fps: {} particles, 30 fps: {}, 10 fps: {} (simulation alone: {}, {}, {})",
            count_at(&mine, fps, 60.0),
            count_at(&mine, fps, 30.0),
            count_at(&mine, fps, 10.0),
            count_at(&mine, |p| p.sim_fps, 60.0),
            count_at(&mine, |p| p.sim_fps, 30.0),
            count_at(&mine, |p| p.sim_fps, 10.0),
        );
    }
    println!("curve: wrote {} and {}", csv.display(), svg.display());
    if let Some(g) = &gpu {
        style_costs(g, &adapter, &dir, quick);
    }
}
