//! End-to-end: the real loop on the demo source, config round trips and
//! errors, the fps-based reset and the particle cap on a fake clock, and the
//! simulate command's determinism across thread counts.

use rutsubo::io::driver::{Clock, Driver};
use rutsubo::run::headless::Output;
use rutsubo::{CaptureMode, Config, Show};

fn demo_show(config: Config) -> Show {
    Show::new(
        config,
        Box::new(capture::DemoSource::default()),
        None,
        CaptureMode::Inline,
    )
}

/// The demo's first seven seconds with a visitor spawned every 1.5 s.
fn demo_config() -> Config {
    let mut config = Config::default();
    config.show.spawn_interval = 1.5;
    config
}

/// After 420 frames of the demo: bodies spawned, every particle finite
/// and inside the tank.
fn check_pile(show: &Show) {
    assert!(show.spawns() >= 2, "{} spawns", show.spawns());
    let n = show.particles().len();
    assert!(n > 1000, "{n} particles");
    let (w, h) = (show.config().sph.tank.width, show.config().sph.tank.height);
    assert!(show.particles().pos().iter().all(|p| p.is_finite()
        && p.x >= 0.0
        && p.x <= w
        && p.y >= 0.0
        && p.y <= h));
}

#[test]
fn the_demo_piles_its_visitors_at_the_bottom() {
    let mut show = demo_show(demo_config());
    for f in 0..420 {
        show.frame(f as f64 / 60.0);
    }
    check_pile(&show);
    // The tank is 2.56 m tall: its bottom tenth holds the pile, and holds
    // more than three times a band of the same height halfway up (bodies
    // still falling through it).
    let ys = show.particles().pos().iter().map(|p| p.y);
    let bottom = ys.clone().filter(|y| *y < 0.26).count();
    let middle = ys.filter(|y| (1.30..1.56).contains(y)).count();
    assert!(
        bottom > 3 * middle,
        "bottom {bottom} vs middle {middle} particles: nothing piled up"
    );
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn headless_demo_draws_coloured_particles_at_the_bottom() {
    let mut show = demo_show(demo_config());
    let out = std::env::temp_dir().join(format!("rutsubo-e2e-{}", std::process::id()));
    let mut driver = Driver::new(Clock::Fixed { rate: 60.0 });
    let output = Output {
        dir: out.clone(),
        every: 140,
        size: (384, 256),
    };
    let written = rutsubo::run::headless::run(&mut show, &mut driver, 420, &output)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(written.paths.len(), 3);
    check_pile(&show);
    let img = image::open(written.paths.last().unwrap())
        .unwrap()
        .to_rgb8();
    let bg = show
        .config()
        .view
        .background
        .map(|c| (c * 255.0).round() as u8);
    let coloured = |y0: u32, y1: u32| {
        (y0..y1)
            .flat_map(|y| (0..img.width()).map(move |x| (x, y)))
            .filter(|&(x, y)| {
                let p = img.get_pixel(x, y).0;
                (0..3).any(|k| (p[k] as i32 - bg[k] as i32).abs() > 40)
            })
            .count()
    };
    // Tank 3.84 x 2.56 m fills 384 x 256 px; the bottom tenth holds the pile.
    let bottom = coloured(230, 256);
    let middle = coloured(100, 126);
    assert!(
        bottom > 2000,
        "only {bottom} coloured pixels in the bottom band"
    );
    assert!(
        bottom > 3 * middle,
        "bottom {bottom} vs middle {middle}: nothing piled up"
    );
    // Visitors' clothes keep their colours: a red shirt is there.
    assert!(
        img.pixels()
            .any(|p| p.0[0] > 180 && p.0[1] < 70 && p.0[2] < 80),
        "no red shirt pixels"
    );
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn every_default_round_trips_through_toml() {
    let c = Config::default();
    let text = c.to_toml();
    let back: Config = toml::from_str(&text).unwrap();
    assert_eq!(back, c);
    let file = std::env::temp_dir().join(format!("rutsubo-cfg-{}.toml", std::process::id()));
    std::fs::write(&file, &text).unwrap();
    assert_eq!(Config::load(Some(&file), &[]).unwrap(), c);
    std::fs::remove_file(file).unwrap();
}

#[test]
fn set_overrides_and_bad_keys_and_values_are_named() {
    let c = Config::load(
        None,
        &["sph.wcsph.viscosity=3".into(), "show.mode=\"water\"".into()],
    )
    .unwrap();
    assert_eq!(c.sph.wcsph.viscosity, 3.0);
    assert_eq!(c.show.mode, rutsubo::Mode::Water);
    let e = Config::load(None, &["sph.viscosty=3".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("viscosty") && e.contains("unknown"), "{e}");
    let e = Config::load(None, &["sph.support_radius=-1".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("sph.support_radius") && e.contains("between"),
        "{e}"
    );
    let e = Config::load(None, &["capture.threshold=2".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("capture.threshold") && e.contains("0..=1"),
        "{e}"
    );
    let file = std::env::temp_dir().join(format!("rutsubo-bad-{}.toml", std::process::id()));
    std::fs::write(&file, "[show]\nparticle_cap = 0\n").unwrap();
    let e = Config::load(Some(&file), &[]).unwrap_err().to_string();
    assert!(
        e.contains("show.particle_cap") && e.contains("1..=2000000"),
        "{e}"
    );
    std::fs::write(&file, "[shw]\nmode = \"water\"\n").unwrap();
    let e = Config::load(Some(&file), &[]).unwrap_err().to_string();
    assert!(
        e.contains("shw") && e.contains(&file.display().to_string()),
        "{e}"
    );
    std::fs::remove_file(file).unwrap();
}

#[test]
fn a_slow_loop_clears_the_tank_after_the_grace_time() {
    let mut config = Config::default();
    config.show.spawn_interval = 1000.0;
    let mut show = demo_show(config);
    let mut wall = 0.0;
    // 3 s of show at 60 fps so a visitor arrives and a body spawns.
    for _ in 0..180 {
        show.frame(wall);
        wall += 1.0 / 60.0;
    }
    assert!(!show.particles().is_empty(), "a body should have spawned");
    assert_eq!(show.clears(), 0);
    // Now the loop runs at 5 fps (fake clock): below 10 fps for 2 s clears.
    let mut cleared_at = None;
    for k in 0..40 {
        wall += 0.2;
        let stats = show.frame(wall).clone();
        if stats.cleared == Some("low frame rate") {
            cleared_at = Some(k);
            break;
        }
    }
    let k = cleared_at.expect("the reset should trigger");
    // The smoothed rate needs ~1 s to fall under 10 fps, then 2 s of grace.
    assert!((8..=20).contains(&k), "cleared after {k} slow frames");
    assert_eq!(show.particles().len(), 0);
    assert_eq!(
        show.tank().springs().links().len(),
        0,
        "links of cleared particles remain"
    );
}

#[test]
fn the_particle_cap_clears_before_a_spawn_would_exceed_it() {
    let mut config = Config::default();
    config.show.spawn_interval = 0.5;
    config.show.particle_cap = 2500;
    let mut show = demo_show(config);
    let mut max = 0;
    for f in 0..600 {
        show.frame(f as f64 / 60.0);
        max = max.max(show.particles().len());
        assert!(
            show.particles().len() <= 2500,
            "{} particles over the cap",
            show.particles().len()
        );
        for l in show.tank().springs().links() {
            assert!((l.b as usize) < show.particles().len());
        }
    }
    assert!(show.clears() >= 1, "the cap never triggered (max {max})");
    assert!(show.spawns() >= 3);
}

#[test]
fn simulate_writes_identical_csvs_for_any_thread_count() {
    let exe = env!("CARGO_BIN_EXE_rutsubo");
    let run = |threads: &str, dir: &str| {
        let out = std::env::temp_dir().join(format!("rutsubo-sim-{dir}-{}", std::process::id()));
        let o = std::process::Command::new(exe)
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "simulate",
                "--scenario",
                "dam-break",
                "--particles",
                "2000",
                "--seconds",
                "0.5",
                "--dump-every",
                "0.25",
            ])
            .args(["--set", "sph.wcsph.viscosity=2.5", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let summary = String::from_utf8_lossy(&o.stdout).to_string();
        assert!(
            summary.starts_with("summary: particles=2000 frames=30 substeps="),
            "{summary}"
        );
        let files: Vec<Vec<u8>> = (0..2)
            .map(|k| std::fs::read(out.join(format!("dump_{k:04}.csv"))).unwrap())
            .collect();
        let _ = std::fs::remove_dir_all(&out);
        files
    };
    let one = run("1", "one");
    let two = run("2", "two");
    assert!(one[0].starts_with(b"x,y,vx,vy,density,pressure\n"));
    assert_eq!(one[0].iter().filter(|&&b| b == b'\n').count(), 2001);
    assert_eq!(one, two, "CSV dumps differ between 1 and 2 threads");
}

/// `rutsubo simulate` with `args`: its log (stderr) and its dump.
fn simulate_dam_break(args: &[&str], dir: &str) -> (String, Vec<u8>) {
    let out = std::env::temp_dir().join(format!("rutsubo-sim-{dir}-{}", std::process::id()));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_rutsubo"))
        .args(["simulate", "--scenario", "dam-break", "--particles", "2000"])
        .args(["--seconds", "0.25", "--dump-every", "0", "--out"])
        .arg(&out)
        .args(args)
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{log}");
    let dump = std::fs::read(out.join("dump_0000.csv")).unwrap();
    let _ = std::fs::remove_dir_all(&out);
    (log, dump)
}

/// The times in `line` ("3.1 ms ... 7.9 ms"), in order.
fn times_ms(line: &str) -> Vec<f64> {
    let words: Vec<&str> = line.split_whitespace().collect();
    words
        .windows(2)
        .filter(|w| w[1].starts_with("ms"))
        .filter_map(|w| w[0].trim_start_matches('(').parse().ok())
        .collect()
}

#[test]
fn auto_measures_both_flips_takes_the_faster_and_keeps_the_verdict() {
    let cache = std::env::temp_dir().join(format!("rutsubo-auto-cache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&cache);
    let choice = |extra: &[&str]| {
        let out = cache.join("out");
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_rutsubo"))
            .args(["simulate", "--scenario", "dam-break", "--particles", "2000"])
            .args(["--seconds", "0.05", "--out"])
            .arg(&out)
            .args(extra)
            .env("RUTSUBO_CACHE_DIR", &cache)
            .output()
            .unwrap();
        let log = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(o.status.success(), "{log}");
        let lines: Vec<String> = log
            .lines()
            .filter(|l| l.starts_with("rutsubo: simulation: "))
            .map(String::from)
            .collect();
        assert_eq!(lines.len(), 1, "{log}");
        lines[0].clone()
    };
    let first = choice(&[]);
    if sph_gpu::Compute::open().is_err() {
        // No adapter (none installed): the CPU's FLIP, and why.
        assert!(first.contains("flip on the CPU") && first.contains("no graphics adapter"));
        return;
    }
    // On this machine's adapter, whichever it is (lavapipe here, a
    // hardware GPU at the venue): both times named, the faster first.
    let times = times_ms(&first);
    assert_eq!(times.len(), 2, "{first}");
    assert!(times[0] <= times[1], "{first}");
    let gpu = first.starts_with("rutsubo: simulation: gpu-flip on ");
    assert!(
        gpu || first.starts_with("rutsubo: simulation: flip on the CPU ("),
        "{first}"
    );
    assert!(first.contains(" particles)"), "{first}");
    assert!(!first.contains("earlier start"), "{first}");
    // A restart reads the verdict kept, the same one.
    let again = choice(&[]);
    assert!(again.contains("measured on an earlier start"), "{again}");
    assert_eq!(times_ms(&again), times, "{again}");
    assert!(cache.join("solver.toml").exists());
    // --recalibrate measures again.
    let fresh = choice(&["--recalibrate"]);
    assert!(!fresh.contains("earlier start"), "{fresh}");
    assert_eq!(times_ms(&fresh).len(), 2, "{fresh}");
    let _ = std::fs::remove_dir_all(&cache);
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn gpu_flip_runs_when_asked_and_gives_the_same_dump_twice() {
    let set = ["--set", "sph.solver=\"gpu-flip\""];
    let (log, one) = simulate_dam_break(&set, "gpu-one");
    assert!(log.contains("simulation: gpu-flip on "), "{log}");
    // It ran on the device, not on the CPU it falls back to (a pipeline
    // that fails validation falls back at once): the frames' time is the
    // device's, and their counters came back across the bus.
    let counters = log.lines().find(|l| l.contains(" over ")).unwrap_or("");
    assert!(counters.starts_with("gpu "), "{log}");
    assert!(!counters.contains(" 0 bytes across the bus"), "{log}");
    let (_, two) = simulate_dam_break(&set, "gpu-two");
    assert_eq!(one, two, "two runs of gpu-flip differ");
    assert_eq!(one.iter().filter(|&&b| b == b'\n').count(), 2001);
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn the_gpu_solver_simulates_on_the_device_that_draws() {
    let mut config = demo_config();
    config.sph.solver = sph_core::SolverKind::GpuFlip;
    let mut show = demo_show(config);
    let wanted = rutsubo::show::gpu_solver::solver_limits;
    let gpu = render::Gpu::headless_with_limits(&wanted).expect("an adapter");
    show.share_device(&gpu);
    assert_eq!(show.tank().solver_device(), Some(&gpu.device));
    let mut pipeline = render::Offscreen::pipeline(&gpu);
    let target = render::Offscreen::new(&gpu, 128, 96);
    let tank = [show.config().sph.tank.width, show.config().sph.tank.height];
    let mut bytes = Vec::new();
    for f in 0..240 {
        show.frame(f as f64 / 60.0);
        // Not a frame that put the particles in cell order (every 60th):
        // the device's are in the CPU's order.
        if f % 60 == 30 {
            // Drawn on the same device between the solver's frames, the
            // particles' positions from the solver's buffer.
            show.set_pictures(&gpu, &mut pipeline);
            let view = show.config().view;
            let drawn = show.drawn();
            let on_device = drawn.positions.expect("drawn from the solver's buffer");
            let from_device = target
                .render(&gpu, &mut pipeline, tank, &view, drawn)
                .expect("a frame drawn");
            bytes.push(show.tank().counters().bus_bytes);
            // The same picture as the instances with those positions in
            // them: the particles' own, in their order.
            let positions = read_back(&gpu, on_device.buffer, on_device.count);
            let mut own = show.instances().to_vec();
            for (i, p) in own[on_device.first..].iter_mut().zip(&positions) {
                i.pos = *p;
            }
            let from_cpu = target
                .render(&gpu, &mut pipeline, tank, &view, &own)
                .expect("a frame drawn");
            assert!(
                from_device == from_cpu,
                "frame {f}: the two drawings differ"
            );
            // They are the frame's particles, as the CPU has them once
            // they are back (the device kept the walls as its guard does).
            show.settle();
            let cpu: Vec<[f32; 2]> = show
                .particles()
                .pos()
                .iter()
                .map(|p| p.to_array())
                .collect();
            assert!(
                positions == cpu,
                "frame {f}: drawn elsewhere than the particles are"
            );
        }
    }
    assert!(
        show.particles().len() > 1000,
        "{} particles",
        show.particles().len()
    );
    assert_eq!(show.solver_kind(), sph_core::SolverKind::GpuFlip);
    // Still on the device at the end (a failed device hands the frames to
    // the CPU, which sends nothing across the bus).
    assert!(bytes.windows(2).all(|w| w[1] > w[0]), "bytes {bytes:?}");
    assert_eq!(gpu.errors(), 0, "graphics errors");
}

/// `n` positions (two f32 each) copied out of `buffer` on `gpu`'s device.
fn read_back(gpu: &render::Gpu, buffer: &wgpu::Buffer, n: usize) -> Vec<[f32; 2]> {
    let size = 8 * n as u64;
    let staging = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("positions back"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut encoder = gpu.device.create_command_encoder(&Default::default());
    encoder.copy_buffer_to_buffer(buffer, 0, &staging, 0, size);
    gpu.queue.submit([encoder.finish()]);
    staging
        .slice(..)
        .map_async(wgpu::MapMode::Read, |r| r.expect("mapped"));
    let wait = wgpu::PollType::Wait {
        submission_index: None,
        timeout: None,
    };
    gpu.device.poll(wait).expect("the device answers");
    let data = staging.slice(..).get_mapped_range().expect("mapped");
    let floats: Vec<f32> = data
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    floats.chunks_exact(2).map(|p| [p[0], p[1]]).collect()
}
