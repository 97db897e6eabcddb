//! Record and replay: a recorded show played back is the same show, bit for
//! bit (B and M, reloads and panel edits included); a recording stays small
//! (a dragged slider too), stops at its cap, a broken one is named, and the
//! recordings of earlier formats still play.

use rutsubo::io::record::{NoCamera, Recorder, Replay};
use rutsubo::{CaptureMode, Config, Mode, Show};
use std::path::Path;

fn dump(show: &Show) -> Vec<u32> {
    let p = show.particles();
    p.pos()
        .iter()
        .chain(p.vel())
        .flat_map(|v| [v.x.to_bits(), v.y.to_bits()])
        .collect()
}

/// Records `frames` frames of the demo show with the keys pressed along the
/// way; returns the particle dump and the configuration at the end, the
/// recording's size and its frames.
fn record(dir: &Path, frames: u32, cap_mb: u64) -> (Vec<u32>, Config, u64, u64) {
    let mut config = Config::default();
    config.show.spawn_interval = 1.5;
    let demo = Box::new(capture::DemoSource::default());
    let mut show = Show::new(config.clone(), demo, None, CaptureMode::Inline);
    show.keep_journal(true);
    let mut rec = Recorder::start(dir, &config, cap_mb).unwrap();
    for f in 0..frames {
        match f {
            100 => show.set_mode(Mode::Water),
            // B, then M: the config's background and mirror change.
            150 => show.recalibrate(),
            180 => show.toggle_mirror(),
            200 => show.request_spawn(),
            300 => {
                let mut c = show.config().clone();
                c.show.spawn_interval = 1.0;
                c.sph.wcsph.viscosity = 3.0;
                show.apply_config(c);
            }
            // A reload of a file that says nothing of the background or
            // the mirror: B's and M's choices stay.
            350 => {
                let mut c = config.clone();
                c.show.spawn_interval = 1.25;
                show.apply_config(c);
            }
            400 | 430 => show.toggle_pause(),
            // M again, then a reload of a file that turns the mirror on: it
            // is on already, so only what the file last said changes.
            450 => show.toggle_mirror(),
            460 => {
                let mut c = config.clone();
                c.capture.mirror = true;
                show.apply_config(c);
            }
            500 => show.request_clear(),
            // B after the last reload: the show ends calibrated.
            600 => show.recalibrate(),
            _ => {}
        }
        // An irregular wall clock, as a real loop has.
        let wall = f as f64 / 60.0 + 0.004 * ((f * 7) % 5) as f64;
        show.frame(wall);
        rec.record(wall, &mut show);
    }
    let bytes = rec.bytes();
    let recorded = rec.frames();
    rec.finish();
    assert!(
        show.spawns() >= 3,
        "the show did something: {} spawns",
        show.spawns()
    );
    // The recording names the method that ran (for `auto`, its choice).
    let mut config = show.config().clone();
    config.sph.solver = show.solver_kind();
    (dump(&show), config, bytes, recorded)
}

fn replay(dir: &Path) -> (Vec<u32>, Config, u64) {
    let (config, mut replay) = Replay::open(dir).unwrap();
    let mut show = Show::new(config, Box::new(NoCamera), None, CaptureMode::Inline);
    while replay.step(&mut show).unwrap() {}
    (dump(&show), show.config().clone(), replay.frames())
}

#[test]
fn a_replay_is_the_recorded_show_bit_for_bit() {
    let dir = std::env::temp_dir().join(format!("rutsubo-record-{}", std::process::id()));
    let (live, live_config, bytes, frames) = record(&dir, 720, 1024);
    let (played, played_config, played_frames) = replay(&dir);
    assert_eq!(played_frames, frames);
    assert!(!live.is_empty());
    assert!(live == played, "the replay differs from the recorded show");
    // B and M are in the recording: the replay ends with the same
    // background rule and mirror.
    assert_eq!(played_config, live_config);
    // Size: this recording took a new silhouette every frame (60 a second);
    // an hour at 30 silhouettes a second is half as many per second.
    let per_frame = bytes as f64 / frames as f64;
    let hour = per_frame * 30.0 * 3600.0;
    eprintln!(
        "{bytes} bytes for {frames} frames: {per_frame:.0} B/frame, an hour at 30 fps ~{:.0} MB",
        hour / 1e6
    );
    assert!(hour < 0.5e9, "an hour would take {:.0} MB", hour / 1e6);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_cap_stops_the_recording_and_the_show_goes_on() {
    let dir = std::env::temp_dir().join(format!("rutsubo-cap-{}", std::process::id()));
    let config = Config::default();
    let demo = Box::new(capture::DemoSource::default());
    let mut show = Show::new(config.clone(), demo, None, CaptureMode::Inline);
    show.keep_journal(true);
    let mut rec = Recorder::start(&dir, &config, 0).unwrap();
    for f in 0..120 {
        show.frame(f as f64 / 60.0);
        rec.record(f as f64 / 60.0, &mut show);
    }
    assert!(!rec.recording(), "a 0 MB cap stops at once");
    assert_eq!(rec.frames(), 1);
    // What was written before the cap plays.
    let (config, mut replay) = Replay::open(&dir).unwrap();
    let mut replayed = Show::new(config, Box::new(NoCamera), None, CaptureMode::Inline);
    assert!(replay.step(&mut replayed).unwrap());
    assert!(!replay.step(&mut replayed).unwrap());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_cut_recording_ends_at_its_last_whole_frame_and_garbage_is_named() {
    let dir = std::env::temp_dir().join(format!("rutsubo-cut-{}", std::process::id()));
    record(&dir, 240, 1024);
    // A crash cuts the file: keep its first part only (a gzip stream cut
    // short unpacks to what it held).
    let path = dir.join("show.rec");
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let (config, mut replay) = Replay::open(&dir).unwrap();
    let mut show = Show::new(config, Box::new(NoCamera), None, CaptureMode::Inline);
    let mut frames = 0;
    loop {
        match replay.step(&mut show) {
            Ok(true) => frames += 1,
            Ok(false) => break,
            // A cut inside the compressed data reads as corrupt: named.
            Err(e) => {
                let e = e.to_string();
                assert!(e.contains("show.rec") && e.contains("frame"), "{e}");
                break;
            }
        }
    }
    assert!(frames > 10 && frames < 240, "{frames} frames played");
    std::fs::write(&path, b"not a recording").unwrap();
    let err = Replay::open(&dir).unwrap_err().to_string();
    assert!(err.contains("show.rec"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
#[cfg(target_os = "linux")]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn a_recording_names_the_solver_that_ran_and_a_replay_says_when_it_cannot_run_it() {
    let base = std::env::temp_dir().join(format!("rutsubo-rec-solver-{}", std::process::id()));
    let (rec, out) = (base.join("rec"), base.join("out"));
    let run = |args: &[&str], backend: Option<&str>| {
        let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_rutsubo"));
        command
            .args(args)
            .env("RUTSUBO_CACHE_DIR", base.join("cache"));
        if let Some(b) = backend {
            command.env("WGPU_BACKEND", b);
        }
        let o = command.output().unwrap();
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    let dirs = [rec.to_str().unwrap(), out.to_str().unwrap()];
    let render = [
        "render", "--source", "demo", "--frames", "2", "--size", "64x64",
    ];
    let args: Vec<&str> = render
        .into_iter()
        .chain(["--out", dirs[1], "--record", dirs[0]])
        .collect();
    let (ok, text) = run(&args, None);
    assert!(ok, "{text}");
    // `auto` chose, and the recording names its choice.
    let config = std::fs::read_to_string(rec.join("config.toml")).unwrap();
    let table: toml::Table = toml::from_str(&config).unwrap();
    let solver = table["sph"]["solver"].as_str().unwrap().to_string();
    assert!(
        solver == "flip" || solver == "gpu-flip",
        "sph.solver = {solver}"
    );
    // Where the recorded method cannot run (no adapter: a backend this
    // build lacks), the replay says so and which it runs instead (and then
    // cannot draw: no adapter).
    let gpu = config.replace(&format!("solver = \"{solver}\""), "solver = \"gpu-flip\"");
    std::fs::write(rec.join("config.toml"), gpu).unwrap();
    let (_, text) = run(&["replay", dirs[0], "--out", dirs[1]], Some("dx12"));
    assert!(
        text.contains("the recording ran gpu-flip, which cannot run here; replaying on flip"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn the_command_line_records_and_replays_a_headless_show() {
    let base = std::env::temp_dir().join(format!("rutsubo-cli-rec-{}", std::process::id()));
    let (rec, live_png, replay_png) = (base.join("rec"), base.join("live"), base.join("replay"));
    let exe = env!("CARGO_BIN_EXE_rutsubo");
    let run = |args: &[&str]| {
        let out = std::process::Command::new(exe).args(args).output().unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).to_string()
                + &String::from_utf8_lossy(&out.stderr),
        )
    };
    let (ok, text) = run(&[
        "render",
        "--source",
        "demo",
        "--frames",
        "240",
        "--every",
        "240",
        "--size",
        "192x128",
        "--set",
        "show.spawn_interval=1.0",
        "--out",
        live_png.to_str().unwrap(),
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert!(ok, "{text}");
    let (ok, text) = run(&[
        "replay",
        rec.to_str().unwrap(),
        "--every",
        "240",
        "--size",
        "192x128",
        "--out",
        replay_png.to_str().unwrap(),
    ]);
    assert!(ok, "{text}");
    assert!(text.contains("replayed 240 frames"), "{text}");
    let a = std::fs::read(live_png.join("frame_00240.png")).unwrap();
    let b = std::fs::read(replay_png.join("frame_00240.png")).unwrap();
    assert!(
        a == b,
        "the replay's last frame differs from the recorded one"
    );
    std::fs::remove_dir_all(&base).ok();
}

#[test]
fn a_frame_with_more_than_255_events_replays_them_all() {
    // A burst of 300 pause toggles (an OSC flood) before one frame: the
    // recording keeps them all, so the replay ends running as the show did
    // (the first format kept 255, an odd number: the replay stayed paused).
    let dir = std::env::temp_dir().join(format!("rutsubo-burst-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    let config = Config::default();
    let demo = Box::new(capture::DemoSource::default());
    let mut show = Show::new(config.clone(), demo, None, CaptureMode::Inline);
    show.keep_journal(true);
    let mut rec = Recorder::start(&dir, &config, 64).unwrap();
    for f in 0..3u32 {
        if f == 1 {
            for _ in 0..300 {
                show.toggle_pause();
            }
        }
        show.frame(f as f64 / 60.0);
        rec.record(f as f64 / 60.0, &mut show);
    }
    rec.finish();
    let live = show.time();
    let (config, mut replay) = Replay::open(&dir).unwrap();
    let mut again = Show::new(config, Box::new(NoCamera), None, CaptureMode::Inline);
    while replay.step(&mut again).unwrap() {}
    assert_eq!(replay.frames(), 3);
    // 300 toggles leave the show running: all three frames stepped.
    assert!((live - 3.0 / 60.0).abs() < 1e-6, "the show stopped: {live}");
    assert_eq!(
        again.time(),
        live,
        "the replay's clock: {} vs {live}",
        again.time()
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Writes a recording made by hand (`raw`, before compression) with the
/// default configuration into `dir`, and plays it: the show after it and
/// the frames played.
fn play_by_hand(dir: &Path, raw: &[u8]) -> (Show, u64) {
    use std::io::Write;
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("config.toml"), Config::default().to_toml()).unwrap();
    let file = std::fs::File::create(dir.join("show.rec")).unwrap();
    let mut gz = flate2::write::GzEncoder::new(file, flate2::Compression::default());
    gz.write_all(raw).unwrap();
    gz.finish().unwrap();
    let (config, mut replay) = Replay::open(dir).unwrap();
    let mut show = Show::new(config, Box::new(NoCamera), None, CaptureMode::Inline);
    while replay.step(&mut show).unwrap() {}
    (show, replay.frames())
}

#[test]
fn a_recording_of_the_first_format_still_plays() {
    // Version 1 counted a frame's events in one byte. Two frames by hand:
    // a pause before the first, nothing before the second; no silhouettes.
    let dir = std::env::temp_dir().join(format!("rutsubo-v1-{}", std::process::id()));
    let mut raw = b"RUTSREC1".to_vec();
    for (wall, events) in [(0.0f64, &[3u8][..]), (1.0 / 60.0, &[][..])] {
        raw.extend_from_slice(&wall.to_le_bytes());
        raw.push(events.len() as u8);
        raw.extend_from_slice(events);
        raw.push(0);
    }
    let (show, frames) = play_by_hand(&dir, &raw);
    assert_eq!(frames, 2);
    assert_eq!(show.time(), 0.0, "paused before the first frame");
    std::fs::remove_dir_all(&dir).ok();
}

/// Records `frames` frames of the demo show; from frame 30, for 60 frames
/// (a second), `drag` is called before each frame, as the panel calls
/// `apply_config` while a slider is dragged. Returns the recording's size
/// on disk (after compression).
fn recording_size(dir: &Path, drag: impl Fn(&mut Show, u32)) -> u64 {
    std::fs::remove_dir_all(dir).ok();
    let config = Config::default();
    let demo = Box::new(capture::DemoSource::default());
    let mut show = Show::new(config.clone(), demo, None, CaptureMode::Inline);
    show.keep_journal(true);
    let mut rec = Recorder::start(dir, &config, 64).unwrap();
    for f in 0..150u32 {
        if (30..90).contains(&f) {
            drag(&mut show, f - 30);
        }
        show.frame(f as f64 / 60.0);
        rec.record(f as f64 / 60.0, &mut show);
    }
    rec.finish();
    std::fs::metadata(dir.join("show.rec")).unwrap().len()
}

#[test]
fn a_second_of_slider_drag_adds_little_to_a_recording() {
    let dir = std::env::temp_dir().join(format!("rutsubo-drag-{}", std::process::id()));
    let still = recording_size(&dir, |_, _| {});
    // A slider moved a little every frame.
    let dragged = recording_size(&dir, |show, i| {
        let mut c = show.config().clone();
        c.sph.flip.flip_ratio = 0.95 - 0.004 * i as f32;
        show.apply_config(c);
    });
    // The pointer held still on the slider: the same config again.
    let held = recording_size(&dir, |show, _| {
        let c = show.config().clone();
        show.apply_config(c);
    });
    let per_frame = |bytes: u64| (bytes as f64 - still as f64) / 60.0;
    eprintln!(
        "recording: {still} bytes still; a second of drag adds {:.1} B a frame, of a held slider {:.1}",
        per_frame(dragged),
        per_frame(held)
    );
    assert!(
        per_frame(dragged) < 24.0,
        "a dragged slider adds {:.1} B a frame",
        per_frame(dragged)
    );
    assert_eq!(held, still, "the same config again is not journaled");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_recording_of_the_second_format_still_plays() {
    // Version 2 kept each new configuration whole (event 4). Three frames
    // by hand: a configuration with water bodies and a shorter interval
    // before the first, a pause before the third; no silhouettes.
    let dir = std::env::temp_dir().join(format!("rutsubo-v2-{}", std::process::id()));
    let mut taken = Config::default();
    taken.show.mode = Mode::Water;
    taken.show.spawn_interval = 2.0;
    let text = taken.to_toml();
    let mut config_event = vec![4u8];
    config_event.extend_from_slice(&(text.len() as u32).to_le_bytes());
    config_event.extend_from_slice(text.as_bytes());
    let mut raw = b"RUTSREC2".to_vec();
    for (f, events) in [(0, vec![config_event]), (1, vec![]), (2, vec![vec![3u8]])] {
        raw.extend_from_slice(&(f as f64 / 60.0).to_le_bytes());
        raw.extend_from_slice(&(events.len() as u32).to_le_bytes());
        for e in events {
            raw.extend_from_slice(&e);
        }
        raw.push(0);
    }
    let (show, frames) = play_by_hand(&dir, &raw);
    assert_eq!(frames, 3);
    assert_eq!(*show.config(), taken, "the whole configuration was taken");
    let two = 2.0 * f64::from(taken.show.frame_dt);
    assert_eq!(show.time(), two, "paused before the third frame");
    std::fs::remove_dir_all(&dir).ok();
}
