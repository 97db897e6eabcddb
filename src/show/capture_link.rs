//! The link between capture and the frame loop: a frame source and its
//! segmenter turn show time into silhouettes, either on a thread of their own
//! (the window: a slow or blocked source never stalls rendering) or inline
//! (headless runs and tests: deterministic, frame for frame).
//!
//! Problems are logged once, not every frame. When no good frame has come
//! for `timeout` seconds of show time the show runs on the fallback source
//! (the demo) while the first source keeps being asked; its first good frame
//! brings the show back to it.

use capture::{CaptureError, FrameSource, PixelizeParams, Segmenter, Silhouette};
use std::panic::AssertUnwindSafe;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Where the source and segmenter run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CaptureMode {
    /// In the caller's thread, inside [`CaptureLink::poll`].
    Inline,
    /// On a thread of their own; `poll` only hands over the newest result.
    Thread,
}

/// Changes to the segmenter, applied before its next frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CaptureCommand {
    /// Take the next frame as the empty background.
    Recalibrate,
    /// Mirror the picture (or not).
    SetMirror(bool),
    /// New settings (a reloaded config).
    SetParams(PixelizeParams),
}

/// A source, its segmenter, and the memory of the last problem.
struct Pump {
    source: Box<dyn FrameSource>,
    name: String,
    segmenter: Segmenter,
    last_error: Option<String>,
    /// Time the last frame that came took to segment [ms].
    busy_ms: f32,
}

impl Pump {
    fn new(source: Box<dyn FrameSource>, params: PixelizeParams) -> Self {
        Self {
            name: source.name(),
            source,
            segmenter: Segmenter::new(params),
            last_error: None,
            busy_ms: 0.0,
        }
    }

    fn apply(&mut self, command: CaptureCommand) {
        match command {
            CaptureCommand::Recalibrate => self.segmenter.request_calibration(),
            CaptureCommand::SetMirror(on) => self.segmenter.params.mirror = on,
            CaptureCommand::SetParams(params) => self.segmenter.params = params,
        }
    }

    /// The silhouette of the frame for show time `time`, if a good new one came.
    fn poll(&mut self, time: f64) -> Option<Silhouette> {
        let mut silhouette = Silhouette::default();
        let t0 = Instant::now();
        // A source that panics (a driver, a decoder) costs a frame, not the show.
        let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
            self.source.frame_at(time).and_then(|frame| match frame {
                Some(frame) => self
                    .segmenter
                    .process_keeping(std::sync::Arc::new(frame), &mut silhouette)
                    .map(|_| true),
                None => Ok(false),
            })
        }))
        .unwrap_or_else(|panic| {
            Err(CaptureError::Camera(format!(
                "the source panicked: {}",
                crate::show::panic::message(&panic)
            )))
        });
        if !matches!(result, Ok(false)) {
            self.busy_ms = t0.elapsed().as_secs_f32() * 1e3;
        }
        match result {
            Ok(true) => {
                if self.last_error.take().is_some() {
                    log::info!("{}: frames are back", self.name);
                }
                Some(silhouette)
            }
            Ok(false) => None,
            Err(e) => {
                let msg = e.to_string();
                if self.last_error.as_deref() != Some(msg.as_str()) {
                    log::warn!("{}: {msg}; keeping the last good silhouette", self.name);
                    self.last_error = Some(msg);
                }
                None
            }
        }
    }
}

/// What the frame loop and the capture thread share.
#[derive(Default)]
struct Mailbox {
    /// Show time of the newest request, taken by the thread.
    request: Option<f64>,
    commands: Vec<CaptureCommand>,
    /// Newest silhouette, taken by the frame loop.
    latest: Option<Silhouette>,
    /// Time the thread spent on its last frame [ms].
    busy_ms: f32,
    /// The thread took a request and has not answered it yet.
    working: bool,
    stop: bool,
}

struct Shared {
    mailbox: Mutex<Mailbox>,
    /// Wakes the thread: a request, or stop.
    wake: Condvar,
    /// Tells the frame loop's side that a request was answered.
    answered: Condvar,
}

impl Shared {
    /// The mailbox, even if the other side panicked while holding it: its
    /// contents are plain values, always consistent.
    fn lock(&self) -> MutexGuard<'_, Mailbox> {
        self.mailbox.lock().unwrap_or_else(|e| e.into_inner())
    }
}

struct Worker {
    name: String,
    shared: Arc<Shared>,
    handle: Option<JoinHandle<()>>,
}

impl Worker {
    fn start(mut pump: Pump) -> Self {
        let name = pump.name.clone();
        let shared = Arc::new(Shared {
            mailbox: Mutex::new(Mailbox::default()),
            wake: Condvar::new(),
            answered: Condvar::new(),
        });
        let theirs = shared.clone();
        let handle = std::thread::Builder::new()
            .name("capture".into())
            .spawn(move || {
                loop {
                    let (time, commands) = {
                        let mut m = theirs.lock();
                        while m.request.is_none() && !m.stop {
                            m = theirs.wake.wait(m).unwrap_or_else(|e| e.into_inner());
                        }
                        if m.stop {
                            return;
                        }
                        m.working = true;
                        (
                            m.request.take().expect("checked"),
                            std::mem::take(&mut m.commands),
                        )
                    };
                    for c in commands {
                        pump.apply(c);
                    }
                    let silhouette = pump.poll(time);
                    let mut m = theirs.lock();
                    m.busy_ms = pump.busy_ms;
                    if silhouette.is_some() {
                        m.latest = silhouette;
                    }
                    m.working = false;
                    drop(m);
                    theirs.answered.notify_all();
                }
            })
            .map_err(|e| log::error!("cannot start the capture thread: {e}"))
            .ok();
        Self {
            name,
            shared,
            handle,
        }
    }
}

impl Drop for Worker {
    /// Stops the thread without waiting for a source that blocks: it is
    /// joined only when it has already finished.
    fn drop(&mut self) {
        self.shared.lock().stop = true;
        self.shared.wake.notify_all();
        if let Some(h) = self.handle.take_if(|h| h.is_finished()) {
            let _ = h.join();
        }
    }
}

enum Backend {
    /// Boxed: a pump (its segmenter) is much larger than a worker's handle.
    Inline(Box<Pump>),
    Thread(Worker),
}

impl Backend {
    fn new(mode: CaptureMode, source: Box<dyn FrameSource>, params: PixelizeParams) -> Self {
        let pump = Pump::new(source, params);
        match mode {
            CaptureMode::Inline => Backend::Inline(Box::new(pump)),
            CaptureMode::Thread => Backend::Thread(Worker::start(pump)),
        }
    }

    fn name(&self) -> &str {
        match self {
            Backend::Inline(pump) => &pump.name,
            Backend::Thread(w) => &w.name,
        }
    }

    fn command(&mut self, command: CaptureCommand) {
        match self {
            Backend::Inline(pump) => pump.apply(command),
            Backend::Thread(w) => w.shared.lock().commands.push(command),
        }
    }

    /// Waits up to `timeout` until the last request was answered (at once
    /// inline); false when it was not.
    fn wait_for_answer(&self, timeout: Duration) -> bool {
        let Backend::Thread(w) = self else {
            return true;
        };
        let m = w.shared.lock();
        w.shared
            .answered
            .wait_timeout_while(m, timeout, |m| {
                (m.request.is_some() || m.working) && !m.stop
            })
            .is_ok_and(|(_, waited)| !waited.timed_out())
    }

    /// The newest silhouette, and the time capture spent on its last frame [ms].
    fn poll(&mut self, time: f64) -> (Option<Silhouette>, f32) {
        match self {
            Backend::Inline(pump) => (pump.poll(time), pump.busy_ms),
            Backend::Thread(w) => {
                let mut m = w.shared.lock();
                m.request = Some(time);
                let out = (m.latest.take(), m.busy_ms);
                drop(m);
                w.shared.wake.notify_one();
                out
            }
        }
    }
}

/// A frame source seen from the frame loop, with its fallback.
pub struct CaptureLink {
    mode: CaptureMode,
    primary: Backend,
    /// The fallback source, until it is first needed.
    spare: Option<Box<dyn FrameSource>>,
    /// The fallback, running, once it was needed.
    fallback: Option<Backend>,
    on_fallback: bool,
    params: PixelizeParams,
    timeout: f64,
    last_good: f64,
    busy_ms: f32,
}

impl std::fmt::Debug for CaptureLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CaptureLink")
            .field("source", &self.source_name())
            .field("mode", &self.mode)
            .finish()
    }
}

impl CaptureLink {
    /// Links `source`; after `timeout` seconds of show time without a good
    /// frame the show runs on `fallback`, and returns to `source` as soon as
    /// it delivers again.
    pub fn new(
        mode: CaptureMode,
        source: Box<dyn FrameSource>,
        fallback: Option<Box<dyn FrameSource>>,
        params: PixelizeParams,
        timeout: f32,
    ) -> Self {
        Self {
            primary: Backend::new(mode, source, params),
            mode,
            spare: fallback,
            fallback: None,
            on_fallback: false,
            params,
            timeout: timeout as f64,
            last_good: 0.0,
            busy_ms: 0.0,
        }
    }

    /// The backend of the source the show is on.
    fn active(&self) -> &Backend {
        match &self.fallback {
            Some(f) if self.on_fallback => f,
            _ => &self.primary,
        }
    }

    /// Name of the source the show is on.
    pub fn source_name(&self) -> &str {
        self.active().name()
    }

    /// Time capture spent on its last frame [ms] (on its own thread in
    /// thread mode).
    pub fn busy_ms(&self) -> f32 {
        self.busy_ms
    }

    /// Sends a change to the segmenters.
    pub fn command(&mut self, command: CaptureCommand) {
        match command {
            CaptureCommand::SetMirror(on) => self.params.mirror = on,
            CaptureCommand::SetParams(params) => self.params = params,
            CaptureCommand::Recalibrate => {}
        }
        self.primary.command(command);
        if let Some(f) = &mut self.fallback {
            f.command(command);
        }
    }

    /// Waits up to `timeout` until the source the show is on has answered
    /// the last [`Self::poll`] (thread mode; inline, it has by then). For
    /// tests and tools that must see every frame, frame for frame; the show
    /// never waits. False when the time ran out.
    pub fn wait_for_answer(&self, timeout: Duration) -> bool {
        self.active().wait_for_answer(timeout)
    }

    /// Asks for the frame at show time `time` and returns the newest good
    /// silhouette, if one came since the last call. In thread mode this never
    /// waits for the source.
    pub fn poll(&mut self, time: f64) -> Option<Silhouette> {
        let (silhouette, busy) = self.primary.poll(time);
        self.busy_ms = busy;
        if silhouette.is_some() {
            self.last_good = time;
            if self.on_fallback {
                log::warn!(
                    "{}: frames are back; leaving the fallback",
                    self.primary.name()
                );
                self.on_fallback = false;
            }
            return silhouette;
        }
        if !self.on_fallback && time - self.last_good > self.timeout {
            self.start_fallback();
        }
        let fallback = self.fallback.as_mut().filter(|_| self.on_fallback)?;
        let (silhouette, busy) = fallback.poll(time);
        self.busy_ms = busy;
        silhouette
    }

    fn start_fallback(&mut self) {
        if self.fallback.is_none() {
            let Some(spare) = self.spare.take() else {
                return;
            };
            self.fallback = Some(Backend::new(self.mode, spare, self.params));
        }
        self.on_fallback = true;
        log::warn!(
            "{}: no good frame for {:.0} s; running on {} until it delivers again",
            self.primary.name(),
            self.timeout,
            self.source_name()
        );
    }
}
