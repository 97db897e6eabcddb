//! A fake camera behind the same traits as a real one (`capture::device`'s
//! `Device` and `Opener`, run by the same capture thread, its buffers in
//! YUYV or MJPEG through the same decoders), linked to the show as the
//! window links a camera: on its own thread, with the demo to fall back on.
//! Driven through an unplug and its return, a 10 s hang, changes of size
//! and encoding mid-stream, garbage, and delivery at 5 and 120 fps; the
//! frame loop's side is polled at 60 Hz of real time, as the window would.
//! The unplug, the hang and the garbage also under the person rule, its
//! network on the capture thread.

use capture::decode::Encoding;
use capture::device::{Device, DeviceSource, Opener};
use capture::{CaptureError, DemoSource, Frame, FrameSource, PixelizeParams};
use rutsubo::show::capture_link::{CaptureLink, CaptureMode};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const CAMERA: &str = "fake camera";
const DEMO: &str = "built-in demo";

/// What the fake camera does, changed by the test while it runs.
#[derive(Debug)]
struct World {
    /// The device is there (unplugged: every call fails, as a vanished
    /// `/dev/videoN` does).
    plugged: bool,
    /// Unplugs so far: a device opened before the last one stays dead, as
    /// a file descriptor of a vanished node does.
    unplugs: u32,
    /// Frames a second it delivers.
    fps: f64,
    /// Encoding and size of its buffers.
    encoding: Encoding,
    width: u32,
    height: u32,
    /// The next call blocks this long first.
    hang: Option<Duration>,
    /// This many of the next buffers are garbage.
    garbage: u32,
    /// Buffers handed out (good or not), and openings.
    delivered: u64,
    opened: u32,
}

impl World {
    fn new(fps: f64) -> Arc<Mutex<World>> {
        Arc::new(Mutex::new(World {
            plugged: true,
            unplugs: 0,
            fps,
            encoding: Encoding::Yuyv,
            width: 160,
            height: 120,
            hang: None,
            garbage: 0,
            delivered: 0,
            opened: 0,
        }))
    }

    fn plug(&mut self, on: bool) {
        if self.plugged && !on {
            self.unplugs += 1;
        }
        self.plugged = on;
    }
}

/// A white wall with a dark visitor-sized block in the middle, as the
/// camera's buffer in `encoding`.
fn buffer(encoding: Encoding, width: u32, height: u32) -> Vec<u8> {
    let dark = |x: u32, y: u32| {
        (width * 3 / 8..width * 5 / 8).contains(&x) && (height / 4..height * 3 / 4).contains(&y)
    };
    match encoding {
        Encoding::Yuyv => {
            let mut out = Vec::with_capacity((width * height * 2) as usize);
            for y in 0..height {
                for x in (0..width).step_by(2) {
                    let luma = if dark(x, y) { 40 } else { 235 };
                    out.extend_from_slice(&[luma, 128, luma, 128]);
                }
            }
            out
        }
        Encoding::Mjpeg => {
            let img = image::RgbImage::from_fn(width, height, |x, y| {
                image::Rgb(if dark(x, y) { [30; 3] } else { [250; 3] })
            });
            let mut out = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90)
                .encode_image(&img)
                .expect("encodes");
            out
        }
    }
}

/// Bytes that are no picture: a JPEG's start and then noise, or a YUYV
/// buffer cut short.
fn garbage(encoding: Encoding, n: u64) -> Vec<u8> {
    let mut x = n.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut noise: Vec<u8> = (0..500)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect();
    if encoding == Encoding::Mjpeg {
        noise[..2].copy_from_slice(&[0xFF, 0xD8]);
    }
    noise
}

/// The world, and the unplugs there had been when it was opened.
struct FakeCamera(Arc<Mutex<World>>, u32);

impl Device for FakeCamera {
    fn frame(&mut self) -> Result<Frame, CaptureError> {
        let hang = self.0.lock().unwrap().hang.take();
        if let Some(hang) = hang {
            std::thread::sleep(hang);
        }
        let fps = self.0.lock().unwrap().fps;
        std::thread::sleep(Duration::from_secs_f64(1.0 / fps));
        let mut w = self.0.lock().unwrap();
        if !w.plugged || w.unplugs != self.1 {
            return Err(CaptureError::Camera(
                "/dev/video0: lost: No such device".into(),
            ));
        }
        w.delivered += 1;
        let (encoding, width, height) = (w.encoding, w.width, w.height);
        let data = if w.garbage > 0 {
            w.garbage -= 1;
            garbage(encoding, w.delivered)
        } else {
            buffer(encoding, width, height)
        };
        drop(w);
        encoding.decode(&data, width, height, width as usize * 2)
    }
}

struct FakeOpener(Arc<Mutex<World>>);

impl Opener for FakeOpener {
    type Device = FakeCamera;

    fn open(&mut self) -> Result<(String, FakeCamera), CaptureError> {
        let mut w = self.0.lock().unwrap();
        if !w.plugged {
            return Err(CaptureError::Camera("no /dev/video0".into()));
        }
        w.opened += 1;
        Ok((CAMERA.into(), FakeCamera(self.0.clone(), w.unplugs)))
    }
}

/// The fake camera linked as the window links a camera, segmented by
/// `params`, falling back to the demo after `timeout` seconds without a
/// good frame.
fn link_with(world: &Arc<Mutex<World>>, timeout: f32, params: PixelizeParams) -> CaptureLink {
    let camera = DeviceSource::start(FakeOpener(world.clone())).expect("opens");
    assert_eq!(camera.name(), CAMERA);
    CaptureLink::new(
        CaptureMode::Thread,
        Box::new(camera),
        Some(Box::new(DemoSource::default())),
        params,
        timeout,
    )
}

/// [`link_with`] the default (white-wall) rule.
fn link(world: &Arc<Mutex<World>>, timeout: f32) -> CaptureLink {
    link_with(world, timeout, PixelizeParams::default())
}

/// The person rule: its network runs on the capture thread for every frame.
fn person() -> PixelizeParams {
    PixelizeParams {
        segmentation: capture::Segmentation::Person,
        ..PixelizeParams::default()
    }
}

/// What one poll saw.
#[derive(Clone, Debug)]
struct Tick {
    /// Seconds since the polling began.
    at: f64,
    source: String,
    /// Cells of the new silhouette, if one came.
    cells: Option<usize>,
    /// How long the poll took [s].
    took: f64,
}

/// Polls the link at 60 Hz for `seconds`, show time being real time since
/// `start`; calls `during` before each poll with the time since the
/// polling began.
fn poll_for(
    link: &mut CaptureLink,
    start: Instant,
    seconds: f64,
    mut during: impl FnMut(f64),
) -> Vec<Tick> {
    let begin = Instant::now();
    let mut ticks = Vec::new();
    loop {
        let at = begin.elapsed().as_secs_f64();
        if at >= seconds {
            return ticks;
        }
        during(at);
        let t0 = Instant::now();
        let silhouette = link.poll(start.elapsed().as_secs_f64());
        ticks.push(Tick {
            at,
            source: link.source_name().to_string(),
            cells: silhouette.map(|s| s.cells.len()),
            took: t0.elapsed().as_secs_f64(),
        });
        std::thread::sleep(Duration::from_secs_f64(1.0 / 60.0));
    }
}

/// The first tick at or after `from` on `source`.
fn first_on(ticks: &[Tick], source: &str, from: f64) -> Option<f64> {
    ticks
        .iter()
        .find(|t| t.at >= from && t.source == source)
        .map(|t| t.at)
}

/// Silhouettes that came in `from..to`.
fn silhouettes(ticks: &[Tick], from: f64, to: f64) -> usize {
    ticks
        .iter()
        .filter(|t| t.at >= from && t.at < to && t.cells.is_some())
        .count()
}

#[test]
fn an_unplugged_camera_gives_way_to_the_demo_and_is_back_within_2_s_of_its_return() {
    unplugged(PixelizeParams::default());
}

#[test]
fn an_unplugged_camera_under_the_person_rule_gives_way_and_is_back() {
    unplugged(person());
}

fn unplugged(params: PixelizeParams) {
    let world = World::new(30.0);
    let start = Instant::now();
    let mut link = link_with(&world, 1.0, params);
    let (unplug, replug) = (1.0, 3.5);
    let ticks = poll_for(&mut link, start, 6.0, |at| {
        world.lock().unwrap().plug(!(unplug..replug).contains(&at));
    });
    assert!(
        silhouettes(&ticks, 0.2, unplug) > 10,
        "the camera's frames did not come: {ticks:?}"
    );
    let to_demo = first_on(&ticks, DEMO, 0.0).expect("never fell back to the demo");
    // Not before `show.source_timeout` (1 s here) without a good frame, and
    // not long after.
    assert!(
        (unplug + 0.9..unplug + 2.0).contains(&to_demo),
        "fell back at {to_demo:.2} s, the camera went at {unplug} s"
    );
    assert!(
        silhouettes(&ticks, to_demo + 0.2, replug) > 5,
        "the demo gave no silhouettes"
    );
    let back = first_on(&ticks, CAMERA, replug).expect("never back on the camera");
    assert!(
        back - replug < 2.0,
        "back on the camera {:.2} s after its return",
        back - replug
    );
    assert!(silhouettes(&ticks, back, 6.0) > 10, "{ticks:?}");
    assert!(world.lock().unwrap().opened >= 2, "never reopened");
}

#[test]
fn a_camera_that_hangs_for_10_s_never_stalls_the_picture() {
    hangs(PixelizeParams::default());
}

#[test]
fn a_camera_that_hangs_under_the_person_rule_never_stalls_the_picture() {
    hangs(person());
}

fn hangs(params: PixelizeParams) {
    let world = World::new(30.0);
    let start = Instant::now();
    let mut link = link_with(&world, 1.0, params);
    let hang_at = 0.5;
    let mut hung = false;
    let ticks = poll_for(&mut link, start, 13.0, |at| {
        if at >= hang_at && !hung {
            world.lock().unwrap().hang = Some(Duration::from_secs(10));
            hung = true;
        }
    });
    let slowest = ticks.iter().map(|t| t.took).fold(0.0, f64::max);
    assert!(
        slowest < 0.05,
        "a poll waited {:.0} ms for the camera",
        slowest * 1e3
    );
    let to_demo = first_on(&ticks, DEMO, 0.0).expect("never fell back to the demo");
    assert!(to_demo < hang_at + 2.5, "fell back only at {to_demo:.2} s");
    // The picture goes on while the camera hangs: the demo's silhouettes,
    // about 30 a second, in every second of the hang.
    for s in (to_demo.ceil() as usize)..10 {
        let got = silhouettes(&ticks, s as f64, s as f64 + 1.0);
        assert!(got >= 10, "{got} silhouettes in second {s} of the hang");
    }
    let back = first_on(&ticks, CAMERA, hang_at + 10.0).expect("never back on the camera");
    assert!(
        back < hang_at + 12.0,
        "back on the camera only at {back:.2} s"
    );
    // The hang was no error: the device was never reopened.
    assert_eq!(world.lock().unwrap().opened, 1);
}

#[test]
fn size_and_encoding_changing_mid_stream_keep_the_silhouettes_coming() {
    let world = World::new(30.0);
    let start = Instant::now();
    let mut link = link(&world, 1.0);
    // YUYV 160x120, then MJPEG 320x240, YUYV 64x48, MJPEG 640x360 (another
    // aspect), each for 0.6 s.
    let phases = [
        (Encoding::Yuyv, 160, 120),
        (Encoding::Mjpeg, 320, 240),
        (Encoding::Yuyv, 64, 48),
        (Encoding::Mjpeg, 640, 360),
    ];
    let ticks = poll_for(&mut link, start, 2.4, |at| {
        let (encoding, width, height) = phases[((at / 0.6) as usize).min(3)];
        let mut w = world.lock().unwrap();
        (w.encoding, w.width, w.height) = (encoding, width, height);
    });
    assert!(
        ticks.iter().all(|t| t.source == CAMERA),
        "fell back to the demo: {ticks:?}"
    );
    let grid = (PixelizeParams::default().cols * PixelizeParams::default().rows) as usize;
    for (i, phase) in phases.iter().enumerate() {
        // Past the switch's first frames: the block is found in each mode,
        // the wall is not.
        let from = i as f64 * 0.6 + 0.2;
        let cells: Vec<usize> = ticks
            .iter()
            .filter(|t| t.at >= from && t.at < from + 0.4)
            .filter_map(|t| t.cells)
            .collect();
        assert!(cells.len() >= 5, "{phase:?}: {} silhouettes", cells.len());
        for c in cells {
            assert!(
                c > grid / 20 && c < grid / 2,
                "{phase:?}: {c} of {grid} cells are the visitor"
            );
        }
    }
    assert_eq!(world.lock().unwrap().opened, 1);
}

#[test]
fn garbage_frames_keep_the_last_silhouette_and_good_ones_follow_at_once() {
    garbage_bursts(PixelizeParams::default());
}

#[test]
fn garbage_frames_under_the_person_rule_keep_the_last_silhouette() {
    garbage_bursts(person());
}

fn garbage_bursts(params: PixelizeParams) {
    let world = World::new(30.0);
    let start = Instant::now();
    let mut link = link_with(&world, 1.0, params);
    let mut sent = [false; 2];
    // 12 garbage YUYV buffers at 0.5 s (0.4 s of them), 12 garbage MJPEG
    // buffers at 1.5 s: each burst shorter than the timeout.
    let ticks = poll_for(&mut link, start, 2.6, |at| {
        let mut w = world.lock().unwrap();
        for (k, (when, encoding)) in [(0.5, Encoding::Yuyv), (1.5, Encoding::Mjpeg)]
            .into_iter()
            .enumerate()
        {
            if at >= when && !sent[k] {
                (w.encoding, w.garbage) = (encoding, 12);
                sent[k] = true;
            }
        }
    });
    assert!(
        ticks.iter().all(|t| t.source == CAMERA),
        "fell back to the demo: {ticks:?}"
    );
    // No silhouette from garbage: the middle of each burst brings none...
    for burst in [0.5, 1.5] {
        assert_eq!(
            silhouettes(&ticks, burst + 0.1, burst + 0.3),
            0,
            "a silhouette came from garbage at {burst} s"
        );
        // ...and good frames follow it at once.
        assert!(
            silhouettes(&ticks, burst + 0.6, burst + 0.9) >= 5,
            "no good frame after the garbage at {burst} s: {ticks:?}"
        );
    }
    // A bad frame is one picture lost, not the device: never reopened.
    let w = world.lock().unwrap();
    assert_eq!((w.opened, w.garbage), (1, 0));
}

/// Delivery at `fps`, polled at 60 Hz for 2 s: the silhouettes that came
/// and the polls made.
fn delivered_at(fps: f64) -> (usize, usize, u64) {
    let world = World::new(fps);
    let start = Instant::now();
    let mut link = link(&world, 1.0);
    // The first second settles the threads; the next two are counted.
    let ticks = poll_for(&mut link, start, 3.0, |_| {});
    assert!(
        ticks.iter().all(|t| t.source == CAMERA),
        "{fps} fps: fell back to the demo"
    );
    let counted = ticks.iter().filter(|t| t.at >= 1.0).count();
    let delivered = world.lock().unwrap().delivered;
    (silhouettes(&ticks, 1.0, 3.0), counted, delivered)
}

#[test]
fn a_camera_at_5_fps_gives_each_of_its_frames_and_no_fallback() {
    let (got, polls, _) = delivered_at(5.0);
    // 2 s at 5 fps: 10 frames, each seen once (at most one per poll).
    assert!(
        (8..=11).contains(&got),
        "{got} silhouettes in 2 s of a 5 fps camera ({polls} polls)"
    );
}

#[test]
fn a_camera_at_120_fps_gives_the_newest_frame_at_every_poll() {
    let (got, polls, delivered) = delivered_at(120.0);
    // Faster than the frame loop: a new silhouette at (nearly) every poll,
    // never a backlog.
    assert!(got <= polls, "{got} silhouettes for {polls} polls");
    assert!(
        got * 10 >= polls * 7,
        "{got} silhouettes for {polls} polls of a 120 fps camera"
    );
    assert!(
        delivered as usize > got,
        "the camera delivered {delivered} frames, the show took {got}"
    );
}
