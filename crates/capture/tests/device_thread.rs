//! The capture thread driven by a fake device: one MJPEG frame that does not
//! decode is followed by the next frame at once (it once made the thread
//! sleep a second and reopen the camera, and the show lose 30 frames); a
//! device error is told once, waits, and reopens the device. What the thread
//! did is read from the device's own log of calls, not from the clock.

use capture::device::{Device, DeviceSource, Opener};
use capture::{CaptureError, Frame, FrameSource};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What the fake device does on each call, in order.
#[derive(Clone, Copy, Debug)]
enum Step {
    /// A good MJPEG picture, filled with this grey.
    Good(u8),
    /// A buffer that starts as a JPEG and is not one.
    Corrupt,
    /// The device is gone (unplugged).
    Gone,
}

/// A 16 x 16 JPEG of one grey.
fn jpeg(grey: u8) -> Vec<u8> {
    let img = image::RgbImage::from_pixel(16, 16, image::Rgb([grey; 3]));
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Jpeg).unwrap();
    out.into_inner()
}

/// Shared between the test and the fake: the script, the log of calls, and
/// whether the test has seen the script's last picture.
#[derive(Default)]
struct Script {
    steps: Vec<Step>,
    next: usize,
    log: Vec<String>,
    seen_last: bool,
}

struct Fake(Arc<Mutex<Script>>);

impl Device for Fake {
    fn frame(&mut self) -> Result<Frame, CaptureError> {
        let step = {
            let mut s = self.0.lock().unwrap();
            let step = s.steps.get(s.next).copied();
            if let Some(step) = step {
                s.next += 1;
                s.log.push(format!("{step:?}"));
            }
            step
        };
        match step {
            // The camera's own decoder, on the camera's own kind of buffer.
            Some(Step::Good(grey)) => capture::decode::mjpeg_to_rgb(&jpeg(grey)),
            Some(Step::Corrupt) => capture::decode::mjpeg_to_rgb(&[0xff, 0xd8, b'n', b'o', b't']),
            Some(Step::Gone) => Err(CaptureError::Camera("device disconnected".into())),
            // After the script, no new picture until the test has seen the
            // last one (so it cannot be overwritten unseen), then a camera
            // at 200 fps showing white.
            None => {
                while !self.0.lock().unwrap().seen_last {
                    std::thread::sleep(Duration::from_millis(1));
                }
                std::thread::sleep(Duration::from_millis(5));
                capture::decode::mjpeg_to_rgb(&jpeg(255))
            }
        }
    }

    fn stop(&mut self) {
        self.0.lock().unwrap().log.push("stop".into());
    }
}

struct FakeOpener(Arc<Mutex<Script>>);

impl Opener for FakeOpener {
    type Device = Fake;
    fn open(&mut self) -> Result<(String, Fake), CaptureError> {
        self.0.lock().unwrap().log.push("open".into());
        Ok(("fake camera".into(), Fake(self.0.clone())))
    }
}

/// Starts the thread on `steps`, polls it as the show would until the
/// script's last picture (grey `last`) has come; returns the device's log
/// and what the polls saw (grey levels and errors).
fn play(steps: &[Step], last: u8) -> (Vec<String>, Vec<String>) {
    let script = Arc::new(Mutex::new(Script {
        steps: steps.to_vec(),
        ..Script::default()
    }));
    let mut source = DeviceSource::start(FakeOpener(script.clone())).expect("opens");
    // Dropped before `source` (even when an assertion fails), so the fake
    // stops waiting and the thread can be joined.
    let _release = Release(script.clone());
    assert_eq!(source.name(), "fake camera");
    let mut seen: Vec<String> = Vec::new();
    let start = Instant::now();
    loop {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "never finished: {seen:?}"
        );
        match source.frame_at(0.0) {
            Ok(Some(f)) => {
                let grey = f.rgb[3 * (8 * 16 + 8)];
                if seen.last() != Some(&format!("{grey}")) {
                    seen.push(format!("{grey}"));
                }
                if script.lock().unwrap().next == steps.len() && grey.abs_diff(last) < 8 {
                    break;
                }
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(1)),
            Err(e) => seen.push(format!("error: {e}")),
        }
    }
    drop(_release);
    drop(source);
    let log = script.lock().unwrap().log.clone();
    (log, seen)
}

/// Tells the fake that the test has seen what it waited for.
struct Release(Arc<Mutex<Script>>);

impl Drop for Release {
    fn drop(&mut self) {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).seen_last = true;
    }
}

#[test]
fn a_frame_that_does_not_decode_is_followed_by_the_next_at_once() {
    let (log, seen) = play(&[Step::Good(40), Step::Corrupt, Step::Good(120)], 120);
    // Opened once; the corrupt frame is followed by the next call, with no
    // stop, wait or reopening between them.
    assert_eq!(
        log[..4],
        ["open", "Good(40)", "Corrupt", "Good(120)"],
        "{log:?}"
    );
    assert_eq!(log.iter().filter(|l| *l == "open").count(), 1, "{log:?}");
    assert_eq!(log.last().map(String::as_str), Some("stop"), "{log:?}");
    // The picture after it arrived (the test waits for it; the one before
    // may have been overwritten by it before a poll came: only the newest
    // is kept).
    assert!(
        seen.iter()
            .any(|s| s.parse::<u8>().is_ok_and(|g| g.abs_diff(120) < 8)),
        "{seen:?}"
    );
}

#[test]
fn a_lost_device_is_told_once_and_reopened() {
    let (log, seen) = play(&[Step::Good(40), Step::Gone, Step::Good(120)], 120);
    assert_eq!(
        log[..6],
        ["open", "Good(40)", "Gone", "stop", "open", "Good(120)"],
        "{log:?}"
    );
    let told = seen
        .iter()
        .filter(|s| s.contains("device disconnected"))
        .count();
    assert_eq!(told, 1, "told {told} times: {seen:?}");
}
