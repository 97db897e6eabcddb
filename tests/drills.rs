//! Fault drills: the capture link and the frame loop driven by a scripted
//! frame source that stops, errors, changes size, sends zero-sized frames
//! and garbage, blocks for seconds, or panics. The show must go on with the
//! last good silhouette (or the demo after the timeout), log each problem
//! once, and come back when good frames do.

use capture::{CaptureError, Frame, FrameSource, PixelizeParams, Silhouette};
use rutsubo::show::capture_link::{CaptureLink, CaptureMode};
use rutsubo::{Config, Show};
use sph_core::SolverKind;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Every log line of this test binary, to count how often a problem is told.
static LINES: Mutex<Vec<String>> = Mutex::new(Vec::new());

struct Collect;

impl log::Log for Collect {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::Level::Info
    }
    fn log(&self, r: &log::Record) {
        LINES
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(r.args().to_string());
    }
    fn flush(&self) {}
}

fn init_log() {
    let _ = log::set_logger(&Collect);
    log::set_max_level(log::LevelFilter::Info);
}

/// Log lines that contain both `who` and `what`.
fn told(who: &str, what: &str) -> usize {
    LINES
        .lock()
        .unwrap()
        .iter()
        .filter(|l| l.contains(who) && l.contains(what))
        .count()
}

/// What the scripted source does at a moment of show time.
#[derive(Clone, Copy, Debug)]
enum Act {
    /// A white 320 x 480 frame with a dark person-sized block.
    Good,
    /// A good scene at another resolution (the camera switched modes).
    OtherSize,
    /// Nothing new.
    Silent,
    /// An error from the driver.
    Error,
    /// A frame with width 0.
    ZeroSized,
    /// A frame whose buffer does not match its size.
    Garbage,
    /// A bug in the source.
    Panic,
}

/// Plays `script`: (start time [s], act) pairs, each until the next one.
struct Scripted {
    name: String,
    script: Vec<(f64, Act)>,
}

fn scene(w: u32, h: u32) -> Frame {
    let mut f = Frame::filled(w, h, [255, 255, 255]);
    for y in h / 4..h * 3 / 4 {
        for x in w * 3 / 8..w * 5 / 8 {
            let i = ((y * w + x) * 3) as usize;
            f.rgb[i..i + 3].copy_from_slice(&[200, 30, 30]);
        }
    }
    f
}

impl FrameSource for Scripted {
    fn name(&self) -> String {
        self.name.clone()
    }
    fn frame_at(&mut self, time: f64) -> Result<Option<Frame>, CaptureError> {
        let act = self
            .script
            .iter()
            .rev()
            .find(|(t, _)| time >= *t)
            .map_or(Act::Silent, |(_, a)| *a);
        match act {
            Act::Good => Ok(Some(scene(320, 480))),
            Act::OtherSize => Ok(Some(scene(640, 360))),
            Act::Silent => Ok(None),
            Act::Error => Err(CaptureError::Camera("device unplugged".into())),
            Act::ZeroSized => Ok(Some(Frame {
                width: 0,
                height: 480,
                rgb: Vec::new(),
            })),
            Act::Garbage => Ok(Some(Frame {
                width: 320,
                height: 480,
                rgb: vec![7; 1234],
            })),
            Act::Panic => panic!("scripted source bug"),
        }
    }
}

fn scripted(name: &str, script: &[(f64, Act)]) -> Box<dyn FrameSource> {
    Box::new(Scripted {
        name: name.into(),
        script: script.to_vec(),
    })
}

fn params() -> PixelizeParams {
    PixelizeParams {
        mirror: false,
        ..Default::default()
    }
}

/// Polls at 60 fps from `from` to `to` [s]; returns the silhouettes that came.
fn run(link: &mut CaptureLink, from: f64, to: f64) -> Vec<Silhouette> {
    let frames = (from * 60.0).round() as u32..(to * 60.0).round() as u32;
    frames.filter_map(|f| link.poll(f as f64 / 60.0)).collect()
}

#[test]
fn bad_frames_keep_the_last_silhouette_are_told_once_and_recover() {
    init_log();
    let who = "drill-bad-frames";
    let mut link = CaptureLink::new(
        CaptureMode::Inline,
        scripted(
            who,
            &[
                (0.0, Act::Good),
                (1.0, Act::Error),
                (2.0, Act::ZeroSized),
                (3.0, Act::Garbage),
                (4.0, Act::OtherSize),
                (5.0, Act::Good),
            ],
        ),
        None,
        params(),
        60.0,
    );
    let good = run(&mut link, 0.0, 1.0);
    assert_eq!(good.len(), 60);
    let person = good[0].cells.len();
    assert!(good[0].present && person > 100, "{person} cells");
    // Error, zero-sized and garbage frames: nothing new for three seconds.
    assert!(run(&mut link, 1.0, 4.0).is_empty());
    assert_eq!(told(who, "device unplugged"), 1, "errors are told once");
    assert_eq!(told(who, "zero-sized"), 1);
    assert_eq!(told(who, "bytes, expected"), 1);
    // Another resolution is a good frame: cropped to the grid, same person.
    let other = run(&mut link, 4.0, 5.0);
    assert_eq!(other.len(), 60);
    assert!(other[0].present);
    assert_eq!(told(who, "frames are back"), 1);
    assert_eq!(run(&mut link, 5.0, 6.0)[0].cells.len(), person);
}

#[test]
fn a_silent_source_falls_back_to_the_demo_and_comes_back() {
    init_log();
    let who = "drill-silent";
    let mut link = CaptureLink::new(
        CaptureMode::Inline,
        scripted(
            who,
            &[(0.0, Act::Good), (1.0, Act::Silent), (10.0, Act::Good)],
        ),
        Some(Box::new(capture::DemoSource::default())),
        params(),
        5.0,
    );
    assert_eq!(run(&mut link, 0.0, 1.0).len(), 60);
    // Silent: nothing for the timeout (5 s after the last good frame) ...
    assert!(run(&mut link, 1.0, 5.9).is_empty());
    assert_eq!(link.source_name(), who);
    // ... then the demo.
    let demo = run(&mut link, 6.1, 9.9);
    assert!(!demo.is_empty(), "the demo delivers");
    assert_eq!(link.source_name(), "built-in demo");
    assert_eq!(
        told(who, "no good frame for 5 s; running on built-in demo"),
        1
    );
    // Good frames again: back on the scripted source at once.
    let back = run(&mut link, 10.0, 10.5);
    assert_eq!(back.len(), 30);
    assert_eq!(link.source_name(), who);
    assert_eq!(told(who, "frames are back"), 1);
}

/// Good frames, `at` of them: then it tells the test it is stuck
/// (`stuck`) and blocks inside `frame_at` until the test lets it go
/// (`release`), or a minute passes (then `late` is set: the frame loop
/// waited for it); then good frames again.
struct Gate {
    at: u32,
    delivered: u32,
    stuck: std::sync::mpsc::Sender<()>,
    release: std::sync::mpsc::Receiver<()>,
    late: std::sync::Arc<std::sync::atomic::AtomicBool>,
    done: bool,
}

impl FrameSource for Gate {
    fn name(&self) -> String {
        "drill-blocking".into()
    }
    fn frame_at(&mut self, _time: f64) -> Result<Option<Frame>, CaptureError> {
        if self.delivered == self.at && !self.done {
            self.done = true;
            let _ = self.stuck.send(());
            if self.release.recv_timeout(Duration::from_secs(60)).is_err() {
                self.late.store(true, std::sync::atomic::Ordering::SeqCst);
            }
        }
        self.delivered += 1;
        Ok(Some(scene(320, 480)))
    }
}

#[test]
fn a_blocking_source_does_not_stall_the_frame_loop() {
    init_log();
    let mut config = Config::default();
    config.show.spawn_interval = 0.5;
    let (stuck_tx, stuck) = std::sync::mpsc::channel();
    let (release, release_rx) = std::sync::mpsc::channel();
    let late = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let source = Gate {
        at: 30,
        delivered: 0,
        stuck: stuck_tx,
        release: release_rx,
        late: late.clone(),
        done: false,
    };
    let mut show = Show::new(config, Box::new(source), None, CaptureMode::Thread);
    let start = Instant::now();
    let wall = |start: Instant| start.elapsed().as_secs_f64();
    // Frames until the source is stuck inside the camera call.
    while stuck.try_recv().is_err() {
        show.frame(wall(start));
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the source never ran"
        );
    }
    // Two seconds of frames while it stays stuck: a loop that waited for
    // the source would get through none of them before the source gave up.
    let time = show.time();
    while show.time() < time + 2.0 {
        show.frame(wall(start));
    }
    release.send(()).expect("the source is still waiting");
    assert!(
        !late.load(std::sync::atomic::Ordering::SeqCst),
        "the frame loop waited for the source"
    );
    assert!(show.spawns() >= 1, "the body from before the block spawned");
}

#[test]
fn a_panicking_source_costs_frames_not_the_show() {
    init_log();
    let who = "drill-panic";
    for mode in [CaptureMode::Inline, CaptureMode::Thread] {
        let mut link = CaptureLink::new(
            mode,
            scripted(
                who,
                &[(0.0, Act::Good), (1.0, Act::Panic), (2.0, Act::Good)],
            ),
            None,
            params(),
            60.0,
        );
        let mut got = 0;
        let mut t = 0.0;
        while t < 3.0 {
            got += link.poll(t).is_some() as usize;
            t += 1.0 / 60.0;
            // The thread answers each request before the next, so both
            // modes see the same frames.
            assert!(
                link.wait_for_answer(Duration::from_secs(10)),
                "{mode:?}: no answer at {t:.2} s"
            );
        }
        // Good frames before and after the panics came through: the one
        // second of panics costs its 60 frames, nothing more (thread mode hands
        // each silhouette over one poll late, so its last one is not seen).
        let want = if mode == CaptureMode::Thread {
            119
        } else {
            120
        };
        assert_eq!(got, want, "{mode:?}: silhouettes");
    }
    // A panic every frame for a second, in each of the two runs: told once each.
    assert_eq!(told(who, "panicked"), 2);
}

fn diverging_simulation_is_contained(solver: SolverKind) {
    let mut config = Config::default();
    config.sph.solver = solver;
    config.show.spawn_interval = 0.5;
    let source = scripted("drill-diverge", &[(0.0, Act::Good)]);
    let mut show = Show::new(config, source, None, CaptureMode::Inline);
    for f in 0..60 {
        show.frame(f as f64 / 60.0);
    }
    assert!(show.particles().len() > 100);
    // An absurd parameter set at runtime, past validation: stiffness a
    // million times the default, a viscosity that overshoots every step,
    // gravity ten thousand times the Earth's.
    let mut wild = show.config().clone();
    wild.sph.wcsph.pressure_stiffness *= 1e6;
    wild.sph.wcsph.viscosity *= 1e4;
    wild.sph.gravity *= 1e4;
    assert!(!show.apply_config(wild), "the tank is kept");
    let (w, h) = (show.config().sph.tank.width, show.config().sph.tank.height);
    // The real clock from here on, so the low-frame-rate reset can act.
    let start = Instant::now();
    let wall = || 1.0 + start.elapsed().as_secs_f64();
    let mut frames = 0;
    while start.elapsed() < Duration::from_secs(6) && frames < 400 {
        show.frame(wall());
        frames += 1;
        let p = show.particles();
        assert!(
            p.pos().iter().all(|x| x.is_finite()
                && x.x >= 0.0
                && x.x <= w
                && x.y >= 0.0
                && x.y <= h),
            "frame {frames}: a particle left the tank or became non-finite"
        );
        assert!(p.vel().iter().all(|v| v.is_finite()));
    }
    let c = show.tank().counters();
    eprintln!("{frames} frames, {} clears, {c}", show.clears());
    assert!(
        c.speed_clamped + c.diverged > 0,
        "the guard never acted: {c}"
    );
}

#[test]
fn a_diverging_simulation_is_contained_flip() {
    diverging_simulation_is_contained(SolverKind::Flip);
}

#[test]
fn a_diverging_simulation_is_contained_wcsph() {
    diverging_simulation_is_contained(SolverKind::Wcsph);
}

/// Sends SIGINT (what Ctrl-C sends) to a running `rutsubo` once its stderr
/// has said `ready` (its loop has started: the handler is in place), and
/// returns its exit status and stdout once it has finished (at most 30 s
/// later, else the test fails).
fn interrupt(args: &[&str], ready: &str) -> (std::process::ExitStatus, String) {
    use std::io::{BufRead, Read};
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_rutsubo"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the binary starts");
    // Stderr is read to its end on a thread of its own, so the child never
    // blocks on a full pipe; its lines come here.
    let stderr = child.stderr.take().unwrap();
    let (lines, said) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            let _ = lines.send(line);
        }
    });
    let started = Instant::now();
    loop {
        match said.recv_timeout(Duration::from_secs(120)) {
            Ok(line) if line.contains(ready) => break,
            Ok(_) => {}
            Err(e) => {
                let _ = child.kill();
                panic!(
                    "{args:?} never said {ready:?} ({e:?} after {:?})",
                    started.elapsed()
                );
            }
        }
    }
    let sent = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(sent.success());
    let deadline = Instant::now() + Duration::from_secs(30);
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("{args:?} did not exit within 30 s of Ctrl-C");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut out = String::new();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    (status, out)
}

#[test]
fn ctrl_c_ends_a_soak_cleanly_with_code_0() {
    let (status, out) = interrupt(
        &["soak", "--minutes", "600", "--render-every", "0"],
        "soak: started",
    );
    assert!(status.success(), "soak exited with {status:?}: {out}");
    let line = out
        .lines()
        .find(|l| l.starts_with("soak:"))
        .expect("a report");
    assert!(
        line.contains("panics=0") && line.contains("nan=0"),
        "{line}"
    );
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn ctrl_c_ends_a_headless_run_cleanly_with_code_0() {
    let dir = std::env::temp_dir().join(format!("rutsubo-ctrlc-{}", std::process::id()));
    let (status, out) = interrupt(
        &[
            "render", "--source", "demo", "--frames", "1000000", "--every", "100000", "--out",
        ]
        .iter()
        .copied()
        .chain([dir.to_str().unwrap()])
        .collect::<Vec<_>>(),
        "rutsubo: source:",
    );
    let _ = std::fs::remove_dir_all(&dir);
    assert!(status.success(), "headless exited with {status:?}: {out}");
    assert!(out.starts_with("wrote "), "{out}");
}

#[test]
fn a_frame_that_panics_starts_the_tank_afresh_and_the_show_goes_on() {
    let mut config = Config::default();
    config.show.spawn_interval = 0.5;
    let source = scripted("drill-frame-panic", &[(0.0, Act::Good)]);
    let mut show = Show::new(config, source, None, CaptureMode::Inline);
    for f in 0..60 {
        show.frame_guarded(f as f64 / 60.0).unwrap();
    }
    assert!(show.particles().len() > 100);
    // Break an invariant the solver relies on (all columns the same length),
    // as a bug would: the next frame panics inside the solver.
    show.break_tank_for_drill();
    let err = show.frame_guarded(1.0).expect_err("the broken tank panics");
    assert!(!err.message.is_empty());
    assert_eq!(show.particles().len(), 0, "the tank started afresh");
    for f in 61..180 {
        show.frame_guarded(f as f64 / 60.0).unwrap();
    }
    assert!(show.particles().len() > 100, "bodies spawn again");
    assert!(show.particles().pos().iter().all(|p| p.is_finite()));
}
