//! The camera's V4L2 backend against a real V4L2 device: frames written
//! into a v4l2loopback node (the kernel's virtual camera) come out of
//! `capture::camera` decoded, at the size written. Ignored where no
//! v4l2loopback module is loaded (`build.rs`), which includes CI.

#![cfg(all(target_os = "linux", not(feature = "nokhwa")))]

use capture::FrameSource;
use capture::camera::{self, CameraConfig};
use linuxvideo::format::{PixFormat, PixelFormat};
use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The first v4l2loopback node: its N of `/dev/videoN`.
fn loopback() -> Option<u32> {
    let mut nodes: Vec<u32> = std::fs::read_dir("/dev")
        .ok()?
        .filter_map(|e| {
            e.ok()?
                .file_name()
                .to_str()?
                .strip_prefix("video")?
                .parse()
                .ok()
        })
        .collect();
    nodes.sort();
    nodes.into_iter().find(|n| {
        linuxvideo::Device::open(format!("/dev/video{n}"))
            .and_then(|d| d.capabilities())
            .is_ok_and(|c| c.driver() == "v4l2 loopback")
    })
}

#[test]
#[cfg_attr(
    rutsubo_no_v4l2loopback,
    ignore = "needs a v4l2loopback device (Debian: v4l2loopback-dkms, then modprobe v4l2loopback)"
)]
fn frames_written_into_a_v4l2loopback_device_come_out_of_the_camera() {
    let n = loopback().expect("the v4l2loopback module is loaded, but no node is its");
    let (width, height) = (160u32, 120u32);
    let output = linuxvideo::Device::open(format!("/dev/video{n}"))
        .and_then(|d| d.video_output(PixFormat::new(width, height, PixelFormat::YUYV)))
        .expect("opens the loopback for output");
    // A white wall with a dark block in the middle, 30 times a second.
    let mut frame = Vec::with_capacity((width * height * 2) as usize);
    for y in 0..height {
        for x in (0..width).step_by(2) {
            let dark = (60..100).contains(&x) && (30..90).contains(&y);
            let luma = if dark { 40 } else { 235 };
            frame.extend_from_slice(&[luma, 128, luma, 128]);
        }
    }
    let stop = Arc::new(AtomicBool::new(false));
    let stopped = stop.clone();
    let writer = std::thread::spawn(move || {
        let mut output = output;
        while !stopped.load(Ordering::Relaxed) {
            output.write_all(&frame).expect("writes a frame");
            std::thread::sleep(Duration::from_millis(33));
        }
    });
    let result = std::panic::catch_unwind(|| {
        let mut cam = camera::start(CameraConfig {
            index: n,
            name: None,
            width,
            height,
            fps: 30,
        })
        .expect("the camera opens the loopback");
        let start = Instant::now();
        let got = loop {
            assert!(start.elapsed() < Duration::from_secs(10), "no frame came");
            match cam.frame_at(0.0) {
                Ok(Some(f)) => break f,
                _ => std::thread::sleep(Duration::from_millis(10)),
            }
        };
        assert_eq!((got.width, got.height), (width, height));
        assert_eq!(got.pixel(80, 60), [28, 28, 28]);
        assert_eq!(got.pixel(5, 5), [255, 255, 255]);
    });
    stop.store(true, Ordering::Relaxed);
    writer.join().unwrap();
    if let Err(panic) = result {
        std::panic::resume_unwind(panic);
    }
}
