//! A live device captured on its own thread, whatever the device: the
//! camera (every backend) and the tests' fake devices go through the same
//! loop. The caller only ever sees the newest frame; a frame that does not
//! decode is followed by the next at once, and a device that errors or
//! disappears is reported, its last frame kept, and reopened every second.

use crate::{CaptureError, Frame, FrameSource};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// An open device, read on the capture thread.
pub trait Device {
    /// The next picture, decoded; blocks until the device has one. A
    /// [`CaptureError::BadFrame`] is one picture lost, a
    /// [`CaptureError::Camera`] the device lost (it is reopened).
    fn frame(&mut self) -> Result<Frame, CaptureError>;

    /// Stops the device's stream before it is dropped or reopened.
    fn stop(&mut self) {}
}

/// Opens a device on the capture thread (a camera may not move between
/// threads), at start and again after each device error.
pub trait Opener: Send + 'static {
    /// What it opens.
    type Device: Device;

    /// The device and its name for logs and the overlay.
    fn open(&mut self) -> Result<(String, Self::Device), CaptureError>;
}

/// How long [`DeviceSource::start`] waits for the first opening.
const OPEN_TIMEOUT: Duration = Duration::from_secs(10);

#[derive(Default)]
struct Shared {
    latest: Option<(u64, Frame)>,
    error: Option<String>,
}

/// A device running on its own thread, as a [`FrameSource`].
pub struct DeviceSource {
    name: String,
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    seen: u64,
    reported: Option<String>,
}

impl std::fmt::Debug for DeviceSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DeviceSource")
            .field("name", &self.name)
            .finish()
    }
}

impl DeviceSource {
    /// Opens the device (an error if it cannot be opened now, or not within
    /// 10 s) and starts the capture thread, which reopens it after failures.
    pub fn start<O: Opener>(mut opener: O) -> Result<Self, CaptureError> {
        let shared = Arc::new(Mutex::new(Shared::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let (s, st) = (shared.clone(), stop.clone());
        let (tx, rx) = std::sync::mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("camera".into())
            .spawn(move || match opener.open() {
                Ok((name, device)) => {
                    let _ = tx.send(Ok(name));
                    capture_loop(device, opener, s, st);
                }
                Err(e) => {
                    let _ = tx.send(Err(e));
                }
            })
            .map_err(|e| CaptureError::Camera(e.to_string()))?;
        let name = match rx.recv_timeout(OPEN_TIMEOUT) {
            Ok(Ok(name)) => name,
            Ok(Err(e)) => return Err(e),
            Err(_) => {
                stop.store(true, Ordering::Relaxed);
                return Err(CaptureError::Camera(format!(
                    "the device did not open within {} s",
                    OPEN_TIMEOUT.as_secs()
                )));
            }
        };
        Ok(Self {
            name,
            shared,
            stop,
            thread: Some(thread),
            seen: 0,
            reported: None,
        })
    }
}

fn capture_loop<O: Opener>(
    mut device: O::Device,
    mut opener: O,
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
) {
    let mut seq = 0u64;
    while !stop.load(Ordering::Relaxed) {
        match device.frame() {
            Ok(frame) => {
                seq += 1;
                let mut s = shared.lock().unwrap_or_else(|p| p.into_inner());
                s.latest = Some((seq, frame));
                s.error = None;
            }
            Err(e) => {
                shared.lock().unwrap_or_else(|p| p.into_inner()).error = Some(e.to_string());
                // A bad frame is followed by the next one at once; only a
                // device error waits and reopens the device.
                if let Some(wait) = crate::retry_after(&e) {
                    std::thread::sleep(wait);
                    device.stop();
                    if let Ok((_, d)) = opener.open() {
                        device = d;
                    }
                }
            }
        }
    }
    device.stop();
}

impl FrameSource for DeviceSource {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn frame_at(&mut self, _time: f64) -> Result<Option<Frame>, CaptureError> {
        let s = self.shared.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(e) = &s.error {
            if self.reported.as_ref() != Some(e) {
                self.reported = Some(e.clone());
                return Err(CaptureError::Camera(e.clone()));
            }
        } else {
            self.reported = None;
        }
        match &s.latest {
            Some((seq, frame)) if *seq > self.seen => {
                self.seen = *seq;
                Ok(Some(frame.clone()))
            }
            _ => Ok(None),
        }
    }
}

impl Drop for DeviceSource {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
